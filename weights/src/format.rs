//! The container: header, hash and tagged sections.

use sha2::{Digest, Sha256};

/// First four bytes of every weights file.
pub const MAGIC: [u8; 4] = *b"SGRW";
/// The format version this crate reads and writes.
pub const FORMAT_VERSION: u16 = 1;
/// Bytes before the payload.
pub const HEADER_LEN: usize = 44;

/// Why a blob is not a usable weights file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FormatError {
    /// Shorter than the header.
    TooShort {
        /// Bytes given.
        len: usize,
    },
    /// The first four bytes are not `SGRW`.
    BadMagic {
        /// The bytes found.
        found: [u8; 4],
    },
    /// A version this build cannot read.
    UnsupportedVersion {
        /// The version found.
        found: u16,
    },
    /// The header's payload length disagrees with the blob's size.
    SizeMismatch {
        /// Payload length stated by the header.
        stated: usize,
        /// Payload bytes present.
        present: usize,
    },
    /// The payload's SHA-256 is not the one in the header.
    HashMismatch,
    /// A section runs past the end of the payload.
    TruncatedSection {
        /// Its tag.
        tag: [u8; 4],
    },
    /// A required section is absent.
    MissingSection {
        /// The tag looked for.
        tag: [u8; 4],
    },
    /// A section appears twice.
    DuplicateSection {
        /// Its tag.
        tag: [u8; 4],
    },
    /// A section's body has the wrong size or contents for its declared shape.
    BadSection {
        /// Its tag.
        tag: [u8; 4],
    },
    /// A layer's shape does not fit the model's dimensions.
    ShapeMismatch {
        /// The layer's tag.
        tag: [u8; 4],
    },
}

impl core::fmt::Display for FormatError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::TooShort { len } => write!(f, "{len} bytes is shorter than the 44-byte header"),
            Self::BadMagic { found } => write!(f, "bad magic {found:02x?}, expected \"SGRW\""),
            Self::UnsupportedVersion { found } => {
                write!(f, "format version {found}, this build reads {FORMAT_VERSION}")
            }
            Self::SizeMismatch { stated, present } => {
                write!(f, "header states a {stated}-byte payload, {present} bytes present")
            }
            Self::HashMismatch => f.write_str("payload SHA-256 does not match the header"),
            Self::TruncatedSection { tag } => write!(f, "section {} is truncated", Tag(tag)),
            Self::MissingSection { tag } => write!(f, "section {} is missing", Tag(tag)),
            Self::DuplicateSection { tag } => write!(f, "section {} appears twice", Tag(tag)),
            Self::BadSection { tag } => write!(f, "section {} is malformed", Tag(tag)),
            Self::ShapeMismatch { tag } => {
                write!(f, "layer {} does not fit the model dimensions", Tag(tag))
            }
        }
    }
}

impl core::error::Error for FormatError {}

/// A tag printed as text when it is ASCII.
struct Tag<'a>(&'a [u8; 4]);

impl core::fmt::Display for Tag<'_> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match core::str::from_utf8(self.0) {
            Ok(s) => write!(f, "{s:?}"),
            Err(_) => write!(f, "{:02x?}", self.0),
        }
    }
}

/// Checks the header and hash; returns the payload.
pub(crate) fn payload(blob: &[u8]) -> Result<&[u8], FormatError> {
    let header = blob.get(..HEADER_LEN).ok_or(FormatError::TooShort { len: blob.len() })?;
    let magic = [header[0], header[1], header[2], header[3]];
    if magic != MAGIC {
        return Err(FormatError::BadMagic { found: magic });
    }
    let version = u16::from_le_bytes([header[4], header[5]]);
    if version != FORMAT_VERSION {
        return Err(FormatError::UnsupportedVersion { found: version });
    }
    let stated = u32::from_le_bytes([header[8], header[9], header[10], header[11]]) as usize;
    let body = &blob[HEADER_LEN..];
    if stated != body.len() {
        return Err(FormatError::SizeMismatch { stated, present: body.len() });
    }
    let digest = Sha256::digest(body);
    if digest.as_slice() != &header[12..44] {
        return Err(FormatError::HashMismatch);
    }
    Ok(body)
}

/// The body of the section tagged `tag` (exactly once) in `payload`.
pub(crate) fn section(payload: &[u8], tag: [u8; 4]) -> Result<&[u8], FormatError> {
    let mut found = None;
    let mut rest = payload;
    while !rest.is_empty() {
        let head = rest.get(..8).ok_or(FormatError::TruncatedSection { tag: [0; 4] })?;
        let this = [head[0], head[1], head[2], head[3]];
        let len = u32::from_le_bytes([head[4], head[5], head[6], head[7]]) as usize;
        let body = rest.get(8..8 + len).ok_or(FormatError::TruncatedSection { tag: this })?;
        if this == tag {
            if found.is_some() {
                return Err(FormatError::DuplicateSection { tag });
            }
            found = Some(body);
        }
        let padded = (8 + len).next_multiple_of(4);
        rest = rest.get(padded..).unwrap_or(&[]);
    }
    found.ok_or(FormatError::MissingSection { tag })
}

/// SHA-256 of a payload (what the header stores).
pub(crate) fn digest(payload: &[u8]) -> [u8; 32] {
    Sha256::digest(payload).into()
}

/// Little-endian readers over byte slices whose length the caller checked.
pub(crate) mod le {
    /// `u32` at byte `at`, 0 when out of range.
    #[inline]
    pub fn u32_at(bytes: &[u8], at: usize) -> u32 {
        bytes.get(at..at + 4).map_or(0, |b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
    /// `i32` at byte `at`, 0 when out of range.
    #[inline]
    pub fn i32_at(bytes: &[u8], at: usize) -> i32 {
        u32_at(bytes, at) as i32
    }
    /// `f32` at byte `at`, 0 when out of range.
    #[inline]
    pub fn f32_at(bytes: &[u8], at: usize) -> f32 {
        f32::from_bits(u32_at(bytes, at))
    }
    /// `u16` at byte `at`, 0 when out of range.
    #[inline]
    pub fn u16_at(bytes: &[u8], at: usize) -> u16 {
        bytes.get(at..at + 2).map_or(0, |b| u16::from_le_bytes([b[0], b[1]]))
    }
}
