//! Coarse 4-DoF pose from matched boxes: each match's centers compared along its reference
//! box's own axes, and the yaw of elongated boxes as a measurement of the rotation.
//!
//! A partially seen object's center moves along the sides that are cut, not across them: a
//! wall seen over 1.3 m in one map and 3.1 m in the other is off by up to metres along its
//! length and by centimetres across it, and its long axis gives the yaw between the maps to a
//! few degrees. One bound per match (as [`CenterBounds`](crate::coarse::CenterBounds) gives
//! GNC) must cover the worst axis and so throws both away. Here every match carries one bound
//! per axis of the reference box, and an elongated pair of boxes adds a yaw residual.
//!
//! The pose is found by hypothesise-and-verify: each elongated match gives two hypotheses
//! (its yaw and the yaw + π, translation from its centers), each pair of matches one (yaw and
//! translation from the two center pairs), and each elongated match with each tight one two
//! (the first's yaw, the second's centers); a pair of matches the best hypothesis so far
//! already explains is skipped (a heuristic: it would mostly propose that hypothesis again).
//! Every hypothesis is scored by the weighted truncated quadratic `Σ w · max(0, 1 − r²)` over
//! all matches (`r` in units of the bounds; `w` = 1 for a match whose horizontal bounds are
//! tight, less for one that places its object only to a metre); the best few are refined by
//! weighted least squares on their inliers, and the refined one with the best score plus label
//! support (how well it lays every box of one map, matched or not, on a box of the same label
//! in the other; only when the maps are given) wins. Both additions can be switched off
//! ([`BoxPoseConfig`]). Rotations are held as (cos, sin), so the search needs no trigonometry
//! per hypothesis.
//! Deterministic: fixed order, ties to the earlier hypothesis, no heap.

use nalgebra::{Point3, Vector3};

use super::{Transform, yaw_rotation};

mod refine;
mod support;

use refine::refine;

/// Settings of the box pose. The defaults were chosen on the training scenes
/// (scene0000–0003) of the ScanNet pairs: with the shipped encoder's matches, and
/// [`Self::full_weight_bound_m`] with weaker matches (see there).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct BoxPoseConfig {
    /// Bound of an axis whose two box sides agree, metres.
    pub base_m: f32,
    /// Metres of bound per metre of disagreement of the two box sides along that axis.
    pub per_extent_gap: f32,
    /// A box is elongated when its length is at least this many times its width; a match of
    /// two elongated boxes measures the yaw and bounds its centers loosely along the length.
    pub elongation: f32,
    /// Along the length of an elongated match, the bound is at least this share of the two
    /// lengths' mean (both maps may see different stretches of a wall).
    pub along_length_share: f32,
    /// Bound of the yaw residual of an elongated match, radians.
    pub yaw_bound_rad: f32,
    /// A match whose two horizontal bounds are both within this counts fully in a
    /// hypothesis's score; a looser one counts `√(full_weight_bound_m / its larger horizontal
    /// bound)`: a match that places its object only to a metre (a wall or a floor, whose
    /// center may slide along its length, or two boxes whose sides disagree) says less about
    /// the pose than a chair placed to centimetres. Infinity, or a value that is not positive
    /// (or NaN), weighs every match 1.
    ///
    /// Chosen on the training scenes with weaker matches than the shipped encoder's (the
    /// training-free descriptors, and the x⁰-only ablation's), where the box pose still misses
    /// pairs: 39 and 40 of 46 registered with every match weighing 1, 41 and 41 with 0.2 m
    /// (twice [`Self::base_m`]: boxes whose sides agree within 10 cm count fully; four
    /// weightings tried, this the best). The shipped encoder's and the shape-fused matches stay
    /// at 46 / 46.
    pub full_weight_bound_m: f32,
    /// Matches (in the given order) whose pairs are hypotheses, as pairs and as
    /// [`Self::yaw_and_position`]: bounds the work at `2 · matches + 5 · pair_matches² / 2`
    /// hypotheses.
    pub pair_matches: usize,
    /// Also hypothesise the yaw of each elongated match (and the yaw + π) with the translation
    /// of each other match that counts fully (weight 1, [`Self::full_weight_bound_m`]; every
    /// match when that setting weighs all alike): a wall can give the rotation and a chair the
    /// position when neither alone, nor a pair of matches, gives both. Among the first
    /// [`Self::pair_matches`] matches: at most `2 · elongated · tight` more hypotheses.
    ///
    /// Chosen with [`Self::label_support`], see there.
    pub yaw_and_position: bool,
    /// Rank the refined hypotheses by their score plus their label support: over every box of
    /// the source map, the best `max(0, 1 − r²)` among the reference map's boxes of the same
    /// label (`r` as for a match of the two boxes, weight 1). A pose that puts unmatched
    /// chairs on chairs and walls on walls is preferred over one only its matches support.
    /// Matched boxes count in both terms, and the support (up to the number of source boxes)
    /// can outweigh the score (up to the matches' total weight): it only chooses among the
    /// hypotheses the matches proposed. Only [`register_boxes_in_maps`] sees the maps;
    /// [`register_boxes`] ranks by score.
    ///
    /// Chosen, with [`Self::yaw_and_position`], on 200 held-out synthetic pairs (`sgreg synth
    /// --seed 777001`, a seed training never draws) and the ScanNet training scenes, with three
    /// matchers (shipped encoder, training-free descriptors, x⁰-only ablation). Pairs
    /// registered (`sgreg bench`):
    ///
    /// | switches | synthetic | training scenes |
    /// |---|---|---|
    /// | neither | 181, 157, 182 | 46, 41, 41 |
    /// | yaw and position | 183, 160, 183 | 46, 40, 42 |
    /// | label support | 182, 163, 184 | 46, 41, 41 |
    /// | both | 183, 170, 186 | 46, 42, 42 |
    pub label_support: bool,
    /// Hypotheses refined, best raw score first.
    pub refined: usize,
    /// Least-squares rounds per refinement (it stops earlier when the pose stops changing).
    pub refine_rounds: usize,
}

