//! FPFH point features (Rusu et al., 2009) on a voxelised scene cloud, computed only where they
//! are needed: normals by PCA over a radius, SPFH per point over the feature radius, FPFH as a
//! point's SPFH plus the distance-weighted mean of its neighbours'.
//!
//! Written here rather than taken from a crate: no maintained Rust crate computes FPFH (the
//! Rust point-cloud crates stop at normals), and this one needs on-demand evaluation for the
//! few hundred points of the matched nodes only.

use nalgebra::{Point3, Vector3};

use super::memo::Memo;
use super::spin::SPIN_DIM;
use crate::robust::grid::Grid;
use crate::robust::normal::normal_of;

/// Bins per angle; the descriptor has three angles.
pub const BINS: usize = 11;
/// Descriptor length.
pub const FPFH_DIM: usize = 3 * BINS;
/// Normal-estimation radius as a multiple of the voxel size.
const NORMAL_RADIUS_VOXELS: f32 = 2.5;
/// Feature radius as a multiple of the voxel size.
const FEATURE_RADIUS_VOXELS: f32 = 5.0;

/// A scene cloud with a grid (nearest point, radius searches), normals, and caches
/// of SPFH, FPFH and spin-image histograms.
pub struct FeatureCloud {
    /// Points, metres.
    pub points: Vec<Point3<f32>>,
    /// Normals, estimated when first needed (most points never are).
    normals: Memo<Vector3<f32>>,
    centroid: Vector3<f32>,
    normal_radius: f32,
    /// Nearest point and radius searches (normals, features); cells of the feature radius
    /// (a feature query reads 27 cells; half-size cells made it 125 and no faster).
    grid: Buckets,
    feature_radius: f32,
    /// SPFH of each point, computed when first needed.
    spfh: Memo<[f32; FPFH_DIM]>,
    /// FPFH of each point, computed when first needed (a node in several matches asks again).
    fpfh: Memo<[f32; FPFH_DIM]>,
    /// Spin image of each point, likewise.
    pub(super) spin: Memo<[f32; SPIN_DIM]>,
    /// A neighbour list reused from one descriptor to the next (an allocation per point
    /// showed in the profile).
    pub(super) scratch: Vec<Near>,
}

/// A cloud's points bucketed by a grid's cells, as f32 in the grid's cell order: a radius query
/// reads each cell's points contiguously (a third of the bytes of the grid's own f64 copies,
/// and no conversion back).
struct Buckets {
    grid: Grid,
    /// `(point index, coordinates)` in the grid's cell order.
    points: Vec<(u32, [f32; 3])>,
}

impl Buckets {
    fn new(points: &[Point3<f32>], cell: f32) -> Self {
        let as_f64: Vec<Point3<f64>> = points.iter().map(|p| p.cast::<f64>()).collect();
        let grid = Grid::new(&as_f64, f64::from(cell));
        let points = grid.order().map(|i| (i as u32, points[i].coords.into())).collect();
        Self { grid, points }
    }
}

/// One point of a radius search.
#[derive(Debug, Clone, Copy)]
pub(super) struct Near {
    /// Index in the cloud.
    pub index: usize,
    /// Squared distance to the query, m².
    pub d2: f32,
    /// The point (read from the search's own copy, so a caller need not look it up).
    pub at: Point3<f32>,
}

/// Points of the cloud within `radius` of `p` into `found` (cleared first), in the grid's
/// visiting order (deterministic). Distances are measured in f32 as kiddo's
/// `SquaredEuclidean` does (`0 + dx² + dy² + dz²`, kept when `≤ radius²`); the grid only
/// proposes candidates (its cells reach a little farther).
fn near_points(buckets: &Buckets, p: &Point3<f32>, radius: f32, found: &mut Vec<Near>) {
    found.clear();
    let reach = f64::from(radius) * (1.0 + 1e-4);
    let r2 = radius * radius;
    buckets.grid.cells_near(&p.cast::<f64>(), reach, |cell| {
        for &(j, q) in &buckets.points[cell] {
            let d2 = 0.0
                + (p.x - q[0]) * (p.x - q[0])
                + (p.y - q[1]) * (p.y - q[1])
                + (p.z - q[2]) * (p.z - q[2]);
            if d2 <= r2 {
                found.push(Near { index: j as usize, d2, at: q.into() });
            }
        }
    });
}

/// [`near_points`] as `(index, distance)` by index.
fn near(grid: &Buckets, p: &Point3<f32>, radius: f32) -> Vec<(usize, f32)> {
    let mut found = Vec::new();
    near_points(grid, p, radius, &mut found);
    let mut found: Vec<(usize, f32)> = found.iter().map(|n| (n.index, n.d2.sqrt())).collect();
    found.sort_unstable_by_key(|&(i, _)| i);
    found
}

impl FeatureCloud {
    /// Indexes `points` (already voxelised at `voxel`); normals are oriented towards the
    /// cloud's centroid (inside the room for indoor scans).
    pub fn new(points: Vec<Point3<f32>>, voxel: f32) -> Self {
        let centroid =
            points.iter().fold(Vector3::zeros(), |s, p| s + p.coords) / points.len().max(1) as f32;
        let normal_radius = NORMAL_RADIUS_VOXELS * voxel;
        // Cells a hair wider than the feature radius: a feature query reaches 1.0001 radii
        // (see `near_points`), and on cells of exactly one radius that is two cells each way
        // (125 to walk instead of 27).
        let grid = Buckets::new(&points, FEATURE_RADIUS_VOXELS * voxel * (1.0 + 2e-4));
        Self {
            normals: Memo::new(points.len()),
            spfh: Memo::new(points.len()),
            fpfh: Memo::new(points.len()),
            spin: Memo::new(points.len()),
            points,
            centroid,
            normal_radius,
            grid,
            feature_radius: FEATURE_RADIUS_VOXELS * voxel,
            scratch: Vec::new(),
        }
    }

