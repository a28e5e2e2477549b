//! `sgreg-weights`: the trained int8 node encoder and label table of sgreg, as data read without
//! allocation.
//!
//! [`SHIPPED`] is the model `sgreg train` produced (reproduce it with the command in the
//! README). [`Model::parse`] checks a blob and returns zero-copy views into it; the core's
//! encoder (`sgreg_core::encode`) runs on those views.
//!
//! # File format (version 1, little-endian)
//!
//! ```text
//! offset  size  field
//! 0       4     magic "SGRW"
//! 4       2     format version (1)
//! 6       2     reserved (0)
//! 8       4     payload length P in bytes
//! 12      32    SHA-256 of the payload
//! 44      P     payload: sections, each: tag [u8; 4] | body length u32 | body | 0-3 pad bytes
//! ```
//!
//! Sections of version 1 (every one required, in any order, each tag once):
//! - `META`: UTF-8 text, one `key=value` per line (encoder, embedding hash, training seed …);
//! - `DIMS`: [`Dims`];
//! - `LNAM`: label names: count u32, then count + 1 offsets u32 into the UTF-8 bytes that follow;
//! - `LTAB`: label table: count u32, width u32, then `count × width` i8 — each label's
//!   contribution to x⁰ (bias included) at the x⁰ scale;
//! - one [`Linear`] section per layer, tagged by [`LayerId`]: `BOX1`, `BOX2`, `X0BX`, `TRIJ`,
//!   `TRIK`, `TRIG`, `PRJ0`, `PRJM`.
//!
//! One optional section (readers without it fall back to `TRIG` itself):
//! - `GTAB`: [`GeometryTable`], `TRIG`'s term tabulated over each scalar of a triplet.
#![no_std]
#![forbid(unsafe_code)]
#![deny(missing_docs)]

#[cfg(feature = "write")]
extern crate std;
#[cfg(feature = "write")]
pub mod write;

mod format;
mod geometry;
mod view;

pub use format::{FORMAT_VERSION, FormatError, HEADER_LEN, MAGIC};
pub use geometry::{GEOMETRY_HEADER_LEN, GEOMETRY_TAG, GeometryBlock, GeometryTable};
pub use view::{Dims, LabelNames, LabelTable, LayerId, Linear, Model};

/// The shipped model, trained by `sgreg train --out weights/data` (see the README).
pub static SHIPPED: &[u8] = include_bytes!("../data/sgreg-encoder.sgw");

/// The shipped model, parsed. Fails only if the committed file is damaged.
pub fn shipped() -> Result<Model<'static>, FormatError> {
    Model::parse(SHIPPED)
}
