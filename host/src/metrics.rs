//! Metrics as published (DESIGN §8), computed in `f64`.
//!
//! - Node overlap: source points moved by `T_ref_src`; a source point overlaps reference node
//!   `b` when ≥ 2 of `b`'s points lie within 0.1 m; `IoU(a, b) = n / (N_a + N_b − n)`.
//! - GT node matches: mutual argmax of IoU with IoU > 0.3. A predicted match is a true
//!   positive when its IoU ≥ 0.3; NR = TP / GT, NP = TP / predicted.
//! - IR: share of correspondences with `|T_gt p − q| < 0.1 m`; PIR: the same among those the
//!   estimator kept as inliers.
//! - RMSE: mean over source points of `|T_gt⁻¹ T_est p − p|`; a pair is registered (RR) when
//!   RMSE < 0.2 m. RRE (degrees) and RTE (metres) compare the two transforms.

use std::collections::HashMap;

use kiddo::{KdTree, SquaredEuclidean};
use nalgebra::Point3;
use sgreg_core::pose::Transform;

use crate::scene::Scene;

/// A rigid transform in f64; `T_ref_src` as everywhere.
pub type Transform64 = nalgebra::IsometryMatrix3<f64>;

/// Radius of the point overlap test, metres.
pub const OVERLAP_RADIUS_M: f64 = 0.1;
/// Reference points within the radius needed for a source point to overlap.
pub const OVERLAP_MIN_POINTS: usize = 2;
/// IoU above which a mutual best pair is a GT match, and from which a prediction is a TP.
pub const IOU_THRESHOLD: f64 = 0.3;
/// Correspondence inlier distance for IR and PIR, metres.
pub const INLIER_DISTANCE_M: f64 = 0.1;
/// RMSE below which a pair counts as registered, metres.
pub const RMSE_THRESHOLD_M: f64 = 0.2;

/// The core's f32 transform in f64.
pub fn to_f64(t: &Transform) -> Transform64 {
    nalgebra::convert(*t)
}

/// Relative rotation error, degrees: `arccos((tr(R_estᵀ R_gt) − 1) / 2)`.
///
/// Evaluated as `2·asin(|R_est − R_gt|_F / √8)`: the same angle, but accurate near zero where
/// the arccos form loses its digits.
pub fn rre_deg(estimate: &Transform64, truth: &Transform64) -> f64 {
    let d = estimate.rotation.matrix() - truth.rotation.matrix();
    (2.0 * (d.norm() / 8f64.sqrt()).clamp(0.0, 1.0).asin()).to_degrees()
}

/// Relative translation error, metres: `|t_est − t_gt|`.
pub fn rte_m(estimate: &Transform64, truth: &Transform64) -> f64 {
    (estimate.translation.vector - truth.translation.vector).norm()
}

/// Two-agent success (DESIGN §8): RTE < 0.2 m and RRE < 5°.
pub fn is_success(rre_deg: f64, rte_m: f64) -> bool {
    rre_deg < 5.0 && rte_m < 0.2
}

/// Mean over `points` of `|T_gt⁻¹ T_est p − p|`, metres (0 for no points).
pub fn rmse(points: &[Point3<f32>], estimate: &Transform64, truth: &Transform64) -> f64 {
    if points.is_empty() {
        return 0.0;
    }
    let error = truth.inverse() * estimate;
    let sum: f64 = points
        .iter()
        .map(|p| {
            let p = p.cast::<f64>();
            (error * p - p).norm()
        })
        .sum();
    sum / points.len() as f64
}

/// Share of `(p, q)` pairs with `|T_gt p − q| < 0.1 m`, in [0, 1] (0 for none).
pub fn inlier_ratio(pairs: &[(Point3<f32>, Point3<f32>)], truth: &Transform64) -> f64 {
    if pairs.is_empty() {
        return 0.0;
    }
    let good = pairs
        .iter()
        .filter(|(p, q)| (truth * p.cast::<f64>() - q.cast::<f64>()).norm() < INLIER_DISTANCE_M)
        .count();
    good as f64 / pairs.len() as f64
}

