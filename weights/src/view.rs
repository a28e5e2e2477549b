//! Zero-copy views of the sections of a checked weights blob.

use crate::format::{FormatError, digest, le, payload, section};
use crate::geometry::{GEOMETRY_TAG, GeometryTable};

/// The model's dimensions (`DIMS` section, 28 bytes).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dims {
    /// Width of x⁰ (published 64).
    pub x0: usize,
    /// Hidden width of the box MLP (16).
    pub box_hidden: usize,
    /// Output width of the box MLP (8).
    pub box_dim: usize,
    /// Width of each of q, k, v (64).
    pub qkv: usize,
    /// Node feature width d = x0 + qkv (128).
    pub feature: usize,
    /// Sinusoid frequencies per scalar (8; 16 values each, sin and cos interleaved).
    pub frequencies: usize,
    /// Triplets per anchor the model was trained with (20).
    pub triplets_per_node: usize,
    /// Width of the sentence embedding the label table was built from (384 for MiniLM).
    pub label_embedding: usize,
    /// The geometric embedding enters `TRIG` as i16 at `x0_scale / 2^shift_g`.
    pub shift_g: u8,
    /// The attention message enters `PRJM` as i16 at `x0_scale / 2^shift_m`.
    pub shift_m: u8,
    /// Metres per unit of the i16 extents `BOX1` reads.
    pub extent_scale: f32,
    /// Real value of one unit of x⁰ (and of the label table).
    pub x0_scale: f32,
}

impl Dims {
    /// Bytes of the `DIMS` section.
    pub const LEN: usize = 28;

    fn parse(body: &[u8]) -> Result<Self, FormatError> {
        if body.len() != Self::LEN {
            return Err(FormatError::BadSection { tag: *b"DIMS" });
        }
        let u = |at| usize::from(le::u16_at(body, at));
        let dims = Self {
            x0: u(0),
            box_hidden: u(2),
            box_dim: u(4),
            qkv: u(6),
            feature: u(8),
            frequencies: u(10),
            triplets_per_node: u(12),
            label_embedding: u(14),
            shift_g: body[16],
            shift_m: body[17],
            extent_scale: le::f32_at(body, 20),
            x0_scale: le::f32_at(body, 24),
        };
        let scales_ok =
            [dims.extent_scale, dims.x0_scale].iter().all(|s| s.is_finite() && *s > 0.0);
        if !scales_ok
            || dims.feature != dims.x0 + dims.qkv
            || dims.shift_g > 15
            || dims.shift_m > 15
        {
            return Err(FormatError::BadSection { tag: *b"DIMS" });
        }
        Ok(dims)
    }

    /// The `DIMS` body of these dimensions.
    pub fn to_bytes(&self) -> [u8; Self::LEN] {
        let mut out = [0u8; Self::LEN];
        let fields =
            [self.x0, self.box_hidden, self.box_dim, self.qkv, self.feature, self.frequencies];
        for (i, v) in
            fields.iter().chain(&[self.triplets_per_node, self.label_embedding]).enumerate()
        {
            out[2 * i..2 * i + 2].copy_from_slice(&(*v as u16).to_le_bytes());
        }
        out[16] = self.shift_g;
        out[17] = self.shift_m;
        out[20..24].copy_from_slice(&self.extent_scale.to_le_bytes());
        out[24..28].copy_from_slice(&self.x0_scale.to_le_bytes());
        out
    }
}

/// The layers of the encoder, with the tag of their section.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LayerId {
    /// Box MLP 3 → 16 with ReLU; input: i16 extents.
    Box1,
    /// Box MLP 16 → 8.
    Box2,
    /// The box columns of the x⁰ projection, 8 → 64 (the label columns are in the table).
    X0Box,
    /// The x⁰_j columns of the triplet projection, 64 → 192 (q ‖ k ‖ v); holds the bias.
    /// The three triplet sections share their channel scales; their output scales and
    /// multipliers record the calibrated q, k, v ranges (the core's attention reads the int32
    /// accumulators in f32).
    TriJ,
    /// The x⁰_k columns of the triplet projection, 64 → 192.
    TriK,
    /// The geometric-embedding columns of the triplet projection, 48 → 192.
    TriG,
    /// The x⁰ columns of the node-match projection, 64 → 128; holds the bias.
    Prj0,
    /// The message columns of the node-match projection, 64 → 128.
    PrjM,
}

