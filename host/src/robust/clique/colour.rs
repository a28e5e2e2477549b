//! Greedy sequential colouring: the upper bound on a clique among a set of vertices.

use super::super::bitgraph::BitGraph;
use super::count;

/// Greedy sequential colouring of `candidates`: vertices in colour order with their colour
/// numbers (1-based, non-decreasing) — an upper bound on any clique among them.
pub(super) fn colour(graph: &BitGraph, candidates: &[u64]) -> (Vec<usize>, Vec<usize>) {
    let size = count(candidates);
    let (mut order, mut colours) = (Vec::with_capacity(size), Vec::with_capacity(size));
    colour_classes(
        graph,
        candidates,
        size,
        |v, colour| {
            order.push(v);
            colours.push(colour);
        },
        |_, _| None,
    );
    (order, colours)
}

/// True when `candidates` is not empty and its greedy colouring ([`colour`]) uses at least
/// `target` colours (an empty set is never a subproblem worth searching, even for target 0).
/// It stops as soon as that is settled: after a class `k` with `left` vertices still
/// uncoloured, at least `k` and at most `k + left` colours are used. On the 3DMatch FPFH set's
/// bound checks, the last ~10 % of the vertices (often one per class) need not be coloured.
pub(super) fn colours_reach(graph: &BitGraph, candidates: &[u64], target: usize) -> bool {
    colour_classes(
        graph,
        candidates,
        count(candidates),
        |_, _| {},
        |colours, left| {
            if colours >= target && colours > 0 {
                Some(true)
            } else if colours + left < target {
                Some(false)
            } else {
                None
            }
        },
    )
    .unwrap_or(false)
}

/// The greedy colouring behind [`colour`] of `candidates`, which hold `size` vertices (the
/// caller counted them): `take(v, colour)` for each vertex in colour order;
/// `settled(colours, left)` before each class and at the end (with the classes so far and the
/// vertices still uncoloured) ends it early with its answer. `None` when it ran to the end
/// unsettled.
///
/// Each class takes, in index order, every uncoloured vertex not adjacent to one it already
/// took. Words before the current vertex's are empty in the open set, so the scan and the
/// row subtraction start at that word.
fn colour_classes(
    graph: &BitGraph,
    candidates: &[u64],
    size: usize,
    mut take: impl FnMut(usize, usize),
    mut settled: impl FnMut(usize, usize) -> Option<bool>,
) -> Option<bool> {
    let mut uncoloured = candidates.to_vec();
    debug_assert_eq!(size, count(candidates), "the vertex count of the candidates");
    let mut left = size;
    let mut open = vec![0u64; uncoloured.len()];
    // Uncoloured vertices lie in words first_word..end only: the scans, the open sets and the
    // row subtractions stop at `end`, which falls as the sparse tail (coloured early) empties
    // (43.6 M instructions of colouring against 45.3 M for the 3DMatch set's exact clique).
    let (mut colour, mut first_word, mut end) = (0, 0, uncoloured.len());
    loop {
        if let Some(answer) = settled(colour, left) {
            return Some(answer);
        }
        if left == 0 {
            return None;
        }
        colour += 1;
        while uncoloured[first_word] == 0 {
            first_word += 1;
        }
        while uncoloured[end - 1] == 0 {
            end -= 1;
        }
        let open = &mut open[..end];
        // The class's first vertex is the first uncoloured one: it is taken, and the open
        // set made from the uncoloured vertices without its neighbours, in one pass.
        let w = first_word;
        let bit = uncoloured[w].trailing_zeros() as usize;
        let v = w * 64 + bit;
        take(v, colour);
        uncoloured[w] &= !(1 << bit);
        left -= 1;
        for ((o, &u), &r) in open[w..].iter_mut().zip(&uncoloured[w..end]).zip(&graph.row(v)[w..]) {
            *o = u & !r;
        }
        let mut w = first_word;
        while w < end {
            if open[w] == 0 {
                // On dense candidate sets a class takes a few vertices and empties the rest of
                // `open` early: skip the empty words four at a time.
                w += 1;
                while open.get(w..w + 4).is_some_and(|q| q[0] | q[1] | q[2] | q[3] == 0) {
                    w += 4;
                }
                continue;
            }
            let bit = open[w].trailing_zeros() as usize;
            let v = w * 64 + bit;
            take(v, colour);
            uncoloured[w] &= !(1 << bit);
            open[w] &= !(1 << bit);
            left -= 1;
            for (o, r) in open[w..].iter_mut().zip(&graph.row(v)[w..]) {
                *o &= !r;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::full_set;
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn colours_reach_agrees_with_the_whole_colouring_for_every_target() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(13);
        for (n, density) in [(0, 0.5), (1, 0.5), (40, 0.1), (70, 0.5), (130, 0.9), (200, 0.97)] {
            let graph = BitGraph::random(&mut rng, n, density);
            // Every vertex, and a random half.
            let every = full_set(n);
            let half: Vec<u64> = every.iter().map(|&w| w & rng.random::<u64>()).collect();
            for set in [&every, &half] {
                let used = colour(&graph, set).1.last().copied().unwrap_or(0);
                for target in 0..=n + 1 {
                    assert_eq!(
                        colours_reach(&graph, set, target),
                        count(set) > 0 && used >= target,
                        "n = {n}, density {density}, target {target}, {used} colours"
                    );
                }
            }
        }
    }
}
