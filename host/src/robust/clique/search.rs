//! Branch and bound: per-vertex subproblems on synthetic sets, a colouring root on dense real
//! graphs, and the recursive search with colouring bounds.

use super::super::bitgraph::{BitGraph, ones};
use super::colour::{colour, colours_reach};
use super::order::degeneracy;
use super::{count, full_set};

/// Branch-and-bound state.
pub(super) struct Search {
    /// Size to beat.
    best_len: usize,
    /// The largest clique found so far that beats the lower bound.
    pub(super) found: Option<Vec<usize>>,
    /// Search nodes expanded.
    pub(super) nodes: u64,
    node_limit: u64,
    /// True when the search stopped at `node_limit`.
    pub(super) aborted: bool,
}

/// The neighbours of `v` within `set`, without trailing empty words (shorter bitsets when
/// they have low indices, as in a densest-first numbering).
fn neighbours_in(graph: &BitGraph, v: usize, set: &[u64]) -> Vec<u64> {
    let mut bits: Vec<u64> = set.iter().zip(graph.row(v)).map(|(s, r)| s & r).collect();
    while bits.last() == Some(&0) {
        bits.pop();
    }
    bits
}

/// Peels `candidates` (the later neighbours of a vertex that joins any clique found) to the
/// vertices with ≥ `best − 1` neighbours among them; true when ≥ `best` remain, i.e. when a
/// clique larger than `best` is still possible.
fn peel(graph: &BitGraph, candidates: &mut [u64], best: usize) -> bool {
    let mut members: Vec<usize> = ones(candidates).collect();
    loop {
        let size = members.len();
        if size < best {
            return false;
        }
        // Highest indices (the sparsest, in a densest-first numbering) first: their removal
        // lowers the counts of the rest within the same pass. Give up as soon as too few remain.
        let mut removed = 0;
        for k in (0..members.len()).rev() {
            let u = members[k];
            if count_and(graph.row(u), candidates) + 1 < best {
                candidates[u / 64] &= !(1 << (u % 64));
                members.swap_remove(k);
                removed += 1;
                if size - removed < best {
                    return false;
                }
            }
        }
        if removed == 0 {
            return true;
        }
    }
}

/// The subgraph induced by `members`, renumbered densest first (the reverse of its own
/// peeling order), with the vertex of `graph` behind each new index.
fn ordered_subgraph(graph: &BitGraph, members: &[usize]) -> (BitGraph, Vec<usize>) {
    let plain = graph.induced(members);
    let densest_first: Vec<usize> = degeneracy(&plain).1.into_iter().rev().collect();
    let order = densest_first.iter().map(|&i| members[i]).collect();
    // Reordered from the small subgraph, not again from the whole graph's long rows.
    (plain.induced(&densest_first), order)
}

impl Search {
    /// A search that must beat `lower_bound` and stops after `node_limit` nodes.
    pub(super) fn new(lower_bound: usize, node_limit: u64) -> Self {
        Self { best_len: lower_bound, found: None, nodes: 0, node_limit, aborted: false }
    }

    /// Searches, for each vertex of `order` in turn, the cliques it forms with the vertices
    /// after it (so every clique is searched once, from its first member in `order`), each
    /// subproblem first peeled to the vertices that could still beat the bound.
    pub(super) fn solve_per_vertex(&mut self, graph: &BitGraph, order: &[usize]) {
        let mut later = vec![0u64; graph.words()];
        for &v in order {
            later[v / 64] |= 1 << (v % 64);
        }
        for (k, &v) in order.iter().enumerate() {
            if self.aborted || order.len() - k <= self.best_len {
                break;
            }
            later[v / 64] &= !(1 << (v % 64));
            let mut candidates = neighbours_in(graph, v, &later);
            if peel(graph, &mut candidates, self.best_len) {
                self.expand(graph, &mut vec![v], candidates);
            }
        }
    }

    /// The root of branch and bound on a graph numbered densest first: one greedy colouring of
    /// all vertices, then, from the last colour class down while the colour still exceeds the
    /// best size, each vertex with the vertices coloured before it that it is adjacent to
    /// (the vertices it leaves out are removed for the rest). On the 3DMatch FPFH set this
    /// branches on 124 of its 5,678 vertices instead of peeling a subproblem for each.
    ///
    /// A subproblem its colouring does not prune is peeled and searched at once while only the
    /// greedy lower bound is known (the first finds the large clique), and deferred to
    /// [`Self::solve_deferred`] afterwards.
    pub(super) fn solve_coloured(&mut self, graph: &BitGraph) {
        let mut remaining = full_set(graph.len());
        let (order, colours) = colour(graph, &remaining);
        let mut deferred: Vec<(usize, Vec<u64>)> = Vec::new();
        for (&v, &c) in order.iter().zip(&colours).rev() {
            if self.aborted || c <= self.best_len {
                break;
            }
            remaining[v / 64] &= !(1 << (v % 64));
            let candidates = neighbours_in(graph, v, &remaining);
            if self.colouring_may_beat(graph, &candidates) {
                if self.found.is_some() {
                    deferred.push((v, candidates));
                } else {
                    self.solve_renumbered(graph, v, candidates);
                }
            }
        }
        self.solve_deferred(graph, deferred);
    }

