//! Refinement of a box-pose hypothesis: weighted least squares on its inliers, again until
//! the pose stops changing.
//!
//! A round's solve reads only which matches are inliers of the pose it starts from and, for
//! the inliers with a yaw, whether that pose lies nearer the opposite yaw. Those flags are
//! kept from the round's scoring (one residual per match and round, where re-testing took
//! three), and a round whose flags equal the last one's ends the refinement: the next round
//! would solve the same system to the same pose, which is where the plain loop stops one round
//! later. The result is the plain loop's, bit for bit.

use nalgebra::Vector3;

use super::{BoxMatch, BoxPoseConfig, Hypothesis, Scales};

/// Most matches whose flags are kept between rounds; longer match lists are refined re-testing
/// every match against the last pose (same result, more work).
const FLAGGED: usize = 256;
const FLAG_WORDS: usize = FLAGGED / 64;

/// What [`solve_inliers`] reads of the pose it starts from, for up to [`FLAGGED`] matches.
#[derive(Clone, Copy, PartialEq, Eq, Default)]
struct Flags {
    /// Bit `i`: match `i` is an inlier (residual below 1).
    inlier: [u64; FLAG_WORDS],
    /// Bit `i`: inlier `i` has a yaw and the pose lies nearer its opposite.
    flipped: [u64; FLAG_WORDS],
}

impl Flags {
    fn inlier(&self, i: usize) -> bool {
        bit(&self.inlier, i)
    }

    fn flipped(&self, i: usize) -> bool {
        bit(&self.flipped, i)
    }
}

fn bit(words: &[u64; FLAG_WORDS], i: usize) -> bool {
    words.get(i / 64).is_some_and(|w| w >> (i % 64) & 1 == 1)
}

fn set(words: &mut [u64; FLAG_WORDS], i: usize) {
    if let Some(w) = words.get_mut(i / 64) {
        *w |= 1 << (i % 64);
    }
}

/// True when `m` has a yaw and `pose` lies nearer its opposite (more than a quarter turn away).
fn nearer_opposite(pose: &Hypothesis, m: &BoxMatch) -> bool {
    m.yaw_axis.is_some_and(|(cm, sm)| pose.cos * cm + pose.sin * sm < 0.0)
}

/// The score of `pose` (as `score_above` without a floor: same terms, same order, same bits)
/// and its flags; `None` when the score is not finite. Flags past [`FLAGGED`] matches are not
/// kept.
fn score_and_flags(
    matches: &[BoxMatch],
    pose: &Hypothesis,
    scales: &Scales,
) -> Option<(f32, Flags)> {
    let mut total = 0.0f32;
    let mut flags = Flags::default();
    for (i, m) in matches.iter().enumerate() {
        let r2 = m.residual2_at(pose, scales);
        total += m.score_term(r2);
        if r2 < 1.0 {
            set(&mut flags.inlier, i);
            if nearer_opposite(pose, m) {
                set(&mut flags.flipped, i);
            }
        }
    }
    total.is_finite().then_some((total, flags))
}

/// Weighted least squares on the inliers of `pose`, again until the pose stops changing (at
/// most [`BoxPoseConfig::refine_rounds`] rounds; a round that fails keeps the last pose).
pub(super) fn refine(
    matches: &[BoxMatch],
    mut pose: Hypothesis,
    config: &BoxPoseConfig,
    scales: &Scales,
) -> Hypothesis {
    let flagged = matches.len() <= FLAGGED && config.refine_rounds > 0;
    let mut flags =
        flagged.then(|| score_and_flags(matches, &pose, scales).map(|(_, f)| f)).flatten();
    for _ in 0..config.refine_rounds {
        let next = match &flags {
            Some(f) => solve_inliers(matches, |i, _| f.inlier(i), |i, _| f.flipped(i), scales),
            None => solve_inliers(
                matches,
                |_, m| m.residual2_at(&pose, scales) < 1.0,
                |_, m| nearer_opposite(&pose, m),
                scales,
            ),
        };
        let Some(mut next) = next else { break };
        let Some((score, next_flags)) = score_and_flags(matches, &next, scales) else { break };
        next.score = score;
        if (next.cos, next.sin, next.translation) == (pose.cos, pose.sin, pose.translation) {
            break;
        }
        pose = next;
        if let Some(flags) = &mut flags {
            if *flags == next_flags {
                break;
            }
            *flags = next_flags;
        }
    }
    pose
}

