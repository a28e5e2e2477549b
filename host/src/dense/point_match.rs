//! Point matching inside one matched node pair (DESIGN §5): up to K_p sampled points per node,
//! descriptor distances turned into scores, the core's log-Sinkhorn with a dustbin, mutual
//! top-3 above the confidence floor.

use nalgebra::Point3;
use sgreg_core::matching::{Match, ScoreMatrix, SinkhornConfig, mutual_top_k, sinkhorn_assignment};
use sgreg_core::math::sum_of;
use wide::{i16x8, i32x4};

use super::fpfh::FeatureCloud;
use super::{
    DESCRIPTOR_GAIN, POINT_CONFIDENCE, POINT_SINKHORN_ITERATIONS, POINT_TOP_K, POINTS_PER_NODE,
    PointFeature,
};
use crate::dense_message::DENSE_VOXEL_M;
use crate::voxel::voxel_downsample;

/// Score matrix of one node pair, dustbin row and column included.
pub(super) type PointScores = ScoreMatrix<{ POINTS_PER_NODE + 1 }, { POINTS_PER_NODE + 1 }>;

/// Descriptor quantisation steps per unit. The histograms (spin images, and each of FPFH's
/// three angle blocks) are non-negative and sum to 100, so a squared norm is at most
/// 3 · (100 · QUANTUM)² = 4.9 · 10⁸ and `‖a‖² + ‖b‖²` fits an i32; a step of 1/128 is far
/// below the differences that rank matches.
const QUANTUM: f32 = 128.0;
/// Descriptor row width: every descriptor zero-padded to the longest (spin images, 48).
const ROW: usize = 48;
const _: () =
    assert!(super::spin::SPIN_DIM <= ROW && super::fpfh::FPFH_DIM <= ROW && ROW.is_multiple_of(8));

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

/// The descriptors of cloud points `indices`, zero-padded to [`ROW`], in steps of
/// `1 / QUANTUM`.
fn descriptor_rows(cloud: &mut FeatureCloud, indices: &[usize], feature: PointFeature) -> Vec<Row> {
    let mut descriptor = Vec::with_capacity(ROW);
    indices
        .iter()
        .map(|&i| {
            descriptor.clear();
            feature.describe_into(cloud, i, &mut descriptor);
            quantised_row(&descriptor)
        })
        .collect()
}

/// `descriptor` (at most [`ROW`] values) quantised and zero-padded into one row.
fn quantised_row(descriptor: &[f32]) -> Row {
    let mut values = [0i16; ROW];
    for (q, v) in values.iter_mut().zip(descriptor) {
        *q = quantise(*v);
    }
    std::array::from_fn(|k| i16x8::from(&values[8 * k..8 * k + 8]))
}

/// A histogram value (0–100) in steps of `1 / QUANTUM`, saturating at the i16 range.
fn quantise(value: f32) -> i16 {
    (value * QUANTUM).round().clamp(f32::from(i16::MIN), f32::from(i16::MAX)) as i16
}

/// One quantised descriptor: [`ROW`] values in 16-bit lanes.
type Row = [i16x8; ROW / 8];

/// `a · b` of two quantised descriptor rows, in units of `1 / QUANTUM²`: 16-bit multiply-adds
/// (`pmaddwd` on x86-64), an exact integer sum, the same on every platform and vector width.
/// `wide` rather than the compiler's vectoriser, which turned this loop into 32-bit multiplies.
fn dot(a: &Row, b: &Row) -> i32 {
    let mut acc = i32x4::ZERO;
    for (x, y) in a.iter().zip(b) {
        acc += x.dot(*y);
    }
    acc.reduce_add()
}

/// Descriptor distances `‖a_r − b_c‖` of every row of `fs` against every row of `fr`
/// (row-major, `fr`'s rows along a row), in descriptor units. The squared distance is
/// `‖a‖² + ‖b‖² − 2 a·b` in integers, so exactly `Σ (a_i − b_i)²` at a third of the work.
fn distance_matrix(fs: &[Row], fr: &[Row]) -> Vec<f32> {
    let norms: Vec<i32> = fr.iter().map(|b| dot(b, b)).collect();
    let mut d = Vec::with_capacity(fs.len() * fr.len());
    for a in fs {
        let norm = dot(a, a);
        d.extend(fr.iter().zip(&norms).map(|(b, nb)| (norm + nb - 2 * dot(a, b)) as f32));
    }
    // A separate pass, so the square roots vectorise.
    d.iter_mut().for_each(|x| *x = x.sqrt() / QUANTUM);
    d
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
    let fs = descriptor_rows(&mut clouds[0], src, feature);
    let fr = descriptor_rows(&mut clouds[1], reference, feature);
    if scores.resize(src.len(), reference.len()).is_err() {
        return Vec::new();
    }
    let d = distance_matrix(&fs, &fr);
    // Fixed-lane sums: a sequential f32 sum's chain of dependent additions took a tenth of
    // the point matching.
    let mean = sum_of(&d, |x| x) / d.len() as f32;
    let sd = (sum_of(&d, |x| (x - mean) * (x - mean)) / d.len() as f32).sqrt().max(1e-3);
    for (r, distances) in d.chunks_exact(reference.len()).enumerate() {
        for (score, x) in scores.row_mut(r).iter_mut().zip(distances) {
            *score = DESCRIPTOR_GAIN * (mean - x) / sd;
        }
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distances_are_those_of_the_quantised_histograms() {
        // Histograms summing to 100, one concentrated (the largest norms), one spread out.
        let mut concentrated = [0f32; ROW];
        concentrated[0] = 100.0;
        let mut other = [0f32; ROW];
        other[ROW - 1] = 100.0;
        let spread: Vec<f32> =
            (0..ROW).map(|i| 100.0 / ROW as f32 + (i % 3) as f32 * 0.01).collect();
        let rows = [concentrated.to_vec(), other.to_vec(), spread];
        let quantised: Vec<Row> = rows.iter().map(|r| quantised_row(r)).collect();
        let d = distance_matrix(&quantised, &quantised);
        for (i, a) in rows.iter().enumerate() {
            for (j, b) in rows.iter().enumerate() {
                let exact: f32 =
                    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f32>().sqrt();
                let got = d[i * rows.len() + j];
                assert!((got - exact).abs() < 0.05, "({i}, {j}): {got} vs {exact}");
            }
        }
        // The two one-bin histograms: √(100² + 100²), exactly representable steps.
        assert_eq!(d[1], (2.0f32 * 100.0 * 100.0 * QUANTUM * QUANTUM).sqrt() / QUANTUM);
        assert_eq!(d[0], 0.0);
    }
}
