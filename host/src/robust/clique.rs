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
use super::sliced::{CarrySaveSum, SlicedCounts};

/// Word operations allowed for the many-seed greedy lower bound.
const GREEDY_BUDGET: usize = 40_000_000;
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
    let mut search =
        Search { best_len: lower_bound, found: None, nodes: 0, node_limit, aborted: false };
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

/// Membership of the `k`-core (every member keeps ≥ `k` neighbours among members).
///
/// A non-empty `k`-core has more than `k` members, so the peeling stops as soon as at most `k`
/// candidates are left: the core is empty. That is the usual end on dense synthetic sets,
/// where the greedy bound is already the whole inlier set. On the criterion benchmark's N = 2000,
/// 90 % set, peeling it down edge by edge took 65.0 M instructions, against 2.4 M with
/// the stop.
fn k_core(graph: &BitGraph, degree: &[usize], k: usize) -> Vec<bool> {
    let mut degree = degree.to_vec();
    let mut member: Vec<bool> = degree.iter().map(|&d| d >= k).collect();
    let mut members = member.iter().filter(|&&m| m).count();
    let mut queue: Vec<usize> = (0..graph.len()).filter(|&v| !member[v]).collect();
    while members > k {
        let Some(v) = queue.pop() else { break };
        for u in ones(graph.row(v)) {
            if member[u] {
                degree[u] -= 1;
                if degree[u] < k {
                    member[u] = false;
                    members -= 1;
                    queue.push(u);
                }
            }
        }
    }
    if members <= k { vec![false; graph.len()] } else { member }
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

/// Core number of every vertex (Batagelj–Zaversnik peeling with degree buckets).
pub fn core_numbers(graph: &BitGraph) -> Vec<usize> {
    degeneracy(graph).0
}

/// Core numbers and a peeling order: each vertex has at most its core number of neighbours
/// after it in the order.
///
/// Peeled in batches, as the k-core decomposition defines the cores: at level `k` every live
/// vertex of live degree ≤ `k` leaves at once (in index order), again until none is left, and
/// then `k` rises to the least live degree. Each batch's vertices have core number `k`, so the
/// core numbers are exact; only the order inside a level differs from the one-at-a-time
/// smallest-last order. On the 3DMatch FPFH set (5,678 vertices) that is 698 batches instead of
/// 5,678 searches for the least degree, and the colouring in the reverse order leaves 124
/// vertices above the maximum clique against 128.
///
/// The live degrees are kept bit-sliced ([`SlicedCounts`]: bit `b` of every vertex's degree in
/// one bitset), so finding a batch is one bit-sliced comparison with `k`, and removing it sums
/// its vertices' live-neighbour rows carry-save and subtracts the sum once. On the dense graphs
/// max clique meets here (thousands of vertices, degree ~1000) that is a few word operations
/// per 64 vertices instead of one scattered decrement per edge, which the bucket queue of
/// Batagelj–Zaversnik also pays.
fn degeneracy(graph: &BitGraph) -> (Vec<usize>, Vec<usize>) {
    degeneracy_from(graph, &graph.degrees())
}

/// [`degeneracy`] given every vertex's degree (`degrees[v]`, as [`BitGraph::degree`]).
fn degeneracy_from(graph: &BitGraph, degrees: &[usize]) -> (Vec<usize>, Vec<usize>) {
    let (n, words) = (graph.len(), graph.words());
    debug_assert_eq!(degrees.len(), n, "a degree per vertex");
    let mut live_degree = SlicedCounts::new(degrees);
    // A batch's live-neighbour rows, summed carry-save before one subtraction.
    let mut batch_neighbours = CarrySaveSum::new(words, n);
    let mut core = vec![0usize; n];
    let mut order = Vec::with_capacity(n);
    let mut alive = full_set(n);
    let mut batch = vec![0u64; words];
    let mut narrower = vec![0u64; words];
    let mut less = vec![0u64; words];
    let mut level = 0usize;
    while order.len() < n {
        // The live vertices of degree ≤ level: bit-sliced `degree < level` or `== level`, top
        // slice down (`batch` holds the `==` so far). A level above every degree's slices
        // takes every live vertex.
        batch.copy_from_slice(&alive);
        less.fill(0);
        if level >> live_degree.slices() == 0 {
            for (b, slice) in live_degree.slice_words().enumerate().rev() {
                if level >> b & 1 == 1 {
                    for ((l, e), &d) in less.iter_mut().zip(&mut batch).zip(slice) {
                        *l |= *e & !d;
                        *e &= d;
                    }
                } else {
                    for (e, &d) in batch.iter_mut().zip(slice) {
                        *e &= !d;
                    }
                }
            }
        }
        let mut any = 0;
        for (e, &l) in batch.iter_mut().zip(&less) {
            *e |= l;
            any |= *e;
        }
        if any == 0 {
            // Nothing left at this level: the next is the least live degree. Keep the live
            // vertices with a 0 in each slice, top down, whenever any live candidate has one;
            // what remains has that least degree, and is the next batch.
            batch.copy_from_slice(&alive);
            for slice in live_degree.slice_words().rev() {
                let mut any = 0;
                for ((z, &c), &d) in narrower.iter_mut().zip(&batch).zip(slice) {
                    *z = c & !d;
                    any |= *z;
                }
                if any != 0 {
                    std::mem::swap(&mut batch, &mut narrower);
                }
            }
            let Some(v) = ones(&batch).next() else { break };
            level = level.max(live_degree.get(v));
        }
        let mut any_alive = 0;
        for (a, &b) in alive.iter_mut().zip(&batch) {
            *a &= !b;
            any_alive |= *a;
        }
        // Each live neighbour's degree drops by its number of neighbours in the batch (a live
        // vertex's count includes every one of them: no underflow). Summed carry-save, about
        // one full adder per row, then subtracted at once: per vertex of the batch that is a
        // few word operations per 64 vertices, where a subtraction of its own row was a borrow
        // chain through most of the slices. The batch that empties the graph has no one to
        // tell.
        for v in ones(&batch) {
            core[v] = level;
            order.push(v);
            if any_alive != 0 {
                batch_neighbours.add_and(graph.row(v), &alive);
            }
        }
        if any_alive != 0 {
            live_degree.subtract(&mut batch_neighbours);
        }
    }
    (core, order)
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

/// `vertices` by descending `key[v]`, ties kept in their order in `vertices`: a stable
/// counting sort, since the keys (degrees, core numbers) are below the vertex count. The two
/// comparison sorts it replaced took 3.1 M of the 3DMatch FPFH set's 125 M instructions.
fn by_descending(vertices: &[usize], key: &[usize]) -> Vec<usize> {
    let largest = vertices.iter().map(|&v| key[v]).max().unwrap_or(0);
    // start[k]: where the vertices of key `largest − k` begin.
    let mut start = vec![0usize; largest + 2];
    for &v in vertices {
        start[largest - key[v] + 1] += 1;
    }
    for k in 1..start.len() {
        start[k] += start[k - 1];
    }
    let mut sorted = vec![0usize; vertices.len()];
    for &v in vertices {
        let slot = &mut start[largest - key[v]];
        sorted[*slot] = v;
        *slot += 1;
    }
    sorted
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

/// The set `0..n` as bits.
fn full_set(n: usize) -> Vec<u64> {
    let mut bits = vec![0u64; n.div_ceil(64)];
    for v in 0..n {
        bits[v / 64] |= 1 << (v % 64);
    }
    bits
}

/// Branch-and-bound state.
struct Search {
    /// Size to beat.
    best_len: usize,
    /// The largest clique found so far that beats the lower bound.
    found: Option<Vec<usize>>,
    nodes: u64,
    node_limit: u64,
    aborted: bool,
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

fn count(bits: &[u64]) -> usize {
    bits.iter().map(|w| w.count_ones() as usize).sum()
}

fn count_and(a: &[u64], b: &[u64]) -> usize {
    a.iter().zip(b).map(|(x, y)| (x & y).count_ones() as usize).sum()
}

impl Search {
    /// Searches, for each vertex of `order` in turn, the cliques it forms with the vertices
    /// after it (so every clique is searched once, from its first member in `order`), each
    /// subproblem first peeled to the vertices that could still beat the bound.
    fn solve_per_vertex(&mut self, graph: &BitGraph, order: &[usize]) {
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
    fn solve_coloured(&mut self, graph: &BitGraph) {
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

/// Greedy sequential colouring of `candidates`: vertices in colour order with their colour
/// numbers (1-based, non-decreasing) — an upper bound on any clique among them.
fn colour(graph: &BitGraph, candidates: &[u64]) -> (Vec<usize>, Vec<usize>) {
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
fn colours_reach(graph: &BitGraph, candidates: &[u64], target: usize) -> bool {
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
    use super::*;
    use rand::{Rng, SeedableRng};

    /// Core numbers by definition: repeatedly remove a live vertex of least live degree; a
    /// vertex's core number is the largest such degree so far.
    fn core_by_definition(graph: &BitGraph) -> Vec<usize> {
        let n = graph.len();
        let mut alive = vec![true; n];
        let (mut core, mut level) = (vec![0; n], 0);
        for _ in 0..n {
            let live_degree =
                |v: usize| (0..n).filter(|&u| alive[u] && graph.has_edge(u, v)).count();
            let v = (0..n).filter(|&v| alive[v]).min_by_key(|&v| (live_degree(v), v)).unwrap();
            level = level.max(live_degree(v));
            core[v] = level;
            alive[v] = false;
        }
        core
    }

    #[test]
    fn degeneracy_gives_exact_cores_and_a_peeling_order_across_word_edges_and_densities() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut graphs: Vec<(String, BitGraph)> =
            [(0, 0.5), (1, 0.5), (63, 0.1), (64, 0.9), (65, 0.5), (130, 0.3)]
                .into_iter()
                .map(|(n, density)| {
                    (format!("n = {n}, density {density}"), BitGraph::random(&mut rng, n, density))
                })
                .collect();
        // Degrees that need every slice and fall to 0 at once: stars with 2^j leaves (one
        // batch of leaves takes the centre's degree from 2^j to 0), a star whose leaves but one
        // also form a clique (removing the last leaf borrows through every slice of the
        // centre), and graphs without edges or with all of them.
        for leaves in [63usize, 64, 128] {
            let mut star = BitGraph::new(leaves + 1);
            for leaf in 1..=leaves {
                star.add_edge(0, leaf);
            }
            graphs.push((format!("star of {leaves}"), star.clone()));
            for a in 2..=leaves {
                for b in a + 1..=leaves {
                    star.add_edge(a, b);
                }
            }
            graphs.push((format!("star of {leaves} around a clique"), star));
        }
        graphs.push(("no edges, n = 128".into(), BitGraph::new(128)));
        graphs.push(("complete, n = 65".into(), BitGraph::random(&mut rng, 65, 1.0)));
        for (name, graph) in &graphs {
            let n = graph.len();
            let (core, order) = degeneracy(graph);
            assert_eq!(core, core_by_definition(graph), "{name}");
            let mut sorted = order.clone();
            sorted.sort_unstable();
            assert_eq!(sorted, (0..n).collect::<Vec<_>>(), "a permutation");
            // Each vertex has at most its core number of neighbours later in the order, and
            // the core numbers never fall along it.
            for (k, &v) in order.iter().enumerate() {
                let later = order[k + 1..].iter().filter(|&&u| graph.has_edge(u, v)).count();
                assert!(later <= core[v], "{name}, vertex {v}");
                if k > 0 {
                    assert!(core[order[k - 1]] <= core[v]);
                }
            }
        }
    }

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

    #[test]
    fn by_descending_is_the_stable_sort_by_descending_key() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        for (n, keys) in [(0, 1), (1, 1), (50, 3), (300, 40), (300, 300)] {
            let key: Vec<usize> = (0..n).map(|_| rng.random_range(0..keys)).collect();
            // Any input order: the ties must keep it.
            let mut vertices: Vec<usize> = (0..n).collect();
            vertices.sort_by_key(|&v| (v * 37) % n.max(1));
            let mut expected = vertices.clone();
            expected.sort_by_key(|&v| std::cmp::Reverse(key[v]));
            assert_eq!(by_descending(&vertices, &key), expected, "n = {n}, keys < {keys}");
        }
    }

    #[test]
    fn k_core_is_the_vertices_of_core_number_at_least_k_for_every_k() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        for (n, density) in [(0, 0.5), (1, 0.5), (40, 0.2), (70, 0.6), (70, 0.97)] {
            let graph = BitGraph::random(&mut rng, n, density);
            let core = core_by_definition(&graph);
            let degree = graph.degrees();
            // Up to past the largest core, where the core is empty (and the peeling stops early).
            for k in 0..=n + 1 {
                let expected: Vec<bool> = core.iter().map(|&c| c >= k).collect();
                assert_eq!(
                    k_core(&graph, &degree, k),
                    expected,
                    "n = {n}, density {density}, k = {k}"
                );
            }
        }
        // A complete graph of 5 vertices is its own 4-core, and its 5-core is empty.
        let mut complete = BitGraph::new(5);
        for a in 0..5 {
            for b in a + 1..5 {
                complete.add_edge(a, b);
            }
        }
        assert_eq!(k_core(&complete, &[4; 5], 4), vec![true; 5]);
        assert_eq!(k_core(&complete, &[4; 5], 5), vec![false; 5]);
    }
}
