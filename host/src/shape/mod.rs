//! Per-node shape features for late fusion into node matching (DESIGN §4, "Shape fusion"):
//! `x² = [x¹ ‖ f_shape]`, where `f_shape` is matched with its own projection ([`fusion`]).
//!
//! `f_shape` of a node is the mean of the dense stage's point descriptors (spin images or FPFH,
//! [`crate::dense::PointFeature`]) over up to [`SAMPLES_PER_NODE`] of the node's points after
//! 5 cm voxelisation, L2-normalised. The descriptors are computed on the node's own points
//! only (normals oriented towards the node's centroid), so the feature describes the object,
//! not what stands next to it, and moves with it: a rigid motion of the points changes it only
//! through where the 5 cm voxel grid cuts them.
//!
//! This is a host feature: it needs both agents' node points, which the coarse message does
//! not carry.

pub mod fusion;

use nalgebra::Point3;

use crate::dense::PointFeature;
use crate::dense::fpfh::FeatureCloud;
use crate::dense_message::DENSE_VOXEL_M;
use crate::scene::Scene;
use crate::voxel::voxel_downsample;

/// Voxel of the node points the shape feature is computed on, metres (the dense message's).
pub const SHAPE_VOXEL_M: f32 = DENSE_VOXEL_M;
/// Points whose descriptors are pooled, at most (an even stride through the voxels).
pub const SAMPLES_PER_NODE: usize = 128;
/// Nodes with fewer voxels than this have no shape feature (too few points for a normal).
pub const MIN_VOXELS: usize = 4;

/// A node's shape feature: unit length, in the descriptor's bin order.
pub type ShapeFeature = Vec<f32>;

/// Why a shape feature could not be computed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ShapeError {
    /// A node point has a NaN or infinite coordinate.
    #[error("node {node}: point {index} is not finite")]
    NonFinitePoint {
        /// The node's id.
        node: u16,
        /// Index of the point among the node's points.
        index: usize,
    },
}

/// The shape feature of one node's `points` (metres, any frame) by `descriptor`; `None` when
/// the node has fewer than [`MIN_VOXELS`] voxels or its descriptors are all zero. `node` names
/// the node in errors.
pub fn node_shape(
    node: u16,
    points: &[Point3<f32>],
    descriptor: PointFeature,
) -> Result<Option<ShapeFeature>, ShapeError> {
    if let Some(index) = points.iter().position(|p| !p.coords.iter().all(|v| v.is_finite())) {
        return Err(ShapeError::NonFinitePoint { node, index });
    }
    let voxels = voxel_downsample(points, SHAPE_VOXEL_M);
    if voxels.len() < MIN_VOXELS {
        return Ok(None);
    }
    let count = voxels.len();
    let stride = count.div_ceil(SAMPLES_PER_NODE).max(1);
    let mut cloud = FeatureCloud::new(voxels, SHAPE_VOXEL_M);
    let mut sum: Vec<f32> = Vec::new();
    for i in (0..count).step_by(stride) {
        let d = descriptor.describe(&mut cloud, i);
        if sum.is_empty() {
            sum = vec![0.0; d.len()];
        }
        sum.iter_mut().zip(&d).for_each(|(s, v)| *s += v);
    }
    let norm = sum.iter().map(|v| v * v).sum::<f32>().sqrt();
    if !(norm > 0.0 && norm.is_finite()) {
        return Ok(None);
    }
    sum.iter_mut().for_each(|v| *v /= norm);
    Ok(Some(sum))
}

/// The shape features of the nodes `ids` of `scene`, in that order (`None` for a node without
/// one, see [`node_shape`]).
pub fn scene_shapes(
    scene: &Scene,
    ids: impl IntoIterator<Item = u16>,
    descriptor: PointFeature,
) -> Result<Vec<Option<ShapeFeature>>, ShapeError> {
    let ids: Vec<u16> = ids.into_iter().collect();
    let by_node = scene.points_of_nodes(&ids);
    ids.iter()
        .map(|&id| node_shape(id, by_node.get(&id).map_or(&[], Vec::as_slice), descriptor))
        .collect()
}

#[cfg(test)]
mod tests {
    use nalgebra::{Rotation3, Vector3};

