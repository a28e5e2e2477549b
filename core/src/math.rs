//! Small numeric kernels shared by the matching layers.
//!
//! [`exp`] replaces `libm::expf` in the Sinkhorn and softmax loops: it uses only IEEE `+`, `×`
//! and bit operations, so it gives the same bits on x86-64 and thumbv7em, it vectorises, and it
//! costs a few dozen instructions on a Cortex-M4F instead of a library call. Why not a crate:
//! the fast-math crates found either use `std` intrinsics, differ per platform, or are not
//! `no_std`.

/// Below this `exp` returns 0 (the f32 normal range ends at `e^−87.34`).
const MIN_ARG: f32 = -87.3;
/// Above this `exp` saturates at `e^88.7 ≈ 3.3 · 10³⁸` (f32::MAX is `e^88.72`).
const MAX_ARG: f32 = 88.7;
/// Adding then subtracting 1.5 · 2²³ rounds an f32 of magnitude < 2²² to the nearest integer.
const ROUND: f32 = 12_582_912.0;

/// `e^x` with a relative error below 2·10⁻⁷ (≈ 2 ulp) on [−87.3, 88.7]; 0 below, `e^88.7`
/// above (NaN gives NaN).
///
/// Range reduction `x = n ln 2 + r`, `|r| ≤ ln 2 / 2`, with `ln 2` split in two parts
/// (Cody–Waite), then a degree-7 minimax polynomial for `e^r` (the Cephes `expf` coefficients)
/// and `2ⁿ` built from its exponent bits.
#[inline]
pub fn exp(x: f32) -> f32 {
    const LOG2_E: f32 = core::f32::consts::LOG2_E;
    const LN2_HI: f32 = 0.693_359_4;
    const LN2_LO: f32 = -2.121_944_4e-4;
    const P: [f32; 6] =
        [1.987_569_2e-4, 1.398_2e-3, 8.333_452e-3, 4.166_579_6e-2, 0.166_666_65, 0.5];
    let clamped = x.clamp(MIN_ARG, MAX_ARG);
    // `biased` holds n = round(x log₂e) in its low mantissa bits: n as a float and as an integer
    // without a float-to-int conversion (which does not vectorise).
    let biased = clamped * LOG2_E + ROUND;
    let n = biased - ROUND;
    let n_int = biased.to_bits() as i32 - ROUND.to_bits() as i32;
    let r = clamped - n * LN2_HI - n * LN2_LO;
    let mut p = P[0];
    for c in &P[1..] {
        p = p * r + *c;
    }
    let e_r = p * r * r + r + 1.0;
    // n ∈ [−126, 128]: split 2ⁿ in two factors so n = 128 stays finite before the product.
    let half = n_int >> 1;
    let scale_a = f32::from_bits(((half + 127) as u32) << 23);
    let scale_b = f32::from_bits(((n_int - half + 127) as u32) << 23);
    // Branch-free so the loops that call it vectorise: 0 below the range, saturated above.
    e_r * scale_a * scale_b * f32::from(u8::from(x >= MIN_ARG))
}

/// Lanes of the split sums: wide enough for 256-bit SIMD, summed in a fixed order.
const LANES: usize = 8;

/// `Σ exp(values_i − shift)`, summed in `LANES` fixed partial sums so the loop vectorises
/// while the result stays the same on every platform.
pub fn sum_exp(values: &[f32], shift: f32) -> f32 {
    sum_of(values, |v| exp(v - shift))
}

/// `Σ term(values_i)` in `LANES` fixed partial sums, summed in a fixed order: vectorises, and
/// gives the same bits on every platform (a sequential f32 sum does neither).
#[inline]
pub fn sum_of(values: &[f32], term: impl Fn(f32) -> f32) -> f32 {
    let mut lanes = [0.0f32; LANES];
    let (chunks, rest) = values.as_chunks::<LANES>();
    for chunk in chunks {
        for i in 0..LANES {
            lanes[i] += term(chunk[i]);
        }
    }
    for (lane, v) in lanes.iter_mut().zip(rest) {
        *lane += term(*v);
    }
    fold_lanes(lanes)
}

/// `Σ exp(values_i + offsets_i − shift)` over the shorter of the two slices, like [`sum_exp`].
pub fn sum_exp_offset(values: &[f32], offsets: &[f32], shift: f32) -> f32 {
    pair_sum(values, offsets, |v, o| exp(v + o - shift))
}

/// `Σ a_i · b_i` over the shorter of the two slices, like [`sum_exp`].
pub fn dot(a: &[f32], b: &[f32]) -> f32 {
    pair_sum(a, b, |x, y| x * y)
}

/// `Σ term(a_i, b_i)` over the shorter of the two slices in [`LANES`] fixed partial sums.
#[inline]
fn pair_sum(a: &[f32], b: &[f32], term: impl Fn(f32, f32) -> f32) -> f32 {
    let mut lanes = [0.0f32; LANES];
    let n = a.len().min(b.len());
    let ((a_chunks, a_rest), (b_chunks, b_rest)) =
        (a[..n].as_chunks::<LANES>(), b[..n].as_chunks::<LANES>());
    for (x, y) in a_chunks.iter().zip(b_chunks) {
        for i in 0..LANES {
            lanes[i] += term(x[i], y[i]);
        }
    }
    for ((lane, x), y) in lanes.iter_mut().zip(a_rest).zip(b_rest) {
        *lane += term(*x, *y);
    }
    fold_lanes(lanes)
}

fn fold_lanes([a, b, c, d, e, f, g, h]: [f32; LANES]) -> f32 {
    ((a + b) + (c + d)) + ((e + f) + (g + h))
}
