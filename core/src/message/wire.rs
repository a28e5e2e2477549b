//! The wire types: a frame header and node records, serialised with postcard.
//!
//! postcard varint-encodes integers wider than 8 bits, so the fixed-width fields (centers,
//! scales, sequence numbers, feature bytes) are raw little-endian byte arrays: their size does
//! not depend on their value, and [`MaxSize`] bounds every frame at compile time.

use core::fmt;

use postcard::experimental::max_size::MaxSize;
use serde::de::{Error as _, SeqAccess, Visitor};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::encode::{FEATURE, Feature};

/// Version of the frame layout this module writes and reads (3 bits on the wire).
pub const FORMAT_VERSION: u8 = 2;
/// The version sits in the top 3 bits of the header's first byte, the flags in the low 5.
pub const VERSION_SHIFT: u8 = 5;

/// Header flag: the message carries only nodes that are new or changed.
pub const FLAG_DELTA: u8 = 1;
/// Header flag: this is the last fragment of its message.
pub const FLAG_LAST: u8 = 1 << 1;
/// Header flag: a signature block (timestamp + MAC) precedes the CRC.
pub const FLAG_SIGNED: u8 = 1 << 2;
/// Header flags (2 bits): log2 of the parts each node's feature is split into (0: whole).
pub const PARTS_SHIFT: u8 = 3;
const PARTS_MASK: u8 = 0b11 << PARTS_SHIFT;

/// Center resolution: one unit is 1 cm, so an i16 spans ±327 m.
pub const CENTER_UNIT_M: f32 = 0.01;
/// Box-size resolution: one u8 unit is 4 cm, so a side spans 0–10.2 m (longer sides saturate).
pub const FOOTPRINT_UNIT_M: f32 = 0.04;
/// Bytes of the weights tag in every header.
pub const WEIGHTS_TAG_LEN: usize = 2;
/// The first [`WEIGHTS_TAG_LEN`] bytes of the SHA-256 of the weights that made the features.
pub type WeightsTag = [u8; WEIGHTS_TAG_LEN];

/// `N` raw bytes: serialised as exactly `N` bytes, no length prefix (serde's own arrays stop
/// at 32 elements, and a postcard byte slice would add a varint length).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Bytes<const N: usize>(pub [u8; N]);

impl<const N: usize> MaxSize for Bytes<N> {
    const POSTCARD_MAX_SIZE: usize = N;
}

impl<const N: usize> Serialize for Bytes<N> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeTuple;
        let mut tuple = serializer.serialize_tuple(N)?;
        for byte in &self.0 {
            tuple.serialize_element(byte)?;
        }
        tuple.end()
    }
}

impl<'de, const N: usize> Deserialize<'de> for Bytes<N> {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct BytesVisitor<const N: usize>;
        impl<'de, const N: usize> Visitor<'de> for BytesVisitor<N> {
            type Value = Bytes<N>;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                write!(f, "{N} bytes")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
                let mut bytes = [0u8; N];
                for (i, byte) in bytes.iter_mut().enumerate() {
                    *byte =
                        seq.next_element()?.ok_or_else(|| A::Error::invalid_length(i, &self))?;
                }
                Ok(Bytes(bytes))
            }
        }
        deserializer.deserialize_tuple(N, BytesVisitor::<N>)
    }
}

/// Frame header, at the start of every frame. 8 bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct FrameHeader {
    /// [`FORMAT_VERSION`] `<< VERSION_SHIFT`, or-ed with the `FLAG_*` bits and the parts count.
    pub version_flags: u8,
    /// Sender id.
    pub agent: u8,
    /// Message sequence number (little endian, wraps).
    pub sequence: Bytes<2>,
    /// Sender clock when the message was made, seconds (wraps every 256 s: enough to age
    /// messages sent at about 1 Hz; signed frames also carry a 48-bit timestamp).
    pub time_s: u8,
    /// Index of this fragment within its message.
    pub fragment: u8,
    /// First 2 bytes of the SHA-256 of the weights that made the features: a tag that keeps
    /// features of different models apart (authenticity is the MAC's job, not this tag's).
    pub weights: Bytes<WEIGHTS_TAG_LEN>,
}

impl FrameHeader {
    /// Format version.
    pub fn version(&self) -> u8 {
        self.version_flags >> VERSION_SHIFT
    }

    /// Flag bits.
    pub fn flags(&self) -> u8 {
        self.version_flags & ((1 << VERSION_SHIFT) - 1)
    }

    /// Message sequence number.
    pub fn sequence(&self) -> u16 {
        u16::from_le_bytes(self.sequence.0)
    }

    /// Sender time, seconds (mod 256).
    pub fn time_s(&self) -> u8 {
        self.time_s
    }

    /// True for a delta message.
    pub fn is_delta(&self) -> bool {
        self.flags() & FLAG_DELTA != 0
    }

    /// True on the last fragment of a message.
    pub fn is_last(&self) -> bool {
        self.flags() & FLAG_LAST != 0
    }

    /// True when a signature block is present.
    pub fn is_signed(&self) -> bool {
        self.flags() & FLAG_SIGNED != 0
    }

    /// Parts each node's feature is split into: 1, 2 or 4 (8 is reserved, refused).
    pub fn parts(&self) -> usize {
        1 << ((self.flags() & PARTS_MASK) >> PARTS_SHIFT)
    }