/// The pose minimising the bounded residuals of the matches `inlier` picks (each axis weighed
/// by 1 / bound², the yaw of elongated matches by 1 / sin² of the yaw bound, reversed where
/// `flipped` says so: the pose started from lies nearer the opposite yaw).
///
/// Linear in `(cos θ, sin θ, t_x, t_y)` with the unit-norm constraint dropped; the rotation is
/// then normalised and the translation solved again for it; `t_z` is the weighted mean.
fn solve_inliers(
    matches: &[BoxMatch],
    inlier: impl Fn(usize, &BoxMatch) -> bool,
    flipped: impl Fn(usize, &BoxMatch) -> bool,
    scales: &Scales,
) -> Option<Hypothesis> {
    let mut normal = [[0.0f32; 4]; 4];
    let mut rhs = [0.0f32; 4];
    let (mut z_sum, mut z_weight) = (0.0f32, 0.0f32);
    let mut inliers = 0usize;
    for (i, m) in matches.iter().enumerate().filter(|&(i, m)| inlier(i, m)) {
        inliers += 1;
        let (p, q, (cu, su)) = (m.src, m.reference, m.axis);
        // x and y of R p + t as rows over (c, s, t_x, t_y).
        let jx = [p.x, -p.y, 1.0, 0.0];
        let jy = [p.y, p.x, 0.0, 1.0];
        let rows = [
            (cu, su, cu * q.x + su * q.y, m.inverse[0]),
            (-su, cu, -su * q.x + cu * q.y, m.inverse[1]),
        ];
        for (a, b, target, inverse) in rows {
            let w = inverse * inverse;
            let j: [f32; 4] = core::array::from_fn(|k| a * jx[k] + b * jy[k]);
            for r in 0..4 {
                rhs[r] += w * j[r] * target;
                for c in 0..4 {
                    normal[r][c] += w * j[r] * j[c];
                }
            }
        }
        if let Some((cm, sm)) = m.yaw_axis {
            let sign = if flipped(i, m) { -1.0 } else { 1.0 };
            let w = scales.yaw_weight;
            normal[0][0] += w;
            normal[1][1] += w;
            rhs[0] += w * sign * cm;
            rhs[1] += w * sign * sm;
        }
        let w = m.inverse[2] * m.inverse[2];
        z_sum += w * (q.z - p.z);
        z_weight += w;
    }
    if inliers == 0 || z_weight <= 0.0 {
        return None;
    }
    let x = solve4(normal, rhs)?;
    let norm = libm::sqrtf(x[0] * x[0] + x[1] * x[1]);
    if !(norm.is_finite() && norm > 0.0) {
        return None;
    }
    let (c, s) = (x[0] / norm, x[1] / norm);
    // The translation for that rotation.
    let (mut n2, mut r2) = ([[0.0f32; 2]; 2], [0.0f32; 2]);
    for (_, m) in matches.iter().enumerate().filter(|&(i, m)| inlier(i, m)) {
        let (p, q, (cu, su)) = (m.src, m.reference, m.axis);
        let (ex, ey) = (c * p.x - s * p.y - q.x, s * p.x + c * p.y - q.y);
        for (a, b, inverse) in [(cu, su, m.inverse[0]), (-su, cu, m.inverse[1])] {
            let w = inverse * inverse;
            let target = -(a * ex + b * ey);
            let j = [a, b];
            for r in 0..2 {
                r2[r] += w * j[r] * target;
                for k in 0..2 {
                    n2[r][k] += w * j[r] * j[k];
                }
            }
        }
    }
    let det = n2[0][0] * n2[1][1] - n2[0][1] * n2[1][0];
    // Also refuses a NaN determinant.
    if det.is_nan() || det.abs() <= f32::EPSILON * (n2[0][0] * n2[1][1]).abs() {
        return None;
    }
    let tx = (r2[0] * n2[1][1] - n2[0][1] * r2[1]) / det;
    let ty = (n2[0][0] * r2[1] - n2[1][0] * r2[0]) / det;
    let translation = Vector3::new(tx, ty, z_sum / z_weight);
    translation.iter().all(|v| v.is_finite()).then_some(Hypothesis {
        cos: c,
        sin: s,
        translation,
        score: 0.0,
    })
}

