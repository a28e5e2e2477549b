//! Bit-sliced counts: one count per vertex, with bit `b` of every count held in one bitset (a
//! "slice"), so a whole set of vertices changes its counts in a few word operations per 64
//! vertices instead of one scattered update each.
//!
//! The peeling order of max clique keeps the live degrees this way ([`SlicedCounts`]) and
//! lowers them by every vertex of a batch at once: the batch's live-neighbour bitsets are first
//! summed carry-save ([`CarrySaveSum`], about one full adder per bitset), then the sum is
//! subtracted from the degrees in one borrow chain. Written here rather than taken from a
//! crate: it is a few loops over the graph's own 64-vertex words, and a general bit-slicing
//! crate would first copy every batch's rows into its own layout.

/// A count per position `0..64 · words`, `slices` bits each, bit-sliced: word `w` of slice `b`
/// holds bit `b` of the counts of positions `64 · w … 64 · w + 63`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct SlicedCounts {
    words: usize,
    slices: usize,
    bits: Vec<u64>,
}

impl SlicedCounts {
    /// `counts[p]` for every position, in as many slices as the largest needs (at least one).
    pub(crate) fn new(counts: &[usize]) -> Self {
        let words = counts.len().div_ceil(64);
        let largest = counts.iter().copied().max().unwrap_or(0);
        let slices = (usize::BITS - largest.leading_zeros()).max(1) as usize;
        let mut bits = vec![0u64; slices * words];
        for (p, &count) in counts.iter().enumerate() {
            for b in 0..slices {
                if count >> b & 1 == 1 {
                    bits[b * words + p / 64] |= 1 << (p % 64);
                }
            }
        }
        Self { words, slices, bits }
    }

    /// Number of slices (bits per count).
    pub(crate) fn slices(&self) -> usize {
        self.slices
    }

    /// The slices, lowest bit first, `words` words each.
    pub(crate) fn slice_words(&self) -> std::slice::ChunksExact<'_, u64> {
        // (No positions: no words, and no slices to yield; a chunk size must not be 0.)
        self.bits.chunks_exact(self.words.max(1))
    }

    /// The count of position `p`.
    pub(crate) fn get(&self, p: usize) -> usize {
        (0..self.slices)
            .map(|b| ((self.bits[b * self.words + p / 64] >> (p % 64) & 1) as usize) << b)
            .sum()
    }

    /// Subtracts `sum` (its [`CarrySaveSum::resolve`]d value) from every count. The caller
    /// guarantees no count falls below zero; bits past the top slice are dropped.
    pub(crate) fn subtract(&mut self, sum: &mut CarrySaveSum) {
        let levels = sum.resolve();
        let words = self.words;
        let borrow = &mut sum.carry;
        borrow.fill(0);
        for (b, slice) in self.bits.chunks_exact_mut(words.max(1)).enumerate() {
            if b < levels {
                let x = &sum.levels[b * words..(b + 1) * words];
                for ((d, &x), borrow) in slice.iter_mut().zip(x).zip(borrow.iter_mut()) {
                    let before = *d;
                    *d = before ^ x ^ *borrow;
                    *borrow = (!before & x) | (!(before ^ x) & *borrow);
                }
            } else {
                // Past the sum's top level only the borrow is left: stop once none is (each
                // word's own stop would be a mispredicted branch).
                let mut borrowing = 0;
                for (d, borrow) in slice.iter_mut().zip(borrow.iter_mut()) {
                    let before = *d;
                    *d = before ^ *borrow;
                    *borrow &= !before;
                    borrowing |= *borrow;
                }
                if borrowing == 0 {
                    break;
                }
            }
        }
        sum.clear();
    }
}

/// A running sum of bitsets (each adds 1 to the count of each of its set positions), kept
/// carry-save: `levels` (weight `2^l`) plus at most one pending bitset per level. Adding a
/// bitset is a full adder at the lowest level with a pending one, whose carry moves up the
/// same way, so `m` bitsets cost about `m` full adders (Harley–Seal), not a carry chain each.
#[derive(Debug, Clone)]
pub(crate) struct CarrySaveSum {
    words: usize,
    /// Level `l`'s words at `l · words`.
    levels: Vec<u64>,
    pending: Vec<u64>,
    has_pending: Vec<bool>,
    /// Scratch: the bitset being added, then its carries.
    carry: Vec<u64>,
    /// Levels in use (past them `levels` is zero and nothing is pending).
    used: usize,
}

