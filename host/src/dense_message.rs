//! Dense messages (DESIGN §6): the points of the nodes a peer asked for, voxel-downsampled and
//! sent as i16 offsets from each node's center, cut into CRC-checked chunks for a link MTU, with
//! selective-repeat recovery: the receiver answers with a bitmap of the chunks it holds and the
//! sender resends only the others.
//!
//! Chunk: `header (postcard) | segments | CRC-16`; a segment is `id (varint) | center (3 × i16
//! cm) | count (varint) | count × 3 × i16` — 6 bytes per point at [`OFFSET_UNIT_M`] (±327 m).

use std::collections::BTreeMap;

use nalgebra::Point3;
use serde::{Deserialize, Serialize};
use sgreg_core::message::wire::{Bytes, center_from_cm, center_to_cm};

/// Voxel size of the points sent, metres (DESIGN §5: node points at 5 cm).
pub const DENSE_VOXEL_M: f32 = 0.05;
/// One unit of a point offset: 1 mm, so an i16 spans ±32.7 m around the node center.
pub const OFFSET_UNIT_M: f32 = 0.001;
/// Bytes per point on the wire.
pub const POINT_BYTES: usize = 6;
/// Chunk format version.
pub const DENSE_VERSION: u8 = 1;
const CRC16: crc::Crc<u16> = crc::Crc::<u16>::new(&crc::CRC_16_IBM_3740);
/// Largest encoded chunk header.
const HEADER_MAX: usize = 1 + 1 + 3 + 3 + 3;
/// Largest segment header: id, center, count.
const SEGMENT_MAX: usize = 3 + 6 + 3;

/// Why a chunk or ack was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum DenseError {
    /// CRC mismatch or too short.
    #[error("chunk CRC mismatch")]
    Crc,
    /// Header or segment does not parse, or indices are out of range.
    #[error("malformed dense chunk")]
    Malformed,
    /// Another request's chunk.
    #[error("chunk of request {0}, expected {1}")]
    OtherRequest(u16, u16),
    /// MTU too small for a chunk header, one segment header and one point.
    #[error("MTU {0} B is too small for a dense chunk")]
    MtuTooSmall(usize),
    /// A node center beyond ±327 m (or not finite).
    #[error("node {0}: center beyond ±327 m or not finite")]
    CenterOutOfRange(u16),
    /// An offset does not fit i16 at the resolution.
    #[error("node {0}: a point lies more than 32.7 m from its center")]
    OffsetOutOfRange(u16),
}

#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
struct ChunkHeader {
    version: u8,
    agent: u8,
    request: u16,
    chunk: u16,
    chunks: u16,
}

#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
struct SegmentHeader {
    id: u16,
    center_cm: Bytes<6>,
    count: u16,
}

/// One node's points as sent: its center and points, metres, sender's map frame.
#[derive(Debug, Clone, PartialEq)]
pub struct NodePoints {
    /// Node id.
    pub id: u16,
    /// Node center.
    pub center: Point3<f32>,
    /// Points.
    pub points: Vec<Point3<f32>>,
}

fn from_cm(cm: &Bytes<6>) -> Point3<f32> {
    Point3::from(center_from_cm(cm))
}

/// The chunks of one dense message.
#[derive(Debug, Clone, PartialEq)]
pub struct DenseMessage {
    /// Request id this answers.
    pub request: u16,
    /// Encoded chunks, each ≤ the MTU.
    pub chunks: Vec<Vec<u8>>,
    /// Points carried.
    pub points: usize,
}

impl DenseMessage {
    /// Encodes `nodes` (points already downsampled) for a link of `mtu` bytes. Offsets are
    /// taken from the center as sent (rounded to 1 cm), so the receiver rebuilds each point
    /// to within half an offset unit.
    pub fn encode(
        agent: u8,
        request: u16,
        nodes: &[NodePoints],
        mtu: usize,
    ) -> Result<Self, DenseError> {
        // Body bytes per chunk: the MTU less the largest header and the CRC.
        let capacity = mtu
            .checked_sub(HEADER_MAX + 2)
            .filter(|&c| c >= SEGMENT_MAX + POINT_BYTES)
            .ok_or(DenseError::MtuTooSmall(mtu))?;
        // Bodies first (segments packed greedily), headers once the count is known.
        let mut bodies: Vec<Vec<u8>> = vec![Vec::new()];
        let mut points = 0;
        for node in nodes {
            let c = node.center;
            let sent_center =
                center_to_cm([c.x, c.y, c.z]).map_err(|_| DenseError::CenterOutOfRange(node.id))?;
            let origin = from_cm(&sent_center);
            let mut offsets = Vec::with_capacity(node.points.len());
            for p in &node.points {
                let d = (p - origin) / OFFSET_UNIT_M;
                let fits = |v: f32| v.abs() <= f32::from(i16::MAX);
                if !(fits(d.x) && fits(d.y) && fits(d.z)) {
                    return Err(DenseError::OffsetOutOfRange(node.id));
                }
                offsets.push([d.x.round() as i16, d.y.round() as i16, d.z.round() as i16]);
            }
            points += offsets.len();
            let mut rest = &offsets[..];
            while !rest.is_empty() {
                let body = bodies.last_mut().expect("one body at least");
                let free = capacity.saturating_sub(body.len() + SEGMENT_MAX);
                let take = (free / POINT_BYTES).min(rest.len()).min(usize::from(u16::MAX));
                if take == 0 {
                    bodies.push(Vec::new());
                    continue;
                }
                let segment =
                    SegmentHeader { id: node.id, center_cm: sent_center, count: take as u16 };
                body.extend(postcard::to_stdvec(&segment).expect("fixed-size header serialises"));
                for o in &rest[..take] {
                    for v in o {
                        body.extend_from_slice(&v.to_le_bytes());
                    }
                }
                rest = &rest[take..];
            }
        }
        let count = bodies.len() as u16;
        let chunks = bodies
            .into_iter()
            .enumerate()
            .map(|(i, body)| {
                let header = ChunkHeader {
                    version: DENSE_VERSION,
                    agent,
                    request,
                    chunk: i as u16,
                    chunks: count,
                };
                let mut chunk = postcard::to_stdvec(&header).expect("header serialises");
                chunk.extend(body);
                let crc = CRC16.checksum(&chunk).to_le_bytes();
                chunk.extend_from_slice(&crc);
                chunk
            })
            .collect();
        Ok(Self { request, chunks, points })
    }

