//! Degrees, k-cores and the peeling order: which vertices can still hold a clique larger than
//! the bound, and the densest-first numbering the colouring bounds need.

use super::super::bitgraph::{BitGraph, ones};
use super::super::sliced::{CarrySaveSum, SlicedCounts};
use super::full_set;

/// Membership of the `k`-core (every member keeps ≥ `k` neighbours among members).
///
/// A non-empty `k`-core has more than `k` members, so the peeling stops as soon as at most `k`
/// candidates are left: the core is empty. That is the usual end on dense synthetic sets,
/// where the greedy bound is already the whole inlier set. On the criterion benchmark's N = 2000,
/// 90 % set, peeling it down edge by edge took 65.0 M instructions, against 2.4 M with
/// the stop.
pub(super) fn k_core(graph: &BitGraph, degree: &[usize], k: usize) -> Vec<bool> {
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
pub(super) fn degeneracy(graph: &BitGraph) -> (Vec<usize>, Vec<usize>) {
    degeneracy_from(graph, &graph.degrees())
}

/// [`degeneracy`] given every vertex's degree (`degrees[v]`, as [`BitGraph::degree`]).
pub(super) fn degeneracy_from(graph: &BitGraph, degrees: &[usize]) -> (Vec<usize>, Vec<usize>) {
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

/// `vertices` by descending `key[v]`, ties kept in their order in `vertices`: a stable
/// counting sort, since the keys (degrees, core numbers) are below the vertex count. The two
/// comparison sorts it replaced took 3.1 M of the 3DMatch FPFH set's 125 M instructions.
pub(super) fn by_descending(vertices: &[usize], key: &[usize]) -> Vec<usize> {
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
