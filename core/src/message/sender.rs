//! The sending side: one coarse message per call, full or delta, cut into node-aligned frames
//! for a link profile.

use core::fmt;

use super::auth::MacKey;
use super::frame::{FrameError, FrameWriter};
use super::profile::Profile;
use super::wire::{
    Bytes, FLAG_DELTA, FLAG_LAST, FORMAT_VERSION, FrameHeader, NodeMeta, NodePart, NodeRecord,
    PARTS_SHIFT, RecordError, VERSION_SHIFT, WeightsTag, feature_bytes,
};
use crate::encode::{FEATURE, Feature};
use crate::graph::Node;

/// Settings of a sender.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SenderConfig {
    /// This agent's id.
    pub agent: u8,
    /// Tag of the weights that made the features (first 2 bytes of their SHA-256).
    pub weights: WeightsTag,
    /// Every this many messages is a full refresh (1: every message is full).
    pub refresh_every: u16,
    /// A node whose center moved, or whose box size changed, by more than this (metres) is
    /// resent in a delta.
    pub center_threshold_m: f32,
    /// A node whose feature's cosine to the last sent one is below this is resent.
    pub min_cosine: f32,
}

impl SenderConfig {
    /// Defaults: a full refresh every 10 messages, 5 cm, cosine 0.99.
    pub fn new(agent: u8, weights: WeightsTag) -> Self {
        Self { agent, weights, refresh_every: 10, center_threshold_m: 0.05, min_cosine: 0.99 }
    }
}

/// Why a message could not be sent.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum SendError {
    /// Nodes and features differ in number, or there are more nodes than the sender holds.
    Capacity,
    /// More than 256 frames.
    TooManyFragments,
    /// A node does not quantise (center or scale).
    Record(RecordError),
    /// A frame could not be written (buffer too small for the profile).
    Frame(FrameError),
}

impl fmt::Display for SendError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Capacity => write!(f, "more nodes than the sender holds, or features ≠ nodes"),
            Self::TooManyFragments => write!(f, "message needs more than 256 frames"),
            Self::Record(e) => write!(f, "node: {e}"),
            Self::Frame(e) => write!(f, "frame: {e}"),
        }
    }
}

impl core::error::Error for SendError {}

/// What one message cost.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct MessageSummary {
    /// Message sequence number.
    pub sequence: u16,
    /// Full refresh (false: delta).
    pub full: bool,
    /// Nodes carried.
    pub nodes: usize,
    /// Frames emitted.
    pub frames: usize,
    /// Bytes emitted, all frames.
    pub bytes: usize,
}

#[derive(Debug, Clone, Copy)]
struct Sent {
    id: u16,
    center: [f32; 3],
    footprint: [f32; 2],
    feature: Feature,
}

/// Sender state: sequence, signing clock, and what the receiver was last told (`N` nodes).
#[derive(Debug, Clone)]
pub struct CoarseSender<const N: usize> {
    config: SenderConfig,
    sequence: u16,
    /// Messages since the last full one (0: the next is full).
    since_full: u16,
    last_timestamp: u64,
    sent: heapless::Vec<Sent, N>,
}

fn cosine(a: &Feature, b: &Feature) -> f32 {
    let (mut ab, mut aa, mut bb) = (0i64, 0i64, 0i64);
    for (&x, &y) in a.values.iter().zip(&b.values) {
        let (x, y) = (i64::from(x), i64::from(y));
        ab += x * y;
        aa += x * x;
        bb += y * y;
    }
    if aa == 0 || bb == 0 {
        return if aa == bb { 1.0 } else { 0.0 };
    }
    ab as f32 / libm::sqrtf(aa as f32 * bb as f32)
}

impl<const N: usize> CoarseSender<N> {
    /// A sender whose first message is full.
    pub fn new(config: SenderConfig) -> Self {
        Self { config, sequence: 0, since_full: 0, last_timestamp: 0, sent: heapless::Vec::new() }
    }

    /// Sequence number the next message gets.
    pub fn next_sequence(&self) -> u16 {
        self.sequence
    }

    fn changed(&self, node: &Node, feature: &Feature) -> bool {
        let center = [node.center.x, node.center.y, node.center.z];
        let footprint = node.footprint();
        let distance2 =
            |a: &[f32], b: &[f32]| -> f32 { a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum() };
        let threshold2 = self.config.center_threshold_m * self.config.center_threshold_m;
        match self.sent.iter().find(|s| s.id == node.id) {
            None => true,
            Some(s) => {
                distance2(&center, &s.center) > threshold2
                    || distance2(&footprint, &s.footprint) > threshold2
                    || cosine(&s.feature, feature) < self.config.min_cosine
                    || (s.feature.scale - feature.scale).abs() > 0.01 * s.feature.scale
            }
        }
    }