    /// The subproblems [`Self::solve_coloured`] deferred, each a vertex and its candidates.
    /// Their candidate sets overlap, so their union is renumbered densest first once and each
    /// set is coloured in that numbering; only the sets it cannot prune are peeled, renumbered
    /// on their own and searched. On the 3DMatch FPFH set the 11 deferred sets (800–900
    /// vertices each) have a union of 1,366, whose numbering bounds every one of them below the
    /// maximum clique (292–306 against 307): 11 peelings and renumberings are saved, and the
    /// whole clique took 148.9 M → 125.5 M instructions.
    fn solve_deferred(&mut self, graph: &BitGraph, deferred: Vec<(usize, Vec<u64>)>) {
        if deferred.is_empty() {
            return;
        }
        let mut union = vec![0u64; graph.words()];
        for (_, set) in &deferred {
            for (u, &x) in union.iter_mut().zip(set) {
                *u |= x;
            }
        }
        let members: Vec<usize> = ones(&union).collect();
        let (local, local_order) = ordered_subgraph(graph, &members);
        let mut position = vec![usize::MAX; graph.len()];
        for (i, &g) in local_order.iter().enumerate() {
            position[g] = i;
        }
        for (v, set) in deferred {
            if self.aborted {
                break;
            }
            let mut local_set = vec![0u64; local.words()];
            for l in ones(&set).map(|g| position[g]) {
                local_set[l / 64] |= 1 << (l % 64);
            }
            if self.colouring_may_beat(&local, &local_set) {
                self.solve_renumbered(graph, v, set);
            }
        }
    }

    /// True when a greedy colouring of `set` leaves room for a clique of the best size in it
    /// (with the vertex branched on, one larger than the best).
    fn colouring_may_beat(&self, graph: &BitGraph, set: &[u64]) -> bool {
        colours_reach(graph, set, self.best_len)
    }

    /// Searches the cliques `v` forms with `candidates` (all adjacent to `v`): peeled to the
    /// vertices that could still beat the best, then on their own subgraph, renumbered densest
    /// first, whose colouring bounds are far tighter than in the whole graph's numbering.
    fn solve_renumbered(&mut self, graph: &BitGraph, v: usize, mut candidates: Vec<u64>) {
        if !peel(graph, &mut candidates, self.best_len) {
            return;
        }
        let members: Vec<usize> = ones(&candidates).collect();
        let (local, local_order) = ordered_subgraph(graph, &members);
        // v joins every clique of the subproblem: beat best_len − 1 there.
        let (best_len, found) = (self.best_len, self.found.take());
        self.best_len = best_len.saturating_sub(1);
        self.expand(&local, &mut Vec::new(), full_set(local.len()));
        match self.found.take() {
            Some(sub) => {
                let mut clique = vec![v];
                clique.extend(sub.iter().map(|&i| local_order[i]));
                self.best_len = clique.len();
                self.found = Some(clique);
            }
            None => (self.best_len, self.found) = (best_len, found),
        }
    }

    fn record(&mut self, clique: &[usize]) {
        if clique.len() > self.best_len {
            self.best_len = clique.len();
            self.found = Some(clique.to_vec());
        }
    }

    /// Extends `clique` with vertices of `candidates` (all adjacent to every clique member).
    fn expand(&mut self, graph: &BitGraph, clique: &mut Vec<usize>, mut candidates: Vec<u64>) {
        self.nodes += 1;
        if self.nodes > self.node_limit {
            self.aborted = true;
            return;
        }
        let depth = clique.len();
        // Absorb candidates adjacent to all other candidates: no branching needed for them.
        let size = count(&candidates);
        let universal: Vec<usize> = ones(&candidates)
            .filter(|&v| count_and(graph.row(v), &candidates) + 1 == size)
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
        let (order, colours) = colour(graph, &candidates);
        for idx in (0..order.len()).rev() {
            if clique.len() + colours[idx] <= self.best_len {
                break;
            }
            let v = order[idx];
            clique.push(v);
            let next: Vec<u64> = candidates.iter().zip(graph.row(v)).map(|(c, r)| c & r).collect();
            if count(&next) == 0 {
                self.record(clique);
            } else {
                self.expand(graph, clique, next);
            }
            clique.pop();
            candidates[v / 64] &= !(1 << (v % 64));
            if self.aborted {
                break;
            }
        }
        clique.truncate(depth);
    }
}

/// Vertices in both `a` and `b`.
fn count_and(a: &[u64], b: &[u64]) -> usize {
    a.iter().zip(b).map(|(x, y)| (x & y).count_ones() as usize).sum()
}
