//! Late fusion of shape features into the node-match scores (DESIGN §4):
//! `S_ij = ⟨W x_i, W y_j⟩/√d + w · ⟨P f_i, P f_j⟩`, then the core's unchanged dual softmax and
//! mutual top-k.
//!
//! The projection `P` is fixed, not learned: it centres the features on the mean of the pair's
//! features (both scenes) and renormalises them, so `⟨P f_i, P f_j⟩` is a cosine in [−1, 1]
//! that says how much more alike two nodes are than the pair's nodes are on average (every
//! mean descriptor of an indoor object is dominated by the same flat-surface bins; uncentred,
//! all cosines sit near 1: on the training scenes it took w = 64 to reach NR 98.8 / NP 85.4,
//! against 99.3 / 85.3 centred at w = 4). The weight `w` is chosen on the training scenes
//! ([`DEFAULT_WEIGHT`]).
//!
//! A learned `P` was tried (a one-off experiment, not kept) and did worse: trained with the
//! project's loss (NLL of the ground-truth matches under the dual softmax, positives weighted
//! by 2·IoU; AdamW, 300 full-batch steps) on the 46 training pairs, a 48 × 8 and a 48 × 48
//! projection (the latter started from this fixed `P`) ended with a higher validation loss
//! than the fixed `P` (0.722 and 0.768 against 0.675) and lower validation NR (89.8 and 84.7
//! against 92.4; NP 76.3 both, against 75.7). On the scenes it can be trained on, the encoder
//! already finds 99 % of the matches: little to learn from, much to overfit.

use sgreg_core::matching::ScoreMatrix;

use super::ShapeFeature;
use crate::dense::PointFeature;
use crate::pipeline::{MATCHES, NODES};

/// Weight `w` of the shape term against the encoder's scores.
///
/// Chosen on the training scenes (scene0000–0003) only, by coarse RR, then the F1 of NR and
/// NP (`sgreg bench … --scenes scene0000,scene0001,scene0002,scene0003 --shape-fusion spin
/// --shape-weight W`). Spin images, w = 0 / 0.25 / 0.5 / 1 / 1.5 / 2 / 3 / 4 / 5 / 6 / 8 / 50:
/// RR 87.0 / 87.0 / 84.8 / 84.8 / 84.8 / 84.8 / 87.0 / 87.0 / 87.0 / 87.0 / 87.0 / 82.6,
/// NR 99.4 / 99.5 / 99.6 / 99.6 / 99.6 / 99.6 / 99.5 / 99.3 / 99.0 / 98.9 / 98.3 / 91.9,
/// NP 82.8 / 83.1 / 83.7 / 84.6 / 84.6 / 85.1 / 85.1 / 85.3 / 85.3 / 85.4 / 85.7 / 83.2;
/// FPFH, w = 2 / 4 / 8: RR 87.0 for all, NR 99.6 / 99.6 / 98.9, NP 85.3 / 85.5 / 85.5.
/// Both descriptors peak at w = 4.
pub const DEFAULT_WEIGHT: f32 = 4.0;

/// Whether and how shape features join node matching.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShapeFusion {
    /// The point descriptor pooled into `f_shape`; `None`: no fusion (the encoder's scores
    /// alone, bit for bit).
    pub descriptor: Option<PointFeature>,
    /// The weight `w` of the shape term.
    pub weight: f32,
}

impl ShapeFusion {
    /// No shape fusion.
    pub const OFF: Self = Self { descriptor: None, weight: DEFAULT_WEIGHT };

    /// For reports: `"off"`, or the descriptor and weight (`"spin, w = 4"`).
    pub fn describe(&self) -> String {
        match self.descriptor {
            None => "off".to_owned(),
            Some(PointFeature::Spin) => format!("spin, w = {}", self.weight),
            Some(PointFeature::Fpfh) => format!("fpfh, w = {}", self.weight),
        }
    }
}

impl Default for ShapeFusion {
    /// [`ShapeMode::default`] at [`DEFAULT_WEIGHT`].
    fn default() -> Self {
        ShapeMode::default().fusion(DEFAULT_WEIGHT)
    }
}

