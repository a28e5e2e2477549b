//! A dense undirected graph as one bitset row per vertex: `n²/8` bytes (500 KB at n = 2000),
//! O(n/64) neighbourhood intersections — what branch-and-bound max clique needs.

use super::packed::Packer;
use super::transpose::Transposer;

/// Undirected graph on vertices `0..n`, adjacency as bit rows.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BitGraph {
    n: usize,
    words: usize,
    bits: Vec<u64>,
}

impl BitGraph {
    /// `n` vertices, no edges.
    pub fn new(n: usize) -> Self {
        let words = n.div_ceil(64);
        Self { n, words, bits: vec![0; n * words] }
    }

    /// Number of vertices.
    pub fn len(&self) -> usize {
        self.n
    }

    /// True without vertices.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Words per row.
    pub fn words(&self) -> usize {
        self.words
    }

    /// Adds the edge `a – b` (no self loops).
    pub fn add_edge(&mut self, a: usize, b: usize) {
        if a != b && a < self.n && b < self.n {
            self.bits[a * self.words + b / 64] |= 1 << (b % 64);
            self.bits[b * self.words + a / 64] |= 1 << (a % 64);
        }
    }

    /// True when `a – b` is an edge.
    pub fn has_edge(&self, a: usize, b: usize) -> bool {
        a < self.n && b < self.n && self.bits[a * self.words + b / 64] & (1 << (b % 64)) != 0
    }

    /// The neighbour bits of `v`.
    pub fn row(&self, v: usize) -> &[u64] {
        &self.bits[v * self.words..(v + 1) * self.words]
    }

    /// All rows, concatenated (row `v` is `words()` words from `v · words()`).
    pub(crate) fn bits_mut(&mut self) -> &mut [u64] {
        &mut self.bits
    }

    /// Degree of `v`.
    pub fn degree(&self, v: usize) -> usize {
        self.row(v).iter().map(|w| w.count_ones() as usize).sum()
    }

    /// Degree of every vertex, in index order.
    pub fn degrees(&self) -> Vec<usize> {
        (0..self.n).map(|v| self.degree(v)).collect()
    }

    /// Number of edges.
    pub fn edge_count(&self) -> usize {
        (0..self.n).map(|v| self.degree(v)).sum::<usize>() / 2
    }

    /// A graph on `n` vertices with each edge drawn with probability `density` (tests).
    #[cfg(test)]
    pub(crate) fn random(rng: &mut impl rand::Rng, n: usize, density: f64) -> Self {
        let mut graph = Self::new(n);
        for a in 0..n {
            for b in a + 1..n {
                if rng.random::<f64>() < density {
                    graph.add_edge(a, b);
                }
            }
        }
        graph
    }

    /// Bytes of adjacency storage.
    pub fn bytes(&self) -> usize {
        self.bits.len() * 8
    }

    /// The subgraph induced by `vertices` (distinct), renumbered `0..vertices.len()` in that
    /// order. Works on 64 × 64 bit blocks: gathers a word from each of 64 kept rows, transposes
    /// them, and stores each kept column's word as a word of its new row (the graph is
    /// symmetric): about a thousand word operations per block instead of one write per edge.
    /// (One write per kept edge cost more even for a subproblem of 856 of 5,678 vertices:
    /// 191 M against 153 M instructions for the whole exact clique of the 3DMatch set.)
    ///
    /// Vertices in index order (a subproblem's members, before renumbering) are packed
    /// instead, one bit extract per row word, on CPUs where that is fast (`robust::packed`):
    /// the same bits. The 3DMatch FPFH set's deferred union (1,366 of 5,678 vertices) took
    /// 0.28–0.41 ms packed against 0.48–0.64 ms by transposes (medians of 10 calls,
    /// interleaved runs).
    pub fn induced(&self, vertices: &[usize]) -> Self {
        let vertices: Vec<usize> = vertices.iter().copied().filter(|&v| v < self.n).collect();
        if vertices.windows(2).all(|p| p[0] < p[1])
            && let Some(packer) = Packer::detect()
        {
            return packer.induced_in_order(self, &vertices);
        }
        self.induced_by_transposes(&vertices)
    }

    /// [`Self::induced`] by 64 × 64 bit transposes, for `vertices` in any order (distinct
    /// vertices of the graph).
    pub(crate) fn induced_by_transposes(&self, vertices: &[usize]) -> Self {
        let mut sub = Self::new(vertices.len());
        let mut position = vec![usize::MAX; self.n];
        for (i, &v) in vertices.iter().enumerate() {
            position[v] = i;
        }
        // Old column words that hold at least one kept vertex.
        let mut kept_word = vec![false; self.words];
        for &v in vertices {
            kept_word[v / 64] = true;
        }
        let mut block = [0u64; 64];
        let transposer = Transposer::new();
        // Eight old words (one cache line per row) at a time, so the rows read and the rows
        // written stay in cache while every group of 64 new rows passes over them.
        for first_word in (0..self.words).step_by(8) {
            let words = first_word..(first_word + 8).min(self.words);
            for (bi, group) in vertices.chunks(64).enumerate() {
                for bj in words.clone().filter(|&w| kept_word[w]) {
                    if group.len() < 64 {
                        // The last group: rows past it stay zero.
                        block.fill(0);
                    }
                    let mut any = 0;
                    for (b, &v) in block.iter_mut().zip(group) {
                        *b = self.bits[v * self.words + bj];
                        any |= *b;
                    }
                    if any == 0 {
                        continue;
                    }
                    // After this, bit r of block[c] says whether new vertex 64·bi + r and old
                    // vertex 64·bj + c are adjacent.
                    transposer.apply(&mut block);
                    for (&b, &k) in block.iter().zip(&position[bj * 64..]) {
                        if b != 0 && k != usize::MAX {
                            sub.bits[k * sub.words + bi] = b;
                        }
                    }
                }
            }
        }
        sub
    }
}

/// Indices of the set bits of `bits`, ascending.
pub fn ones(bits: &[u64]) -> impl Iterator<Item = usize> + '_ {
    bits.iter().enumerate().flat_map(|(w, &word)| {
        let mut rest = word;
        std::iter::from_fn(move || {
            if rest == 0 {
                return None;
            }
            let bit = rest.trailing_zeros() as usize;
            rest &= rest - 1;
            Some(w * 64 + bit)
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::seq::SliceRandom;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn induced_matches_the_definition_across_word_edges() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for n in [1usize, 5, 63, 64, 65, 130, 300] {
            let graph = BitGraph::random(&mut rng, n, 1.0 / 3.0);
            // A shuffled subset (every other vertex kept at random), in a random order.
            let mut members: Vec<usize> = (0..n).filter(|_| rng.random::<bool>()).collect();
            members.shuffle(&mut rng);
            // Shuffled (transposes), and ascending (packed where the CPU packs fast).
            let mut ascending = members.clone();
            ascending.sort_unstable();
            for members in [members, ascending] {
                let sub = graph.induced(&members);
                assert_eq!(sub.len(), members.len());
                for (i, &a) in members.iter().enumerate() {
                    for (j, &b) in members.iter().enumerate() {
                        assert_eq!(sub.has_edge(i, j), graph.has_edge(a, b), "n {n}, ({i}, {j})");
                    }
                }
            }
        }
    }
}