    /// True when the parts count is one this format defines (1, 2 or 4).
    pub(crate) fn flags_known(&self) -> bool {
        self.parts() <= 4
    }
}

/// A node's center, horizontal box size and feature scale as sent: centimetres, 4 cm units and
/// an f16.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct NodeMeta {
    /// Node id in the sender's graph.
    pub id: u16,
    /// Center in the sender's map frame, centimetres, three little-endian i16.
    pub center_cm: Bytes<6>,
    /// Horizontal box size (length, width), [`FOOTPRINT_UNIT_M`] units, saturating at 255:
    /// what tells the receiver how far a partially seen object's center may have moved.
    pub footprint: Bytes<2>,
    /// Feature scale (real value of one int8 unit) as little-endian f16 bits.
    pub scale: Bytes<2>,
}

/// Why a node cannot be put on the wire.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum RecordError {
    /// A center coordinate is not finite or beyond ±327 m.
    CenterOutOfRange,
    /// A box side is negative or not finite.
    BadFootprint,
    /// The feature scale is not finite and positive, or does not fit an f16.
    BadScale,
}

impl fmt::Display for RecordError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::CenterOutOfRange => write!(f, "node center beyond ±327 m or not finite"),
            Self::BadFootprint => write!(f, "node box size negative or not finite"),
            Self::BadScale => write!(f, "feature scale not finite and positive in f16"),
        }
    }
}

impl core::error::Error for RecordError {}

impl NodeMeta {
    /// Quantises a node: center to 1 cm, horizontal box size (length, width) to 4 cm
    /// (saturating), scale to f16.
    pub fn new(
        id: u16,
        center: [f32; 3],
        footprint: [f32; 2],
        scale: f32,
    ) -> Result<Self, RecordError> {
        let center_cm = center_to_cm(center)?;
        if footprint.iter().any(|e| !(e.is_finite() && *e >= 0.0)) {
            return Err(RecordError::BadFootprint);
        }
        let footprint = Bytes(footprint.map(footprint_units));
        let half = half::f16::from_f32(scale);
        if !(half.is_finite() && half.to_f32() > 0.0) {
            return Err(RecordError::BadScale);
        }
        Ok(Self { id, center_cm, footprint, scale: Bytes(half.to_bits().to_le_bytes()) })
    }

    /// Horizontal box size (length, width), metres (4 cm steps).
    pub fn footprint(&self) -> [f32; 2] {
        self.footprint.0.map(|u| f32::from(u) * FOOTPRINT_UNIT_M)
    }

    /// Center, metres.
    pub fn center(&self) -> [f32; 3] {
        center_from_cm(&self.center_cm)
    }

    /// Feature scale (may be zero, negative or not finite on a hostile frame: check it).
    pub fn scale(&self) -> f32 {
        half::f16::from_bits(u16::from_le_bytes(self.scale.0)).to_f32()
    }
}

/// A box side as sent: [`FOOTPRINT_UNIT_M`] units, rounded, saturating at 0 and 255 (NaN → 0).
pub fn footprint_units(side_m: f32) -> u8 {
    // Saturating float-to-int cast: sides beyond 10.2 m send 255.
    libm::roundf(side_m / FOOTPRINT_UNIT_M) as u8
}

/// A box side at the resolution the message carries it, metres.
pub fn footprint_as_sent(side_m: f32) -> f32 {
    f32::from(footprint_units(side_m)) * FOOTPRINT_UNIT_M
}

/// A point as three little-endian i16 centimetres ([`CENTER_UNIT_M`], ±327 m).
pub fn center_to_cm(center: [f32; 3]) -> Result<Bytes<6>, RecordError> {
    let mut cm = [0u8; 6];
    for (axis, &c) in center.iter().enumerate() {
        let units = libm::roundf(c / CENTER_UNIT_M);
        if !units.is_finite() || units.abs() > f32::from(i16::MAX) {
            return Err(RecordError::CenterOutOfRange);
        }
        cm[2 * axis..2 * axis + 2].copy_from_slice(&(units as i16).to_le_bytes());
    }
    Ok(Bytes(cm))
}

/// The point [`center_to_cm`] wrote, metres.
pub fn center_from_cm(cm: &Bytes<6>) -> [f32; 3] {
    let c = &cm.0;
    [0, 1, 2].map(|a| f32::from(i16::from_le_bytes([c[2 * a], c[2 * a + 1]])) * CENTER_UNIT_M)
}

/// A whole node: id, center, box size, scale and the 128 int8 feature values. 139–140 bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct NodeRecord {
    /// Id, center, box size, scale.
    pub meta: NodeMeta,
    /// Feature values (int8 as bytes).
    pub values: Bytes<FEATURE>,
}

/// One of `P` equal parts of a node's feature, for links too small for a whole node: each
/// part carries the center too, so a lone part still places the node.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct NodePart<const D: usize> {
    /// Id, center, box size, scale.
    pub meta: NodeMeta,
    /// Which part (`0..P`): values `index·D .. (index+1)·D`.
    pub index: u8,
    /// Those feature values.
    pub values: Bytes<D>,
}

/// int8 feature values as wire bytes.
pub fn feature_bytes(feature: &Feature) -> [u8; FEATURE] {
    feature.values.map(|v| v as u8)
}

/// Wire bytes back to int8 values.
pub fn feature_values<const D: usize>(bytes: &Bytes<D>) -> [i8; D] {
    bytes.0.map(|b| b as i8)
}