impl CarrySaveSum {
    /// An empty sum over `words` words for up to `max_bitsets` bitsets between subtractions
    /// (as a binary counter, `m` of them reach level `⌊log₂ m⌋` at most).
    pub(crate) fn new(words: usize, max_bitsets: usize) -> Self {
        let max_levels = (usize::BITS - max_bitsets.leading_zeros()).max(1) as usize;
        Self {
            words,
            levels: vec![0; max_levels * words],
            pending: vec![0; max_levels * words],
            has_pending: vec![false; max_levels],
            carry: vec![0; words],
            used: 0,
        }
    }

    /// Adds the bitset `a & b` (word by word).
    pub(crate) fn add_and(&mut self, a: &[u64], b: &[u64]) {
        for ((c, &a), &b) in self.carry.iter_mut().zip(a).zip(b) {
            *c = a & b;
        }
        let words = self.words;
        let mut level = 0;
        while level < self.has_pending.len() {
            let at = level * words..(level + 1) * words;
            if !self.has_pending[level] {
                self.pending[at].copy_from_slice(&self.carry);
                self.has_pending[level] = true;
                self.used = self.used.max(level + 1);
                return;
            }
            // Full adder of the level, its pending bitset and the incoming one: the sum stays,
            // the carry moves up.
            let (sum, pending) = (&mut self.levels[at.clone()], &self.pending[at]);
            for ((s, &p), c) in sum.iter_mut().zip(pending).zip(self.carry.iter_mut()) {
                let (a, x) = (*s, p ^ *c);
                *s = a ^ x;
                *c = (p & *c) | (a & x);
            }
            self.has_pending[level] = false;
            level += 1;
        }
        // Only past the number of bitsets given to `new`.
        debug_assert!(false, "more bitsets than CarrySaveSum::new was given");
    }

    /// Folds the pending bitsets into the levels (plain binary counts again) and returns the
    /// number of levels in use.
    fn resolve(&mut self) -> usize {
        let words = self.words;
        for level in 0..self.used {
            if !self.has_pending[level] {
                continue;
            }
            self.has_pending[level] = false;
            self.carry.copy_from_slice(&self.pending[level * words..(level + 1) * words]);
            // Half adders up the levels until no carry is left.
            for up in level..self.has_pending.len() {
                let sum = &mut self.levels[up * words..(up + 1) * words];
                let mut carrying = 0;
                for (s, c) in sum.iter_mut().zip(self.carry.iter_mut()) {
                    let before = *s;
                    *s = before ^ *c;
                    *c &= before;
                    carrying |= *c;
                }
                self.used = self.used.max(up + 1);
                if carrying == 0 {
                    break;
                }
            }
        }
        self.used
    }

    /// Back to zero.
    fn clear(&mut self) {
        self.levels[..self.used * self.words].fill(0);
        self.has_pending[..self.used].fill(false);
        self.used = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn subtracting_carry_saved_sums_matches_plain_counts() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for (positions, bitsets_per_round) in
            [(0usize, 1usize), (1, 1), (63, 2), (64, 5), (65, 17), (300, 1), (300, 64)]
        {
            let words = positions.div_ceil(64);
            let mut plain: Vec<usize> = (0..positions).map(|_| rng.random_range(0..5000)).collect();
            // Room for every subtraction below: no count may fall below zero.
            for c in &mut plain {
                *c += 4 * bitsets_per_round;
            }
            let mut sliced = SlicedCounts::new(&plain);
            let mut sum = CarrySaveSum::new(words, bitsets_per_round);
            // Bits past the last position stay clear, as in a graph's rows.
            let tail = if positions % 64 == 0 { u64::MAX } else { (1u64 << (positions % 64)) - 1 };
            for _round in 0..4 {
                for _ in 0..bitsets_per_round {
                    let mut a: Vec<u64> = (0..words).map(|_| rng.random()).collect();
                    if let Some(last) = a.last_mut() {
                        *last &= tail;
                    }
                    let b: Vec<u64> = (0..words).map(|_| rng.random()).collect();
                    for (p, count) in plain.iter_mut().enumerate() {
                        *count -= ((a[p / 64] & b[p / 64]) >> (p % 64) & 1) as usize;
                    }
                    sum.add_and(&a, &b);
                }
                sliced.subtract(&mut sum);
                let got: Vec<usize> = (0..positions).map(|p| sliced.get(p)).collect();
                assert_eq!(got, plain, "{positions} positions, {bitsets_per_round} per round");
            }
        }
    }
}
