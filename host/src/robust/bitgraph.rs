//! A dense undirected graph as one bitset row per vertex: `n²/8` bytes (500 KB at n = 2000),
//! O(n/64) neighbourhood intersections — what branch-and-bound max clique needs.

use wide::u64x2;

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
    pub fn induced(&self, vertices: &[usize]) -> Self {
        let vertices: Vec<usize> = vertices.iter().copied().filter(|&v| v < self.n).collect();
        let mut sub = Self::new(vertices.len());
        let mut position = vec![usize::MAX; self.n];
        for (i, &v) in vertices.iter().enumerate() {
            position[v] = i;
        }
        // Old column words that hold at least one kept vertex.
        let mut kept_word = vec![false; self.words];
        for &v in &vertices {
            kept_word[v / 64] = true;
        }
        let mut block = [0u64; 64];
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
                    transpose64(&mut block);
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

/// Transposes a 64 × 64 bit matrix in place: bit `c` of `a[r]` becomes bit `r` of `a[c]`.
/// Recursive block swaps (halves, quarters, … single bits). Vector `k` holds rows `k` and
/// `k + 32`, so the halves' swap is done in scalars while loading, and each later round swaps
/// whole two-lane vectors (`wide`) with constant shifts and no lane shuffles. Over pairs of
/// adjacent rows instead, every round shuffled lanes: 107–173 ns a transpose against 73 ns
/// (1 M dependent transposes on this machine), and the exact clique of the 3DMatch set took
/// 166 M instructions against 151 M.
pub(crate) fn transpose64(a: &mut [u64; 64]) {
    let mut v = [u64x2::ZERO; 32];
    for (k, lanes) in v.iter_mut().enumerate() {
        let (x, y) = (a[k], a[k + 32]);
        let t = ((x >> 32) ^ y) & 0x0000_0000_FFFF_FFFF;
        *lanes = u64x2::from_array([x ^ (t << 32), y ^ t]);
    }
    swap_round::<16>(&mut v, 0x0000_FFFF_0000_FFFF);
    swap_round::<8>(&mut v, 0x00FF_00FF_00FF_00FF);
    swap_round::<4>(&mut v, 0x0F0F_0F0F_0F0F_0F0F);
    swap_round::<2>(&mut v, 0x3333_3333_3333_3333);
    swap_round::<1>(&mut v, 0x5555_5555_5555_5555);
    for (k, lanes) in v.iter().enumerate() {
        [a[k], a[k + 32]] = lanes.to_array();
    }
}

/// One round of [`transpose64`]: for each vector `k` with bit `J` of `k` clear, swaps the bits
/// of its rows at positions with bit `J` set with those of vector `k + J`'s rows at positions
/// with bit `J` clear. The 16 pairs are enumerated without a test, so the compiler unrolls the
/// round.
#[inline(always)]
fn swap_round<const J: u32>(v: &mut [u64x2; 32], mask: u64) {
    let mask = u64x2::splat(mask);
    let step = J as usize;
    for i in 0..16 {
        let k = (i / step) * 2 * step + i % step;
        let (x, y) = (v[k], v[k + step]);
        let t = ((x >> J) ^ y) & mask;
        v[k + step] = y ^ t;
        v[k] = x ^ (t << J);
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

    fn next(state: &mut u64) -> u64 {
        *state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        *state >> 11
    }

    #[test]
    fn transpose_matches_the_definition() {
        let mut state = 0x9E37_79B9_7F4A_7C15u64;
        let mut a = [0u64; 64];
        for w in &mut a {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            *w = state;
        }
        let mut t = a;
        transpose64(&mut t);
        for (r, row) in a.iter().enumerate() {
            for (c, column) in t.iter().enumerate() {
                assert_eq!((row >> c) & 1, (column >> r) & 1, "({r}, {c})");
            }
        }
    }

    #[test]
    fn induced_matches_the_definition_across_word_edges() {
        let mut state = 7u64;
        for n in [1usize, 5, 63, 64, 65, 130, 300] {
            let mut graph = BitGraph::new(n);
            for a in 0..n {
                for b in a + 1..n {
                    if next(&mut state).is_multiple_of(3) {
                        graph.add_edge(a, b);
                    }
                }
            }
            // A shuffled subset (every other vertex kept at random), in a random order.
            let mut members: Vec<usize> =
                (0..n).filter(|_| next(&mut state).is_multiple_of(2)).collect();
            for i in (1..members.len()).rev() {
                members.swap(i, (next(&mut state) % (i as u64 + 1)) as usize);
            }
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
