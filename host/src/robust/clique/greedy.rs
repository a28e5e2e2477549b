//! The greedy lower bound: cliques grown from many seeds.

use super::super::bitgraph::BitGraph;

/// Word operations allowed for the many-seed greedy lower bound.
const GREEDY_BUDGET: usize = 40_000_000;
/// Greedy cliques from many seeds taken in `order`: each takes, in that order, every vertex
/// adjacent to all it has taken. Stops when no remaining seed's `bound` (degree or core number)
/// can beat the best, after `patience` seeds without improvement, or after a fixed budget of
/// word operations (all deterministic, unlike a time limit).
pub(super) fn greedy(
    graph: &BitGraph,
    order: &[usize],
    bound: &[usize],
    patience: usize,
) -> Vec<usize> {
    let mut best: Vec<usize> = Vec::new();
    let (mut work, mut since_improvement) = (0usize, 0usize);
    for &seed in order {
        if bound[seed] < best.len() || work > GREEDY_BUDGET || since_improvement > patience {
            break;
        }
        since_improvement += 1;
        let mut common = graph.row(seed).to_vec();
        let mut clique = vec![seed];
        for &v in order {
            if common[v / 64] & (1 << (v % 64)) != 0 {
                clique.push(v);
                for (c, r) in common.iter_mut().zip(graph.row(v)) {
                    *c &= r;
                }
            }
        }
        work += order.len() + clique.len() * graph.words();
        if clique.len() > best.len() {
            best = clique;
            since_improvement = 0;
        }
    }
    best
}
