//! The encoder's kernels chosen at run time. On an x86-64 CPU with AVX2 (pulp's `V3` level:
//! AVX2, FMA, BMI1/2, …) the core's own kernels are built for it and installed in the core's
//! table ([`sgreg_core::encode::kernels`]); elsewhere the portable build stays. The host binary
//! itself keeps targeting x86-64-v2, so it still runs on x86 companion boards without AVX2.
//!
//! The AVX2 build is the core's code, inlined into a function compiled for AVX2: the same
//! wrapping integer sums and the same f32 operations in the same order (nothing is fused), so
//! the same bits; a test below compares the two on seeded inputs.
//!
//! Written here with `pulp` (the crate that guards the feature detection and the call into
//! code compiled for more features), which keeps `unsafe` out of this crate's code.

use sgreg_core::encode::kernels::{Kernels, PORTABLE, active, install};

/// Installs the fastest kernels this CPU runs and names the kernels in use afterwards:
/// `"avx2"` or `"portable"`. Only the first install of a program counts; loading weights
/// ([`crate::learned::LearnedModel`]) and the `sgreg` binary's start call this.
pub fn install_fastest() -> &'static str {
    if let Some((_, kernels)) = fastest() {
        install(kernels);
    }
    in_use()
}

/// The name of the kernels in use: `"avx2"`, `"portable"`, or `"other"` (a table installed
/// by someone else).
pub fn in_use() -> &'static str {
    let kernels = active();
    match fastest() {
        Some((name, fastest)) if std::ptr::eq(kernels, fastest) => name,
        _ if std::ptr::eq(kernels, &PORTABLE) => "portable",
        _ => "other",
    }
}

/// The kernels for a wider vector unit this CPU has, if any.
fn fastest() -> Option<(&'static str, &'static Kernels)> {
    #[cfg(target_arch = "x86_64")]
    if pulp::x86::V3::try_new().is_some() {
        return Some(("avx2", &x86::V3_KERNELS));
    }
    None
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use pulp::x86::V3;
    use sgreg_core::encode::TripletRow;
    use sgreg_core::encode::kernels::{Kernels, PORTABLE};
    use sgreg_core::encode::quant::PackedInputs;

    /// The core's kernels built for AVX2. Each checks the CPU again (pulp caches the
    /// detection) and falls back to the portable kernel, so the table is safe anywhere.
    pub(super) static V3_KERNELS: Kernels = Kernels { matvec_64, logits };

    fn matvec_64(weights: &[u8], x: &PackedInputs, out: &mut [i32]) {
        match V3::try_new() {
            Some(simd) => simd.vectorize(|| sgreg_core::encode::quant::matvec_64(weights, x, out)),
            None => (PORTABLE.matvec_64)(weights, x, out),
        }
    }

    fn logits(query: &TripletRow, rows: &[TripletRow], scale: f32, logits: &mut [f32]) {
        match V3::try_new() {
            Some(simd) => {
                simd.vectorize(|| sgreg_core::encode::logits::logits_of(query, rows, scale, logits))
            }
            None => (PORTABLE.logits)(query, rows, scale, logits),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sgreg_core::encode::TripletRow;

    /// A fixed LCG over u32.
    fn lcg(state: &mut u32) -> u32 {
        *state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
        *state
    }

    #[test]
    fn the_fastest_kernels_give_the_portable_bits() {
        let Some((name, fastest)) = fastest() else {
            // CI's and the development machines' CPUs have AVX2; a machine without it has
            // only the portable kernels, and nothing to compare.
            eprintln!("no wider kernels on this CPU: nothing to compare");
            return;
        };
        let mut state = 0x2545_f491;
        // Matrix-vector products: full-range int8 weights and i16 input pairs, with rows
        // missing past the weights (their outputs are 0).
        for rows in [0usize, 1, 3, 64, 192] {
            let weights: Vec<u8> = (0..rows * 64).map(|_| lcg(&mut state) as u8).collect();
            let x: [u32; 32] = std::array::from_fn(|_| lcg(&mut state));
            let (mut a, mut b) = (vec![7i32; rows + 5], vec![7i32; rows + 5]);
            (PORTABLE.matvec_64)(&weights, &x, &mut a);
            (fastest.matvec_64)(&weights, &x, &mut b);
            assert_eq!(a, b, "{name}, {rows} rows");
        }
        // Logits: f32 bits of both signs over seven decades, some zeros, 0 to 37 keys.
        let mut value = || {
            let r = lcg(&mut state);
            let x = (r >> 8) as f32 / (1 << 24) as f32 - 0.5;
            let decade = [1e-3, 1e-2, 0.1, 1.0, 10.0, 100.0, 1e3][(r % 7) as usize];
            if r.is_multiple_of(17) { 0 } else { (x * decade).to_bits() as i32 }
        };
        for keys in [0usize, 1, 4, 5, 37] {
            let rows: Vec<TripletRow> =
                (0..keys).map(|_| std::array::from_fn(|_| value())).collect();
            let query: TripletRow = std::array::from_fn(|_| value());
            let (mut a, mut b) = (vec![0f32; keys], vec![0f32; keys]);
            (PORTABLE.logits)(&query, &rows, 0.125, &mut a);
            (fastest.logits)(&query, &rows, 0.125, &mut b);
            let bits = |v: &[f32]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&a), bits(&b), "{name}, {keys} keys");
        }
    }
}