/// `A x = b` for the 4 × 4 normal equations (nalgebra's LU with partial pivoting); `None` when
/// a pivot is below 10⁻⁶ of the largest entry (nearly singular: too few or collinear inliers)
/// or the solution is not finite.
fn solve4(a: [[f32; 4]; 4], b: [f32; 4]) -> Option<[f32; 4]> {
    let a = nalgebra::Matrix4::from_fn(|r, c| a[r][c]);
    let scale = a.amax();
    if scale.is_nan() || scale <= 0.0 {
        return None;
    }
    let lu = a.lu();
    let u = lu.u();
    // Also refuses a NaN pivot.
    if (0..4).any(|k| u[(k, k)].is_nan() || u[(k, k)].abs() <= 1e-6 * scale) {
        return None;
    }
    let x = lu.solve(&nalgebra::Vector4::from(b))?;
    x.iter().all(|v| v.is_finite()).then(|| x.into())
}

#[cfg(test)]
mod tests {
    use super::super::tests::seeded_scenes;
    use super::super::{best_raw, score_above};
    use super::*;

    /// The refinement as first written: every round re-tests every match against the pose it
    /// starts from; a pose equal to the last one, a failed solve or a score that is not finite
    /// ends it.
    fn plain_refine(
        matches: &[BoxMatch],
        mut pose: Hypothesis,
        config: &BoxPoseConfig,
        scales: &Scales,
    ) -> Hypothesis {
        for _ in 0..config.refine_rounds {
            let next = solve_inliers(
                matches,
                |_, m| m.residual2_at(&pose, scales) < 1.0,
                |_, m| nearer_opposite(&pose, m),
                scales,
            );
            let Some(mut next) = next else { break };
            let Some(score) = score_above(matches, &next, scales, None) else { break };
            next.score = score;
            if (next.cos, next.sin, next.translation) == (pose.cos, pose.sin, pose.translation) {
                break;
            }
            pose = next;
        }
        pose
    }

    /// The bits of a pose (`==` would take −0.0 for 0.0).
    fn bits(pose: &Hypothesis) -> [u32; 6] {
        let t = pose.translation;
        [pose.cos, pose.sin, t.x, t.y, t.z, pose.score].map(f32::to_bits)
    }

    #[test]
    fn kept_flags_refine_every_hypothesis_to_the_plain_loops_bits() {
        let mut refined = 0;
        for rounds in [0, 1, 2, 3, 10] {
            let config = BoxPoseConfig { refine_rounds: rounds, ..Default::default() };
            let scales = Scales::of(&config);
            for (scene, matches) in seeded_scenes(&config).enumerate() {
                for start in best_raw(&matches, &config, &scales, true) {
                    let plain = plain_refine(&matches, start, &config, &scales);
                    let kept = refine(&matches, start, &config, &scales);
                    assert_eq!(bits(&kept), bits(&plain), "scene {scene}, {rounds} rounds");
                    refined += usize::from(bits(&plain) != bits(&start));
                }
            }
        }
        assert!(refined > 1000, "only {refined} hypotheses moved");
    }

    #[test]
    fn the_flagged_limit_and_past_it_refine_to_the_plain_loops_bits_too() {
        let config = BoxPoseConfig::default();
        let scales = Scales::of(&config);
        let mut all: heapless::Vec<BoxMatch, 300> = heapless::Vec::new();
        for m in seeded_scenes(&config).flatten() {
            let _ = all.push(m);
        }
        // The last flagged length, the first one past it, and a longer one.
        for len in [FLAGGED, FLAGGED + 1, 300] {
            let matches = all.get(..len).expect("enough seeded matches");
            let starts = best_raw(matches, &config, &scales, true);
            assert!(!starts.is_empty());
            for start in starts {
                let plain = plain_refine(matches, start, &config, &scales);
                let kept = refine(matches, start, &config, &scales);
                assert_eq!(bits(&kept), bits(&plain), "{len} matches");
            }
        }
    }
}
