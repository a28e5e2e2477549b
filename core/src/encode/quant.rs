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
/// Sixteen independent lanes widened to i16 before the multiply, which the compiler's SLP
/// vectoriser finds (a plain reduction loop stays scalar on baseline x86-64); for the
/// 16-value blocks of the geometric term. Over a length known only at run time LLVM
/// multiplies in i32 (`pmulld`): the 64-input rows use [`dot_row_64`].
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

/// `Σ w_i · x_i` over int8 weights and int16 inputs.
#[inline]
pub fn dot_i16(weights: &[u8], inputs: &[i16]) -> i32 {
    dot_lanes(weights, inputs)
}

/// Inputs per row of [`matvec_64`].
pub const MATVEC_INPUTS: usize = 64;

/// 64 inputs widened to i16 and packed two per word (even index in the low half): loaded once
/// per anchor or node, then shared by every row of [`matvec_64`].
pub type PackedInputs = [u32; MATVEC_INPUTS / 2];

/// `x` packed for [`matvec_64`].
#[inline]
pub fn pack_inputs<T: Copy + Into<i16>>(x: &[T; MATVEC_INPUTS]) -> PackedInputs {
    core::array::from_fn(|k| {
        let (lo, hi) = (x[2 * k].into(), x[2 * k + 1].into());
        u32::from(lo as u16) | (u32::from(hi as u16) << 16)
    })
}

/// `acc + w0 · low(pair) + w1 · high(pair)`: one 16-bit multiply-accumulate per weight
/// (`SMLABB` / `SMLATB` on a Cortex-M4) after a sign-extending byte load.
#[inline(always)]
fn mac_pair(acc: i32, w0: u8, w1: u8, pair: u32) -> i32 {
    acc.wrapping_add(i32::from(w0 as i8) * i32::from(pair as u16 as i16))
        .wrapping_add(i32::from(w1 as i8) * ((pair as i32) >> 16))
}

/// `out[c] = Σ_i w[c][i] · x[i]` over the int8 rows of `weights` (row-major, 64 per row) for
/// `c < out.len()`; rows missing from `weights` give 0.
///
/// The sums are exact wrapping integers, so every kernel gives the same bits; each target
/// gets the faster one: [`matvec_64_paired`] on Arm, where it takes about 2.3 instructions per
/// multiply-add on a Cortex-M4 against about 5.5 for a row-by-row kernel (measured in QEMU),
/// and [`matvec_64_rows`] elsewhere, whose rows of (even, odd) pairs become `pmaddwd` on
/// x86-64: about 30 instructions per 64-input row (the paired kernel is 1.5× slower there).
/// Always inlined (as are the kernels it picks), so that a host's build of it for a wider
/// vector unit ([`super::kernels`]) compiles the whole kernel for that unit. The encoder
/// reaches it only through the kernel table, so it is built once per target all the same.
#[inline(always)]
pub fn matvec_64(weights: &[u8], x: &PackedInputs, out: &mut [i32]) {
    if cfg!(target_arch = "arm") {
        matvec_64_paired(weights, x, out);
    } else {
        matvec_64_rows(weights, x, out);
    }
}

/// `Σ w_i · x_i` over one full row of 64: eight i32 lanes, each adding the products of one
/// adjacent (even, odd) pair per step — the exact shape of `pmaddwd`, which LLVM then emits
/// (with a dynamic length it multiplied in i32 with `pmulld`, about twice the instructions).
#[inline(always)]
fn dot_row_64(row: &[u8; MATVEC_INPUTS], inputs: &[i16; MATVEC_INPUTS]) -> i32 {
    const LANES: usize = 8;
    let mut lanes = [0i32; LANES];
    let (w_chunks, _) = row.as_chunks::<{ 2 * LANES }>();
    let (x_chunks, _) = inputs.as_chunks::<{ 2 * LANES }>();
    for (w, x) in w_chunks.iter().zip(x_chunks) {
        for k in 0..LANES {
            let even = i32::from(w[2 * k] as i8) * i32::from(x[2 * k]);
            let odd = i32::from(w[2 * k + 1] as i8) * i32::from(x[2 * k + 1]);
            lanes[k] = lanes[k].wrapping_add(even.wrapping_add(odd));
        }
    }
    lanes.iter().fold(0i32, |s, &v| s.wrapping_add(v))
}

