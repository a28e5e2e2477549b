//! The subgraph induced by vertices taken in index order, by a parallel bit extract of each
//! row word (BMI2's `pext`): the exact clique's subproblems and deferred union keep their
//! members' order before renumbering them, so no transposes are needed there.
//!
//! [`Packer`] exists only on CPUs with BMI2 and AVX-512 F; elsewhere
//! [`super::BitGraph::induced`] transposes, with the same bits (a test compares them).
//! AVX-512 F stands in for a fast `pext`: AMD's Zen 1 and Zen 2 microcode it (up to hundreds of
//! cycles, growing with the mask's bits) and lack AVX-512. CPUs with a fast `pext` but no
//! AVX-512 (Zen 3, Intel's client cores from Haswell to Raptor Lake) keep the transposes: a
//! missed speed-up, never a different answer. Written here because no crate packs bit rows,
//! and pulp (the crate behind `crate::kernels`) wraps no BMI2 instruction; calling the BMI2
//! function after the CPU check is this crate's second `unsafe` block.

use super::bitgraph::BitGraph;

/// Packs bit rows onto vertices in index order with BMI2's bit extract.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Packer {
    #[cfg(target_arch = "x86_64")]
    bmi2: bmi2::Token,
    /// Elsewhere there is no packer.
    #[cfg(not(target_arch = "x86_64"))]
    never: std::convert::Infallible,
}

impl Packer {
    /// A packer when this CPU has BMI2 and AVX-512 F (checked on every call: a cached load).
    pub(crate) fn detect() -> Option<Self> {
        #[cfg(target_arch = "x86_64")]
        return bmi2::Token::detect().map(|bmi2| Self { bmi2 });
        #[cfg(not(target_arch = "x86_64"))]
        None
    }

    /// The subgraph of `graph` induced by `vertices`, which must be ascending, distinct and
    /// vertices of `graph`, numbered in that order (as [`BitGraph::induced`]).
    pub(crate) fn induced_in_order(&self, graph: &BitGraph, vertices: &[usize]) -> BitGraph {
        debug_assert!(vertices.windows(2).all(|p| p[0] < p[1]), "ascending vertices");
        #[cfg(target_arch = "x86_64")]
        return self.bmi2.induced_in_order(graph, vertices);
        #[cfg(not(target_arch = "x86_64"))]
        match self.never {}
    }
}

/// [`Packer::induced_in_order`] with any bit extract `pext` (the portable one in tests).
#[cfg_attr(not(any(target_arch = "x86_64", test)), allow(dead_code))]
#[inline(always)]
fn induced_with(pext: impl Fn(u64, u64) -> u64, graph: &BitGraph, vertices: &[usize]) -> BitGraph {
    let plan = plan(&mask_of(graph.words(), vertices));
    let mut sub = BitGraph::new(vertices.len());
    let words = sub.words();
    for (&v, out) in vertices.iter().zip(sub.bits_mut().chunks_exact_mut(words.max(1))) {
        pack_with(&pext, &plan, graph.row(v), out);
    }
    sub
}

/// `vertices` as a bitset of `words` words.
fn mask_of(words: usize, vertices: &[usize]) -> Vec<u64> {
    let mut mask = vec![0u64; words];
    for &v in vertices {
        mask[v / 64] |= 1 << (v % 64);
    }
    mask
}

/// One non-empty word of the mask: where its bits go in every packed row.
#[derive(Debug, Clone, Copy)]
struct Step {
    /// Index of the word in a full row.
    word: usize,
    /// The mask's bits in it.
    mask: u64,
    /// Position of its first packed bit within the packed word it starts in.
    shift: u32,
    /// True when its bits fill that packed word (the rest go to the next).
    fills: bool,
}

/// The packing steps of `mask`, one per non-empty word. They are the same for every row,
/// so the packing of a row carries no positions from word to word.
fn plan(mask: &[u64]) -> Vec<Step> {
    let mut fill = 0u32;
    let mut steps = Vec::new();
    for (word, &mask) in mask.iter().enumerate().filter(|&(_, &m)| m != 0) {
        let total = fill + mask.count_ones();
        steps.push(Step { word, mask, shift: fill, fills: total >= 64 });
        fill = total % 64;
    }
    steps
}

