//! Pairwise compatibility of correspondences: `(p_i, q_i)` and `(p_j, q_j)` are compatible when
//! a rigid motion could map both, i.e. `| |p_i − p_j| − |q_i − q_j| | < threshold`.
//!
//! Only the upper triangle is computed (64 candidates per output word, eight per vector step;
//! a pyramid's thresholds share one pass over the pairs); the lower triangle is filled by
//! transposing 64 × 64 bit blocks, which costs a few hundred word operations per block
//! instead of one write per edge.

use nalgebra::Point3;
use rayon::prelude::*;
use wide::f32x8;

use super::bitgraph::BitGraph;
use super::transpose::Transposer;

/// Builds the compatibility graph. Rows are computed independently (in parallel when
/// `parallel`), so the graph is the same bit for bit on any thread count.
pub fn compatibility_graph(
    src: &[Point3<f32>],
    reference: &[Point3<f32>],
    threshold: f32,
    parallel: bool,
) -> BitGraph {
    let mut graphs = compatibility_graphs(src, reference, &[threshold], parallel);
    graphs.pop().unwrap_or_else(|| BitGraph::new(0))
}

/// The compatibility graphs of several thresholds (a pyramid's levels) from one pass over the
/// pairs: each pair's distance gap, the two square roots that are most of the work, is
/// computed once and compared with every threshold. Graph `k` is bit for bit
/// `compatibility_graph(src, reference, thresholds[k], _)`.
pub fn compatibility_graphs(
    src: &[Point3<f32>],
    reference: &[Point3<f32>],
    thresholds: &[f32],
    parallel: bool,
) -> Vec<BitGraph> {
    let n = src.len().min(reference.len());
    let mut graphs: Vec<BitGraph> = thresholds.iter().map(|_| BitGraph::new(n)).collect();
    if n == 0 || graphs.is_empty() {
        return graphs;
    }
    let words = graphs[0].words();
    let points = Soa::new(src, reference);
    // Row i of every graph, side by side.
    let mut rows: Vec<Vec<&mut [u64]>> = (0..n).map(|_| Vec::with_capacity(graphs.len())).collect();
    for graph in &mut graphs {
        for (row, bits) in rows.iter_mut().zip(graph.bits_mut().chunks_mut(words)) {
            row.push(bits);
        }
    }
    let limits: Vec<f32x8> = thresholds.iter().map(|&t| f32x8::splat(t)).collect();
    let fill = |(i, row): (usize, &mut Vec<&mut [u64]>)| upper_rows(&points, i, &limits, row);
    if parallel {
        rows.par_iter_mut().enumerate().for_each(fill);
    } else {
        rows.iter_mut().enumerate().for_each(fill);
    }
    drop(rows);
    graphs.iter_mut().for_each(mirror_upper);
    graphs
}

/// Coordinates as structure of arrays in 8-lane vectors, zero-padded to whole 64-point
/// words, so a word of candidates is eight vector steps.
struct Soa {
    n: usize,
    p: [Vec<f32x8>; 3],
    q: [Vec<f32x8>; 3],
}

impl Soa {
    fn new(src: &[Point3<f32>], reference: &[Point3<f32>]) -> Self {
        let n = src.len().min(reference.len());
        let lanes = n.div_ceil(64) * 8;
        let split = |pts: &[Point3<f32>]| -> [Vec<f32x8>; 3] {
            std::array::from_fn(|axis| {
                (0..lanes)
                    .map(|l| {
                        f32x8::from_array(std::array::from_fn(|k| {
                            pts.get(l * 8 + k).map_or(0.0, |p| p[axis])
                        }))
                    })
                    .collect()
            })
        };
        Self { n, p: split(&src[..n]), q: split(&reference[..n]) }
    }

    /// The coordinates of point `i` of `side`.
    fn at(side: &[Vec<f32x8>; 3], i: usize) -> [f32; 3] {
        std::array::from_fn(|axis| side[axis][i / 8].as_array()[i % 8])
    }
}

/// Writes the bits `j > i` of row `i` of each threshold's graph (`rows[k]` for the threshold
/// `limits[k]`, splat over the lanes); words before `i`'s own stay zero.
///
/// Eight candidates per step in explicit vectors (`wide`), and each comparison with a
/// threshold packed by one movemask: the compiler's vectorisation of the scalar loop packed
/// the bits one shift and or at a time, which cost more than the two square roots.
fn upper_rows(points: &Soa, i: usize, limits: &[f32x8], rows: &mut [&mut [u64]]) {
    let n = points.n;
    let (p, q) = (&points.p, &points.q);
    let (pi, qi) = (Soa::at(p, i), Soa::at(q, i));
    let (pi, qi) = (pi.map(f32x8::splat), qi.map(f32x8::splat));
    let mut packed = vec![0u64; limits.len()];
    for w in i / 64..n.div_ceil(64) {
        packed.fill(0);
        for step in 0..8 {
            let l = w * 8 + step;
            let (dx, dy, dz) = (p[0][l] - pi[0], p[1][l] - pi[1], p[2][l] - pi[2]);
            let (ex, ey, ez) = (q[0][l] - qi[0], q[1][l] - qi[1], q[2][l] - qi[2]);
            let dp = (dx * dx + dy * dy + dz * dz).sqrt();
            let dq = (ex * ex + ey * ey + ez * ez).sqrt();
            let gap = (dp - dq).abs();
            for (bits, &limit) in packed.iter_mut().zip(limits) {
                *bits |= u64::from(gap.simd_lt(limit).to_bitmask()) << (8 * step);
            }
        }
        // Only the columns after i, and none past the last point (the zero padding).
        let mut keep = if w + 1 == n.div_ceil(64) && !n.is_multiple_of(64) {
            u64::MAX >> (64 - n % 64)
        } else {
            u64::MAX
        };
        if w == i / 64 {
            keep &= if i % 64 == 63 { 0 } else { u64::MAX << (i % 64 + 1) };
        }
        for (row, &bits) in rows.iter_mut().zip(&packed) {
            if let Some(word) = row.get_mut(w) {
                *word = bits & keep;
            }
        }
    }
}

/// Copies every upper-triangle bit `(i, j), j > i` to `(j, i)`, one 64 × 64 block at a time.
fn mirror_upper(graph: &mut BitGraph) {
    let (n, words) = (graph.len(), graph.words());
    let bits = graph.bits_mut();
    let mut block = [0u64; 64];
    let transposer = Transposer::new();
    for bi in 0..words {
        let rows = (n - bi * 64).min(64);
        for bj in bi..words {
            // Block (bi, bj): rows bi·64.., word bj; its transpose lands in rows bj·64.., word bi.
            block.fill(0);
            for (r, b) in block.iter_mut().enumerate().take(rows) {
                *b = bits[(bi * 64 + r) * words + bj];
            }
            transposer.apply(&mut block);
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
            // One pass for a pyramid gives every level its own graph.
            let thresholds = [0.1, 0.3, 0.6];
            let levels = compatibility_graphs(&src, &reference, &thresholds, false);
            assert_eq!(levels, compatibility_graphs(&src, &reference, &thresholds, true));
            assert_eq!(levels[1], graph);
            for (level, threshold) in levels.iter().zip(thresholds) {
                for i in 0..n {
                    for j in 0..n {
                        let gap =
                            ((src[i] - src[j]).norm() - (reference[i] - reference[j]).norm()).abs();
                        let expected = i != j && gap < threshold;
                        assert_eq!(
                            level.has_edge(i, j),
                            expected,
                            "n {n}, {threshold}: ({i}, {j})"
                        );
                    }
                }
            }
        }
    }
}
