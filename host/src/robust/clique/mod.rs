//! Exact maximum clique: k-core pruning, a greedy lower bound, and bitset branch-and-bound with
//! greedy-colouring bounds (the BBMC family of San Segundo et al., after Tomita's MCQ/MCS).
//!
//! One addition matters for registration graphs, where the inliers form a near-complete
//! subgraph of hundreds of vertices: at every search node, vertices adjacent to every other
//! candidate are moved into the clique without branching (they belong to some maximum clique
//! extending it), so the search only branches over the few vertices that miss an edge.
//!
//! Written here rather than taken from a crate: the clique crates on crates.io are either
//! heuristic, or exact without colouring bounds or bitsets, and none takes a lower bound.
//!
//! The steps live in submodules, in the order [`max_clique`] runs them: `order` (degrees,
//! k-cores, the peeling order), `greedy` (the lower bound), `colour` (greedy colouring, the
//! upper bound) and `search` (branch and bound).

mod colour;
mod greedy;
mod order;
mod search;

use super::bitgraph::BitGraph;
use greedy::greedy;
use order::{by_descending, degeneracy_from, k_core};
use search::Search;

pub use order::core_numbers;

/// Seeds tried after the last improvement of the greedy lower bound by degree (cheap, usually
/// right on synthetic sets). On the dense synthetic sets each seed costs a whole greedy pass
/// (an N = 2000, 90 % set: 17.4 M instructions with 32 seeds of patience, 10.3 M with 4); over
/// corr-bench's 65 clique calls 4 made none dearer (695.5 M → 620.5 M in all) and every clique
/// the same size.
const DEGREE_PATIENCE: usize = 4;
/// Seeds tried after the last improvement of the greedy lower bound by core number (the
/// fallback for weak bounds). It only seeds the search on dense real graphs, whose colouring
/// root finds the maximum clique in its first subproblem anyway: on the 3DMatch FPFH set 256
/// seeds (bound 283) took 32 % more instructions in all than 8 (bound 73), for the same 128
/// branched vertices.
const CORE_PATIENCE: usize = 8;

/// A maximum clique and how it was found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Clique {
    /// Vertices of the clique, ascending.
    pub vertices: Vec<usize>,
    /// False only when the search hit its node limit (the clique is then the best found).
    pub exact: bool,
    /// Search nodes expanded.
    pub nodes: u64,
    /// Size of the greedy / given lower bound the search started from.
    pub lower_bound: usize,
}

/// The maximum clique of `graph`. `known` is a clique already known (the previous pyramid
/// level's, say); it is used as the lower bound when it is a clique and ignored otherwise.
/// `node_limit` caps the search (use `u64::MAX` for no cap).
///
/// Steps: a greedy lower bound `b` (by degree, and by core number when the degree one is
/// weak); the `b`-core (a larger clique has every member of degree ≥ `b`). When the core is at
/// most twice `b` (synthetic sets), one peeled subproblem per core vertex over its later
/// neighbours. Otherwise (dense real graphs) the core is renumbered densest first and coloured
/// once; only the vertices coloured above the bound are branched on, each over its neighbours
/// coloured before it, bounded by their own colouring, peeled to the `b − 1`-core, and, when
/// neither prunes it, renumbered densest first on its own and searched with colouring bounds
/// (after the first such search, these wait until the root is done: their union is renumbered
/// once, and its colouring of each set prunes most of them before any peeling).
/// The numbering decides everything on dense real graphs: on the 3DMatch FPFH set (5,678
/// vertices, density 0.18) the proof branches on 124 vertices and expands 66 search nodes
/// with it, and does not finish in 10⁵ nodes without it.
pub fn max_clique(graph: &BitGraph, known: &[usize], node_limit: u64) -> Clique {
    let degree = graph.degrees();
    let mut order = by_descending(&(0..graph.len()).collect::<Vec<_>>(), &degree);
    let mut best = greedy(graph, &order, &degree, DEGREE_PATIENCE);
    if is_clique(graph, known) && known.len() > best.len() {
        best = known.to_vec();
    }
    let mut in_core = k_core(graph, &degree, best.len());
    // The peeling order of the whole graph, when core numbers were needed.
    let mut peeling = None;
    if in_core.iter().filter(|&&m| m).count() > 2 * best.len() {
        // The bound is weak next to the core it leaves (dense real FPFH graphs): greedy again
        // by core number, which starts from the densest region.
        let (core, order_by_peeling) = degeneracy_from(graph, &degree);
        // `order` is by degree (ties by index): now by core number, then that.
        order = by_descending(&order, &core);
        let by_core = greedy(graph, &order, &core, CORE_PATIENCE);
        if by_core.len() > best.len() {
            best = by_core;
        }
        in_core = core.iter().map(|&c| c >= best.len()).collect();
        peeling = Some(order_by_peeling);
    }
    let lower_bound = best.len();
    let mut search = Search::new(lower_bound, node_limit);
    // Nothing larger than `best` fits in a core of at most best.len() vertices.
    if in_core.iter().filter(|&&m| m).count() > lower_bound {
        match peeling {
            // A strong bound (the core is at most twice it, as on synthetic sets): search in
            // place, in degree order; universal vertices settle near-cliques at once.
            None => {
                order.retain(|&v| in_core[v]);
                search.solve_per_vertex(graph, &order);
            }
            // A weak bound on a large core: renumber the core densest first (the reverse of
            // its peeling order) so that greedy colouring in index order is tight, and
            // branch on the vertices that colouring leaves above the bound. The whole graph's
            // peeling order restricted to the core is a peeling order of the core.
            Some(peeling) => {
                let original: Vec<usize> =
                    peeling.into_iter().rev().filter(|&v| in_core[v]).collect();
                let ordered = graph.induced(&original);
                search.solve_coloured(&ordered);
                if let Some(found) = &mut search.found {
                    for v in found.iter_mut() {
                        *v = original[*v];
                    }
                }
            }
        }
    }
    let (exact, nodes) = (!search.aborted, search.nodes);
    let mut vertices = search.found.unwrap_or(best);
    vertices.sort_unstable();
    Clique { vertices, exact, nodes, lower_bound }
}

/// True when every pair of `vertices` is adjacent (and all are vertices of the graph).
pub fn is_clique(graph: &BitGraph, vertices: &[usize]) -> bool {
    vertices.iter().all(|&v| v < graph.len())
        && vertices
            .iter()
            .enumerate()
            .all(|(i, &a)| vertices[i + 1..].iter().all(|&b| graph.has_edge(a, b)))
}

/// The set `0..n` as bits.
fn full_set(n: usize) -> Vec<u64> {
    let mut bits = vec![0u64; n.div_ceil(64)];
    for v in 0..n {
        bits[v / 64] |= 1 << (v % 64);
    }
    bits
}

/// Vertices in `bits`.
fn count(bits: &[u64]) -> usize {
    bits.iter().map(|w| w.count_ones() as usize).sum()
}
