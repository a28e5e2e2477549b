//! Pairwise compatibility of correspondences: `(p_i, q_i)` and `(p_j, q_j)` are compatible when
//! a rigid motion could map both, i.e. `| |p_i − p_j| − |q_i − q_j| | < threshold`.

use nalgebra::Point3;
use rayon::prelude::*;

use super::bitgraph::BitGraph;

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
    let words = graph.words();
    // Structure of arrays so the inner loop vectorises.
    let split = |pts: &[Point3<f32>]| -> [Vec<f32>; 3] {
        [
            pts.iter().map(|p| p.x).collect(),
            pts.iter().map(|p| p.y).collect(),
            pts.iter().map(|p| p.z).collect(),
        ]
    };
    let (ps, qs) = (split(&src[..n]), split(&reference[..n]));
    let row_bits = |i: usize, row: &mut [u64]| {
        // Only j > i: the lower triangle is mirrored afterwards. Blocks of 64 candidates fill
        // one word each; the distance loop over a block vectorises.
        let (pi, qi) = ([ps[0][i], ps[1][i], ps[2][i]], [qs[0][i], qs[1][i], qs[2][i]]);
        let mut hit = [false; 64];
        for (w, word) in row.iter_mut().enumerate().skip((i + 1) / 64) {
            let lo = (w * 64).max(i + 1);
            let hi = (w * 64 + 64).min(n);
            for (h, j) in hit.iter_mut().zip(lo..hi) {
                let (dx, dy, dz) = (ps[0][j] - pi[0], ps[1][j] - pi[1], ps[2][j] - pi[2]);
                let (ex, ey, ez) = (qs[0][j] - qi[0], qs[1][j] - qi[1], qs[2][j] - qi[2]);
                let dp = (dx * dx + dy * dy + dz * dz).sqrt();
                let dq = (ex * ex + ey * ey + ez * ez).sqrt();
                *h = (dp - dq).abs() < threshold;
            }
            let mut bits = 0u64;
            for (b, &h) in hit.iter().enumerate().take(hi.saturating_sub(lo)) {
                bits |= u64::from(h) << ((lo + b) % 64);
            }
            *word |= bits;
        }
    };
    if n == 0 {
        return graph;
    }
    if parallel {
        graph.bits_mut().par_chunks_mut(words).enumerate().for_each(|(i, row)| row_bits(i, row));
    } else {
        graph.bits_mut().chunks_mut(words).enumerate().for_each(|(i, row)| row_bits(i, row));
    }
    mirror_upper(&mut graph);
    graph
}

/// Copies every upper-triangle bit `(i, j), j > i` to `(j, i)`.
fn mirror_upper(graph: &mut BitGraph) {
    let n = graph.len();
    for i in 0..n {
        let neighbours: Vec<usize> =
            super::bitgraph::ones(graph.row(i)).filter(|&j| j > i).collect();
        for j in neighbours {
            graph.row_mut(j)[i / 64] |= 1 << (i % 64);
        }
    }
}
