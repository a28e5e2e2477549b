//! The subgraph induced by vertices taken in index order, by a parallel bit extract of each
//! row word (BMI2's `pext`): the exact clique's subproblems and deferred union keep their
//! members' order before renumbering them, so no transposes are needed there.
//!
//! [`Packer`] exists only on CPUs with a fast `pext`; elsewhere [`super::BitGraph::induced`]
//! transposes, with the same bits (a test compares them). Written here because no crate
//! packs bit rows, and pulp (the crate behind `crate::kernels`) wraps no BMI2 instruction;
//! calling the BMI2 function after the CPU check is this crate's second `unsafe` block.

use super::bitgraph::BitGraph;

/// Packs bit rows onto vertices in index order with BMI2's bit extract.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Packer {
    #[cfg(target_arch = "x86_64")]
    bmi2: bmi2::Token,
}

impl Packer {
    /// A packer when this CPU has a fast bit extract (checked once per call of the caller).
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
        let mut mask = vec![0u64; graph.words()];
        for &v in vertices {
            mask[v / 64] |= 1 << (v % 64);
        }
        let plan = plan(&mask);
        let mut sub = BitGraph::new(vertices.len());
        let words = sub.words();
        for (&v, out) in vertices.iter().zip(sub.bits_mut().chunks_exact_mut(words.max(1))) {
            self.pack(&plan, graph.row(v), out);
        }
        sub
    }

    fn pack(&self, plan: &[Step], row: &[u64], out: &mut [u64]) {
        #[cfg(target_arch = "x86_64")]
        self.bmi2.pack(plan, row, out);
        #[cfg(not(target_arch = "x86_64"))]
        let _ = (plan, row, out);
    }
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

/// Writes into `out`, packed from bit 0 on, the bits of `row` that `plan`'s masks select, with
/// any bit extract `pext` (the portable one in tests). Branch-free, from a plan made once:
/// with the positions carried from word to word and a branch on where the bits cross into the
/// next word, the 3DMatch FPFH set's deferred union took 0.78× the transposes' time, against
/// 0.59× now.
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
    // The bits after the last full word (when the last step filled one and spilled over).
    if let Some(last) = out.get_mut(o) {
        *last = low;
    }
}

#[cfg(target_arch = "x86_64")]
mod bmi2 {
    /// Proof that this CPU has BMI2 and AVX-512 F: only [`Token::detect`] makes one. Every CPU
    /// with AVX-512 runs `pext` in about a cycle; AMD's before Zen 3, which lack AVX-512,
    /// take hundreds, and keep the transposes.
    #[derive(Debug, Clone, Copy)]
    pub(super) struct Token(());

    impl Token {
        pub(super) fn detect() -> Option<Self> {
            let has = std::arch::is_x86_feature_detected!("bmi2")
                && std::arch::is_x86_feature_detected!("avx512f");
            has.then_some(Self(()))
        }

        pub(super) fn pack(self, plan: &[super::Step], row: &[u64], out: &mut [u64]) {
            #[allow(unsafe_code)]
            // SAFETY: a `Token` exists only when `detect` found BMI2, which `pack_bmi2` is
            // compiled for.
            unsafe {
                pack_bmi2(plan, row, out)
            }
        }
    }

    #[target_feature(enable = "bmi2")]
    fn pack_bmi2(plan: &[super::Step], row: &[u64], out: &mut [u64]) {
        super::pack_with(|x, m| std::arch::x86_64::_pext_u64(x, m), plan, row, out);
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

    /// Random graphs and kept sets across word edges: every mask word full, empty or sparse.
    fn cases() -> Vec<(BitGraph, Vec<usize>)> {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut cases = Vec::new();
        for (n, density, keep) in
            [(1, 0.5, 1.0), (64, 0.5, 1.0), (65, 0.9, 0.9), (130, 0.5, 0.02), (300, 0.3, 0.4)]
        {
            let mut graph = BitGraph::new(n);
            for a in 0..n {
                for b in a + 1..n {
                    if rng.random::<f64>() < density {
                        graph.add_edge(a, b);
                    }
                }
            }
            let mut kept: Vec<usize> = (0..n).filter(|_| rng.random::<f64>() < keep).collect();
            if n == 300 {
                // Whole words kept and whole words dropped.
                kept.retain(|&v| v / 64 != 2);
                kept.extend(128..192);
                kept.sort_unstable();
                kept.dedup();
            }
            cases.push((graph, kept));
        }
        cases
    }

    #[test]
    fn packing_gives_the_induced_subgraph() {
        for (graph, vertices) in cases() {
            let mut mask = vec![0u64; graph.words()];
            for &v in &vertices {
                mask[v / 64] |= 1 << (v % 64);
            }
            let plan = plan(&mask);
            let words = vertices.len().div_ceil(64);
            for (i, &v) in vertices.iter().enumerate() {
                let mut row = vec![0u64; words];
                pack_with(pext_portable, &plan, graph.row(v), &mut row);
                for (j, &u) in vertices.iter().enumerate() {
                    let bit = row[j / 64] >> (j % 64) & 1 == 1;
                    assert_eq!(bit, graph.has_edge(v, u), "n {}, ({i}, {j})", graph.len());
                }
                // Nothing past the last packed vertex.
                if vertices.len() % 64 != 0 {
                    assert_eq!(row[words - 1] >> (vertices.len() % 64), 0);
                }
            }
        }
    }

    #[test]
    fn the_packer_gives_the_transposes_bits() {
        let Some(packer) = Packer::detect() else {
            use std::io::Write;
            let _ = writeln!(
                std::io::stderr(),
                "SKIPPED: this CPU has no fast bit extract (BMI2 with AVX-512)"
            );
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
