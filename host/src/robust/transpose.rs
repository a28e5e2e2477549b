//! 64 × 64 bit-matrix transposes, the inner step of renumbering a bit graph
//! ([`super::BitGraph::induced`]) and of mirroring a compatibility graph's upper triangle.
//!
//! [`Transposer`] uses AVX-512 (VBMI byte permutes and the GFNI affine instruction, which
//! transposes an 8 × 8 bit block in one step) when the CPU has it, and the portable
//! [`transpose64`] otherwise. Both give the same bits (a test compares them). The host still
//! targets x86-64-v2: the wider code is chosen at run time. It is written by hand because no
//! crate offers a bit-matrix transpose, and pulp (the crate behind `crate::kernels`) wraps no
//! VBMI or GFNI instruction; calling the AVX-512 function after the CPU check is one of this
//! crate's two `unsafe` blocks (the other is in `super::packed`).

use wide::u64x2;

/// Transposes 64 × 64 bit matrices with the fastest code this CPU runs (checked once, when
/// made).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Transposer {
    #[cfg(target_arch = "x86_64")]
    avx512: Option<avx512::Token>,
}

impl Transposer {
    /// Checks the CPU.
    pub(crate) fn new() -> Self {
        Self {
            #[cfg(target_arch = "x86_64")]
            avx512: avx512::Token::detect(),
        }
    }

    /// Transposes `a` in place: bit `c` of `a[r]` becomes bit `r` of `a[c]`.
    #[inline]
    pub(crate) fn apply(&self, a: &mut [u64; 64]) {
        #[cfg(target_arch = "x86_64")]
        if let Some(token) = self.avx512 {
            token.transpose(a);
            return;
        }
        transpose64(a);
    }

    /// True when the AVX-512 code is in use.
    #[cfg(test)]
    fn is_avx512(&self) -> bool {
        #[cfg(target_arch = "x86_64")]
        return self.avx512.is_some();
        #[cfg(not(target_arch = "x86_64"))]
        false
    }
}

