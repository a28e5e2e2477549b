//! Pairwise compatibility of correspondences: `(p_i, q_i)` and `(p_j, q_j)` are compatible when
//! a rigid motion could map both, i.e. `| |p_i − p_j| − |q_i − q_j| | < threshold`.
//!
//! Only the upper triangle is computed (64 candidates per output word, in a loop the compiler
//! vectorises); the lower triangle is filled by transposing 64 × 64 bit blocks, which costs a
//! few hundred word operations per block instead of one write per edge.

use nalgebra::Point3;
use rayon::prelude::*;

use super::bitgraph::{BitGraph, transpose64};

/// Builds the compatibility graph. Rows are computed independently (in parallel when
/// `parallel`), so the graph is the same bit for bit on any thread count.
pub fn compatibility_graph(
    src: &[Point3<f32>],
    reference: &[Point3<f32>],
    threshold: f32,
    parallel: bool,
) -> BitGraph {
    let n = src.len().min(reference.len());
    let mut graph = BitGraph::new(n);
    if n == 0 {
        return graph;
    }
    let words = graph.words();
    let points = Soa::new(&src[..n], &reference[..n]);
    let fill = |(i, row): (usize, &mut [u64])| upper_row(&points, i, threshold, row);
    if parallel {
        graph.bits_mut().par_chunks_mut(words).enumerate().for_each(fill);
    } else {
        graph.bits_mut().chunks_mut(words).enumerate().for_each(fill);
    }
    mirror_upper(&mut graph);
    graph
}

/// Coordinates as structure of arrays, so the distance loop vectorises.
struct Soa {
    p: [Vec<f32>; 3],
    q: [Vec<f32>; 3],
}

impl Soa {
    fn new(src: &[Point3<f32>], reference: &[Point3<f32>]) -> Self {
        let split = |pts: &[Point3<f32>]| -> [Vec<f32>; 3] {
            [
                pts.iter().map(|p| p.x).collect(),
                pts.iter().map(|p| p.y).collect(),
                pts.iter().map(|p| p.z).collect(),
            ]
        };
        Self { p: split(src), q: split(reference) }
    }
}

/// Writes the bits `j > i` of row `i`; words before `i`'s own stay zero.
fn upper_row(points: &Soa, i: usize, threshold: f32, row: &mut [u64]) {
    let n = points.p[0].len();
    let (p, q) = (&points.p, &points.q);
    let (pi, qi) = ([p[0][i], p[1][i], p[2][i]], [q[0][i], q[1][i], q[2][i]]);
    let mut gap = [0.0f32; 64];
    for (w, word) in row.iter_mut().enumerate().skip(i / 64) {
        let (lo, hi) = (w * 64, (w * 64 + 64).min(n));
        let (px, py, pz) = (&p[0][lo..hi], &p[1][lo..hi], &p[2][lo..hi]);
        let (qx, qy, qz) = (&q[0][lo..hi], &q[1][lo..hi], &q[2][lo..hi]);
        for (k, g) in gap.iter_mut().enumerate().take(hi - lo) {
            let (dx, dy, dz) = (px[k] - pi[0], py[k] - pi[1], pz[k] - pi[2]);
            let (ex, ey, ez) = (qx[k] - qi[0], qy[k] - qi[1], qz[k] - qi[2]);
            let dp = (dx * dx + dy * dy + dz * dz).sqrt();
            let dq = (ex * ex + ey * ey + ez * ez).sqrt();
            *g = (dp - dq).abs();
        }
        let mut bits = 0u64;
        for (b, &g) in gap.iter().enumerate().take(hi - lo) {
            bits |= u64::from(g < threshold) << b;
        }
        if w == i / 64 {
            // Keep only the columns after i.
            let r = i % 64;
            bits &= if r == 63 { 0 } else { u64::MAX << (r + 1) };
        }
        *word = bits;
    }
}

/// Copies every upper-triangle bit `(i, j), j > i` to `(j, i)`, one 64 × 64 block at a time.
fn mirror_upper(graph: &mut BitGraph) {
    let (n, words) = (graph.len(), graph.words());
    let bits = graph.bits_mut();
    let mut block = [0u64; 64];
    for bi in 0..words {
        let rows = (n - bi * 64).min(64);
        for bj in bi..words {
            // Block (bi, bj): rows bi·64.., word bj; its transpose lands in rows bj·64.., word bi.
            block.fill(0);
            for (r, b) in block.iter_mut().enumerate().take(rows) {
                *b = bits[(bi * 64 + r) * words + bj];
            }
            transpose64(&mut block);
            let cols = (n - bj * 64).min(64);
            for (c, &b) in block.iter().enumerate().take(cols) {
                bits[(bj * 64 + c) * words + bi] |= b;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn graph_matches_brute_force_at_every_size_around_word_edges() {
        for n in [1usize, 2, 63, 64, 65, 127, 128, 130, 200] {
            let point = |i: usize, s: f32| {
                let f = i as f32;
                Point3::new((f * 0.37 * s).sin() * 3.0, (f * 0.91).cos() * 2.0, (f * 0.13).sin())
            };
            let src: Vec<_> = (0..n).map(|i| point(i, 1.0)).collect();
            let reference: Vec<_> = (0..n).map(|i| point(i, 1.1)).collect();
            let graph = compatibility_graph(&src, &reference, 0.3, false);
            assert_eq!(graph, compatibility_graph(&src, &reference, 0.3, true));
            for i in 0..n {
                for j in 0..n {
                    let gap =
                        ((src[i] - src[j]).norm() - (reference[i] - reference[j]).norm()).abs();
                    let expected = i != j && gap < 0.3;
                    assert_eq!(graph.has_edge(i, j), expected, "n {n}, edge ({i}, {j})");
                }
            }
        }
    }
}
