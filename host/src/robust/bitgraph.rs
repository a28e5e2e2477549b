//! A dense undirected graph as one bitset row per vertex: `n²/8` bytes (500 KB at n = 2000),
//! O(n/64) neighbourhood intersections — what branch-and-bound max clique needs.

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

    /// Number of edges.
    pub fn edge_count(&self) -> usize {
        (0..self.n).map(|v| self.degree(v)).sum::<usize>() / 2
    }

    /// Bytes of adjacency storage.
    pub fn bytes(&self) -> usize {
        self.bits.len() * 8
    }

    /// The subgraph induced by `vertices` (distinct), renumbered `0..vertices.len()` in that
    /// order. Costs one pass over each member's row plus one write per kept edge.
    pub fn induced(&self, vertices: &[usize]) -> Self {
        let mut sub = Self::new(vertices.len());
        let mut mask = vec![0u64; self.words];
        let mut position = vec![usize::MAX; self.n];
        for (i, &v) in vertices.iter().enumerate() {
            if v < self.n {
                mask[v / 64] |= 1 << (v % 64);
                position[v] = i;
            }
        }
        let mut kept = vec![0u64; self.words];
        for (i, &v) in vertices.iter().enumerate() {
            if v >= self.n {
                continue;
            }
            for ((k, r), m) in kept.iter_mut().zip(self.row(v)).zip(&mask) {
                *k = r & m;
            }
            let row = &mut sub.bits[i * sub.words..(i + 1) * sub.words];
            for u in ones(&kept) {
                let j = position[u];
                row[j / 64] |= 1 << (j % 64);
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