    use super::*;

    /// Points on the surface of an axis-aligned box of `size` (metres) with its corner at the
    /// origin, on a 1.3 cm grid.
    fn box_surface(size: [f32; 3]) -> Vec<Point3<f32>> {
        const STEP: f32 = 0.013;
        let n = size.map(|s| (s / STEP) as usize + 1);
        let mut points = Vec::new();
        for i in 0..n[0] {
            for j in 0..n[1] {
                for k in 0..n[2] {
                    let on_face = i == 0
                        || j == 0
                        || k == 0
                        || i == n[0] - 1
                        || j == n[1] - 1
                        || k == n[2] - 1;
                    if on_face {
                        points.push(Point3::new(i as f32, j as f32, k as f32) * STEP);
                    }
                }
            }
        }
        points
    }

    /// Points on a horizontal disc (a table top) of radius `r` at height `z`, 1.3 cm apart.
    fn disc(r: f32, z: f32) -> Vec<Point3<f32>> {
        const STEP: f32 = 0.013;
        let n = (r / STEP) as i32;
        let mut points = Vec::new();
        for i in -n..=n {
            for j in -n..=n {
                let (x, y) = (i as f32 * STEP, j as f32 * STEP);
                if x * x + y * y <= r * r {
                    points.push(Point3::new(x, y, z));
                }
            }
        }
        points
    }

    fn dot(a: &[f32], b: &[f32]) -> f32 {
        a.iter().zip(b).map(|(x, y)| x * y).sum()
    }

    #[test]
    fn shape_features_are_unit_length_and_survive_a_rigid_motion() {
        let points = box_surface([0.6, 0.4, 0.8]);
        let motion = Rotation3::from_axis_angle(&Vector3::z_axis(), 0.7);
        let moved: Vec<Point3<f32>> =
            points.iter().map(|p| motion * p + Vector3::new(4.2, -3.1, 0.4)).collect();
        for descriptor in [PointFeature::Spin, PointFeature::Fpfh] {
            let a = node_shape(1, &points, descriptor).unwrap().unwrap();
            let b = node_shape(1, &moved, descriptor).unwrap().unwrap();
            assert!((dot(&a, &a) - 1.0).abs() < 1e-5);
            // Only the voxel grid's cut through the points differs (measured: spin 0.975, FPFH
            // 0.998; a disc scores 0.88 / 0.86 against the box).
            assert!(dot(&a, &b) > 0.95, "{descriptor:?}: cosine {}", dot(&a, &b));
        }
    }

    #[test]
    fn a_box_is_closer_to_a_moved_box_than_to_a_disc() {
        let cabinet = box_surface([0.6, 0.4, 0.8]);
        let motion = Rotation3::from_axis_angle(&Vector3::z_axis(), 2.1);
        let moved: Vec<Point3<f32>> = cabinet.iter().map(|p| motion * p).collect();
        let table = disc(0.5, 0.7);
        for descriptor in [PointFeature::Spin, PointFeature::Fpfh] {
            let a = node_shape(1, &cabinet, descriptor).unwrap().unwrap();
            let b = node_shape(2, &moved, descriptor).unwrap().unwrap();
            let c = node_shape(3, &table, descriptor).unwrap().unwrap();
            assert!(
                dot(&a, &b) > dot(&a, &c) + 0.05,
                "{descriptor:?}: {} vs {}",
                dot(&a, &b),
                dot(&a, &c)
            );
        }
    }

    #[test]
    fn empty_and_tiny_nodes_have_no_feature_and_bad_points_are_an_error() {
        assert_eq!(node_shape(7, &[], PointFeature::Spin), Ok(None));
        let three = [Point3::origin(), Point3::new(0.2, 0.0, 0.0), Point3::new(0.0, 0.2, 0.0)];
        assert_eq!(node_shape(7, &three, PointFeature::Fpfh), Ok(None));
        let mut bad = box_surface([0.3, 0.3, 0.3]);
        bad[5].y = f32::NAN;
        assert_eq!(
            node_shape(7, &bad, PointFeature::Spin),
            Err(ShapeError::NonFinitePoint { node: 7, index: 5 })
        );
    }
}
