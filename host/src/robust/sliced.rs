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

/// Bits needed for `x` (at least one).
fn bit_length(x: usize) -> usize {
    (usize::BITS - x.leading_zeros()).max(1) as usize
}

/// A count per position `0..64 · words`, `slices` bits each, bit-sliced: word `w` of slice `b`
/// holds bit `b` of the counts of positions `64 · w … 64 · w + 63`.
#[derive(Debug)]
pub(crate) struct SlicedCounts {
    words: usize,
    slices: usize,
    bits: Vec<u64>,
}

impl SlicedCounts {
    /// `counts[p]` for every position, in as many slices as the largest needs (at least one).
    pub(crate) fn new(counts: &[usize]) -> Self {
        let words = counts.len().div_ceil(64);
        let slices = bit_length(counts.iter().copied().max().unwrap_or(0));
        let mut bits = vec![0u64; slices * words];
        // Word by word and without a branch: a test per bit mispredicted half the time on
        // degrees (2.7 % of the 3DMatch set's exact clique in perf samples).
        for (w, group) in counts.chunks(64).enumerate() {
            for b in 0..slices {
                bits[b * words + w] = group
                    .iter()
                    .enumerate()
                    .fold(0, |word, (i, &count)| word | ((count >> b & 1) as u64) << i);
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

    /// Subtracts `sum` (its [`CarrySaveSum::resolve`]d value) from every count and empties
    /// `sum`. The caller guarantees no count falls below zero.
    pub(crate) fn subtract(&mut self, sum: &mut CarrySaveSum) {
        debug_assert_eq!(sum.words, self.words, "a sum over other positions");
        let used_levels = sum.resolve();
        let words = self.words;
        // The sum's carry words are free now: they hold the borrows.
        let borrow = &mut sum.carry;
        borrow.fill(0);
        for (b, slice) in self.bits.chunks_exact_mut(words.max(1)).enumerate() {
            if b < used_levels {
                let x = &sum.levels[b * words..(b + 1) * words];
                for ((d, &x), borrow) in slice.iter_mut().zip(x).zip(borrow.iter_mut()) {
                    let before = *d;
                    *d = before ^ x ^ *borrow;
                    *borrow = (!before & x) | (!(before ^ x) & *borrow);
                }
            } else if !ripple(slice, borrow, |before, borrow| (before ^ borrow, borrow & !before)) {
                // Past the sum's top level only the borrow is left, and none is.
                break;
            }
        }
        // No count fell below zero, so no level of the sum lies above the top slice (its value
        // is at most a count).
        sum.clear(used_levels);
    }
}

/// One pass of a one-bitset carry or borrow through `slice`: each word and its carry become
/// `step(word, carry)`. False when no carry is left (each word's own stop would be a
/// mispredicted branch).
fn ripple(slice: &mut [u64], carry: &mut [u64], step: impl Fn(u64, u64) -> (u64, u64)) -> bool {
    let mut carrying = 0;
    for (word, c) in slice.iter_mut().zip(carry.iter_mut()) {
        (*word, *c) = step(*word, *c);
        carrying |= *c;
    }
    carrying != 0
}

/// A running sum of bitsets (each adds 1 to the count of each of its set positions), kept
/// carry-save: `levels` (weight `2^l`) plus at most one pending bitset per level, the levels
/// with a pending one being the set bits of the number of bitsets added (a binary counter).
/// The `m`-th bitset is added by one full adder at each level from 0 up to the first without
/// a pending bitset, where what is left of it waits: `m` bitsets cost `m − popcount(m)` full
/// adders (Harley–Seal), not a carry chain each.
#[derive(Debug)]
pub(crate) struct CarrySaveSum {
    words: usize,
    /// Level `l`'s words at `l · words`.
    levels: Vec<u64>,
    /// Level `l`'s pending bitset at `l · words` (valid when bit `l` of `added` is set).
    pending: Vec<u64>,
    /// Bitsets added since the last subtraction.
    added: usize,
    /// Most bitsets between subtractions, as given to [`Self::new`].
    capacity: usize,
    /// Scratch: the bitset being added, then its carries; the borrows of
    /// [`SlicedCounts::subtract`].
    carry: Vec<u64>,
}

impl CarrySaveSum {
    /// An empty sum over `words` words for up to `max_bitsets` bitsets between subtractions.
    pub(crate) fn new(words: usize, max_bitsets: usize) -> Self {
        let max_levels = bit_length(max_bitsets);
        Self {
            words,
            levels: vec![0; max_levels * words],
            pending: vec![0; max_levels * words],
            added: 0,
            capacity: max_bitsets,
            carry: vec![0; words],
        }
    }

    /// Adds the bitset `a & b` (word by word). Panics past the number of bitsets given to
    /// [`Self::new`] (a caller's error; the normal path returns before).
    pub(crate) fn add_and(&mut self, a: &[u64], b: &[u64]) {
        debug_assert!(a.len() == self.words && b.len() == self.words, "bitsets of other sizes");
        assert!(self.added < self.capacity, "more bitsets than CarrySaveSum::new was given");
        for ((c, &a), &b) in self.carry.iter_mut().zip(a).zip(b) {
            *c = a & b;
        }
        let words = self.words;
        // The levels with a pending bitset that this one meets: the trailing ones of the count.
        let full_adders = self.added.trailing_ones() as usize;
        for level in 0..full_adders {
            let at = level * words..(level + 1) * words;
            // Full adder of the level, its pending bitset and the incoming one: the sum stays,
            // the carry moves up.
            let (sum, pending) = (&mut self.levels[at.clone()], &self.pending[at]);
            for ((s, &p), c) in sum.iter_mut().zip(pending).zip(self.carry.iter_mut()) {
                let (a, x) = (*s, p ^ *c);
                *s = a ^ x;
                *c = (p & *c) | (a & x);
            }
        }
        let at = full_adders * words..(full_adders + 1) * words;
        self.pending[at].copy_from_slice(&self.carry);
        self.added += 1;
    }

    /// Folds the pending bitsets into the levels (plain binary counts again) and returns the
    /// number of levels in use: the bit length of the number of bitsets, which bounds every
    /// count, so no carry leaves the last of them.
    fn resolve(&mut self) -> usize {
        let (words, used) = (self.words, bit_length(self.added));
        for level in (0..used).filter(|&l| self.added >> l & 1 == 1) {
            self.carry.copy_from_slice(&self.pending[level * words..(level + 1) * words]);
            // Half adders up the levels until no carry is left.
            for up in level..used {
                let sum = &mut self.levels[up * words..(up + 1) * words];
                if !ripple(sum, &mut self.carry, |before, carry| (before ^ carry, carry & before)) {
                    break;
                }
            }
        }
        self.added = 0;
        used
    }

    /// Back to zero, after [`Self::resolve`] (which cleared the count) returned `used_levels`.
    fn clear(&mut self, used_levels: usize) {
        self.levels[..used_levels * self.words].fill(0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// Subtracts rounds of bitsets from `plain` both ways and compares after every round.
    /// `dense`: every bit set (each position's sum reaches the round's size), else `a & b`.
    fn check(
        rng: &mut impl Rng,
        mut plain: Vec<usize>,
        rounds: &[usize],
        capacity: usize,
        dense: bool,
    ) {
        let positions = plain.len();
        let words = positions.div_ceil(64);
        // Bits past the last position stay clear, as in a graph's rows.
        let tail =
            if positions.is_multiple_of(64) { u64::MAX } else { (1u64 << (positions % 64)) - 1 };
        let mut sliced = SlicedCounts::new(&plain);
        let mut sum = CarrySaveSum::new(words, capacity);
        for &bitsets in rounds {
            for _ in 0..bitsets {
                let draw = |rng: &mut dyn FnMut() -> u64| -> Vec<u64> {
                    let mut v: Vec<u64> = (0..words).map(|_| rng()).collect();
                    if let Some(last) = v.last_mut() {
                        *last &= tail;
                    }
                    v
                };
                let (a, b) = if dense {
                    (draw(&mut || u64::MAX), draw(&mut || u64::MAX))
                } else {
                    (draw(&mut || rng.random()), draw(&mut || rng.random()))
                };
                for (p, count) in plain.iter_mut().enumerate() {
                    *count -= ((a[p / 64] & b[p / 64]) >> (p % 64) & 1) as usize;
                }
                sum.add_and(&a, &b);
            }
            sliced.subtract(&mut sum);
            let got: Vec<usize> = (0..positions).map(|p| sliced.get(p)).collect();
            assert_eq!(got, plain, "{positions} positions, rounds {rounds:?}, dense {dense}");
        }
    }

    #[test]
    fn subtracting_carry_saved_sums_matches_plain_counts() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for (positions, per_round) in
            [(0usize, 1usize), (1, 1), (63, 2), (64, 5), (65, 17), (300, 1), (300, 64)]
        {
            // Room for every subtraction below: no count may fall below zero.
            let plain = (0..positions).map(|_| rng.random_range(0..5000) + 4 * per_round).collect();
            check(&mut rng, plain, &[per_round; 4], per_round, false);
        }
    }

    #[test]
    fn sums_that_reach_the_top_level_and_counts_that_reach_zero() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        // Every position gets exactly m per round (the sum's top level is set), at capacities
        // around powers of two; the counts start at 2m or more, including 2^j and 2^j − 1, and
        // the last rounds take them to exactly 0 (at 2^j a borrow runs through every slice).
        for m in [1usize, 3, 4, 5, 7, 8, 9, 15, 16, 17, 63, 64, 65] {
            let power = 2 * m.next_power_of_two();
            for start in [2 * m, 2 * m + 1, power, power - 1].into_iter().filter(|&s| s >= 2 * m) {
                // Rounds of m, none and m, then at most m each until nothing is left.
                let mut rounds = vec![m, 0, m];
                let mut left = start - 2 * m;
                while left > 0 {
                    rounds.push(left.min(m));
                    left -= left.min(m);
                }
                for positions in [1usize, 64, 130] {
                    check(&mut rng, vec![start; positions], &rounds, m, true);
                }
            }
        }
    }

    #[test]
    #[should_panic(expected = "more bitsets")]
    fn more_bitsets_than_given_panics() {
        let mut sum = CarrySaveSum::new(1, 1);
        sum.add_and(&[1], &[1]);
        sum.add_and(&[1], &[1]);
    }
}