    /// Makes the next message from `nodes` and their `features` (same order) and hands each
    /// frame to `emit`. `time_s` is the header time (seconds, wrapping at 256); `signer` is the
    /// key and the current time in 10 µs units (frame timestamps are made strictly increasing
    /// from it). `buf` must hold one frame of `profile`.
    #[allow(clippy::too_many_arguments)]
    pub fn send(
        &mut self,
        nodes: &[Node],
        features: &[Feature],
        profile: Profile,
        time_s: u8,
        signer: Option<(&MacKey, u64)>,
        buf: &mut [u8],
        mut emit: impl FnMut(&[u8]),
    ) -> Result<MessageSummary, SendError> {
        if nodes.len() != features.len() || nodes.len() > N {
            return Err(SendError::Capacity);
        }
        let signed = signer.is_some();
        let full = self.since_full == 0;
        // Which nodes go out, as metadata; checked before any state changes.
        let mut chosen: heapless::Vec<(NodeMeta, usize), N> = heapless::Vec::new();
        for (i, (node, feature)) in nodes.iter().zip(features).enumerate() {
            if full || self.changed(node, feature) {
                let center = [node.center.x, node.center.y, node.center.z];
                let meta = NodeMeta::new(node.id, center, node.footprint(), feature.scale)
                    .map_err(SendError::Record)?;
                chosen.push((meta, i)).map_err(|_| SendError::Capacity)?;
            }
        }
        let parts = profile.parts(signed).max(1);
        let per_frame = profile.records_per_frame(signed).max(1);
        let records = chosen.len() * parts;
        let frames = records.div_ceil(per_frame).max(1);
        if frames > 256 {
            return Err(SendError::TooManyFragments);
        }
        let mut summary = MessageSummary {
            sequence: self.sequence,
            full,
            nodes: chosen.len(),
            ..Default::default()
        };
        let parts_bits = (parts.trailing_zeros() as u8) << PARTS_SHIFT;
        for fragment in 0..frames {
            let mut flags = parts_bits;
            if !full {
                flags |= FLAG_DELTA;
            }
            if fragment + 1 == frames {
                flags |= FLAG_LAST;
            }
            let header = FrameHeader {
                version_flags: (FORMAT_VERSION << VERSION_SHIFT) | flags,
                agent: self.config.agent,
                sequence: Bytes(self.sequence.to_le_bytes()),
                time_s,
                fragment: fragment as u8,
                weights: Bytes(self.config.weights),
            };
            let mut writer = FrameWriter::new(buf, &header).map_err(SendError::Frame)?;
            let first = fragment * per_frame;
            for r in first..(first + per_frame).min(records) {
                let (meta, i) = chosen[r / parts];
                let values = feature_bytes(&features[i]);
                let index = r % parts;
                match parts {
                    1 => writer.push(&NodeRecord { meta, values: Bytes(values) }),
                    2 => writer.push(&NodePart::<64> {
                        meta,
                        index: index as u8,
                        values: Bytes(sub_array(&values, index)),
                    }),
                    _ => writer.push(&NodePart::<32> {
                        meta,
                        index: index as u8,
                        values: Bytes(sub_array(&values, index)),
                    }),
                }
                .map_err(SendError::Frame)?;
            }
            let signing = signer.map(|(key, now)| {
                self.last_timestamp = now.max(self.last_timestamp + 1);
                (key, self.last_timestamp)
            });
            let len = writer.finish(signing).map_err(SendError::Frame)?;
            emit(&buf[..len]);
            summary.frames += 1;
            summary.bytes += len;
        }
        // Remember what the receiver was told.
        if full {
            self.sent.clear();
        }
        for &(meta, i) in &chosen {
            let (node, feature) = (&nodes[i], features[i]);
            let entry = Sent {
                id: meta.id,
                center: [node.center.x, node.center.y, node.center.z],
                footprint: node.footprint(),
                feature,
            };
            match self.sent.iter_mut().find(|s| s.id == meta.id) {
                Some(s) => *s = entry,
                // Capacity N ≥ nodes.len() was checked above.
                None => {
                    let _ = self.sent.push(entry);
                }
            }
        }
        self.sequence = self.sequence.wrapping_add(1);
        self.since_full = (self.since_full + 1) % self.config.refresh_every.max(1);
        Ok(summary)
    }
}

/// Values `index·D .. (index+1)·D` of a feature.
fn sub_array<const D: usize>(values: &[u8; FEATURE], index: usize) -> [u8; D] {
    let mut out = [0u8; D];
    if let Some(src) = values.get(index * D..(index + 1) * D) {
        out.copy_from_slice(src);
    }
    out
}