impl Default for BoxPoseConfig {
    fn default() -> Self {
        Self {
            base_m: 0.1,
            per_extent_gap: 1.0,
            elongation: 2.0,
            along_length_share: 0.6,
            yaw_bound_rad: 10.0 * core::f32::consts::PI / 180.0,
            full_weight_bound_m: 0.2,
            pair_matches: 64,
            yaw_and_position: true,
            label_support: true,
            refined: MAX_REFINED,
            refine_rounds: 10,
        }
    }
}

/// Most hypotheses [`register_boxes`] refines.
pub const MAX_REFINED: usize = 8;

/// A node's box: center, yaw-aligned size and yaw, in its map frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrientedBox {
    /// Center, metres.
    pub center: Point3<f32>,
    /// Size along the box's x axis, y axis and z, metres.
    pub extent: Vector3<f32>,
    /// Yaw of the box's x axis about +z, radians.
    pub yaw: f32,
}

impl OrientedBox {
    /// (length, width, direction of the length in radians, height): the longer horizontal
    /// side first, whichever box axis it lies on.
    fn sides(&self) -> (f32, f32, f32, f32) {
        let e = self.extent;
        if e.x >= e.y {
            (e.x, e.y, self.yaw, e.z)
        } else {
            (e.y, e.x, self.yaw + core::f32::consts::FRAC_PI_2, e.z)
        }
    }
}

/// A node's box and label id, as the label support sees a map.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LabelledBox {
    /// Label id (the label table's: equal ids, equal labels).
    pub label: u16,
    /// The box, in its map frame.
    pub oriented: OrientedBox,
}

/// One node match as the box pose sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxMatch {
    /// Source center, source frame, metres.
    pub src: Point3<f32>,
    /// Reference center, reference frame, metres.
    pub reference: Point3<f32>,
    /// Cosine and sine of the reference box's length direction.
    axis: (f32, f32),
    /// Bounds along the reference box's length, its width and z, metres.
    pub bounds: [f32; 3],
    /// `1 / bounds`, for the residuals.
    inverse: [f32; 3],
    /// For a match of two elongated boxes: the yaw taking the source box's length onto the
    /// reference box's, radians, up to π.
    pub yaw: Option<f32>,
    /// Cosine and sine of `yaw`.
    yaw_axis: Option<(f32, f32)>,
    /// Weight in a hypothesis's score, in (0, 1] ([`BoxPoseConfig::full_weight_bound_m`]).
    weight: f32,
}