    /// Total bytes of all chunks.
    pub fn bytes(&self) -> usize {
        self.chunks.iter().map(Vec::len).sum()
    }

    /// The chunks an ack does not list as received.
    pub fn missing<'a>(&'a self, ack: &'a Ack) -> impl Iterator<Item = &'a [u8]> + 'a {
        self.chunks.iter().enumerate().filter(|(i, _)| !ack.has(*i)).map(|(_, c)| c.as_slice())
    }
}

/// A receiver's acknowledgement: which chunks of a request it holds.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Ack {
    /// Request id.
    pub request: u16,
    /// Bit `i` set when chunk `i` has arrived.
    pub bitmap: Vec<u8>,
}

impl Ack {
    /// True when chunk `i` is held.
    pub fn has(&self, i: usize) -> bool {
        self.bitmap.get(i / 8).is_some_and(|b| b & (1 << (i % 8)) != 0)
    }

    /// Wire bytes (postcard).
    pub fn to_bytes(&self) -> Vec<u8> {
        postcard::to_stdvec(self).expect("ack serialises")
    }

    /// Parses wire bytes.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, DenseError> {
        postcard::from_bytes(bytes).map_err(|_| DenseError::Malformed)
    }
}

/// Reassembles one dense message from chunks in any order.
#[derive(Debug, Clone, Default)]
pub struct DenseReceiver {
    request: u16,
    chunks: Option<u16>,
    received: Vec<bool>,
    nodes: BTreeMap<u16, Vec<(u16, Point3<f32>)>>,
}

impl DenseReceiver {
    /// Expects the answer to `request`.
    pub fn new(request: u16) -> Self {
        Self { request, ..Self::default() }
    }

    /// Checks and stores one chunk (duplicates are ignored). Nothing changes on error.
    pub fn apply(&mut self, chunk: &[u8]) -> Result<(), DenseError> {
        let split = chunk.len().checked_sub(2).ok_or(DenseError::Crc)?;
        if CRC16.checksum(&chunk[..split]).to_le_bytes() != chunk[split..] {
            return Err(DenseError::Crc);
        }
        let (header, mut rest) = postcard::take_from_bytes::<ChunkHeader>(&chunk[..split])
            .map_err(|_| DenseError::Malformed)?;
        if header.request != self.request {
            return Err(DenseError::OtherRequest(header.request, self.request));
        }
        let total = self.chunks.unwrap_or(header.chunks);
        if header.version != DENSE_VERSION || header.chunks != total || header.chunk >= total {
            return Err(DenseError::Malformed);
        }
        let mut decoded: Vec<(u16, Point3<f32>)> = Vec::new();
        while !rest.is_empty() {
            let (segment, after) = postcard::take_from_bytes::<SegmentHeader>(rest)
                .map_err(|_| DenseError::Malformed)?;
            let len = usize::from(segment.count) * POINT_BYTES;
            let raw = after.get(..len).ok_or(DenseError::Malformed)?;
            let origin = from_cm(&segment.center_cm);
            for p in raw.chunks_exact(POINT_BYTES) {
                let v = |i: usize| {
                    f32::from(i16::from_le_bytes([p[2 * i], p[2 * i + 1]])) * OFFSET_UNIT_M
                };
                decoded.push((segment.id, origin + nalgebra::Vector3::new(v(0), v(1), v(2))));
            }
            rest = &after[len..];
        }
        self.chunks = Some(total);
        self.received.resize(usize::from(total), false);
        let slot = &mut self.received[usize::from(header.chunk)];
        if !*slot {
            *slot = true;
            for (id, p) in decoded {
                self.nodes.entry(id).or_default().push((header.chunk, p));
            }
        }
        Ok(())
    }

    /// True once every chunk has arrived.
    pub fn is_complete(&self) -> bool {
        self.chunks.is_some() && self.received.iter().all(|&r| r)
    }

    /// The acknowledgement to send back.
    pub fn ack(&self) -> Ack {
        let mut bitmap = vec![0u8; self.received.len().div_ceil(8)];
        for (i, _) in self.received.iter().enumerate().filter(|(_, r)| **r) {
            bitmap[i / 8] |= 1 << (i % 8);
        }
        Ack { request: self.request, bitmap }
    }

    /// Points per node received so far, in chunk order.
    pub fn nodes(&self) -> BTreeMap<u16, Vec<Point3<f32>>> {
        self.nodes
            .iter()
            .map(|(&id, pts)| {
                let mut pts = pts.clone();
                pts.sort_by_key(|(chunk, _)| *chunk);
                (id, pts.into_iter().map(|(_, p)| p).collect())
            })
            .collect()
    }
}