/// Point overlap between the nodes of two scenes under the ground truth.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct NodeOverlap {
    /// `IoU(src_id, ref_id)` for every pair with any overlap.
    pub iou: HashMap<(u16, u16), f64>,
    /// GT matches: mutual argmax with IoU > 0.3, sorted by source id.
    pub gt_matches: Vec<(u16, u16)>,
}

impl NodeOverlap {
    /// Computes node IoU with a kd-tree over the reference points.
    pub fn compute(src: &Scene, reference: &Scene, t_ref_src: &Transform64) -> Self {
        let mut tree: KdTree<f64, 3> = KdTree::new();
        for (i, p) in reference.points.iter().enumerate() {
            tree.add(&[f64::from(p.x), f64::from(p.y), f64::from(p.z)], i as u64);
        }
        let radius2 = OVERLAP_RADIUS_M * OVERLAP_RADIUS_M;
        let mut shared: HashMap<(u16, u16), usize> = HashMap::new();
        let mut near: HashMap<u16, usize> = HashMap::new();
        for (p, &a) in src.points.iter().zip(&src.instances) {
            let q = t_ref_src * p.cast::<f64>();
            near.clear();
            for hit in tree.within_unsorted::<SquaredEuclidean>(&[q.x, q.y, q.z], radius2) {
                if let Some(&b) = reference.instances.get(hit.item as usize) {
                    *near.entry(b).or_default() += 1;
                }
            }
            for (&b, &count) in &near {
                if count >= OVERLAP_MIN_POINTS {
                    *shared.entry((a, b)).or_default() += 1;
                }
            }
        }
        let count = |scene: &Scene| -> HashMap<u16, usize> {
            let mut c = HashMap::new();
            for &id in &scene.instances {
                *c.entry(id).or_default() += 1;
            }
            c
        };
        let (src_counts, ref_counts) = (count(src), count(reference));
        let iou: HashMap<(u16, u16), f64> = shared
            .into_iter()
            .map(|((a, b), n)| {
                let union =
                    src_counts[&a] + ref_counts[&b] - n.min(src_counts[&a] + ref_counts[&b]);
                ((a, b), n as f64 / union.max(1) as f64)
            })
            .collect();
        let gt_matches = mutual_best(&iou);
        Self { iou, gt_matches }
    }

    /// IoU of a source and a reference node (0 without overlap).
    pub fn of(&self, src_id: u16, ref_id: u16) -> f64 {
        self.iou.get(&(src_id, ref_id)).copied().unwrap_or(0.0)
    }

    /// `(TP, FP)` of predicted node matches `(src_id, ref_id)`: TP when IoU ≥ 0.3.
    pub fn score_predictions(&self, predicted: &[(u16, u16)]) -> (usize, usize) {
        let tp = predicted.iter().filter(|&&(a, b)| self.of(a, b) >= IOU_THRESHOLD).count();
        (tp, predicted.len() - tp)
    }
}