impl LayerId {
    /// Every layer, in data-flow order.
    pub const ALL: [Self; 8] = [
        Self::Box1,
        Self::Box2,
        Self::X0Box,
        Self::TriJ,
        Self::TriK,
        Self::TriG,
        Self::Prj0,
        Self::PrjM,
    ];

    /// The section tag.
    pub fn tag(self) -> [u8; 4] {
        *match self {
            Self::Box1 => b"BOX1",
            Self::Box2 => b"BOX2",
            Self::X0Box => b"X0BX",
            Self::TriJ => b"TRIJ",
            Self::TriK => b"TRIK",
            Self::TriG => b"TRIG",
            Self::Prj0 => b"PRJ0",
            Self::PrjM => b"PRJM",
        }
    }

    /// `(outputs, inputs)` the layer must have under `dims`.
    pub fn shape(self, dims: &Dims) -> (usize, usize) {
        match self {
            Self::Box1 => (dims.box_hidden, 3),
            Self::Box2 => (dims.box_dim, dims.box_hidden),
            Self::X0Box => (dims.x0, dims.box_dim),
            Self::TriJ | Self::TriK => (3 * dims.qkv, dims.x0),
            Self::TriG => (3 * dims.qkv, 6 * dims.frequencies),
            Self::Prj0 => (dims.feature, dims.x0),
            Self::PrjM => (dims.feature, dims.qkv),
        }
    }
}

/// One int8 linear layer (a `Linear` section).
///
/// Body: `out u16 | in u16 | in_scale f32 | out × out_scale f32 | out × weight_scale f32 |
/// out × bias i32 | out × multiplier i32 | out × shift i8 | pad to 4 | out × in weights i8`
/// (row-major: output channel by output channel).
///
/// Conventions (TFLite Micro): weights are symmetric per output channel in [−127, 127] with
/// real value `w · weight_scale[c]`; inputs are symmetric with real value `x · in_scale`; the
/// bias is at scale `in_scale · weight_scale[c]`; `multiplier[c] · 2^shift[c]` (Q31) is
/// `in_scale · weight_scale[c] / out_scale[c]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Linear<'a> {
    outputs: usize,
    inputs: usize,
    body: &'a [u8],
}

impl<'a> Linear<'a> {
    /// Bytes of a layer body with these dimensions.
    pub fn body_len(outputs: usize, inputs: usize) -> usize {
        (8 + 17 * outputs).next_multiple_of(4) + outputs * inputs
    }

    fn parse(body: &'a [u8], tag: [u8; 4]) -> Result<Self, FormatError> {
        let outputs = usize::from(le::u16_at(body, 0));
        let inputs = usize::from(le::u16_at(body, 2));
        if body.len() != Self::body_len(outputs, inputs) || outputs == 0 || inputs == 0 {
            return Err(FormatError::BadSection { tag });
        }
        let layer = Self { outputs, inputs, body };
        let finite = |s: f32| s.is_finite() && s > 0.0;
        let scales_ok = finite(layer.in_scale())
            && (0..outputs).all(|c| finite(layer.out_scale(c)) && finite(layer.weight_scale(c)));
        let shifts_ok = (0..outputs).all(|c| (-31..=30).contains(&layer.shift(c)));
        if !scales_ok || !shifts_ok {
            return Err(FormatError::BadSection { tag });
        }
        Ok(layer)
    }

    /// Output channels.
    #[inline]
    pub fn outputs(&self) -> usize {
        self.outputs
    }

    /// Inputs per channel.
    #[inline]
    pub fn inputs(&self) -> usize {
        self.inputs
    }

    /// Real value of one input unit.
    #[inline]
    pub fn in_scale(&self) -> f32 {
        le::f32_at(self.body, 4)
    }

    /// Real value of one output unit of channel `c`.
    #[inline]
    pub fn out_scale(&self, c: usize) -> f32 {
        le::f32_at(self.body, self.word_at(0, c))
    }

    /// Real value of one weight unit of channel `c`.
    #[inline]
    pub fn weight_scale(&self, c: usize) -> f32 {
        le::f32_at(self.body, self.word_at(1, c))
    }

    /// Bias of channel `c` at scale `in_scale · weight_scale[c]`.
    #[inline]
    pub fn bias(&self, c: usize) -> i32 {
        le::i32_at(self.body, self.word_at(2, c))
    }