/// `--shape-fusion`: which point descriptor is pooled into `f_shape`, or none.
///
/// Off by default: the coarse message carries no shape feature, so fusion needs every node's
/// points of both maps on one host — more than the link sends in coarse mode (features only)
/// or dense mode (the requested nodes' points only) — and the device cannot reproduce it. Turn
/// it on where both maps are local. On the training scenes (scene0000–0003) at w = 4 spin
/// images kept coarse RR at 87.0 and raised NP from 82.8 to 85.3 (NR 99.4 → 99.3; dense RR 100
/// either way); FPFH did as well (RR 87.0, NR 99.6, NP 85.5) at seven times the cost (≈ 245
/// against 35 ms per pair), so spin images are the descriptor to pick.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum ShapeMode {
    /// No shape fusion: the encoder's scores alone (what the device computes; the default).
    #[default]
    Off,
    /// Pooled spin images (48-d).
    Spin,
    /// Pooled FPFH (33-d).
    Fpfh,
}

impl ShapeMode {
    /// The fusion this mode names, at `weight`.
    pub fn fusion(self, weight: f32) -> ShapeFusion {
        let descriptor = match self {
            Self::Off => None,
            Self::Spin => Some(PointFeature::Spin),
            Self::Fpfh => Some(PointFeature::Fpfh),
        };
        ShapeFusion { descriptor, weight }
    }
}

/// Why shape scores could not be added.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FusionError {
    /// The features do not match the score matrix's shape.
    #[error("{src} × {reference} shape features for a {rows} × {cols} score matrix")]
    Shape {
        /// Score rows.
        rows: usize,
        /// Score columns.
        cols: usize,
        /// Source features given.
        src: usize,
        /// Reference features given.
        reference: usize,
    },
    /// Two features have different lengths.
    #[error("shape features of lengths {0} and {1}")]
    Length(usize, usize),
    /// The weight is not a finite number.
    #[error("shape weight {0} is not finite")]
    Weight(f32),
}

/// `P f` of every present feature: centred on the mean of all present features of both sides,
/// then unit length (`None` when absent or equal to the mean).
fn project(
    src: &[Option<ShapeFeature>],
    reference: &[Option<ShapeFeature>],
) -> Result<[Vec<Option<ShapeFeature>>; 2], FusionError> {
    let present: Vec<&ShapeFeature> = src.iter().chain(reference).flatten().collect();
    let dim = present.first().map_or(0, |f| f.len());
    if let Some(f) = present.iter().find(|f| f.len() != dim) {
        return Err(FusionError::Length(dim, f.len()));
    }
    let mut mean = vec![0.0f32; dim];
    for f in &present {
        mean.iter_mut().zip(f.iter()).for_each(|(m, v)| *m += v);
    }
    mean.iter_mut().for_each(|m| *m /= present.len().max(1) as f32);
    let centre = |f: &Option<ShapeFeature>| {
        let mut c: Vec<f32> = f.as_ref()?.iter().zip(&mean).map(|(v, m)| v - m).collect();
        let norm = c.iter().map(|v| v * v).sum::<f32>().sqrt();
        (norm > 1e-6).then(|| {
            c.iter_mut().for_each(|v| *v /= norm);
            c
        })
    };
    Ok([src.iter().map(centre).collect(), reference.iter().map(centre).collect()])
}

/// Adds `weight · ⟨P f_i, P f_j⟩` to every score `S_ij` (rows: `src`, columns: `reference`,
/// in graph node order). A node without a feature adds nothing to its row or column.
pub fn add_shape_scores<const R: usize, const C: usize>(
    scores: &mut ScoreMatrix<R, C>,
    src: &[Option<ShapeFeature>],
    reference: &[Option<ShapeFeature>],
    weight: f32,
) -> Result<(), FusionError> {
    let (rows, cols) = (scores.rows(), scores.cols());
    if src.len() != rows || reference.len() != cols {
        return Err(FusionError::Shape { rows, cols, src: src.len(), reference: reference.len() });
    }
    if !weight.is_finite() {
        return Err(FusionError::Weight(weight));
    }
    let [ps, pr] = project(src, reference)?;
    for (r, a) in ps.iter().enumerate() {
        let Some(a) = a else { continue };
        for (c, b) in pr.iter().enumerate() {
            let Some(b) = b else { continue };
            let cosine: f32 = a.iter().zip(b).map(|(x, y)| x * y).sum();
            let row = scores.row_mut(r);
            row[c] += weight * cosine;
        }
    }
    Ok(())
}