/// Writes into `out` from word 0 on, packed, the bits of `row` that `plan`'s masks select,
/// with the bit extract `pext`. `out` needs a word per 64 of the masks' bits (rounded up);
/// its words past those are left as they are, and the bits above the last packed one are
/// zero. Branch-free, from a plan made once per mask: with the positions carried from word to
/// word and a branch on where the bits cross into the next word, the 3DMatch FPFH set's
/// deferred union took 0.78× the transposes' time, against 0.59× now (ratios of medians of 10
/// calls in the same runs).
#[inline(always)]
fn pack_with(pext: impl Fn(u64, u64) -> u64, plan: &[Step], row: &[u64], out: &mut [u64]) {
    // `low`: the packed word being filled, at index `o`.
    let (mut low, mut o) = (0u64, 0usize);
    for step in plan {
        let wide = u128::from(pext(row[step.word], step.mask)) << step.shift;
        let word = low | wide as u64;
        // Every step adds at least one bit, so word `o` exists here.
        out[o] = word;
        low = if step.fills { (wide >> 64) as u64 } else { word };
        o += usize::from(step.fills);
    }
    // The bits spilled past the last full word; when the last step filled none, this writes
    // the partial word again, unchanged. No word is left when the bits end on a word's end.
    if let Some(last) = out.get_mut(o) {
        *last = low;
    }
}

#[cfg(target_arch = "x86_64")]
mod bmi2 {
    use super::BitGraph;

    /// Proof that this CPU has BMI2 and AVX-512 F: only [`Token::detect`] makes one. AVX-512
    /// F stands in for a `pext` at one per cycle (see the module docs).
    #[derive(Debug, Clone, Copy)]
    pub(super) struct Token(());

    impl Token {
        pub(super) fn detect() -> Option<Self> {
            let has = std::arch::is_x86_feature_detected!("bmi2")
                && std::arch::is_x86_feature_detected!("avx512f");
            has.then_some(Self(()))
        }

        pub(super) fn induced_in_order(self, graph: &BitGraph, vertices: &[usize]) -> BitGraph {
            #[allow(unsafe_code)]
            // SAFETY: a `Token` exists only when `detect` found BMI2, which `induced_bmi2` is
            // compiled for.
            unsafe {
                induced_bmi2(graph, vertices)
            }
        }
    }

    #[target_feature(enable = "bmi2")]
    fn induced_bmi2(graph: &BitGraph, vertices: &[usize]) -> BitGraph {
        super::induced_with(|x, m| std::arch::x86_64::_pext_u64(x, m), graph, vertices)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Bit extract by definition: the bits of `x` at the set bits of `mask`, packed low.
    fn pext_portable(x: u64, mask: u64) -> u64 {
        let (mut out, mut k, mut rest) = (0u64, 0, mask);
        while rest != 0 {
            out |= (x >> rest.trailing_zeros() & 1) << k;
            k += 1;
            rest &= rest - 1;
        }
        out
    }

    /// Random graphs with random and with fixed kept sets across word edges.
    fn cases() -> Vec<(BitGraph, Vec<usize>)> {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut cases = Vec::new();
        for (n, density, keep) in
            [(1, 0.5, 1.0), (64, 0.5, 1.0), (65, 0.9, 0.9), (130, 0.5, 0.02), (300, 0.3, 0.4)]
        {
            let graph = BitGraph::random(&mut rng, n, density);
            let kept = (0..n).filter(|_| rng.random::<f64>() < keep).collect();
            cases.push((graph, kept));
        }
        let fixed: [(usize, Vec<usize>); 6] = [
            // A word's 32 bits at shift 32 end on a packed word's end; the next word starts a
            // new one at shift 0.
            (200, (0..32).chain(96..128).chain(130..140).collect()),
            // Full words with an empty one between: 128 bits, ending on a word's end.
            (256, (0..64).chain(192..256).collect()),
            // A full word at shift 1 spills one bit, then one more vertex.
            (256, [5].into_iter().chain(64..128).chain([200]).collect()),
            // Several words kept whole, one dropped.
            (300, (0..300).filter(|v| v / 64 != 3).collect()),
            (70, Vec::new()),
            (0, Vec::new()),
        ];
        for (n, kept) in fixed {
            cases.push((BitGraph::random(&mut rng, n, 0.5), kept));
        }
        cases
    }

    #[test]
    fn packing_gives_the_induced_subgraph() {
        for (graph, vertices) in cases() {
            let sub = induced_with(pext_portable, &graph, &vertices);
            assert_eq!(sub.len(), vertices.len());
            for (i, &v) in vertices.iter().enumerate() {
                for (j, &u) in vertices.iter().enumerate() {
                    assert_eq!(sub.has_edge(i, j), graph.has_edge(v, u), "n {}", graph.len());
                }
            }
            // Bit for bit the transposes' graph: nothing set past the last packed vertex.
            assert_eq!(sub, graph.induced_by_transposes(&vertices), "n {}", graph.len());
        }
    }

    #[test]
    fn the_packer_gives_the_transposes_bits() {
        let Some(packer) = Packer::detect() else {
            use std::io::Write;
            let _ = writeln!(std::io::stderr(), "SKIPPED: this CPU lacks BMI2 or AVX-512 F");
            return;
        };
        for (graph, vertices) in cases() {
            assert_eq!(
                packer.induced_in_order(&graph, &vertices),
                graph.induced_by_transposes(&vertices),
                "n {}",
                graph.len()
            );
        }
    }
}