    /// Q31 requantization multiplier of channel `c`.
    #[inline]
    pub fn multiplier(&self, c: usize) -> i32 {
        le::i32_at(self.body, self.word_at(3, c))
    }

    /// Requantization shift of channel `c` (positive: left).
    #[inline]
    pub fn shift(&self, c: usize) -> i8 {
        self.body.get(self.word_at(4, c)).map_or(0, |&b| b as i8)
    }

    /// Every channel's weight scale ([`Self::weight_scale`]) as little-endian f32 bytes: for
    /// loops over all channels, which then read them without a bounds check each.
    #[inline]
    pub fn weight_scales(&self) -> &'a [[u8; 4]] {
        self.channel_words(1)
    }

    /// Every channel's bias ([`Self::bias`]) as little-endian i32 bytes.
    #[inline]
    pub fn biases(&self) -> &'a [[u8; 4]] {
        self.channel_words(2)
    }

    /// Every channel's multiplier ([`Self::multiplier`]) as little-endian i32 bytes.
    #[inline]
    pub fn multipliers(&self) -> &'a [[u8; 4]] {
        self.channel_words(3)
    }

    /// Every channel's shift ([`Self::shift`]) as an i8 byte.
    #[inline]
    pub fn shifts(&self) -> &'a [u8] {
        let start = self.word_at(4, 0);
        self.body.get(start..start + self.outputs).unwrap_or(&[])
    }

    /// Byte offset of channel `c`'s entry in per-channel block `block`: 0 out scales, 1 weight
    /// scales, 2 biases, 3 multipliers (4-byte words), 4 the shifts (bytes), after the 8-byte
    /// header. The one place that knows the layout of a layer's channel data.
    fn word_at(&self, block: usize, c: usize) -> usize {
        if block < 4 { 8 + 4 * (block * self.outputs + c) } else { 8 + 16 * self.outputs + c }
    }

    /// Block `block` (0..4) of the per-channel words, one 4-byte word per channel.
    fn channel_words(&self, block: usize) -> &'a [[u8; 4]] {
        let start = self.word_at(block, 0);
        let words = self.body.get(start..start + 4 * self.outputs).unwrap_or(&[]);
        words.as_chunks::<4>().0
    }

    /// The weights of channel `c` (i8 stored as bytes; empty when `c` is out of range).
    #[inline]
    pub fn row(&self, c: usize) -> &'a [u8] {
        let start = (8 + 17 * self.outputs).next_multiple_of(4) + c * self.inputs;
        self.body.get(start..start + self.inputs).unwrap_or(&[])
    }

    /// All weights, channel after channel (`outputs × inputs` i8 stored as bytes).
    #[inline]
    pub fn weights(&self) -> &'a [u8] {
        let start = (8 + 17 * self.outputs).next_multiple_of(4);
        self.body.get(start..).unwrap_or(&[])
    }
}

/// The label table (`LTAB`): each label's int8 contribution to x⁰ (bias included).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LabelTable<'a> {
    count: usize,
    width: usize,
    values: &'a [u8],
}

impl<'a> LabelTable<'a> {
    fn parse(body: &'a [u8]) -> Result<Self, FormatError> {
        let count = le::u32_at(body, 0) as usize;
        let width = le::u32_at(body, 4) as usize;
        let values = body.get(8..).ok_or(FormatError::BadSection { tag: *b"LTAB" })?;
        if count.checked_mul(width) != Some(values.len()) || count > usize::from(u16::MAX) + 1 {
            return Err(FormatError::BadSection { tag: *b"LTAB" });
        }
        Ok(Self { count, width, values })
    }

    /// Labels in the table.
    pub fn len(&self) -> usize {
        self.count
    }

    /// Whether the table is empty.
    pub fn is_empty(&self) -> bool {
        self.count == 0
    }

    /// Values per label (the x⁰ width).
    pub fn width(&self) -> usize {
        self.width
    }

    /// The row of label `id` (i8 stored as bytes), or `None` for an unknown id.
    #[inline]
    pub fn row(&self, id: u16) -> Option<&'a [u8]> {
        let start = usize::from(id).checked_mul(self.width)?;
        (usize::from(id) < self.count).then(|| self.values.get(start..start + self.width))?
    }
}

/// The label names (`LNAM`), by label id.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LabelNames<'a> {
    count: usize,
    offsets: &'a [u8],
    text: &'a str,
}