/// Transposes a 64 × 64 bit matrix in place: bit `c` of `a[r]` becomes bit `r` of `a[c]`.
/// Recursive block swaps (halves, quarters, … single bits). Vector `k` holds rows `k` and
/// `k + 32`, so the halves' swap is done in scalars while loading, and each later round swaps
/// whole two-lane vectors (`wide`) with constant shifts and no lane shuffles. Over pairs of
/// adjacent rows instead, every round shuffled lanes: 107–173 ns a transpose against 73 ns
/// (1 M dependent transposes on this machine), and the exact clique of the 3DMatch set took
/// 166 M instructions against 151 M.
fn transpose64(a: &mut [u64; 64]) {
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

#[cfg(target_arch = "x86_64")]
mod avx512 {
    use std::arch::x86_64::{
        __m512i, _mm512_gf2p8affine_epi64_epi8, _mm512_permutexvar_epi8, _mm512_set1_epi64,
        _mm512_shuffle_i64x2, _mm512_unpackhi_epi64, _mm512_unpacklo_epi64,
    };

    /// Proof that this CPU has AVX-512 F, BW and VBMI and GFNI: only [`Token::detect`] makes one.
    #[derive(Debug, Clone, Copy)]
    pub(super) struct Token(());

    impl Token {
        /// A token when this CPU (and its OS, for the 512-bit registers) runs the AVX-512 code.
        pub(super) fn detect() -> Option<Self> {
            let has = std::arch::is_x86_feature_detected!("avx512f")
                && std::arch::is_x86_feature_detected!("avx512bw")
                && std::arch::is_x86_feature_detected!("avx512vbmi")
                && std::arch::is_x86_feature_detected!("gfni");
            has.then_some(Self(()))
        }

        /// Transposes `a` in place with the AVX-512 code.
        pub(super) fn transpose(self, a: &mut [u64; 64]) {
            #[allow(unsafe_code)]
            // SAFETY: a `Token` exists only when `detect` found every feature that
            // `transpose_gfni` is compiled for.
            unsafe {
                transpose_gfni(a)
            }
        }
    }

    /// Byte permutation: byte `8b + i` of each vector takes byte `8(7 − i) + b`, so that word `b`
    /// holds the 8 × 8 block of rows `8j..8j + 8` (reversed, as the affine step wants them) and
    /// columns `8b..8b + 8`.
    const TO_BLOCKS: [u8; 64] = {
        let mut index = [0u8; 64];
        let mut k = 0;
        while k < 64 {
            let (b, i) = (k / 8, k % 8);
            index[k] = (8 * (7 - i) + b) as u8;
            k += 1;
        }
        index
    };

    /// Byte permutation: the 8 × 8 byte transpose of a vector (byte `8k + j` takes `8j + k`).
    const BYTE_TRANSPOSE: [u8; 64] = {
        let mut index = [0u8; 64];
        let mut k = 0;
        while k < 64 {
            index[k] = (8 * (k % 8) + k / 8) as u8;
            k += 1;
        }
        index
    };

    /// The transpose in three steps over eight vectors of eight rows each:
    /// 1. within each vector, gather each 8 × 8 bit block into one word (byte permute) and
    ///    transpose it (`gf2p8affineqb` of the block against the unit bytes `1 << k`: result byte
    ///    `k`, bit `i` is bit `k` of the block's byte `7 − i`);
    /// 2. transpose the 8 × 8 words across the vectors (unpacks and 128-bit lane shuffles);
    /// 3. within each vector, transpose the 8 × 8 bytes (byte permute).
    #[target_feature(enable = "avx512f,avx512bw,avx512vbmi,gfni")]
    fn transpose_gfni(a: &mut [u64; 64]) {
        let mut v: [__m512i; 8] = bytemuck::cast(*a);
        let to_blocks: __m512i = bytemuck::cast(TO_BLOCKS);
        let units = _mm512_set1_epi64(0x8040_2010_0804_0201_u64 as i64);
        for x in &mut v {
            *x = _mm512_gf2p8affine_epi64_epi8::<0>(units, _mm512_permutexvar_epi8(to_blocks, *x));
        }
        // Word b of vector j becomes word j of vector b.
        let lo = |x, y| _mm512_unpacklo_epi64(x, y);
        let hi = |x, y| _mm512_unpackhi_epi64(x, y);
        let (t0, t1, t2, t3) = (lo(v[0], v[1]), hi(v[0], v[1]), lo(v[2], v[3]), hi(v[2], v[3]));
        let (t4, t5, t6, t7) = (lo(v[4], v[5]), hi(v[4], v[5]), lo(v[6], v[7]), hi(v[6], v[7]));
        let even = |x, y| _mm512_shuffle_i64x2::<0b10_00_10_00>(x, y);
        let odd = |x, y| _mm512_shuffle_i64x2::<0b11_01_11_01>(x, y);
        let (s0, s1, s2, s3) = (even(t0, t2), odd(t0, t2), even(t1, t3), odd(t1, t3));
        let (s4, s5, s6, s7) = (even(t4, t6), odd(t4, t6), even(t5, t7), odd(t5, t7));
        let words = [
            even(s0, s4),
            even(s2, s6),
            even(s1, s5),
            even(s3, s7),
            odd(s0, s4),
            odd(s2, s6),
            odd(s1, s5),
            odd(s3, s7),
        ];
        let byte_transpose: __m512i = bytemuck::cast(BYTE_TRANSPOSE);
        for (x, w) in v.iter_mut().zip(words) {
            *x = _mm512_permutexvar_epi8(byte_transpose, w);
        }
        *a = bytemuck::cast(v);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_matrix(rng: &mut ChaCha8Rng) -> [u64; 64] {
        std::array::from_fn(|_| rng.random())
    }

    #[test]
    fn transpose_matches_the_definition() {
        let a = random_matrix(&mut ChaCha8Rng::seed_from_u64(1));
        let mut t = a;
        transpose64(&mut t);
        for (r, row) in a.iter().enumerate() {
            for (c, column) in t.iter().enumerate() {
                assert_eq!((row >> c) & 1, (column >> r) & 1, "({r}, {c})");
            }
        }
    }

    #[test]
    fn the_fastest_transpose_gives_the_portable_bits() {
        let transposer = Transposer::new();
        if !transposer.is_avx512() {
            // Straight to stderr: the test harness hides `eprintln!` of a passing test.
            use std::io::Write;
            let _ = writeln!(
                std::io::stderr(),
                "SKIPPED in part: this CPU lacks AVX-512 VBMI or GFNI, only the portable transpose ran"
            );
        }
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for round in 0..200 {
            let mut a = random_matrix(&mut rng);
            // Sparse, one-sided and single-bit-per-row matrices too.
            match round % 4 {
                1 => {
                    for (r, w) in a.iter_mut().enumerate() {
                        *w &= *w >> (r % 7 + 1);
                    }
                }
                2 => a[..32].fill(0),
                3 => {
                    for (r, w) in a.iter_mut().enumerate() {
                        *w = 1 << ((r * 7 + round) % 64);
                    }
                }
                _ => {}
            }
            let (mut fast, mut portable) = (a, a);
            transposer.apply(&mut fast);
            transpose64(&mut portable);
            assert_eq!(fast, portable, "round {round}");
        }
    }
}
