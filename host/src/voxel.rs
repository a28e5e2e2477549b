//! Voxel downsampling shared by the dense message, point features and the robust back-end's
//! clouds: one centroid per occupied cube, in voxel-key order (so the result does not depend
//! on the input order).

use nalgebra::{Point3, Vector3};

/// Cube coordinates `⌊p / voxel⌋` of every point.
fn cube_keys(points: &[Point3<f32>], voxel: f64) -> Vec<[i64; 3]> {
    points
        .iter()
        .map(|p| {
            // Written out: `[0, 1, 2].map(..)` stayed a call per element.
            let axis = |v: f32| (f64::from(v) / voxel).floor() as i64;
            [axis(p.x), axis(p.y), axis(p.z)]
        })
        .collect()
}

/// The cube keys as one integer each, ordered as the keys compare (x, then y, then z): the
/// mixed-radix number `((x − x₀) · n_y + (y − y₀)) · n_z + (z − z₀)` over the cloud's own
/// spans `n`, so it has as few significant bytes as the cloud's extent allows (the radix sort
/// skips the bytes that are the same in every key: three passes for a room at 5 cm, two for a
/// node). Also returns that product, which every number is below. `None` when the product
/// does not fit in 64 bits.
fn packed(keys: &[[i64; 3]]) -> Option<(Vec<u64>, u64)> {
    let mut lo = [i64::MAX; 3];
    let mut hi = [i64::MIN; 3];
    for k in keys {
        for a in 0..3 {
            lo[a] = lo[a].min(k[a]);
            hi[a] = hi[a].max(k[a]);
        }
    }
    if keys.is_empty() {
        return Some((Vec::new(), 0));
    }
    let span = |a: usize| hi[a].abs_diff(lo[a]).checked_add(1);
    let (ny, nz) = (span(1)?, span(2)?);
    let cubes = span(0)?.checked_mul(ny)?.checked_mul(nz)?;
    let codes = keys
        .iter()
        .map(|k| {
            let axis = |a: usize| k[a].abs_diff(lo[a]);
            (axis(0) * ny + axis(1)) * nz + axis(2)
        })
        .collect();
    Some((codes, cubes))
}

/// Where each run of equal keys starts among `len` sorted positions (`key(k)`: the key at
/// position `k`), the length appended.
fn run_starts<K: PartialEq>(len: usize, key: impl Fn(usize) -> K) -> Vec<usize> {
    let mut starts: Vec<usize> = (0..len).filter(|&k| k == 0 || key(k - 1) != key(k)).collect();
    starts.push(len);
    starts
}

/// The points' indices sorted by cube, with [`run_starts`] of the cubes: cubes in key order,
/// each cube's points in input order. All sorts are stable, so equal keys keep input order.
/// Packed keys go through `radsort`'s radix sort (a few passes over the bytes; a comparison
/// sort was most of every voxelisation): when they fit 32 bits, as `key << 32 | index` words
/// sorted by their upper half, so each pass reads the key it moves instead of looking it up by
/// index; a cloud too wide to pack sorts the keys themselves.
fn by_cube(points: &[Point3<f32>], voxel: f64) -> (Vec<u32>, Vec<usize>) {
    let keys = cube_keys(points, voxel);
    let mut order: Vec<u32> = (0..points.len() as u32).collect();
    match packed(&keys) {
        Some((codes, cubes)) if cubes <= 1 << 32 => {
            let mut tagged: Vec<u64> =
                codes.iter().zip(&order).map(|(&c, &i)| c << 32 | u64::from(i)).collect();
            radsort::sort_by_key(&mut tagged, |&t| (t >> 32) as u32);
            let starts = run_starts(tagged.len(), |k| tagged[k] >> 32);
            (tagged.iter().map(|&t| t as u32).collect(), starts)
        }
        Some((codes, _)) => {
            radsort::sort_by_key(&mut order, |&i| codes[i as usize]);
            let starts = run_starts(order.len(), |k| codes[order[k] as usize]);
            (order, starts)
        }
        None => {
            order.sort_by_key(|&i| keys[i as usize]);
            let starts = run_starts(order.len(), |k| keys[order[k] as usize]);
            (order, starts)
        }
    }
}

/// Centroids of the occupied `voxel`-sized cubes, metres, in f64.
pub fn voxel_centroids(points: &[Point3<f32>], voxel: f64) -> Vec<Point3<f64>> {
    // Each cube's points summed in input order: the centroids are bit for bit those of a
    // BTreeMap keyed by cube, at a fraction of the cost (no per-key node allocation).
    let (order, starts) = by_cube(points, voxel);
    starts
        .windows(2)
        .map(|run| {
            let cube = &order[run[0]..run[1]];
            let sum = cube
                .iter()
                .fold(Vector3::zeros(), |s, &i| s + points[i as usize].cast::<f64>().coords);
            Point3::from(sum / cube.len() as f64)
        })
        .collect()
}

/// Number of occupied `voxel`-sized cubes (the length of [`voxel_centroids`]).
pub fn voxel_count(points: &[Point3<f32>], voxel: f64) -> usize {
    let keys = cube_keys(points, voxel);
    match packed(&keys) {
        Some((mut codes, _)) => {
            radsort::sort(&mut codes);
            codes.dedup();
            codes.len()
        }
        None => by_cube(points, voxel).1.len() - 1,
    }
}

/// [`voxel_centroids`] as f32 points.
pub fn voxel_downsample(points: &[Point3<f32>], voxel: f32) -> Vec<Point3<f32>> {
    voxel_centroids(points, f64::from(voxel)).iter().map(|p| p.cast::<f32>()).collect()
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use super::*;

    /// The reference: a BTreeMap keyed by cube, points summed in input order.
    fn by_map(points: &[Point3<f32>], voxel: f64) -> Vec<Point3<f64>> {
        let mut cubes: BTreeMap<[i64; 3], (Vector3<f64>, usize)> = BTreeMap::new();
        for p in points {
            let p = p.cast::<f64>();
            let cube = cubes.entry([0, 1, 2].map(|a| (p[a] / voxel).floor() as i64)).or_default();
            *cube = (cube.0 + p.coords, cube.1 + 1);
        }
        cubes.values().map(|(s, n)| Point3::from(s / *n as f64)).collect()
    }

    #[test]
    fn centroids_equal_a_map_keyed_by_cube() {
        let points: Vec<Point3<f32>> = (0..2000)
            .map(|i| {
                let f = i as f32;
                Point3::new(
                    (f * 0.618).fract() * 3.0 - 1.0,
                    (f * 0.414).fract(),
                    -(f * 0.73).fract(),
                )
            })
            .collect();
        // 32-bit keys, 64-bit keys (1e-4: ~3·10¹² cubes), and keys too wide to pack.
        for voxel in [0.05, 0.2, 1e-4, 1e-9] {
            let expected = by_map(&points, voxel);
            assert_eq!(voxel_centroids(&points, voxel), expected, "{voxel}");
            assert_eq!(voxel_count(&points, voxel), expected.len(), "{voxel}");
        }
        assert!(voxel_centroids(&[], 0.05).is_empty());
        assert_eq!(voxel_count(&[], 0.05), 0);
    }
}