/// [`matvec_64`] one row at a time with `dot_row_64`.
#[inline(always)]
pub fn matvec_64_rows(weights: &[u8], x: &PackedInputs, out: &mut [i32]) {
    let inputs: [i16; MATVEC_INPUTS] =
        core::array::from_fn(|i| (x[i / 2] >> (16 * (i % 2))) as u16 as i16);
    let (rows, _) = weights.as_chunks::<MATVEC_INPUTS>();
    for (c, o) in out.iter_mut().enumerate() {
        *o = rows.get(c).map_or(0, |row| dot_row_64(row, &inputs));
    }
}

/// [`matvec_64`] four rows per pass, sharing each load of an input pair.
#[inline(always)]
pub fn matvec_64_paired(weights: &[u8], x: &PackedInputs, out: &mut [i32]) {
    const ROWS: usize = 4;
    let (row_groups, _) = weights.as_chunks::<{ ROWS * MATVEC_INPUTS }>();
    let (out_groups, _) = out.as_chunks_mut::<ROWS>();
    let paired = ROWS * out_groups.len().min(row_groups.len());
    for (rows, o) in row_groups.iter().zip(out_groups.iter_mut()) {
        let (r01, r23) = rows.split_at(2 * MATVEC_INPUTS);
        let (r0, r1) = r01.split_at(MATVEC_INPUTS);
        let (r2, r3) = r23.split_at(MATVEC_INPUTS);
        let w = [r0, r1, r2, r3].map(|r| r.as_chunks::<2>().0);
        let mut acc = [0i32; ROWS];
        for (k, &pair) in x.iter().enumerate() {
            for (a, row) in acc.iter_mut().zip(&w) {
                if let Some(p) = row.get(k) {
                    *a = mac_pair(*a, p[0], p[1], pair);
                }
            }
        }
        *o = acc;
    }
    // Rows past the last group of four, and rows missing from `weights` (0).
    for (c, o) in out.iter_mut().enumerate().skip(paired) {
        let row = weights.get(c * MATVEC_INPUTS..(c + 1) * MATVEC_INPUTS).unwrap_or(&[]);
        let (w, _) = row.as_chunks::<2>();
        *o = w.iter().zip(x).fold(0, |acc, (p, &pair)| mac_pair(acc, p[0], p[1], pair));
    }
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

    #[test]
    fn both_matvec_kernels_equal_plain_dot_products() {
        // A fixed LCG: full-range bytes, including -128 (the kernels must not assume ±127).
        let mut state = 0x2545_f491_u32;
        let mut next = move || {
            state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (state >> 24) as u8
        };
        let weights: [u8; 7 * MATVEC_INPUTS] = core::array::from_fn(|_| next());
        let x8: [i8; MATVEC_INPUTS] = core::array::from_fn(|_| next() as i8);
        let x16: [i16; MATVEC_INPUTS] =
            core::array::from_fn(|_| i16::from_le_bytes([next(), next()]));
        for packed in [pack_inputs(&x8), pack_inputs(&x16)] {
            let unpacked: [i16; MATVEC_INPUTS] =
                core::array::from_fn(|i| (packed[i / 2] >> (16 * (i % 2))) as u16 as i16);
            // 7 rows into 8 outputs: an odd row and a row missing from the weights.
            let expected: [i32; 8] = core::array::from_fn(|c| {
                let row = weights.get(c * MATVEC_INPUTS..(c + 1) * MATVEC_INPUTS);
                row.map_or(0, |row| {
                    row.iter().zip(unpacked).map(|(&w, x)| i32::from(w as i8) * i32::from(x)).sum()
                })
            });
            let (mut paired, mut rows) = ([0; 8], [0; 8]);
            matvec_64_paired(&weights, &packed, &mut paired);
            matvec_64_rows(&weights, &packed, &mut rows);
            assert_eq!(paired, expected);
            assert_eq!(rows, expected);
        }
        assert_eq!(pack_inputs(&x8)[0] as u16 as i16, i16::from(x8[0]));
    }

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