impl<'a> LabelNames<'a> {
    fn parse(body: &'a [u8]) -> Result<Self, FormatError> {
        let bad = FormatError::BadSection { tag: *b"LNAM" };
        let count = le::u32_at(body, 0) as usize;
        let offsets = body.get(4..4 + 4 * (count + 1)).ok_or(bad)?;
        let text =
            core::str::from_utf8(body.get(4 + 4 * (count + 1)..).ok_or(bad)?).map_err(|_| bad)?;
        let names = Self { count, offsets, text };
        let mut previous = 0;
        for i in 0..=count {
            let at = le::u32_at(offsets, 4 * i) as usize;
            if at < previous || at > text.len() || !text.is_char_boundary(at) {
                return Err(bad);
            }
            previous = at;
        }
        Ok(names)
    }

    /// Number of names.
    pub fn len(&self) -> usize {
        self.count
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.count == 0
    }

    /// The name of label `id`.
    pub fn get(&self, id: u16) -> Option<&'a str> {
        let i = usize::from(id);
        if i >= self.count {
            return None;
        }
        let start = le::u32_at(self.offsets, 4 * i) as usize;
        let end = le::u32_at(self.offsets, 4 * (i + 1)) as usize;
        self.text.get(start..end)
    }

    /// The id of the label spelled exactly `name` (first match).
    pub fn id_of(&self, name: &str) -> Option<u16> {
        (0..self.count).find(|&i| self.get(i as u16) == Some(name)).map(|i| i as u16)
    }

    /// Every name, by id.
    pub fn iter(&self) -> impl Iterator<Item = &'a str> + '_ {
        (0..self.count).filter_map(|i| self.get(i as u16))
    }
}

/// A checked weights blob: every view borrows from it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Model<'a> {
    /// `key=value` lines of the `META` section.
    pub meta: &'a str,
    /// Dimensions.
    pub dims: Dims,
    /// Label names by id.
    pub names: LabelNames<'a>,
    /// Label table by id.
    pub labels: LabelTable<'a>,
    /// Layers in [`LayerId::ALL`] order.
    layers: [Linear<'a>; 8],
    /// The tabulated geometric term (`GTAB`), when the file has one.
    pub geometry: Option<GeometryTable<'a>>,
    /// SHA-256 of the payload.
    pub hash: [u8; 32],
}

impl<'a> Model<'a> {
    /// Checks magic, version, size and hash, then every section's shape.
    pub fn parse(blob: &'a [u8]) -> Result<Self, FormatError> {
        let payload = payload(blob)?;
        let meta = core::str::from_utf8(section(payload, *b"META")?)
            .map_err(|_| FormatError::BadSection { tag: *b"META" })?;
        let dims = Dims::parse(section(payload, *b"DIMS")?)?;
        let names = LabelNames::parse(section(payload, *b"LNAM")?)?;
        let labels = LabelTable::parse(section(payload, *b"LTAB")?)?;
        if labels.width() != dims.x0 || labels.len() != names.len() {
            return Err(FormatError::ShapeMismatch { tag: *b"LTAB" });
        }
        let mut layers = [Linear { outputs: 0, inputs: 0, body: &[] }; 8];
        for (slot, id) in layers.iter_mut().zip(LayerId::ALL) {
            let layer = Linear::parse(section(payload, id.tag())?, id.tag())?;
            if (layer.outputs(), layer.inputs()) != id.shape(&dims) {
                return Err(FormatError::ShapeMismatch { tag: id.tag() });
            }
            *slot = layer;
        }
        let geometry = match section(payload, GEOMETRY_TAG) {
            Ok(body) => Some(GeometryTable::parse(body, 3 * dims.qkv)?),
            Err(FormatError::MissingSection { .. }) => None,
            Err(e) => return Err(e),
        };
        Ok(Self { meta, dims, names, labels, layers, geometry, hash: digest(payload) })
    }

    /// The layer `id`.
    pub fn layer(&self, id: LayerId) -> &Linear<'a> {
        // `layers` is in `LayerId::ALL` order, which lists every variant once.
        &self.layers[id as usize]
    }

    /// The value of `key` in the `META` section.
    pub fn meta_value(&self, key: &str) -> Option<&'a str> {
        self.meta.lines().find_map(|l| l.strip_prefix(key)?.strip_prefix('='))
    }
}
