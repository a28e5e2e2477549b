//! Voxel downsampling shared by the dense message, point features and the robust back-end's
//! clouds: one centroid per occupied cube, in voxel-key order (so the result does not depend
//! on the input order).

use std::collections::BTreeMap;

use nalgebra::{Point3, Vector3};

/// Centroids of the occupied `voxel`-sized cubes, metres, in f64.
pub fn voxel_centroids(points: &[Point3<f32>], voxel: f64) -> Vec<Point3<f64>> {
    let mut voxels: BTreeMap<[i64; 3], (Vector3<f64>, usize)> = BTreeMap::new();
    for p in points {
        let p = p.cast::<f64>();
        let key = [0, 1, 2].map(|a| (p[a] / voxel).floor() as i64);
        let entry = voxels.entry(key).or_insert((Vector3::zeros(), 0));
        entry.0 += p.coords;
        entry.1 += 1;
    }
    voxels.values().map(|(s, n)| Point3::from(s / *n as f64)).collect()
}

/// [`voxel_centroids`] as f32 points.
pub fn voxel_downsample(points: &[Point3<f32>], voxel: f32) -> Vec<Point3<f32>> {
    voxel_centroids(points, f64::from(voxel)).iter().map(|p| p.cast::<f32>()).collect()
}
