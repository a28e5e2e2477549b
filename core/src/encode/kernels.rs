//! The encoder's two hottest kernels behind a table that a host may replace, once, with
//! builds of the same functions for a wider vector unit (the host's AVX2 build, chosen at run
//! time on x86-64 CPUs that have it).
//!
//! Every kernel of the table must give the portable kernel's bits (for logits: on every input
//! that is not NaN; NaN payloads are unspecified, and the encoder rounds a NaN to 0 either way).
//! Builds of the core's own kernels for any vector width do by construction: the
//! matrix-vector product sums wrapping integers, and the logits keep a fixed order of f32
//! additions per key (Rust never fuses a multiply and an add). The host's test compares its
//! build with the portable one. The firmware, which installs nothing, calls the portable
//! kernels through the table too: one atomic load and one indirect call per kernel call (a
//! version that called them directly on 32-bit Arm saved 2.8 k of the floor scene's 7.28 M
//! encode instructions on the Cortex-M4, not worth a second path).
//!
//! The table is a write-once global ([`once_cell::race::OnceRef`], no `unsafe` here): it only
//! changes how fast the same bits come out, so no caller needs to know which table is in use.

use once_cell::race::OnceRef;

use super::encoder::TripletRow;
use super::quant::PackedInputs;

/// The replaceable kernels. Each must give its portable kernel's bits, with the same length
/// rules.
#[derive(Debug, Clone, Copy)]
pub struct Kernels {
    /// As [`super::quant::matvec_64`]: `out[c] = Σ_i w[c][i] · x[i]` over 64-input int8 rows
    /// for every `c < out.len()`, 0 for rows missing from the weights.
    pub matvec_64: fn(&[u8], &PackedInputs, &mut [i32]),
    /// As [`super::logits::logits_of`]: `logits[t] = ⟨query, k_t⟩ · scale` for
    /// `t < min(rows, logits)`, the rest of `logits` untouched.
    pub logits: fn(&TripletRow, &[TripletRow], f32, &mut [f32]),
}

/// This target's portable kernels.
pub static PORTABLE: Kernels =
    Kernels { matvec_64: super::quant::matvec_64, logits: super::logits::logits_of };

static INSTALLED: OnceRef<'static, Kernels> = OnceRef::new();

/// Makes `kernels` the encoder's for the rest of the program; false (and nothing changes) when
/// a table was installed before. `kernels` must give [`PORTABLE`]'s bits (see [`Kernels`]):
/// every encoding of the program runs on it.
pub fn install(kernels: &'static Kernels) -> bool {
    INSTALLED.set(kernels).is_ok()
}

/// The kernels in use: the installed table, else [`PORTABLE`].
#[inline]
pub fn active() -> &'static Kernels {
    INSTALLED.get().unwrap_or(&PORTABLE)
}

/// The encoder's matrix-vector product: [`Kernels::matvec_64`] of the kernels in use.
#[inline(always)]
pub(crate) fn matvec_64(weights: &[u8], x: &PackedInputs, out: &mut [i32]) {
    (active().matvec_64)(weights, x, out);
}

/// The encoder's attention logits: [`Kernels::logits`] of the kernels in use.
#[inline(always)]
pub(crate) fn logits(query: &TripletRow, rows: &[TripletRow], scale: f32, logits: &mut [f32]) {
    (active().logits)(query, rows, scale, logits);
}
