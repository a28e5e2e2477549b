//! Point matching inside one matched node pair (DESIGN §5): up to K_p sampled points per node,
//! descriptor distances turned into scores, the core's log-Sinkhorn with a dustbin, mutual
//! top-3 above the confidence floor.

use nalgebra::Point3;
use sgreg_core::matching::{Match, ScoreMatrix, SinkhornConfig, mutual_top_k, sinkhorn_assignment};

use super::fpfh::FeatureCloud;
use super::{
    DESCRIPTOR_GAIN, POINT_CONFIDENCE, POINT_SINKHORN_ITERATIONS, POINT_TOP_K, POINTS_PER_NODE,
    PointFeature,
};
use crate::dense_message::DENSE_VOXEL_M;
use crate::voxel::voxel_downsample;

/// Score matrix of one node pair, dustbin row and column included.
pub(super) type PointScores = ScoreMatrix<{ POINTS_PER_NODE + 1 }, { POINTS_PER_NODE + 1 }>;

/// Independent partial sums of a squared distance (descriptors are zero-padded to a multiple),
/// so the compiler can keep them in vector registers.
const LANES: usize = 8;

/// Up to [`POINTS_PER_NODE`] cloud indices of one node's `points`: voxelised, then an even
/// stride through them, each mapped to the nearest cloud point (duplicates dropped).
pub(super) fn node_samples(points: &[Point3<f32>], cloud: &FeatureCloud) -> Vec<usize> {
    let voxels = voxel_downsample(points, DENSE_VOXEL_M);
    let stride = voxels.len().div_ceil(POINTS_PER_NODE).max(1);
    let mut idx: Vec<usize> = voxels.iter().step_by(stride).map(|p| cloud.nearest(p)).collect();
    idx.sort_unstable();
    idx.dedup();
    idx.truncate(POINTS_PER_NODE);
    idx
}

/// The descriptors of cloud points `indices`, one row each, zero-padded to a multiple of
/// [`LANES`]; returns the rows and the row width.
fn descriptor_rows(
    cloud: &mut FeatureCloud,
    indices: &[usize],
    feature: PointFeature,
) -> (Vec<f32>, usize) {
    let width = feature.len().next_multiple_of(LANES);
    let mut rows = Vec::with_capacity(indices.len() * width);
    for &i in indices {
        feature.describe_into(cloud, i, &mut rows);
        rows.resize(rows.len().next_multiple_of(width), 0.0);
    }
    (rows, width)
}

/// `‖a − b‖²` of two rows of equal, [`LANES`]-multiple length.
fn squared_distance(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0f32; LANES];
    for (x, y) in a.chunks_exact(LANES).zip(b.chunks_exact(LANES)) {
        for l in 0..LANES {
            let d = x[l] - y[l];
            acc[l] += d * d;
        }
    }
    acc.iter().sum()
}

/// Point matches of one node pair: `(src cloud index, ref cloud index, confidence)`.
pub(super) fn match_points(
    clouds: &mut [FeatureCloud; 2],
    src: &[usize],
    reference: &[usize],
    scores: &mut PointScores,
    feature: PointFeature,
) -> Vec<(usize, usize, f32)> {
    if src.is_empty() || reference.is_empty() {
        return Vec::new();
    }
    let (fs, width) = descriptor_rows(&mut clouds[0], src, feature);
    let (fr, _) = descriptor_rows(&mut clouds[1], reference, feature);
    if scores.resize(src.len(), reference.len()).is_err() {
        return Vec::new();
    }
    let d: Vec<f32> = fs
        .chunks_exact(width)
        .flat_map(|a| fr.chunks_exact(width).map(|b| squared_distance(a, b).sqrt()))
        .collect();
    let mean = d.iter().sum::<f32>() / d.len() as f32;
    let sd = (d.iter().map(|x| (x - mean) * (x - mean)).sum::<f32>() / d.len() as f32).sqrt();
    let sd = sd.max(1e-3);
    let cols = reference.len();
    scores.fill_with(|r, c| DESCRIPTOR_GAIN * (mean - d[r * cols + c]) / sd);
    let config =
        SinkhornConfig { iterations: POINT_SINKHORN_ITERATIONS, ..SinkhornConfig::default() };
    if sinkhorn_assignment(scores, &config).is_err() {
        return Vec::new();
    }
    let found: Result<heapless::Vec<Match, { 3 * POINTS_PER_NODE }>, _> =
        mutual_top_k(scores, POINT_TOP_K, POINT_CONFIDENCE);
    found
        .map(|m| {
            m.iter()
                .map(|m| {
                    (src[usize::from(m.src)], reference[usize::from(m.reference)], m.confidence)
                })
                .collect()
        })
        .unwrap_or_default()
}