/// Pairs that are each other's best (ties by lower id) with IoU above the threshold.
fn mutual_best(iou: &HashMap<(u16, u16), f64>) -> Vec<(u16, u16)> {
    let mut best_ref: HashMap<u16, (f64, u16)> = HashMap::new();
    let mut best_src: HashMap<u16, (f64, u16)> = HashMap::new();
    let better = |new: (f64, u16), old: Option<&(f64, u16)>| {
        old.is_none_or(|o| new.0 > o.0 || (new.0 == o.0 && new.1 < o.1))
    };
    for (&(a, b), &v) in iou {
        if better((v, b), best_ref.get(&a)) {
            best_ref.insert(a, (v, b));
        }
        if better((v, a), best_src.get(&b)) {
            best_src.insert(b, (v, a));
        }
    }
    let mut out: Vec<(u16, u16)> = best_ref
        .iter()
        .filter(|(a, (v, b))| *v > IOU_THRESHOLD && best_src.get(b).is_some_and(|s| s.1 == **a))
        .map(|(&a, &(_, b))| (a, b))
        .collect();
    out.sort_unstable();
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::SceneNode;
    use nalgebra::{Rotation3, Translation3, Vector3};

    fn yaw(deg: f64, t: [f64; 3]) -> Transform64 {
        Transform64::from_parts(
            Translation3::new(t[0], t[1], t[2]),
            Rotation3::from_axis_angle(&Vector3::z_axis(), deg.to_radians()),
        )
    }

    #[test]
    fn rre_and_rte_of_known_differences() {
        let (a, b) = (yaw(0.0, [0.0; 3]), yaw(10.0, [3.0, 4.0, 0.0]));
        assert!((rre_deg(&a, &b) - 10.0).abs() < 1e-9);
        assert!((rte_m(&a, &b) - 5.0).abs() < 1e-12);
        assert_eq!(rre_deg(&a, &a), 0.0);
        assert!(!is_success(0.0, 5.0) && is_success(1.0, 0.1) && !is_success(5.0, 0.0));
    }

    #[test]
    fn rmse_of_a_pure_offset_is_the_offset() {
        let points = [Point3::new(1.0f32, 2.0, 3.0), Point3::new(-4.0, 0.0, 1.0)];
        let truth = yaw(30.0, [1.0, 1.0, 0.0]);
        let estimate = Transform64::from_parts(
            Translation3::new(0.0, 0.3, 0.0),
            nalgebra::Rotation3::identity(),
        ) * truth;
        assert!((rmse(&points, &estimate, &truth) - 0.3).abs() < 1e-9);
        assert_eq!(rmse(&points, &truth, &truth), 0.0);
        assert!(rmse(&points, &estimate, &truth) > RMSE_THRESHOLD_M);
    }

    #[test]
    fn inlier_ratio_counts_pairs_within_ten_centimetres() {
        let truth = yaw(90.0, [0.0; 3]);
        let p = Point3::new(1.0f32, 0.0, 0.0);
        let pairs = [
            (p, Point3::new(0.0, 1.0, 0.0)),
            (p, Point3::new(0.0, 1.05, 0.0)),
            (p, Point3::new(0.0, 1.2, 0.0)),
            (p, Point3::new(1.0, 0.0, 0.0)),
        ];
        assert!((inlier_ratio(&pairs, &truth) - 0.5).abs() < 1e-12);
        assert_eq!(inlier_ratio(&[], &truth), 0.0);
    }

    /// A grid of points on a 1 m square at height z, 5 cm apart.
    fn square(x0: f32, z: f32) -> Vec<Point3<f32>> {
        (0..20)
            .flat_map(|i| {
                (0..20).map(move |j| Point3::new(x0 + i as f32 * 0.05, j as f32 * 0.05, z))
            })
            .collect()
    }

    fn scene(parts: &[(u16, Vec<Point3<f32>>)]) -> Scene {
        let mut s = Scene::default();
        for (id, pts) in parts {
            s.nodes.push(SceneNode {
                id: *id,
                label: "box".into(),
                score: 1.0,
                center: Point3::origin(),
                extent: Vector3::zeros(),
                yaw: None,
            });
            s.instances.extend(std::iter::repeat_n(*id, pts.len()));
            s.points.extend(pts.iter().copied());
        }
        s
    }

    #[test]
    fn node_iou_and_gt_matches() {
        // Source node 1 = the full square; reference node 7 = the same square, node 8 = its
        // right half only (a partial view), node 9 far away.
        let full = square(0.0, 0.0);
        let right_half: Vec<_> = full.iter().filter(|p| p.x >= 0.5 - 1e-6).copied().collect();
        let t = yaw(0.0, [0.0; 3]);
        let src = scene(&[(1, full.clone()), (2, square(5.0, 0.0))]);
        let reference = scene(&[(7, full), (8, right_half), (9, square(20.0, 0.0))]);
        let overlap = NodeOverlap::compute(&src, &reference, &t);
        assert!((overlap.of(1, 7) - 1.0).abs() < 1e-12, "{}", overlap.of(1, 7));
        // 200 of node 1's 400 points (plus the boundary column within 0.1 m) overlap node 8.
        let half = overlap.of(1, 8);
        assert!(half > 0.5 && half < 0.7, "{half}");
        assert_eq!(overlap.of(2, 9), 0.0);
        assert_eq!(overlap.gt_matches, vec![(1, 7)]);
        assert_eq!(overlap.score_predictions(&[(1, 7), (1, 8), (2, 9)]), (2, 1));
    }
}
