//! The attention logits of one anchor: `⟨q, k_t⟩ · scale` for each of its triplets `t`.
//!
//! Every kernel gives the same bits: a logit is eight partial sums over the channels
//! `8m + lane` (m = 0..8 in order, from 0.0), combined as `((l0 + l1) + (l2 + l3)) +
//! ((l4 + l5) + (l6 + l7))`. The kernels differ only in how the compiler sees the loops:
//! - `by_key` reads each key in place. On a Cortex-M4 (scalar FPU) that is the cheapest
//!   (7.33 M instructions for the floor scene's encoding against 7.58 M for `in_groups`).
//!   On x86-64 LLVM vectorised it across four keys, gathering every channel from four rows
//!   768 bytes apart with one `insertps` per value.
//! - `in_groups` takes the keys four at a time, each first read into an f32 array, and LLVM
//!   then vectorises along the channels: the host's encoding of the 40-node pair went from
//!   0.84 to 0.71 ms (one key at a time with the array: 0.76 ms).

use super::QKV;
use super::encoder::TripletRow;

/// Partial sums of each logit.
const LANES: usize = 8;

/// `logits[t] = ⟨query, k_t⟩ · scale` for the triplet rows `rows` (f32 bits; the key is the
/// middle third of a row; `t < min(rows, logits)`), with this target's kernel. Always inlined
/// (as are the kernels it picks), so that a host's build of it for a wider vector unit
/// ([`super::kernels`]) compiles the whole kernel for that unit.
#[inline(always)]
pub fn logits_of(query: &TripletRow, rows: &[TripletRow], scale: f32, logits: &mut [f32]) {
    if cfg!(target_arch = "arm") {
        by_key(query, rows, scale, logits);
    } else {
        in_groups(query, rows, scale, logits);
    }
}

/// The eight partial sums combined in their fixed order.
#[inline(always)]
fn combine(l: &[f32; LANES]) -> f32 {
    ((l[0] + l[1]) + (l[2] + l[3])) + ((l[4] + l[5]) + (l[6] + l[7]))
}

/// [`logits_of`] one key at a time, read in place.
#[inline(always)]
fn by_key(query: &TripletRow, rows: &[TripletRow], scale: f32, logits: &mut [f32]) {
    for (o, row) in logits.iter_mut().zip(rows) {
        let mut lanes = [0.0f32; LANES];
        let (q_chunks, _) = query[..QKV].as_chunks::<LANES>();
        let (k_chunks, _) = row[QKV..2 * QKV].as_chunks::<LANES>();
        for (x, y) in q_chunks.iter().zip(k_chunks) {
            for l in 0..LANES {
                lanes[l] += f32::from_bits(x[l] as u32) * f32::from_bits(y[l] as u32);
            }
        }
        *o = combine(&lanes) * scale;
    }
}

/// [`logits_of`] four keys at a time, each read into an array first.
#[inline(always)]
fn in_groups(query: &TripletRow, rows: &[TripletRow], scale: f32, logits: &mut [f32]) {
    const KEYS: usize = 4;
    let q: [f32; QKV] = core::array::from_fn(|c| f32::from_bits(query[c] as u32));
    let (q_chunks, _) = q.as_chunks::<LANES>();
    for (out, group) in logits.chunks_mut(KEYS).zip(rows.chunks(KEYS)) {
        let mut lanes = [[0.0f32; LANES]; KEYS];
        for (lanes, row) in lanes.iter_mut().zip(group) {
            let k: [f32; QKV] = core::array::from_fn(|c| f32::from_bits(row[QKV + c] as u32));
            for (x, y) in q_chunks.iter().zip(k.as_chunks::<LANES>().0) {
                for l in 0..LANES {
                    lanes[l] += x[l] * y[l];
                }
            }
        }
        for (o, l) in out.iter_mut().zip(&lanes) {
            *o = combine(l) * scale;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_kernels_give_the_same_bits() {
        // A fixed LCG: values of both signs over seven decades, some exact zeros.
        let mut state = 0x9e37_79b9_u32;
        let mut next = move || {
            state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            let x = (state >> 8) as f32 / (1 << 24) as f32 - 0.5;
            let decade = [1e-3, 1e-2, 0.1, 1.0, 10.0, 100.0, 1e3][(state % 7) as usize];
            if state.is_multiple_of(17) { 0.0 } else { x * decade }
        };
        let mut rows = [[0i32; 3 * QKV]; 20];
        for v in rows.iter_mut().flatten() {
            *v = next().to_bits() as i32;
        }
        // Counts that fill no group, part of one, and every slot.
        for count in [1, 3, 7, 20] {
            let rows = &rows[..count];
            for query in rows {
                let (mut a, mut b) = ([0.0f32; 20], [0.0f32; 20]);
                by_key(query, rows, 0.125, &mut a);
                in_groups(query, rows, 0.125, &mut b);
                assert_eq!(a.map(f32::to_bits), b.map(f32::to_bits), "{count} triplets");
                assert!(a[..count].iter().any(|v| *v != 0.0));
            }
        }
    }
}
