//! The optional `GTAB` section: the triplet projection's geometric term tabulated over its
//! scalar, so the encoder interpolates instead of evaluating sinusoids and 16-wide dot
//! products per channel (DESIGN §4's cost note).
//!
//! Body: `cos_entries u16 | distance_entries u16 | channels u16 | 0 u16 | distance_step_m f32`,
//! then i16 values, channel-minor: the cosine block (`cos_entries` rows at
//! `cos = −1 + 2n / (cos_entries − 1)`), then the first-neighbour distance block and the
//! second-neighbour distance block (`distance_entries` rows each, at `d = n · distance_step_m`
//! metres). Each value is `TRIG`'s block for that scalar times its quantized embedding, in the
//! units of the triplet accumulators (already divided by `2^shift_g`).

use crate::format::{FormatError, le};

/// Tag of the section.
pub const GEOMETRY_TAG: [u8; 4] = *b"GTAB";
/// Bytes before the values.
pub const GEOMETRY_HEADER_LEN: usize = 12;

/// Which scalar of a triplet a block of the table is indexed by.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GeometryBlock {
    /// The cosine of the triplet's xy angle, in [−1, 1].
    Cos,
    /// The distance anchor → first neighbour `j`, metres.
    FirstDistance,
    /// The distance anchor → second neighbour `k`, metres.
    SecondDistance,
}

/// A checked `GTAB` section.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GeometryTable<'a> {
    cos_entries: usize,
    distance_entries: usize,
    channels: usize,
    distance_step_m: f32,
    values: &'a [u8],
}

impl<'a> GeometryTable<'a> {
    /// Bytes of a body with these sizes.
    pub fn body_len(cos_entries: usize, distance_entries: usize, channels: usize) -> usize {
        GEOMETRY_HEADER_LEN + 2 * channels * (cos_entries + 2 * distance_entries)
    }

    pub(crate) fn parse(body: &'a [u8], channels_expected: usize) -> Result<Self, FormatError> {
        let bad = FormatError::BadSection { tag: GEOMETRY_TAG };
        let cos_entries = usize::from(le::u16_at(body, 0));
        let distance_entries = usize::from(le::u16_at(body, 2));
        let channels = usize::from(le::u16_at(body, 4));
        let distance_step_m = le::f32_at(body, 8);
        if cos_entries < 2
            || distance_entries < 2
            || !(distance_step_m.is_finite() && distance_step_m > 0.0)
            || body.len() != Self::body_len(cos_entries, distance_entries, channels)
        {
            return Err(bad);
        }
        if channels != channels_expected {
            return Err(FormatError::ShapeMismatch { tag: GEOMETRY_TAG });
        }
        let values = body.get(GEOMETRY_HEADER_LEN..).ok_or(bad)?;
        Ok(Self { cos_entries, distance_entries, channels, distance_step_m, values })
    }

    /// Rows of the cosine block.
    pub fn cos_entries(&self) -> usize {
        self.cos_entries
    }

    /// Rows of each distance block.
    pub fn distance_entries(&self) -> usize {
        self.distance_entries
    }

    /// Metres between two rows of a distance block.
    pub fn distance_step_m(&self) -> f32 {
        self.distance_step_m
    }

    /// Values per row (the triplet projection's output channels).
    pub fn channels(&self) -> usize {
        self.channels
    }

    /// Rows of `block`.
    pub fn entries(&self, block: GeometryBlock) -> usize {
        match block {
            GeometryBlock::Cos => self.cos_entries,
            _ => self.distance_entries,
        }
    }

    /// Row `n` of `block`: `channels` i16, little-endian (empty when out of range).
    pub fn row(&self, block: GeometryBlock, n: usize) -> &'a [u8] {
        let first = match block {
            GeometryBlock::Cos => 0,
            GeometryBlock::FirstDistance => self.cos_entries,
            GeometryBlock::SecondDistance => self.cos_entries + self.distance_entries,
        };
        if n >= self.entries(block) {
            return &[];
        }
        let start = 2 * self.channels * (first + n);
        self.values.get(start..start + 2 * self.channels).unwrap_or(&[])
    }
}
