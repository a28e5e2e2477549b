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
/// Seeds tried after the last improvement of the greedy lower bound by degree (cheap, usually
/// right on synthetic sets) and by core number (the fallback for weak bounds).
const DEGREE_PATIENCE: usize = 32;
const CORE_PATIENCE: usize = 256;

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
/// weak); the `b`-core (a larger clique has every member of degree ≥ `b`); then, as in PMC,
/// one subproblem per core vertex in greedy order over its neighbours later in that order,
/// each peeled to its own `b − 1`-core and searched with colouring bounds.
pub fn max_clique(graph: &BitGraph, known: &[usize], node_limit: u64) -> Clique {
    let degree: Vec<usize> = (0..graph.len()).map(|v| graph.degree(v)).collect();
    let mut order: Vec<usize> = (0..graph.len()).collect();
    order.sort_by_key(|&v| (std::cmp::Reverse(degree[v]), v));
    let mut best = greedy(graph, &order, &degree, DEGREE_PATIENCE);
    if is_clique(graph, known) && known.len() > best.len() {
        best = known.to_vec();
    }
    let mut in_core = k_core(graph, &degree, best.len());
    if in_core.iter().filter(|&&m| m).count() > 2 * best.len() {
        // The bound is weak next to the core it leaves (dense real FPFH graphs): greedy again
        // by core number, which starts from the densest region.
        let core = core_numbers(graph);
        order.sort_by_key(|&v| (std::cmp::Reverse(core[v]), std::cmp::Reverse(degree[v]), v));
        let by_core = greedy(graph, &order, &core, CORE_PATIENCE);
        if by_core.len() > best.len() {
            best = by_core;
        }
        in_core = core.iter().map(|&c| c >= best.len()).collect();
    }
    let lower_bound = best.len();
    order.retain(|&v| in_core[v]);
    let mut search =
        Search { graph, best_len: lower_bound, found: None, nodes: 0, node_limit, aborted: false };
    // Nothing larger than `best` fits in a core of at most best.len() vertices.
    if order.len() > lower_bound {
        search.solve_per_vertex(&order);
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

/// Membership of the `k`-core (every member keeps ≥ `k` neighbours among members).
fn k_core(graph: &BitGraph, degree: &[usize], k: usize) -> Vec<bool> {
    let mut degree = degree.to_vec();
    let mut member: Vec<bool> = degree.iter().map(|&d| d >= k).collect();
    let mut queue: Vec<usize> = (0..graph.len()).filter(|&v| !member[v]).collect();
    while let Some(v) = queue.pop() {
        for u in ones(graph.row(v)) {
            if member[u] {
                degree[u] -= 1;
                if degree[u] < k {
                    member[u] = false;
                    queue.push(u);
                }
            }
        }
    }
    member
}

/// Peels `candidates` (the later neighbours of a vertex that joins any clique found) to the
/// vertices with ≥ `best − 1` neighbours among them; true when ≥ `best` remain, i.e. when a
/// clique larger than `best` is still possible.
fn peel(graph: &BitGraph, candidates: &mut [u64], best: usize) -> bool {
    loop {
        let size = count(candidates);
        if size < best {
            return false;
        }
        let snapshot = candidates.to_vec();
        for u in ones(&snapshot) {
            if count_and(graph.row(u), candidates) + 1 < best {
                candidates[u / 64] &= !(1 << (u % 64));
            }
        }
        if count(candidates) == size {
            return true;
        }
    }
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
    for k in 0..n {
        let v = sorted[k];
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

/// Greedy cliques from many seeds taken in `order`: each takes, in that order, every vertex
/// adjacent to all it has taken. Stops when no remaining seed's `bound` (degree or core number)
/// can beat the best, after `patience` seeds without improvement, or after a fixed budget of
/// word operations (all deterministic, unlike a time limit).
fn greedy(graph: &BitGraph, order: &[usize], bound: &[usize], patience: usize) -> Vec<usize> {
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

/// Branch-and-bound state.
struct Search<'a> {
    graph: &'a BitGraph,
    /// Size to beat.
    best_len: usize,
    /// The largest clique found so far that beats the lower bound.
    found: Option<Vec<usize>>,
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
    /// Searches, for each vertex of `order` in turn, the cliques it forms with the vertices
    /// after it (so every clique is searched once, from its first member in `order`).
    fn solve_per_vertex(&mut self, order: &[usize]) {
        let mut later = vec![0u64; self.graph.words()];
        for &v in order {
            later[v / 64] |= 1 << (v % 64);
        }
        for (k, &v) in order.iter().enumerate() {
            if self.aborted || order.len() - k <= self.best_len {
                break;
            }
            later[v / 64] &= !(1 << (v % 64));
            let mut candidates: Vec<u64> =
                later.iter().zip(self.graph.row(v)).map(|(l, r)| l & r).collect();
            if peel(self.graph, &mut candidates, self.best_len) {
                self.expand(&mut vec![v], candidates);
            }
        }
    }

    fn record(&mut self, clique: &[usize]) {
        if clique.len() > self.best_len {
            self.best_len = clique.len();
            self.found = Some(clique.to_vec());
        }
    }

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
            self.record(clique);
            clique.truncate(depth);
            return;
        }
        let (order, colours) = self.colour(&candidates);
        for idx in (0..order.len()).rev() {
            if clique.len() + colours[idx] <= self.best_len {
                break;
            }
            let v = order[idx];
            clique.push(v);
            let next: Vec<u64> =
                candidates.iter().zip(self.graph.row(v)).map(|(c, r)| c & r).collect();
            if count(&next) == 0 {
                self.record(clique);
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