impl BoxMatch {
    /// The match of boxes `src` (source frame) and `reference` (reference frame); `None` when
    /// a value is not finite or a side is negative.
    pub fn new(src: &OrientedBox, reference: &OrientedBox, config: &BoxPoseConfig) -> Option<Self> {
        let finite = |b: &OrientedBox| {
            b.center.coords.iter().chain(b.extent.iter()).all(|v| v.is_finite())
                && b.yaw.is_finite()
                && b.extent.iter().all(|&v| v >= 0.0)
        };
        if !finite(src) || !finite(reference) {
            return None;
        }
        let (ls, ws, ds, hs) = src.sides();
        let (lr, wr, dr, hr) = reference.sides();
        let bound = |a: f32, b: f32| config.base_m + config.per_extent_gap * libm::fabsf(a - b);
        let mut bounds = [bound(ls, lr), bound(ws, wr), bound(hs, hr)];
        let elongated = ls >= config.elongation * ws && lr >= config.elongation * wr;
        let yaw = if elongated {
            bounds[0] = bounds[0].max(config.along_length_share * (ls + lr) / 2.0);
            Some(wrap(dr - ds, TAU))
        } else {
            None
        };
        if !bounds.iter().all(|b| b.is_finite() && *b > 0.0) {
            return None;
        }
        // A setting that is not positive (or NaN) weighs every match 1; a positive one never
        // less than the least positive f32 (its ratio may underflow to 0).
        let full = config.full_weight_bound_m;
        let weight = if full > 0.0 {
            libm::sqrtf((full / bounds[0].max(bounds[1])).min(1.0)).max(f32::MIN_POSITIVE)
        } else {
            1.0
        };
        Some(Self {
            src: src.center,
            reference: reference.center,
            axis: (libm::cosf(dr), libm::sinf(dr)),
            bounds,
            inverse: bounds.map(|b| 1.0 / b),
            yaw,
            yaw_axis: yaw.map(|y| (libm::cosf(y), libm::sinf(y))),
            weight,
        })
    }

    /// Weight of the match in a hypothesis's score, in (0, 1].
    pub fn weight(&self) -> f32 {
        self.weight
    }

    /// The match's term of a hypothesis's score, `w · max(0, 1 − r²)`, given its squared
    /// residual `r2` under the hypothesis (a NaN residual adds 0).
    #[inline(always)]
    fn score_term(&self, r2: f32) -> f32 {
        self.weight * (1.0 - r2).max(0.0)
    }

    /// Squared residual under `pose`, in units of the bounds (an inlier is below 1). The yaw
    /// term is the sine of the yaw difference (up to a half turn) over the sine of the bound.
    pub fn residual2(&self, pose: &BoxPose, config: &BoxPoseConfig) -> f32 {
        self.residual2_at(&Hypothesis::of(pose), &Scales::of(config))
    }

    #[inline(always)]
    fn residual2_at(&self, pose: &Hypothesis, scales: &Scales) -> f32 {
        let (c, s) = (pose.cos, pose.sin);
        let (p, q, t) = (self.src, self.reference, pose.translation);
        let ex = c * p.x - s * p.y + t.x - q.x;
        let ey = s * p.x + c * p.y + t.y - q.y;
        let ez = p.z + t.z - q.z;
        let (cu, su) = self.axis;
        let along = (cu * ex + su * ey) * self.inverse[0];
        let across = (-su * ex + cu * ey) * self.inverse[1];
        let up = ez * self.inverse[2];
        let mut r2 = along * along + across * across + up * up;
        if let Some((cm, sm)) = self.yaw_axis {
            let (rel_cos, rel_sin) = (c * cm + s * sm, s * cm - c * sm);
            let e = if rel_cos < 0.0 { -rel_sin } else { rel_sin } * scales.inverse_sin_yaw;
            r2 += e * e;
        }
        r2
    }
}

/// Whether each of `matches` is an inlier of `pose` (residual below 1, as
/// [`BoxMatch::residual2`]), the pose's rotation worked out once for all of them.
pub fn inliers<'a>(
    matches: &'a [BoxMatch],
    pose: &BoxPose,
    config: &BoxPoseConfig,
) -> impl Iterator<Item = bool> + 'a {
    let (hypothesis, scales) = (Hypothesis::of(pose), Scales::of(config));
    matches.iter().map(move |m| m.residual2_at(&hypothesis, &scales) < 1.0)
}

/// A 4-DoF `T_ref_src` and how well the matches support it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxPose {
    /// Yaw about +z, radians.
    pub yaw: f32,
    /// Translation, metres.
    pub translation: Vector3<f32>,
    /// `Σ w · max(0, 1 − r²)` over the matches (`w`: [`BoxMatch::weight`]).
    pub score: f32,
}

impl BoxPose {
    /// The pose as a transform.
    pub fn transform(&self) -> Transform {
        Transform::from_parts(self.translation.into(), yaw_rotation(self.yaw))
    }
}

/// A pose as the search holds it: the rotation by its cosine and sine (no trigonometry per
/// hypothesis), the translation, and its score once scored.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Hypothesis {
    cos: f32,
    sin: f32,
    translation: Vector3<f32>,
    score: f32,
}