    /// Normal of point `i` (PCA over the normal radius, oriented towards the centroid).
    pub(super) fn normal(&mut self, i: usize) -> Vector3<f32> {
        if let Some(n) = self.normals.get(i) {
            return n;
        }
        let mut near = Vec::new();
        near_points(&self.grid, &self.points[i], self.normal_radius, &mut near);
        self.normal_among(i, &near)
    }

    /// [`Self::normal`] from `near`, the search's answer for point `i` at the normal radius or
    /// a larger one. The points within the normal radius are summed in the search's order,
    /// which is the same at either radius (the same cells, in the same order, each in index
    /// order; a larger radius only adds points): the normal does not depend on which search
    /// asked first.
    pub(super) fn normal_among(&mut self, i: usize, near: &[Near]) -> Vector3<f32> {
        if let Some(n) = self.normals.get(i) {
            return n;
        }
        let p = self.points[i];
        let r2 = self.normal_radius * self.normal_radius;
        let within = near.iter().filter(|n| n.d2 <= r2).map(|n| n.at.cast::<f64>());
        let mut n = normal_of(within).cast::<f32>();
        if n.dot(&(self.centroid - p.coords)) < 0.0 {
            n = -n;
        }
        self.normals.set(i, n);
        n
    }

    /// Points within the feature radius of point `i`, in the search's (deterministic) order,
    /// into `found` (cleared first).
    pub(super) fn feature_neighbours(&self, i: usize, found: &mut Vec<Near>) {
        near_points(&self.grid, &self.points[i], self.feature_radius, found);
    }

    /// The feature radius, metres.
    pub(super) fn feature_radius(&self) -> f32 {
        self.feature_radius
    }

    /// Index of the cloud point nearest to `p` (ties: the lower index; 0 for an empty cloud).
    pub fn nearest(&self, p: &Point3<f32>) -> usize {
        let p = p.cast::<f64>();
        // A node sample (a 5 cm voxel of the node's points) lies within a voxel or two of its
        // cloud point: the search bounded by the normal radius answers and prunes most cells,
        // the unbounded one covers any other query (the same nearest point either way).
        let grid = &self.grid.grid;
        grid.nearest_within(&p, f64::from(self.normal_radius))
            .or_else(|| grid.nearest_n(&p, 1).first().copied())
            .map_or(0, |(i, _)| i)
    }

    /// SPFH of point `i`; `neighbours` are its points within the feature radius when the
    /// caller already has them.
    fn spfh(&mut self, i: usize, neighbours: Option<&[(usize, f32)]>) -> [f32; FPFH_DIM] {
        if let Some(h) = self.spfh.get(i) {
            return h;
        }
        let (p, n) = (self.points[i], self.normal(i));
        let mut hist = [0f32; FPFH_DIM];
        let searched;
        let neighbours = match neighbours {
            Some(given) => given,
            None => {
                searched = near(&self.grid, &p, self.feature_radius);
                &searched
            }
        };
        let mut count = 0;
        for &(j, d) in neighbours {
            if j == i || d <= f32::EPSILON {
                continue;
            }
            let (q, m) = (self.points[j], self.normal(j));
            let dir = (q - p) / d;
            // Darboux frame at p.
            let u = n;
            let v = u.cross(&dir);
            if v.norm() < 1e-6 {
                continue;
            }
            let v = v.normalize();
            let w = u.cross(&v);
            let alpha = v.dot(&m);
            let phi = u.dot(&dir);
            let theta = w.dot(&m).atan2(u.dot(&m));
            let bin = |x: f32, lo: f32, hi: f32| {
                (((x - lo) / (hi - lo) * BINS as f32) as usize).min(BINS - 1)
            };
            hist[bin(alpha, -1.0, 1.0)] += 1.0;
            hist[BINS + bin(phi, -1.0, 1.0)] += 1.0;
            hist[2 * BINS + bin(theta, -std::f32::consts::PI, std::f32::consts::PI)] += 1.0;
            count += 1;
        }
        if count > 0 {
            for h in &mut hist {
                *h *= 100.0 / count as f32;
            }
        }
        self.spfh.set(i, hist);
        hist
    }

    /// FPFH of point `i`, each angle's histogram summing to 100.
    pub fn fpfh(&mut self, i: usize) -> [f32; FPFH_DIM] {
        if let Some(f) = self.fpfh.get(i) {
            return f;
        }
        let p = self.points[i];
        let neighbours = near(&self.grid, &p, self.feature_radius);
        let mut out = self.spfh(i, Some(&neighbours));
        let mut weight_sum = 0.0;
        let mut acc = [0f32; FPFH_DIM];
        for &(j, d) in neighbours.iter().filter(|&&(j, d)| j != i && d > f32::EPSILON) {
            let h = self.spfh(j, None);
            for (a, v) in acc.iter_mut().zip(h) {
                *a += v / d;
            }
            weight_sum += 1.0 / d;
        }
        if weight_sum > 0.0 {
            for (o, a) in out.iter_mut().zip(acc) {
                *o += a / weight_sum;
            }
        }
        for block in out.chunks_mut(BINS) {
            let s: f32 = block.iter().sum();
            if s > 0.0 {
                block.iter_mut().for_each(|v| *v *= 100.0 / s);
            }
        }
        self.fpfh.set(i, out);
        out
    }
}