/// Node matching with late shape fusion: the core encodes both graphs and scores them
/// (`⟨W x_i, W y_j⟩/√d`), the host adds the shape term of `descriptor` features at `weight`,
/// and the core's dual softmax and mutual top-k pick the matches.
pub(crate) fn match_nodes_fused(
    src: &crate::scene::Scene,
    reference: &crate::scene::Scene,
    workspace: &mut crate::pipeline::Workspace,
    learned: &crate::learned::LearnedModel,
    config: &sgreg_core::coarse::CoarseConfig,
    descriptor: PointFeature,
    weight: f32,
) -> anyhow::Result<heapless::Vec<sgreg_core::matching::Match, MATCHES>> {
    use anyhow::Context;
    workspace.encode(&learned.model).map_err(|e| anyhow::anyhow!("encoding nodes: {e}"))?;
    let mut scores = Box::new(sgreg_core::matching::ScoreMatrix::<NODES, NODES>::new());
    let [f_src, f_ref] = workspace.features();
    sgreg_core::encode::feature_scores(f_src, f_ref, &mut scores)
        .map_err(|e| anyhow::anyhow!("scoring nodes: {e}"))?;
    let [g_src, g_ref] = workspace.graphs();
    let ids = |g: &sgreg_core::graph::SceneGraph<NODES>| -> Vec<u16> {
        g.nodes().iter().map(|n| n.id).collect()
    };
    let s_src = super::scene_shapes(src, ids(g_src), descriptor)
        .with_context(|| format!("{}: shape features", src.name))?;
    let s_ref = super::scene_shapes(reference, ids(g_ref), descriptor)
        .with_context(|| format!("{}: shape features", reference.name))?;
    add_shape_scores(&mut scores, &s_src, &s_ref, weight)?;
    sgreg_core::matching::match_nodes(&mut scores, &config.matching)
        .map_err(|e| anyhow::anyhow!("matching nodes: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn matrix(rows: usize, cols: usize) -> ScoreMatrix<4, 4> {
        let mut m = ScoreMatrix::zeros(rows, cols).unwrap();
        m.fill_with(|r, c| (r * cols + c) as f32 * 0.25);
        m
    }

    #[test]
    fn identical_shapes_score_above_different_ones() {
        let (a, b, c) = (vec![1.0, 0.0, 0.0], vec![0.0, 1.0, 0.0], vec![0.0, 0.0, 1.0]);
        let src = [Some(a.clone()), Some(b.clone())];
        let reference = [Some(b), Some(c), Some(a)];
        let mut m = ScoreMatrix::<4, 4>::zeros(2, 3).unwrap();
        add_shape_scores(&mut m, &src, &reference, 2.0).unwrap();
        let s = |r, c| m.get(r, c).unwrap();
        assert!(s(0, 2) > s(0, 0) && s(0, 2) > s(0, 1), "a matches a");
        assert!(s(1, 0) > s(1, 1) && s(1, 0) > s(1, 2), "b matches b");
        assert!(s(0, 2) <= 2.0 + 1e-6, "the term is at most the weight");
    }

    #[test]
    fn nodes_without_features_and_zero_weight_leave_scores_alone() {
        let before = matrix(2, 2);
        let mut m = before.clone();
        add_shape_scores(&mut m, &[None, Some(vec![1.0, 0.0])], &[None, None], 3.0).unwrap();
        assert_eq!(m, before);
        let features = [Some(vec![1.0, 0.0]), Some(vec![0.0, 1.0])];
        add_shape_scores(&mut m, &features, &features, 0.0).unwrap();
        assert_eq!(m, before);
    }

    #[test]
    fn mismatched_input_is_a_typed_error() {
        let mut m = matrix(2, 2);
        let one = [Some(vec![1.0, 0.0])];
        let two = [Some(vec![1.0, 0.0]), Some(vec![0.0, 1.0])];
        assert_eq!(
            add_shape_scores(&mut m, &one, &two, 1.0),
            Err(FusionError::Shape { rows: 2, cols: 2, src: 1, reference: 2 })
        );
        let uneven = [Some(vec![1.0, 0.0]), Some(vec![1.0, 0.0, 0.0])];
        assert_eq!(add_shape_scores(&mut m, &two, &uneven, 1.0), Err(FusionError::Length(2, 3)));
        assert_eq!(
            add_shape_scores(&mut m, &two, &two, f32::NAN).map_err(|e| e.to_string()),
            Err("shape weight NaN is not finite".into())
        );
    }
}