impl Hypothesis {
    fn of(pose: &BoxPose) -> Self {
        let (sin, cos) = (libm::sinf(pose.yaw), libm::cosf(pose.yaw));
        Self { cos, sin, translation: pose.translation, score: pose.score }
    }

    /// The rotation by the unit vector `(cos, sin)` and the translation taking `p` onto `q`.
    fn aligning(cos: f32, sin: f32, p: &Point3<f32>, q: &Point3<f32>) -> Self {
        let rotated = Vector3::new(cos * p.x - sin * p.y, sin * p.x + cos * p.y, p.z);
        Self { cos, sin, translation: q.coords - rotated, score: 0.0 }
    }

    fn pose(&self) -> BoxPose {
        BoxPose {
            yaw: libm::atan2f(self.sin, self.cos),
            translation: self.translation,
            score: self.score,
        }
    }
}

/// The settings the residuals need, worked out once.
struct Scales {
    inverse_sin_yaw: f32,
    yaw_weight: f32,
}

impl Scales {
    fn of(config: &BoxPoseConfig) -> Self {
        let sin = libm::sinf(config.yaw_bound_rad);
        Self { inverse_sin_yaw: 1.0 / sin, yaw_weight: 1.0 / (sin * sin) }
    }
}

/// A score a hypothesis must beat to be kept, and the total weight of the matches (the most
/// they can add).
#[derive(Clone, Copy)]
struct Floor {
    score: f32,
    total_weight: f32,
}

const TAU: f32 = core::f32::consts::TAU;

/// `a` moved by whole periods into `[−period / 2, period / 2)`.
fn wrap(a: f32, period: f32) -> f32 {
    a - period * libm::floorf(a / period + 0.5)
}

/// The best-supported pose of `matches`, or `None` when no hypothesis can be formed (no
/// elongated match and no usable pair). The refined hypotheses are ranked by their score alone
/// ([`register_boxes_in_maps`] adds the label support of both maps).
pub fn register_boxes(matches: &[BoxMatch], config: &BoxPoseConfig) -> Option<BoxPose> {
    register_boxes_in_maps(matches, core::iter::empty(), core::iter::empty(), config)
}

/// [`register_boxes`], the refined hypotheses ranked by score plus label support
/// ([`BoxPoseConfig::label_support`]) over every box of both maps (`src`: source frame,
/// `reference`: reference frame), matched or not. The returned score is the matches' alone.
pub fn register_boxes_in_maps<S, R>(
    matches: &[BoxMatch],
    src: S,
    reference: R,
    config: &BoxPoseConfig,
) -> Option<BoxPose>
where
    S: IntoIterator<Item = LabelledBox>,
    R: IntoIterator<Item = LabelledBox>,
    R::IntoIter: Clone,
{
    let scales = Scales::of(config);
    let refined: heapless::Vec<Hypothesis, MAX_REFINED> = best_raw(matches, config, &scales, true)
        .into_iter()
        .map(|start| refine(matches, start, config, &scales))
        .collect();
    let support = if config.label_support {
        support::label_support(&refined, src, reference, config, &scales)
    } else {
        [0.0; MAX_REFINED]
    };
    let mut best: Option<(f32, Hypothesis)> = None;
    for (pose, support) in refined.iter().zip(support) {
        let rank = pose.score + support;
        if best.is_none_or(|(b, _)| rank > b) {
            best = Some((rank, *pose));
        }
    }
    best.map(|(_, b)| b.pose())
}

