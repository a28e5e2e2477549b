//! The geometric term of the triplet projection, `TRIG · g(s)` for each scalar `s` of a
//! triplet: from the weights' table (`GTAB`) by linear interpolation when the scalar lies on
//! it, otherwise from the quantized sinusoids and `TRIG` itself.
//!
//! DESIGN §4's cost note: each block of `TRIG` sees one scalar only, so its 192 outputs are a
//! function of that scalar. Tabulated at 1/8 steps of the cosine and 12.5 cm steps of the
//! distances, interpolation stays within 5.5·10⁻⁴ of the largest value of the shipped model
//! and replaces 16 multiply-adds plus the sinusoids per channel and scalar by one lerp.

use sgreg_weights::{GeometryBlock, GeometryTable, Linear, Model};

use super::QKV;
use super::encoder::TripletRow;
use super::quant::{dot_i16, round_i16, rounding_divide_by_pot};
use super::sinusoid::{PER_SCALAR, embed_scalar};

/// Rows of the cosine block the host writes: steps of 1/8 over [−1, 1].
pub const COS_ENTRIES: usize = 17;
/// Metres between two rows of a distance block the host writes.
pub const DISTANCE_STEP_M: f32 = 0.125;
/// Rows of each distance block the host writes: 0 to 10 m (longer edges use `TRIG`).
pub const DISTANCE_ENTRIES: usize = 81;
/// Interpolation weights are in units of 2⁻⁸.
const FRACTION_BITS: u32 = 8;

/// How the term of one scalar is evaluated.
///
/// `Exact` comes first with tag 0 (`repr(u8)`), so `Exact([0; 16])`, the encoder scratch's
/// initial value, is all zero bytes and a firmware's scratch stays in `.bss` rather than
/// taking its size again in flash as `.data`.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(u8)]
pub(crate) enum Term {
    /// Off the table, or no table: the quantized embedding, multiplied by `TRIG`.
    Exact([i16; PER_SCALAR]),
    /// `fraction / 256` of the way from table row `row` to row `row + 1`.
    Table {
        /// The lower row.
        row: usize,
        /// 0..=256.
        fraction: i32,
    },
}

/// A [`Term`] with its table rows looked up (for the channel loop).
#[derive(Debug, Clone, Copy)]
pub(crate) enum Source<'a> {
    Table { lower: &'a [u8], upper: &'a [u8], fraction: i32 },
    Exact(&'a [i16; PER_SCALAR]),
}

/// Column offset of `block` in a row of `TRIG`.
pub(crate) fn trig_offset(block: GeometryBlock) -> usize {
    match block {
        GeometryBlock::Cos => 0,
        GeometryBlock::FirstDistance => PER_SCALAR,
        GeometryBlock::SecondDistance => 2 * PER_SCALAR,
    }
}

/// `g(s)` quantized to i16 at `unit`.
fn quantized_embedding(s: f32, unit: f32) -> [i16; PER_SCALAR] {
    let mut g = [0.0; PER_SCALAR];
    embed_scalar(s, &mut g);
    g.map(|v| round_i16(v / unit))
}

/// The scalar at row `n` of `block` for a table with `cos_entries` cosine rows and distance
/// rows `distance_step_m` apart.
pub fn row_scalar(block: GeometryBlock, n: usize, cos_entries: usize, distance_step_m: f32) -> f32 {
    match block {
        GeometryBlock::Cos => -1.0 + 2.0 * n as f32 / cos_entries.saturating_sub(1).max(1) as f32,
        _ => n as f32 * distance_step_m,
    }
}

/// The exact term of channel `c` for the quantized embedding `g`: `TRIG`'s block times `g`,
/// divided by `2^shift_g` (rounded), in the units of the triplet accumulators.
#[inline]
fn exact_value(trig_block: &[u8], g: &[i16; PER_SCALAR], shift_g: u32) -> i32 {
    rounding_divide_by_pot(dot_i16(trig_block, g), shift_g)
}

