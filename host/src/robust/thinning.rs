//! Correspondence thinning (DESIGN §5): score-ordered non-maximum suppression on the source
//! points, then the best `k` per voxel with a global cap. Both keep the better-scored pair
//! when two compete and break score ties by the lower index, so the result is deterministic.

use std::collections::HashMap;

use kiddo::{KdTree, SquaredEuclidean};
use nalgebra::Point3;

/// Published NMS radius on source points, metres.
pub const NMS_RADIUS_M: f32 = 0.05;
/// Published voxel of the per-voxel top-k, metres.
pub const VOXEL_M: f32 = 0.5;

/// Indices of `scores` from best to worst (ties: lower index first).
fn by_score(scores: &[f32]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..scores.len()).collect();
    order.sort_by(|&a, &b| scores[b].total_cmp(&scores[a]).then(a.cmp(&b)));
    order
}

/// Greedy NMS: walking from the best score down, a pair is kept unless its source point lies
/// within `radius` of the source point of a pair already kept. Returns kept indices, best first.
pub fn nms(src: &[Point3<f32>], scores: &[f32], radius: f32) -> Vec<usize> {
    let mut tree: KdTree<f32, 3> = KdTree::new();
    let mut kept = Vec::new();
    let r2 = radius * radius;
    for i in by_score(&scores[..scores.len().min(src.len())]) {
        let p = [src[i].x, src[i].y, src[i].z];
        if kept.is_empty() || tree.nearest_one::<SquaredEuclidean>(&p).distance >= r2 {
            tree.add(&p, i as u64);
            kept.push(i);
        }
    }
    kept
}

/// Of `candidates`, the best `per_voxel` in each `voxel`-sized cube of source space, then the
/// best `cap` overall. Returns indices, best first.
pub fn voxel_top_k(
    src: &[Point3<f32>],
    scores: &[f32],
    candidates: &[usize],
    voxel: f32,
    per_voxel: usize,
    cap: usize,
) -> Vec<usize> {
    let mut order: Vec<usize> =
        candidates.iter().copied().filter(|&i| i < src.len() && i < scores.len()).collect();
    order.sort_by(|&a, &b| scores[b].total_cmp(&scores[a]).then(a.cmp(&b)));
    let mut taken: HashMap<[i64; 3], usize> = HashMap::new();
    let mut out = Vec::new();
    for i in order {
        let key = [0, 1, 2].map(|a| (src[i][a] / voxel).floor() as i64);
        let count = taken.entry(key).or_default();
        if *count < per_voxel {
            *count += 1;
            out.push(i);
            if out.len() == cap {
                break;
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nms_keeps_the_best_of_each_neighbourhood() {
        let src = [
            Point3::new(0.0, 0.0, 0.0),
            Point3::new(0.03, 0.0, 0.0), // within 5 cm of 0, better score: suppresses 0
            Point3::new(0.2, 0.0, 0.0),
            Point3::new(0.22, 0.0, 0.0), // within 5 cm of 2, same score: lower index wins
        ];
        let kept = nms(&src, &[0.5, 0.9, 0.7, 0.7], NMS_RADIUS_M);
        assert_eq!(kept, vec![1, 2]);
    }

    #[test]
    fn voxel_top_k_limits_each_voxel_and_the_total() {
        let src = [
            Point3::new(0.1, 0.1, 0.1),
            Point3::new(0.2, 0.1, 0.1),
            Point3::new(0.3, 0.1, 0.1),
            Point3::new(1.1, 0.1, 0.1),
            Point3::new(2.1, 0.1, 0.1),
        ];
        let scores = [0.1, 0.9, 0.5, 0.3, 0.2];
        let all: Vec<usize> = (0..5).collect();
        assert_eq!(voxel_top_k(&src, &scores, &all, VOXEL_M, 2, 100), vec![1, 2, 3, 4]);
        assert_eq!(voxel_top_k(&src, &scores, &all, VOXEL_M, 2, 2), vec![1, 2]);
        assert_eq!(voxel_top_k(&src, &scores, &all, VOXEL_M, 1, 100), vec![1, 3, 4]);
    }
}
