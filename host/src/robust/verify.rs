//! Geometric verification of candidate poses and point-to-plane ICP (DESIGN §5), on voxelised
//! clouds with normals and nearest neighbours from a uniform grid ([`super::grid`]).
//!
//! Verification scores how well `T` lays the source cloud onto the reference cloud: for each
//! source voxel point, the nearest reference point within `max_distance`, with the robust
//! similarity `σ² / (σ² + r²)` of both the point-to-point and the point-to-plane residual
//! (σ = voxel size), averaged over source points. 1 is a perfect overlap, 0 no overlap.

use std::sync::OnceLock;

use nalgebra::{Matrix4, Matrix6, Point3, Rotation3, Translation3, Vector3, Vector4, Vector6};
use sgreg_core::pose::{Model, Transform};

use super::grid::Grid;
use super::normal::normal_of;
use crate::metrics::Transform64;

/// Published verification voxel, metres.
pub const VERIFY_VOXEL_M: f64 = 0.5;
/// Published ICP voxel, metres.
pub const ICP_VOXEL_M: f64 = 0.2;
/// Published ICP maximum correspondence distance, metres.
pub const ICP_MAX_DISTANCE_M: f64 = 0.5;
/// Neighbours used to estimate a normal.
const NORMAL_NEIGHBOURS: usize = 10;

/// Cell of the search grid in voxels: ICP and verification look at most 3 voxels far
/// (fine: 15 cm on 5 cm voxels; coarse: 0.5 m on 0.2 m; verification 0.5 m on 0.5 m), so a
/// query reads the 27 cells around it.
const GRID_CELL_VOXELS: f64 = 3.0;

/// A voxel-downsampled cloud (centroid per voxel) and, built on the first query, its search
/// index; a point's normal is estimated when a query first pairs with it. A cloud only ever
/// moved onto another (the source side of ICP and verification) never pays for either, and a
/// reference pays only for the points the source reaches.
pub struct Cloud {
    /// Voxel centroids, metres.
    pub points: Vec<Point3<f64>>,
    /// Voxel edge, metres.
    voxel: f64,
    index: OnceLock<Index>,
}

/// What queries against a [`Cloud`] need.
struct Index {
    /// Unit normal per point (PCA of its neighbours; +z when undetermined), when first asked.
    normals: Vec<OnceLock<Vector3<f64>>>,
    /// Nearest neighbours within a radius (ICP, verification).
    grid: Grid,
}

impl Cloud {
    /// Downsamples `points` to one centroid per `voxel`-sized cube (sorted by voxel key, so the
    /// order does not depend on the input order); normals and the index wait for a query.
    pub fn new(points: &[Point3<f32>], voxel: f64) -> Self {
        let points = crate::voxel::voxel_centroids(points, voxel);
        Self { points, voxel, index: OnceLock::new() }
    }

    fn index(&self) -> &Index {
        self.index.get_or_init(|| Index {
            normals: (0..self.points.len()).map(|_| OnceLock::new()).collect(),
            grid: Grid::new(&self.points, GRID_CELL_VOXELS * self.voxel),
        })
    }

    /// Unit normal of point `i` (PCA of its 10 nearest neighbours; +z when undetermined).
    pub fn normal(&self, i: usize) -> Vector3<f64> {
        let index = self.index();
        *index.normals[i].get_or_init(|| {
            let near = index.grid.nearest_n(&self.points[i], NORMAL_NEIGHBOURS);
            normal_of(near.iter().filter_map(|&(j, _)| self.points.get(j).copied()))
        })
    }

    /// Index and squared distance of the point nearest to `p`, when it is within
    /// `max_distance` (ties: the lower index).
    fn nearest_within(&self, p: &Point3<f64>, max_distance: f64) -> Option<(usize, f64)> {
        if self.points.is_empty() {
            return None;
        }
        self.index().grid.nearest_within(p, max_distance)
    }
}

/// Verification score of `t` (`T_ref_src`) in [0, 1]; higher is better.
pub fn verification_score(
    src: &Cloud,
    reference: &Cloud,
    t: &Transform64,
    max_distance: f64,
    voxel: f64,
) -> f64 {
    verification_score_sampled(src, reference, t, max_distance, voxel, usize::MAX)
}

