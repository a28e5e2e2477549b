//! Byte-stream links (UART radios): each frame is followed by a CRC-32 (ISO-HDLC, little
//! endian), COBS-encoded, and ended by a zero byte — the layout zenoh's serial link uses.

use core::fmt;

const CRC32: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);

/// Why stream bytes did not give a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum StreamError {
    /// The output buffer is too small.
    NoRoom,
    /// A packet longer than the decoder's buffer; bytes are dropped up to the next zero.
    Overflow,
    /// Not valid COBS.
    Cobs,
    /// Shorter than its CRC-32, or the CRC-32 does not match.
    Crc,
}

impl fmt::Display for StreamError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NoRoom => write!(f, "output buffer too small"),
            Self::Overflow => write!(f, "packet longer than the decoder buffer"),
            Self::Cobs => write!(f, "invalid COBS encoding"),
            Self::Crc => write!(f, "CRC-32 mismatch"),
        }
    }
}

impl core::error::Error for StreamError {}

/// Largest stream encoding of a `len`-byte frame (COBS overhead, CRC-32, delimiter).
pub const fn encoded_max(len: usize) -> usize {
    let payload = len + 4;
    payload + payload.div_ceil(254) + 1
}

/// Encodes `frame` for a byte stream into `out`; returns the bytes written.
pub fn encode(frame: &[u8], out: &mut [u8]) -> Result<usize, StreamError> {
    let crc = CRC32.checksum(frame).to_le_bytes();
    let mut encoder = cobs::CobsEncoder::new(&mut *out);
    encoder.push(frame).map_err(|_| StreamError::NoRoom)?;
    encoder.push(&crc).map_err(|_| StreamError::NoRoom)?;
    let written = encoder.finalize();
    *out.get_mut(written).ok_or(StreamError::NoRoom)? = 0;
    Ok(written + 1)
}

/// Splits a byte stream into checked frames, `M` bytes of buffer (no heap).
#[derive(Debug, Clone)]
pub struct StreamDecoder<const M: usize> {
    buf: heapless::Vec<u8, M>,
    overflow: bool,
    /// The last result borrowed `buf`; clear it at the next byte.
    consumed: bool,
}

impl<const M: usize> Default for StreamDecoder<M> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const M: usize> StreamDecoder<M> {
    /// A decoder at the start of a stream.
    pub const fn new() -> Self {
        Self { buf: heapless::Vec::new(), overflow: false, consumed: false }
    }

    /// Feeds one byte. At a delimiter returns the frame decoded since the last one (or why it
    /// is refused); otherwise `None`. Empty packets (repeated zeros) are skipped.
    pub fn feed(&mut self, byte: u8) -> Option<Result<&[u8], StreamError>> {
        if core::mem::take(&mut self.consumed) {
            self.buf.clear();
        }
        if byte != 0 {
            if self.buf.push(byte).is_err() {
                self.overflow = true;
            }
            return None;
        }
        if core::mem::take(&mut self.overflow) {
            self.buf.clear();
            return Some(Err(StreamError::Overflow));
        }
        if self.buf.is_empty() {
            return None;
        }
        self.consumed = true;
        let len = match cobs::decode_in_place(&mut self.buf) {
            Ok(len) => len,
            Err(_) => return Some(Err(StreamError::Cobs)),
        };
        let checked = len.checked_sub(4).and_then(|body| {
            let (frame, crc) = (self.buf.get(..body)?, self.buf.get(body..len)?);
            (CRC32.checksum(frame).to_le_bytes() == crc).then_some(frame)
        });
        Some(checked.ok_or(StreamError::Crc))
    }
}
