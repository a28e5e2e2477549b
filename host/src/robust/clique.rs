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

use super::bitgraph::{BitGraph, ones};

/// Word operations allowed for the many-seed greedy lower bound.
const GREEDY_BUDGET: usize = 40_000_000;
/// Seeds tried after the last improvement of the greedy lower bound.
const GREEDY_PATIENCE: usize = 256;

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
pub fn max_clique(graph: &BitGraph, known: &[usize], node_limit: u64) -> Clique {
    let n = graph.len();
    if n == 0 {
        return Clique { vertices: Vec::new(), exact: true, nodes: 0, lower_bound: 0 };
    }
    let core = core_numbers(graph);
    let mut best = greedy(graph, &core);
    if is_clique(graph, known) && known.len() > best.len() {
        best = known.to_vec();
    }
    let lower_bound = best.len();
    // A clique larger than `best` needs every member's core number ≥ best.len().
    let mut candidates = vec![0u64; graph.words()];
    for v in (0..n).filter(|&v| core[v] >= best.len()) {
        candidates[v / 64] |= 1 << (v % 64);
    }
    let mut search = Search { graph, best, nodes: 0, node_limit, aborted: false };
    search.expand(&mut Vec::new(), candidates);
    let mut vertices = search.best;
    vertices.sort_unstable();
    Clique { vertices, exact: !search.aborted, nodes: search.nodes, lower_bound }
}

/// True when every pair of `vertices` is adjacent (and all are vertices of the graph).
pub fn is_clique(graph: &BitGraph, vertices: &[usize]) -> bool {
    vertices.iter().all(|&v| v < graph.len())
        && vertices
            .iter()
            .enumerate()
            .all(|(i, &a)| vertices[i + 1..].iter().all(|&b| graph.has_edge(a, b)))
}

/// Core number of every vertex (Batagelj–Zaversnik peeling with degree buckets).
pub fn core_numbers(graph: &BitGraph) -> Vec<usize> {
    let n = graph.len();
    let mut degree: Vec<usize> = (0..n).map(|v| graph.degree(v)).collect();
    let max_degree = degree.iter().copied().max().unwrap_or(0);
    // Vertices sorted by degree, with the start of each degree's bucket.
    let mut start = vec![0usize; max_degree + 2];
    for &d in &degree {
        start[d + 1] += 1;
    }
    for d in 1..start.len() {
        start[d] += start[d - 1];
    }
    let mut sorted = vec![0usize; n];
    let mut position = vec![0usize; n];
    let mut fill = start.clone();
    for v in 0..n {
        position[v] = fill[degree[v]];
        sorted[position[v]] = v;
        fill[degree[v]] += 1;
    }
    for i in 0..n {
        let v = sorted[i];
        for u in ones(graph.row(v)) {
            if degree[u] > degree[v] {
                // Move u to the front of its bucket, then shrink the bucket by one.
                let du = degree[u];
                let (pu, pw) = (position[u], start[du]);
                let w = sorted[pw];
                if u != w {
                    sorted.swap(pu, pw);
                    position[u] = pw;
                    position[w] = pu;
                }
                start[du] += 1;
                degree[u] -= 1;
            }
        }
    }
    degree
}

/// Greedy cliques from many seeds, highest core first: each takes, in (core, degree) order,
/// every vertex adjacent to all it has taken. Stops when no remaining seed's core can beat the
/// best, after [`GREEDY_PATIENCE`] seeds without improvement, or after a fixed budget of word
/// operations (all deterministic, unlike a time limit).
fn greedy(graph: &BitGraph, core: &[usize]) -> Vec<usize> {
    let n = graph.len();
    let degree: Vec<usize> = (0..n).map(|v| graph.degree(v)).collect();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by_key(|&v| (std::cmp::Reverse(core[v]), std::cmp::Reverse(degree[v]), v));
    let mut best: Vec<usize> = Vec::new();
    let (mut work, mut since_improvement) = (0usize, 0usize);
    for &seed in &order {
        if core[seed] < best.len() || work > GREEDY_BUDGET || since_improvement > GREEDY_PATIENCE {
            break;
        }
        since_improvement += 1;
        let mut common = graph.row(seed).to_vec();
        let mut clique = vec![seed];
        for &v in &order {
            if common[v / 64] & (1 << (v % 64)) != 0 {
                clique.push(v);
                for (c, r) in common.iter_mut().zip(graph.row(v)) {
                    *c &= r;
                }
            }
        }
        work += n + clique.len() * graph.words();
        if clique.len() > best.len() {
            best = clique;
            since_improvement = 0;
        }
    }
    best
}

struct Search<'a> {
    graph: &'a BitGraph,
    best: Vec<usize>,
    nodes: u64,
    node_limit: u64,
    aborted: bool,
}

fn first_one(bits: &[u64]) -> Option<usize> {
    bits.iter().position(|&w| w != 0).map(|w| w * 64 + bits[w].trailing_zeros() as usize)
}

fn count(bits: &[u64]) -> usize {
    bits.iter().map(|w| w.count_ones() as usize).sum()
}

fn count_and(a: &[u64], b: &[u64]) -> usize {
    a.iter().zip(b).map(|(x, y)| (x & y).count_ones() as usize).sum()
}

impl Search<'_> {
    /// Extends `clique` with vertices of `candidates` (all adjacent to every clique member).
    fn expand(&mut self, clique: &mut Vec<usize>, mut candidates: Vec<u64>) {
        self.nodes += 1;
        if self.nodes > self.node_limit {
            self.aborted = true;
            return;
        }
        let depth = clique.len();
        // Absorb candidates adjacent to all other candidates: no branching needed for them.
        let size = count(&candidates);
        let universal: Vec<usize> = ones(&candidates)
            .filter(|&v| count_and(self.graph.row(v), &candidates) + 1 == size)
            .collect();
        for &v in &universal {
            clique.push(v);
            candidates[v / 64] &= !(1 << (v % 64));
        }
        if count(&candidates) == 0 {
            if clique.len() > self.best.len() {
                self.best = clique.clone();
            }
            clique.truncate(depth);
            return;
        }
        let (order, colours) = self.colour(&candidates);
        for idx in (0..order.len()).rev() {
            if clique.len() + colours[idx] <= self.best.len() {
                break;
            }
            let v = order[idx];
            clique.push(v);
            let next: Vec<u64> =
                candidates.iter().zip(self.graph.row(v)).map(|(c, r)| c & r).collect();
            if count(&next) == 0 {
                if clique.len() > self.best.len() {
                    self.best = clique.clone();
                }
            } else {
                self.expand(clique, next);
            }
            clique.pop();
            candidates[v / 64] &= !(1 << (v % 64));
            if self.aborted {
                break;
            }
        }
        clique.truncate(depth);
    }

    /// Greedy sequential colouring of `candidates`: vertices in colour order with their colour
    /// numbers (1-based, non-decreasing) — an upper bound on any clique among them.
    fn colour(&self, candidates: &[u64]) -> (Vec<usize>, Vec<usize>) {
        let mut uncoloured = candidates.to_vec();
        let (mut order, mut colours) = (Vec::new(), Vec::new());
        let mut colour = 0;
        while count(&uncoloured) > 0 {
            colour += 1;
            let mut open = uncoloured.clone();
            while let Some(v) = first_one(&open) {
                order.push(v);
                colours.push(colour);
                uncoloured[v / 64] &= !(1 << (v % 64));
                open[v / 64] &= !(1 << (v % 64));
                for (o, r) in open.iter_mut().zip(self.graph.row(v)) {
                    *o &= !r;
                }
            }
        }
        (order, colours)
    }
}
