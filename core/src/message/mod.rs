//! Coarse messages (DESIGN §6): what an agent broadcasts about its graph at about 1 Hz — per
//! node its id, center, horizontal box size and int8 feature — cut into frames that fit real
//! radio links.
//!
//! ```text
//! CoarseSender::send ─► frames (≤ MTU, whole nodes each) ─radio─► RemoteMap::apply
//!   header | records | [timestamp | MAC] | CRC-16          (byte streams: stream::encode)
//! ```
//!
//! * [`wire`]: the postcard types (header, node record, node part), fixed width where it counts.
//! * [`profile`]: named links and how many records a frame of each carries, proven to fit at
//!   compile time.
//! * [`frame`]: writing and checking one frame (CRC, optional MAC).
//! * [`auth`]: MAVLink-2-style signing and per-sender replay rejection.
//! * [`sender`] / [`receiver`]: full and delta messages; a fixed-capacity remote graph that
//!   survives loss, duplicates and reordering because every frame stands on its own.
//! * [`stream`]: COBS framing with a CRC-32 trailer for UART radios.
//! * [`graph_blob`]: an agent's own scene graph as a postcard blob (the mapping module's output).
//!
//! Sizes, unsigned: header 8 B, CRC 2 B, whole node 139 B (140 B for ids ≥ 128) — a 250 B
//! frame carries one node in 149–150 B, a 1472 B frame ten in ≈ 1,400 B. Links under 150 B
//! split each feature into 2 or 4 parts, each part with the node's center and box size, so a
//! lone frame still places its node.

pub mod auth;
pub mod frame;
pub mod graph_blob;
pub mod profile;
pub mod receiver;
pub mod sender;
pub mod stream;
pub mod wire;

pub use auth::{MacKey, ReplayError, ReplayGuard};
pub use frame::{DecodedRecord, Frame, FrameError, FrameWriter};
pub use graph_blob::{
    GraphBlobError, graph_blob_max_len, read_graph_blob, read_graph_blob_into, write_graph_blob,
};
pub use profile::{PROFILES, Profile};
pub use receiver::{ApplyReport, MessageError, RemoteMap, RemoteNode};
pub use sender::{CoarseSender, MessageSummary, SendError, SenderConfig};
pub use wire::{FrameHeader, NodeMeta, NodePart, NodeRecord, RecordError, WeightsTag};

/// The tag frames carry for `model`: the first two bytes of its SHA-256.
pub fn weights_tag(model: &sgreg_weights::Model<'_>) -> WeightsTag {
    [model.hash[0], model.hash[1]]
}
