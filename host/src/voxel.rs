//! Voxel downsampling shared by the dense message, point features and the robust back-end's
//! clouds: one centroid per occupied cube, in voxel-key order (so the result does not depend
//! on the input order).

use nalgebra::{Point3, Vector3};

/// Centroids of the occupied `voxel`-sized cubes, metres, in f64.
pub fn voxel_centroids(points: &[Point3<f32>], voxel: f64) -> Vec<Point3<f64>> {
    // Sorting (key, input index) pairs groups each cube's points in input order: the sums, and
    // so the centroids, are bit for bit those of a BTreeMap keyed by cube, at a fraction of the
    // cost (no per-key node allocation).
    let mut keyed: Vec<([i64; 3], u32)> = points
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let p = p.cast::<f64>();
            ([0, 1, 2].map(|a| (p[a] / voxel).floor() as i64), i as u32)
        })
        .collect();
    keyed.sort_unstable();
    let mut centroids = Vec::new();
    for cube in keyed.chunk_by(|a, b| a.0 == b.0) {
        let sum = cube
            .iter()
            .fold(Vector3::zeros(), |s, &(_, i)| s + points[i as usize].cast::<f64>().coords);
        centroids.push(Point3::from(sum / cube.len() as f64));
    }
    centroids
}

/// [`voxel_centroids`] as f32 points.
pub fn voxel_downsample(points: &[Point3<f32>], voxel: f32) -> Vec<Point3<f32>> {
    voxel_centroids(points, f64::from(voxel)).iter().map(|p| p.cast::<f32>()).collect()
}
