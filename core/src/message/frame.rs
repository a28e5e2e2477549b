//! One frame on the wire: `header | records | [timestamp (6) | MAC (6)] | CRC-16`.
//!
//! Records follow the header until the trailer; each is a [`NodeRecord`] or, when the header
//! says features are split, a [`NodePart`]. The CRC (CRC-16/IBM-3740, little endian) covers
//! everything before it; the MAC covers everything before it.

use core::fmt;

use serde::Serialize;

use super::auth::{MacKey, SIGNATURE_LEN};
use super::wire::{
    FLAG_SIGNED, FORMAT_VERSION, FrameHeader, NodeMeta, NodePart, NodeRecord, feature_values,
};
use crate::encode::FEATURE;

/// Bytes of the CRC trailer.
pub const CRC_LEN: usize = 2;
const CRC16: crc::Crc<u16> = crc::Crc::<u16>::new(&crc::CRC_16_IBM_3740);

/// Why a frame was refused. No refused frame changes any state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum FrameError {
    /// Shorter than a header and a CRC.
    TooShort,
    /// The CRC does not match: corrupted in transit.
    Crc,
    /// The header does not parse.
    Header,
    /// A format version this build does not read.
    Version(u8),
    /// Flag bits this format does not define (a parts count of 8).
    Flags(u8),
    /// A record does not parse, or the body ends inside one.
    Record,
    /// The receiver requires signed frames and this one is not.
    Unsigned,
    /// The MAC does not match: forged or altered.
    BadMac,
    /// The output buffer is too small, or a record does not fit the frame.
    NoRoom,
}

impl fmt::Display for FrameError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::TooShort => write!(f, "frame shorter than header and CRC"),
            Self::Crc => write!(f, "CRC mismatch"),
            Self::Header => write!(f, "malformed header"),
            Self::Version(v) => write!(f, "format version {v} (this build reads 1)"),
            Self::Flags(b) => write!(f, "unknown flag bits {b:#04x}"),
            Self::Record => write!(f, "malformed node record"),
            Self::Unsigned => write!(f, "unsigned frame where a signature is required"),
            Self::BadMac => write!(f, "MAC mismatch: forged or altered frame"),
            Self::NoRoom => write!(f, "frame buffer too small"),
        }
    }
}

impl core::error::Error for FrameError {}

/// Writes one frame into a caller's buffer.
pub struct FrameWriter<'a> {
    buf: &'a mut [u8],
    len: usize,
    records: usize,
}

impl<'a> FrameWriter<'a> {
    /// Starts a frame with `header` (its `FLAG_SIGNED` bit is set by [`finish`](Self::finish)
    /// when a key is given).
    pub fn new(buf: &'a mut [u8], header: &FrameHeader) -> Result<Self, FrameError> {
        let len = postcard::to_slice(header, buf).map_err(|_| FrameError::NoRoom)?.len();
        Ok(Self { buf, len, records: 0 })
    }

    /// Appends a record.
    pub fn push<T: Serialize>(&mut self, record: &T) -> Result<(), FrameError> {
        let rest = self.buf.get_mut(self.len..).ok_or(FrameError::NoRoom)?;
        self.len += postcard::to_slice(record, rest).map_err(|_| FrameError::NoRoom)?.len();
        self.records += 1;
        Ok(())
    }

    /// Records written so far.
    pub fn records(&self) -> usize {
        self.records
    }

    /// Signs (when `signer` is given: key and timestamp in 10 µs units) and appends the CRC;
    /// returns the frame's length.
    pub fn finish(self, signer: Option<(&MacKey, u64)>) -> Result<usize, FrameError> {
        let mut len = self.len;
        if let Some((key, timestamp)) = signer {
            // Version and flags are the header's first byte.
            let flags = self.buf.get_mut(0).ok_or(FrameError::NoRoom)?;
            *flags |= FLAG_SIGNED;
            let stamp = self.buf.get_mut(len..len + 6).ok_or(FrameError::NoRoom)?;
            stamp.copy_from_slice(&timestamp.to_le_bytes()[..6]);
            let tag = key.tag(&self.buf[..len + 6]);
            let slot = self.buf.get_mut(len + 6..len + SIGNATURE_LEN).ok_or(FrameError::NoRoom)?;
            slot.copy_from_slice(&tag);
            len += SIGNATURE_LEN;
        }
        let crc = CRC16.checksum(&self.buf[..len]).to_le_bytes();
        self.buf.get_mut(len..len + CRC_LEN).ok_or(FrameError::NoRoom)?.copy_from_slice(&crc);
        Ok(len + CRC_LEN)
    }
}

