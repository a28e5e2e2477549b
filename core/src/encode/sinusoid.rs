//! The sinusoidal geometric embedding of a triplet (DESIGN §4).
//!
//! `g(s)` is 16 values: for the 8 frequencies `ω_i = 10000^(−i/8)`, `sin(ω_i s), cos(ω_i s)`
//! interleaved. A triplet embeds three scalars — the cosine of its xy angle and its two edge
//! lengths in metres — into 48 values. [`sin`] is a short polynomial rather than `libm::sinf`
//! (≈ 1,200 instructions on a Cortex-M4F, computed in f64): 48 sinusoids per triplet would
//! otherwise dominate the encoder.

use crate::graph::TripletGeometry;

/// Frequencies per scalar.
pub const FREQUENCIES: usize = 8;
/// Values per scalar.
pub const PER_SCALAR: usize = 2 * FREQUENCIES;
/// Values per triplet.
pub const TRIPLET_EMBEDDING: usize = 3 * PER_SCALAR;

/// `10000^(−i/8)` for i = 0..8 (exact decimal expansions rounded to f32).
pub const OMEGA: [f32; FREQUENCIES] =
    [1.0, 0.316_227_77, 0.1, 0.031_622_775, 0.01, 0.003_162_277_6, 0.001, 0.000_316_227_76];

/// `x − 2πn` in [−π, π] (2π split in two parts, Cody–Waite, so the reduction is exact for
/// |x| ≤ 1000); NaN for non-finite `x`.
fn reduce(x: f32) -> f32 {
    const TWO_PI_HI: f32 = 6.281_25;
    const TWO_PI_LO: f32 = 0.001_935_307_2;
    const INV_TWO_PI: f32 = 0.159_154_94;
    if !x.is_finite() {
        return f32::NAN;
    }
    let n = libm::roundf(x * INV_TWO_PI);
    (x - n * TWO_PI_HI) - n * TWO_PI_LO
}

/// `sin(r)` for r in [−π/2, π/2]: the Taylor polynomial to degree 11 (error < 6·10⁻⁸).
fn sin_poly(r: f32) -> f32 {
    let r2 = r * r;
    let p = 1.0
        + r2 * (-1.0 / 6.0
            + r2 * (1.0 / 120.0
                + r2 * (-1.0 / 5040.0 + r2 * (1.0 / 362_880.0 + r2 * (-1.0 / 39_916_800.0)))));
    r * p
}

/// `sin(x)` to within 2·10⁻⁶ for |x| ≤ 1000, using only `+ − ×` and rounding: reduction to
/// [−π, π], folding to [−π/2, π/2] by `sin(r) = sin(±π − r)`, then `sin_poly`.
pub fn sin(x: f32) -> f32 {
    const PI: f32 = core::f32::consts::PI;
    const HALF_PI: f32 = core::f32::consts::FRAC_PI_2;
    let mut r = reduce(x);
    if r > HALF_PI {
        r = PI - r;
    } else if r < -HALF_PI {
        r = -PI - r;
    }
    sin_poly(r)
}

/// `cos(x) = sin(π/2 − |r|)` after the same reduction (so no precision is lost adding π/2).
pub fn cos(x: f32) -> f32 {
    sin_poly(core::f32::consts::FRAC_PI_2 - libm::fabsf(reduce(x)))
}

/// `g(s)` into `out` (16 values).
pub fn embed_scalar(s: f32, out: &mut [f32; PER_SCALAR]) {
    for (pair, omega) in out.chunks_exact_mut(2).zip(OMEGA) {
        pair[0] = sin(omega * s);
        pair[1] = cos(omega * s);
    }
}

/// `[g(cos_xy) ‖ g(d_ij) ‖ g(d_ik)]` (48 values).
pub fn embed_triplet(geometry: &TripletGeometry) -> [f32; TRIPLET_EMBEDDING] {
    let mut out = [0.0; TRIPLET_EMBEDDING];
    for (chunk, s) in
        out.chunks_exact_mut(PER_SCALAR).zip([geometry.cos_xy, geometry.d_ij, geometry.d_ik])
    {
        let mut g = [0.0; PER_SCALAR];
        embed_scalar(s, &mut g);
        chunk.copy_from_slice(&g);
    }
    out
}