/// Channel `c` of `block`'s exact term at scalar `s` for `model`: what the host writes into
/// the table (`None` when it does not fit in i16 or `c` is not a channel).
pub fn exact_term(model: &Model<'_>, block: GeometryBlock, s: f32, c: usize) -> Option<i16> {
    let shift_g = u32::from(model.dims.shift_g);
    let g_unit = model.dims.x0_scale / (1u32 << shift_g) as f32;
    let offset = trig_offset(block);
    let row = model.layer(sgreg_weights::LayerId::TriG).row(c);
    let block_row = row.get(offset..offset + PER_SCALAR)?;
    i16::try_from(exact_value(block_row, &quantized_embedding(s, g_unit), shift_g)).ok()
}

/// Where `s` falls in `block` of `table` (NaN and scalars off the table: exact).
pub(crate) fn term(
    table: Option<&GeometryTable<'_>>,
    block: GeometryBlock,
    s: f32,
    g_unit: f32,
) -> Term {
    if let Some(table) = table {
        let x = match block {
            GeometryBlock::Cos => (s + 1.0) * 0.5 * (table.cos_entries() - 1) as f32,
            _ => s / table.distance_step_m(),
        };
        let last = table.entries(block) - 1;
        if (0.0..=last as f32).contains(&x) {
            let row = (x as usize).min(last - 1);
            let fraction = i32::from(round_i16((x - row as f32) * (1 << FRACTION_BITS) as f32));
            return Term::Table { row, fraction };
        }
    }
    Term::Exact(quantized_embedding(s, g_unit))
}

impl Term {
    /// This term with its rows looked up in `table` (rows missing give zeros).
    pub(crate) fn source<'a>(
        &'a self,
        table: Option<&GeometryTable<'a>>,
        block: GeometryBlock,
    ) -> Source<'a> {
        match (self, table) {
            (Self::Table { row, fraction }, Some(t)) => Source::Table {
                lower: t.row(block, *row),
                upper: t.row(block, row + 1),
                fraction: *fraction,
            },
            (Self::Table { .. }, None) => Source::Table { lower: &[], upper: &[], fraction: 0 },
            (Self::Exact(g), _) => Source::Exact(g),
        }
    }
}

impl Source<'_> {
    /// The term of every channel plus `plus`, into `out` (one per channel of `tri_g`), in the
    /// units of the triplet accumulators (wrapping sums); `block` says which columns of
    /// `tri_g` the exact path reads.
    pub(crate) fn write_row_plus(
        &self,
        tri_g: &Linear<'_>,
        block: GeometryBlock,
        shift_g: u32,
        plus: &TripletRow,
        out: &mut TripletRow,
    ) {
        match self {
            Self::Table { lower, upper, fraction } => {
                // Full rows as fixed-size arrays, so the loop has one known length; rows missing
                // from the table add nothing.
                let (Some(lower), Some(upper)) = (full_row(lower), full_row(upper)) else {
                    *out = *plus;
                    return;
                };
                for (((o, p), a), b) in out.iter_mut().zip(plus).zip(lower).zip(upper) {
                    let (a, b) =
                        (i32::from(i16::from_le_bytes(*a)), i32::from(i16::from_le_bytes(*b)));
                    // Round half up: (b − a) · fraction fits easily in i32.
                    let step = ((b - a) * fraction + (1 << (FRACTION_BITS - 1))) >> FRACTION_BITS;
                    *o = (a + step).wrapping_add(*p);
                }
            }
            Self::Exact(g) => {
                let offset = trig_offset(block);
                for (c, (o, p)) in out.iter_mut().zip(plus).enumerate() {
                    let row = tri_g.row(c);
                    let columns = row.get(offset..offset + PER_SCALAR).unwrap_or(&[]);
                    *o = exact_value(columns, g, shift_g).wrapping_add(*p);
                }
            }
        }
    }
}

/// A table row as `3 · QKV` little-endian i16 (`None` when shorter).
fn full_row(row: &[u8]) -> Option<&[[u8; 2]; 3 * QKV]> {
    row.as_chunks::<2>().0.first_chunk::<{ 3 * QKV }>()
}