/// The best raw hypotheses, best first (ties keep the earlier one). `prune`: drop a hypothesis
/// as soon as its score bound shows it cannot enter (false only in the test that shows this
/// changes nothing).
fn best_raw(
    matches: &[BoxMatch],
    config: &BoxPoseConfig,
    scales: &Scales,
    prune: bool,
) -> heapless::Vec<Hypothesis, MAX_REFINED> {
    let mut best_raw: heapless::Vec<Hypothesis, MAX_REFINED> = heapless::Vec::new();
    let keep = config.refined.clamp(1, MAX_REFINED);
    let total_weight: f32 = matches.iter().map(|m| m.weight).sum();
    let consider = |mut hypothesis: Hypothesis,
                    best_raw: &mut heapless::Vec<Hypothesis, MAX_REFINED>| {
        // Huge (finite) centers can overflow the translation to ∞, whose score is a finite 0.
        if !hypothesis.translation.iter().all(|v| v.is_finite()) {
            return;
        }
        // Only a score above the last one kept can enter.
        let full = prune && best_raw.len() == keep;
        let floor = if full { best_raw.last() } else { None }
            .map(|last| Floor { score: last.score, total_weight });
        let Some(score) = score_above(matches, &hypothesis, scales, floor) else { return };
        hypothesis.score = score;
        let at = best_raw.iter().position(|b| score > b.score).unwrap_or(best_raw.len());
        if at < keep {
            if best_raw.len() == keep {
                best_raw.pop();
            }
            // `at` ≤ len and len < capacity here, so the insert cannot fail.
            let _ = best_raw.insert(at, hypothesis);
        }
    };
    for m in matches {
        if let Some((cos, sin)) = m.yaw_axis {
            for (cos, sin) in [(cos, sin), (-cos, -sin)] {
                consider(Hypothesis::aligning(cos, sin, &m.src, &m.reference), &mut best_raw);
            }
        }
    }
    // A pair of matches the best hypothesis so far already explains would propose about it
    // again.
    let explained =
        |a: &BoxMatch, b: &BoxMatch, best_raw: &heapless::Vec<Hypothesis, MAX_REFINED>| {
            best_raw
                .first()
                .is_some_and(|h| a.residual2_at(h, scales) < 1.0 && b.residual2_at(h, scales) < 1.0)
        };
    let paired = &matches[..matches.len().min(config.pair_matches)];
    for (i, a) in paired.iter().enumerate() {
        for b in &paired[i + 1..] {
            if explained(a, b, &best_raw) {
                continue;
            }
            if let Some(hypothesis) = from_two(a, b) {
                consider(hypothesis, &mut best_raw);
            }
        }
    }
    if config.yaw_and_position {
        for (i, elongated) in paired.iter().enumerate() {
            let Some((cos, sin)) = elongated.yaw_axis else { continue };
            let tight = || paired.iter().enumerate().filter(|&(j, m)| j != i && m.weight >= 1.0);
            for (cos, sin) in [(cos, sin), (-cos, -sin)] {
                for (_, placed) in tight() {
                    if explained(elongated, placed, &best_raw) {
                        continue;
                    }
                    let hypothesis = Hypothesis::aligning(cos, sin, &placed.src, &placed.reference);
                    consider(hypothesis, &mut best_raw);
                }
            }
        }
    }
    best_raw
}

/// Least separation of two source centers (and most disagreement of their distance with the
/// reference one) for a pair hypothesis, metres.
const PAIR_MIN_SEPARATION_M: f32 = 0.5;

/// The rotation turning the segment between two matches' source centers onto the one between
/// their reference centers (horizontally), and the translation aligning the midpoints.
fn from_two(a: &BoxMatch, b: &BoxMatch) -> Option<Hypothesis> {
    let dp = (b.src.x - a.src.x, b.src.y - a.src.y);
    let dq = (b.reference.x - a.reference.x, b.reference.y - a.reference.y);
    let (np, nq) = (libm::sqrtf(dp.0 * dp.0 + dp.1 * dp.1), libm::sqrtf(dq.0 * dq.0 + dq.1 * dq.1));
    if np < PAIR_MIN_SEPARATION_M || libm::fabsf(np - nq) > PAIR_MIN_SEPARATION_M {
        return None;
    }
    let norm = np * nq;
    let cos = (dp.0 * dq.0 + dp.1 * dq.1) / norm;
    let sin = (dp.0 * dq.1 - dp.1 * dq.0) / norm;
    let mid_p = Point3::from((a.src.coords + b.src.coords) / 2.0);
    let mid_q = Point3::from((a.reference.coords + b.reference.coords) / 2.0);
    Some(Hypothesis::aligning(cos, sin, &mid_p, &mid_q))
}

/// Margin of [`score_above`]'s bound, far above the rounding of sums of ≤ 1 terms.
const SCORE_BOUND_SLACK: f32 = 1e-3;

/// The score of `pose`, or `None` as soon as it cannot beat `floor` (every remaining match
/// adds at most its weight) or is not finite: the hypotheses it drops could not have been kept.
fn score_above(
    matches: &[BoxMatch],
    pose: &Hypothesis,
    scales: &Scales,
    floor: Option<Floor>,
) -> Option<f32> {
    let term = |m: &BoxMatch| m.score_term(m.residual2_at(pose, scales));
    let mut total = 0.0f32;
    match floor {
        None => matches.iter().for_each(|m| total += term(m)),
        Some(floor) => {
            let mut seen_weight = 0.0f32;
            for m in matches {
                total += term(m);
                seen_weight += m.weight;
                let left = floor.total_weight - seen_weight;
                if total + left + SCORE_BOUND_SLACK <= floor.score {
                    return None;
                }
            }
        }
    }
    total.is_finite().then_some(total)
}

#[cfg(test)]
mod tests;