/// A frame that passed its CRC, header, record and (when a key was given) MAC checks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Frame<'a> {
    /// The header.
    pub header: FrameHeader,
    /// Signature timestamp (10 µs units), when signed.
    pub timestamp: Option<u64>,
    body: &'a [u8],
}

/// A node, or a part of one, as decoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct DecodedRecord {
    /// Id, center, scale.
    pub meta: NodeMeta,
    /// Part index (0 for whole nodes).
    pub index: u8,
    /// Values of this part: `values[..len]` are dims `index·len ..`.
    pub values: [i8; FEATURE],
    /// Values carried.
    pub len: usize,
}

fn take_record(parts: usize, bytes: &[u8]) -> Result<(DecodedRecord, &[u8]), FrameError> {
    let mut values = [0i8; FEATURE];
    let (meta, index, len, rest) = match parts {
        1 => {
            let (r, rest) =
                postcard::take_from_bytes::<NodeRecord>(bytes).map_err(|_| FrameError::Record)?;
            values = feature_values(&r.values);
            (r.meta, 0, FEATURE, rest)
        }
        2 => {
            let (r, rest) =
                postcard::take_from_bytes::<NodePart<64>>(bytes).map_err(|_| FrameError::Record)?;
            values[..64].copy_from_slice(&feature_values(&r.values));
            (r.meta, r.index, 64, rest)
        }
        _ => {
            let (r, rest) =
                postcard::take_from_bytes::<NodePart<32>>(bytes).map_err(|_| FrameError::Record)?;
            values[..32].copy_from_slice(&feature_values(&r.values));
            (r.meta, r.index, 32, rest)
        }
    };
    if usize::from(index) >= parts {
        return Err(FrameError::Record);
    }
    Ok((DecodedRecord { meta, index, values, len }, rest))
}

impl<'a> Frame<'a> {
    /// Checks and parses `bytes`. With `key`, unsigned frames and bad MACs are refused; without
    /// one, a signature is parsed but not verified.
    pub fn decode(bytes: &'a [u8], key: Option<&MacKey>) -> Result<Self, FrameError> {
        let split = bytes.len().checked_sub(CRC_LEN).ok_or(FrameError::TooShort)?;
        let (signed_part, crc) = bytes.split_at(split);
        if CRC16.checksum(signed_part).to_le_bytes() != crc {
            return Err(FrameError::Crc);
        }
        let (header, after_header) = postcard::take_from_bytes::<FrameHeader>(signed_part)
            .map_err(|_| FrameError::Header)?;
        if header.version() != FORMAT_VERSION {
            return Err(FrameError::Version(header.version()));
        }
        if !header.flags_known() {
            return Err(FrameError::Flags(header.flags()));
        }
        let (body, timestamp) = if header.is_signed() {
            let at = after_header.len().checked_sub(SIGNATURE_LEN).ok_or(FrameError::TooShort)?;
            let (body, signature) = after_header.split_at(at);
            let (stamp, tag) = signature.split_at(6);
            let mut wide = [0u8; 8];
            wide[..6].copy_from_slice(stamp);
            if let Some(key) = key {
                let covered = signed_part.len() - 6;
                if !key.verify(&signed_part[..covered], tag) {
                    return Err(FrameError::BadMac);
                }
            }
            (body, Some(u64::from_le_bytes(wide)))
        } else {
            if key.is_some() {
                return Err(FrameError::Unsigned);
            }
            (after_header, None)
        };
        let frame = Self { header, timestamp, body };
        // Every record must parse before anything is used.
        for record in frame.records() {
            record?;
        }
        Ok(frame)
    }

    /// The records, in order.
    pub fn records(&self) -> impl Iterator<Item = Result<DecodedRecord, FrameError>> + 'a {
        let parts = self.header.parts();
        let mut rest = self.body;
        core::iter::from_fn(move || {
            if rest.is_empty() {
                return None;
            }
            match take_record(parts, rest) {
                Ok((record, next)) => {
                    rest = next;
                    Some(Ok(record))
                }
                Err(e) => {
                    rest = &[];
                    Some(Err(e))
                }
            }
        })
    }
}
