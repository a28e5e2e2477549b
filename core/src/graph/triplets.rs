//! Triplets (DESIGN §3): for each anchor node `i`, pairs `{j, k}` of its neighbours.
//!
//! Of all unordered neighbour pairs, the `K` pairs with the smallest `|e_ij| + |e_ik|` are kept
//! (ties broken by the two node ids), so firmware and host produce identical triplets; the
//! published code samples them at random. Each pair is ordered anti-clockwise about z: with
//! `e_ij = o_j − o_i`, `j` and `k` are swapped when `(e_ij × e_ik)_z < 0`.
//!
//! The geometry a triplet exposes — the two 3-D edge lengths and the cosine of the angle between
//! the xy projections of the edges — is unchanged by any yaw rotation and translation.

use super::{Edges, SceneGraph};

/// Default number of triplets kept per anchor (the published K).
pub const DEFAULT_TRIPLETS_PER_NODE: usize = 20;

/// The yaw- and translation-invariant geometry of one triplet.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct TripletGeometry {
    /// `|o_j − o_i|`, metres.
    pub d_ij: f32,
    /// `|o_k − o_i|`, metres.
    pub d_ik: f32,
    /// Cosine of the angle between the xy projections of `e_ij` and `e_ik`, in [−1, 1];
    /// 1 when either projection is shorter than 1 µm (an edge along z).
    pub cos_xy: f32,
}

/// One triplet of an anchor: an anti-clockwise ordered pair of its neighbours (node indices).
/// Only the pair is stored (4 B; a 64-node set is 5 KB instead of 26 KB): its geometry comes
/// from the graph's centers with [`Triplet::geometry`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Triplet {
    /// First neighbour `j` (the pair turns anti-clockwise from `j` to `k`).
    pub j: u16,
    /// Second neighbour `k`.
    pub k: u16,
}

impl Triplet {
    /// The geometry the encoder embeds, from the centers of `graph` (the graph the triplets
    /// were built for) with `anchor` the triplet's node index; `None` when an index is not a
    /// node of `graph`.
    pub fn geometry<const N: usize>(
        &self,
        graph: &SceneGraph<N>,
        anchor: usize,
    ) -> Option<TripletGeometry> {
        let nodes = graph.nodes();
        let center = |i: usize| nodes.get(i).map(|n| n.center);
        let o_i = center(anchor)?;
        let (e_ij, e_ik) = (center(usize::from(self.j))? - o_i, center(usize::from(self.k))? - o_i);
        let norm_xy = |v: &nalgebra::Vector3<f32>| libm::sqrtf(v.x * v.x + v.y * v.y);
        let denominator = norm_xy(&e_ij) * norm_xy(&e_ik);
        let cos_xy = if denominator < 1e-12 {
            1.0
        } else {
            ((e_ij.x * e_ik.x + e_ij.y * e_ik.y) / denominator).clamp(-1.0, 1.0)
        };
        Some(TripletGeometry { d_ij: e_ij.norm(), d_ik: e_ik.norm(), cos_xy })
    }
}

/// The triplets of every node of a graph: at most `K` per node, for at most `N` nodes.
#[derive(Debug, Clone, PartialEq)]
pub struct Triplets<const N: usize, const K: usize = DEFAULT_TRIPLETS_PER_NODE> {
    per_node: [heapless::Vec<Triplet, K>; N],
    nodes: usize,
}

impl<const N: usize, const K: usize> Default for Triplets<N, K> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize, const K: usize> Triplets<N, K> {
    /// No triplets.
    pub const fn new() -> Self {
        Self { per_node: [const { heapless::Vec::new() }; N], nodes: 0 }
    }

    /// Builds the triplets of `graph` over `edges`.
    pub fn build<const E: usize>(graph: &SceneGraph<N>, edges: &Edges<E>) -> Self {
        let mut triplets = Self::new();
        triplets.fill(graph, edges);
        triplets
    }

    /// Rebuilds in place.
    pub fn fill<const E: usize>(&mut self, graph: &SceneGraph<N>, edges: &Edges<E>) {
        let nodes = graph.nodes();
        self.nodes = nodes.len();
        for (anchor, kept) in self.per_node.iter_mut().enumerate() {
            kept.clear();
            if anchor >= nodes.len() {
                continue;
            }
            // (cost, smaller id, larger id, j, k) of the best pairs so far, sorted ascending.
            let mut best: heapless::Vec<(f32, u16, u16, usize, usize), K> = heapless::Vec::new();
            // Edges built for another graph may name missing nodes: skip them, never index out.
            // Gathered once (one pass over the edges) rather than rescanned per neighbour.
            let mut neighbours: heapless::Vec<(usize, f32), N> = heapless::Vec::new();
            for (n, d) in edges.neighbours(anchor).filter(|&(n, _)| n < nodes.len()) {
                // A node has at most N − 1 distinct neighbours; duplicates past N are dropped.
                let _ = neighbours.push((n, d));
            }
            for &(j, d_ij) in &neighbours {
                for &(k, d_ik) in neighbours.iter().filter(|&&(k, _)| k > j) {
                    let (id_j, id_k) = (nodes[j].id, nodes[k].id);
                    let key = (d_ij + d_ik, id_j.min(id_k), id_j.max(id_k), j, k);
                    // `(a.0, a.1, a.2) > (key.0, key.1, key.2)` as `partial_cmp` orders
                    // tuples (false when a cost is NaN), written out: the generic tuple
                    // comparison was a third of this loop.
                    let worse = |a: &(f32, u16, u16, usize, usize)| {
                        a.0 > key.0 || (a.0 == key.0 && (a.1, a.2) > (key.1, key.2))
                    };
                    // Full and not better than the worst kept: nothing to do (the common case
                    // at high-degree anchors such as floors).
                    if best.is_full() && !best.last().is_some_and(worse) {
                        continue;
                    }
                    let at = best.iter().position(worse).unwrap_or(best.len());
                    if at < K {
                        if best.is_full() {
                            best.pop();
                        }
                        // Cannot fail: one slot was freed above when full.
                        let _ = best.insert(at, key);
                    }
                }
            }
            for &(_, _, _, j, k) in &best {
                let _ = kept.push(make_triplet(graph, anchor, j, k));
            }
        }
    }

    /// Triplets of node index `i` (empty for nodes with fewer than 2 neighbours).
    pub fn of(&self, i: usize) -> &[Triplet] {
        if i < self.nodes { self.per_node.get(i).map_or(&[], |t| t.as_slice()) } else { &[] }
    }

    /// Number of nodes the set was built for.
    pub fn node_count(&self) -> usize {
        self.nodes
    }

    /// Total number of triplets.
    pub fn len(&self) -> usize {
        self.per_node.iter().take(self.nodes).map(|t| t.len()).sum()
    }

    /// True when no node has a triplet.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The pair `{j, k}` of anchor `i` ordered anti-clockwise about z.
fn make_triplet<const N: usize>(graph: &SceneGraph<N>, i: usize, j: usize, k: usize) -> Triplet {
    let nodes = graph.nodes();
    let e_ij = nodes[j].center - nodes[i].center;
    let e_ik = nodes[k].center - nodes[i].center;
    let cross_z = e_ij.x * e_ik.y - e_ij.y * e_ik.x;
    let (j, k) = if cross_z < 0.0 { (k, j) } else { (j, k) };
    Triplet { j: j as u16, k: k as u16 }
}
