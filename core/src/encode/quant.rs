//! Fixed-point arithmetic of the int8 layers, as TFLite Micro defines it (gemmlowp).

/// `round(a · b / 2³¹)` with saturation: the high half of the doubled product.
#[inline]
pub fn saturating_rounding_doubling_high_mul(a: i32, b: i32) -> i32 {
    if a == i32::MIN && b == i32::MIN {
        return i32::MAX;
    }
    let ab = i64::from(a) * i64::from(b);
    let nudge = if ab >= 0 { 1i64 << 30 } else { 1 - (1i64 << 30) };
    ((ab + nudge) / (1i64 << 31)) as i32
}

/// `x / 2^exponent` rounded to nearest, ties away from zero (`exponent` in 0..=31).
#[inline]
pub fn rounding_divide_by_pot(x: i32, exponent: u32) -> i32 {
    let exponent = exponent.min(31);
    let mask = ((1i64 << exponent) - 1) as i32;
    let remainder = x & mask;
    let threshold = (mask >> 1) + i32::from(x < 0);
    (x >> exponent) + i32::from(remainder > threshold)
}

/// `x · multiplier · 2^shift / 2³¹`, rounded (the requantization of one accumulator).
#[inline]
pub fn multiply_by_quantized_multiplier(x: i32, multiplier: i32, shift: i8) -> i32 {
    let left = u32::try_from(shift.max(0)).unwrap_or(0).min(30);
    let right = u32::try_from((-i32::from(shift)).max(0)).unwrap_or(0);
    let scaled = x.saturating_mul(1 << left);
    rounding_divide_by_pot(saturating_rounding_doubling_high_mul(scaled, multiplier), right)
}

/// An accumulator requantized and clamped to int8.
#[inline]
pub fn requantize_i8(acc: i32, multiplier: i32, shift: i8) -> i8 {
    multiply_by_quantized_multiplier(acc, multiplier, shift).clamp(-128, 127) as i8
}

/// `Σ w_i · x_i` over int8 weights (stored as bytes) and integer inputs.
#[inline]
pub fn dot(weights: &[u8], inputs: impl IntoIterator<Item = i32>) -> i32 {
    weights.iter().zip(inputs).fold(0i32, |acc, (&w, x)| acc.wrapping_add(i32::from(w as i8) * x))
}

/// Lanes of the dot products: 16 independent i32 sums, added in a fixed order at the end.
const DOT_LANES: usize = 16;

/// `Σ w_i · x_i` over int8 weights (stored as bytes) and inputs that fit in i16.
///
/// Sixteen independent lanes widened to i16 before the multiply: the shape of SIMD
/// multiply-add (`pmaddwd` on x86-64, `SMLAD` on Cortex-M4), which the compiler's SLP
/// vectoriser finds; a plain reduction loop stays scalar on baseline x86-64.
#[inline]
fn dot_lanes<T: Copy + Into<i16>>(weights: &[u8], inputs: &[T]) -> i32 {
    let mut lanes = [0i32; DOT_LANES];
    let (w_chunks, w_rest) = weights.as_chunks::<DOT_LANES>();
    let (x_chunks, x_rest) = inputs.as_chunks::<DOT_LANES>();
    for (w, x) in w_chunks.iter().zip(x_chunks) {
        let w16: [i16; DOT_LANES] = w.map(|v| i16::from(v as i8));
        let x16: [i16; DOT_LANES] = x.map(Into::into);
        for k in 0..DOT_LANES {
            lanes[k] = lanes[k].wrapping_add(i32::from(w16[k]) * i32::from(x16[k]));
        }
    }
    let mut acc = lanes.iter().fold(0i32, |s, &v| s.wrapping_add(v));
    for (&w, &x) in w_rest.iter().zip(x_rest) {
        acc = acc.wrapping_add(i32::from(w as i8) * i32::from(x.into()));
    }
    acc
}

/// `Σ w_i · x_i` over int8 weights (stored as bytes) and int8 inputs.
#[inline]
pub fn dot_i8(weights: &[u8], inputs: &[i8]) -> i32 {
    dot_lanes(weights, inputs)
}

/// `Σ w_i · x_i` over int8 weights and int16 inputs.
#[inline]
pub fn dot_i16(weights: &[u8], inputs: &[i16]) -> i32 {
    dot_lanes(weights, inputs)
}

/// `round(x)` (ties away from zero) saturated to `[lo, hi]`, NaN → 0: the same integer as
/// `libm::roundf(x)` saturated, without its bit manipulation (≈ 40 instructions a call on a
/// Cortex-M4). Clamping first keeps `|c| < 2²⁴`, where `c − trunc(c)` is exact.
#[inline]
fn round_clamped(x: f32, lo: i32, hi: i32) -> i32 {
    let c = x.clamp(lo as f32, hi as f32);
    let truncated = c as i32;
    let fraction = c - truncated as f32;
    truncated + i32::from(fraction >= 0.5) - i32::from(fraction <= -0.5)
}

/// `round(x)` to the nearest integer, ties away from zero, saturated to i16 (NaN → 0).
#[inline]
pub fn round_i16(x: f32) -> i16 {
    round_clamped(x, i32::from(i16::MIN), i32::from(i16::MAX)) as i16
}

/// `round(x)` saturated to i8 (NaN → 0).
#[inline]
pub fn round_i8(x: f32) -> i8 {
    round_clamped(x, i32::from(i8::MIN), i32::from(i8::MAX)) as i8
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The reference: libm's `roundf`, saturated by `as`.
    fn reference(x: f32) -> (i16, i8) {
        (libm::roundf(x) as i16, libm::roundf(x) as i8)
    }

    #[test]
    fn rounding_equals_roundf_on_edges_and_a_sweep() {
        let edges = [
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.5,
            -1.5,
            2.5,
            0.499_999_97,
            -0.499_999_97,
            126.5,
            127.5,
            -128.5,
            -127.5,
            32_766.5,
            32_767.5,
            -32_768.5,
            1e9,
            -1e9,
            8_388_607.5,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
            f32::MAX,
            f32::MIN,
            f32::MIN_POSITIVE,
        ];
        // Every f32 bit pattern with a stride coprime to 2³²: 4.3 M values of all exponents
        // (all 2³² patterns agree too: 35 s in release, run by hand).
        let sweep = (0..u32::MAX / 997).map(|i| f32::from_bits(i.wrapping_mul(997)));
        for x in edges.into_iter().chain(sweep) {
            assert_eq!((round_i16(x), round_i8(x)), reference(x), "x = {x:e} ({:#x})", x.to_bits());
        }
    }
}