/// [`verification_score`] over at most `max_points` source points, taken with a fixed stride
/// (every k-th point, deterministic).
pub fn verification_score_sampled(
    src: &Cloud,
    reference: &Cloud,
    t: &Transform64,
    max_distance: f64,
    voxel: f64,
    max_points: usize,
) -> f64 {
    if src.points.is_empty() {
        return 0.0;
    }
    let stride = src.points.len().div_ceil(max_points.max(1)).max(1);
    let s2 = voxel * voxel;
    let similarity = |r2: f64| s2 / (s2 + r2);
    let sampled = src.points.iter().step_by(stride);
    let count = sampled.len();
    let total: f64 = sampled
        .filter_map(|p| {
            let q = t * p;
            let (j, d2) = reference.nearest_within(&q, max_distance)?;
            let plane = reference.normal(j).dot(&(q - reference.points[j]));
            Some(0.5 * (similarity(d2) + similarity(plane * plane)))
        })
        .sum();
    total / count as f64
}

/// Source points one ICP iteration pairs at most: a larger cloud is sampled with a fixed
/// stride (every k-th point, deterministic). 600 well-spread points fix four or six degrees of
/// freedom to well under a centimetre (on the 59 ScanNet pairs 600, 1,500 and 3,000 give the
/// same RR, IR and PIR; see the dense verification budgets); pairing every point of a 5 cm
/// room cloud (10–20 k) made ICP half of the dense registration's time.
pub const ICP_MAX_SOURCE_POINTS: usize = 600;
/// ICP stops when a step's norm (radians and metres together) is below this.
pub const ICP_STEP_TOLERANCE: f64 = 1e-4;

/// Point-to-plane ICP from `initial`: at most `iterations` linearised Gauss–Newton steps over
/// nearest-neighbour pairs within `max_distance` (at most [`ICP_MAX_SOURCE_POINTS`] source
/// points), over `model` (4-DoF keeps roll and pitch).
pub fn icp(
    src: &Cloud,
    reference: &Cloud,
    initial: &Transform,
    model: Model,
    max_distance: f64,
    iterations: usize,
) -> Transform {
    icp_until([src, reference], initial, model, max_distance, iterations, |_| false)
}

/// [`icp`] of `[source, reference]` that also stops as soon as `stop` holds for the current
/// estimate (`T_ref_src`): a caller that knows where an estimate ends can cut the iterations
/// short.
pub fn icp_until(
    [src, reference]: [&Cloud; 2],
    initial: &Transform,
    model: Model,
    max_distance: f64,
    iterations: usize,
    stop: impl Fn(&Transform64) -> bool,
) -> Transform {
    let mut t: Transform64 = nalgebra::convert(*initial);
    let stride = src.points.len().div_ceil(ICP_MAX_SOURCE_POINTS).max(1);
    for _ in 0..iterations {
        let (mut h6, mut b6) = (Matrix6::<f64>::zeros(), Vector6::<f64>::zeros());
        let mut pairs = 0;
        for p in src.points.iter().step_by(stride) {
            let q = t * p;
            let Some((j, _)) = reference.nearest_within(&q, max_distance) else { continue };
            let n = reference.normal(j);
            let r = n.dot(&(q - reference.points[j]));
            // d r / d(ω, v) for q' = (I + [ω]×) q + v.
            let j6 = Vector6::new(
                q.y * n.z - q.z * n.y,
                q.z * n.x - q.x * n.z,
                q.x * n.y - q.y * n.x,
                n.x,
                n.y,
                n.z,
            );
            h6 += j6 * j6.transpose();
            b6 -= j6 * r;
            pairs += 1;
        }
        if pairs < 6 {
            break;
        }
        let step: Vector6<f64> = match model {
            Model::Se3 => h6.cholesky().map_or(Vector6::zeros(), |c| c.solve(&b6)),
            Model::FourDof => {
                // Keep ω_z and v: rows/columns 2..6.
                let h4: Matrix4<f64> = h6.fixed_view::<4, 4>(2, 2).into_owned();
                let b4: Vector4<f64> = b6.fixed_rows::<4>(2).into_owned();
                let x = h4.cholesky().map_or(Vector4::zeros(), |c| c.solve(&b4));
                Vector6::new(0.0, 0.0, x[0], x[1], x[2], x[3])
            }
        };
        let omega = Vector3::new(step[0], step[1], step[2]);
        let update = Transform64::from_parts(
            Translation3::new(step[3], step[4], step[5]),
            Rotation3::from_scaled_axis(omega),
        );
        t = update * t;
        // Converged: the last step moved by under 0.1 mm / 0.006° (a 10⁻⁶ stop gave the same
        // dense results on the 59 ScanNet pairs with ≈ 15 % more solve time).
        if step.norm() < ICP_STEP_TOLERANCE || stop(&t) {
            break;
        }
    }
    nalgebra::convert(t)
}
