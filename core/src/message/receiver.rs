//! The receiving side: a remote agent's graph kept in fixed capacity, rebuilt from whatever
//! frames arrive, in any order, duplicated or not.

use core::fmt;

use super::auth::{MacKey, ReplayError, ReplayGuard};
use super::frame::{Frame, FrameError};
use super::wire::WeightsTag;
use crate::encode::{FEATURE, Feature};

/// Why a frame was not applied. A refused frame changes no state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum MessageError {
    /// Corrupt, malformed, unsigned where required, or forged.
    Frame(FrameError),
    /// Features from other weights: never matched against ours.
    WeightsMismatch {
        /// Tag in the frame.
        theirs: WeightsTag,
        /// Our tag.
        ours: WeightsTag,
    },
    /// From a different agent than this map follows.
    OtherAgent(u8),
    /// A replayed signed frame, or no room to track the sender.
    Replay(ReplayError),
    /// A record with a scale that is not finite and positive.
    BadScale,
}

impl fmt::Display for MessageError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Frame(e) => write!(f, "{e}"),
            Self::WeightsMismatch { theirs, ours } => {
                write!(f, "features from weights {theirs:02x?}, ours are {ours:02x?}")
            }
            Self::OtherAgent(a) => write!(f, "frame from agent {a}, not the one followed"),
            Self::Replay(ReplayError::Replayed) => write!(f, "replayed frame"),
            Self::Replay(ReplayError::TooManySenders) => write!(f, "too many senders to track"),
            Self::BadScale => write!(f, "feature scale not finite and positive"),
        }
    }
}

impl core::error::Error for MessageError {}

impl From<FrameError> for MessageError {
    fn from(e: FrameError) -> Self {
        Self::Frame(e)
    }
}

/// A remote node as received.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct RemoteNode {
    /// Id in the sender's graph.
    pub id: u16,
    /// Center in the sender's map frame, metres (1 cm resolution).
    pub center: [f32; 3],
    /// Horizontal box size (length, width), metres (4 cm resolution, sides ≥ 10.2 m saturate).
    pub footprint: [f32; 2],
    /// Feature (parts not yet received are zero).
    pub feature: Feature,
    /// Parts the feature was split into.
    pub parts: u8,
    /// Bit `i` set when part `i` has arrived.
    pub received: u8,
    /// Message sequence of the values held.
    pub sequence: u16,
    /// Latest full message that carried it (or the delta that added it).
    pub refreshed: u16,
}

impl RemoteNode {
    /// True when every part of the feature has arrived.
    pub fn is_complete(&self) -> bool {
        u32::from(self.received) == (1u32 << self.parts) - 1
    }
}

/// What one applied frame did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct ApplyReport {
    /// Message sequence.
    pub sequence: u16,
    /// Fragment index.
    pub fragment: u8,
    /// Records in the frame.
    pub records: usize,
    /// Records that updated or added a node.
    pub applied: usize,
    /// Records older than what is held (reordered frames), ignored.
    pub stale: usize,
    /// New nodes that did not fit the capacity.
    pub dropped: usize,
    /// Nodes removed because two full refreshes passed without them.
    pub removed: usize,
}

/// True when sequence `a` is after `b` (serial-number arithmetic, RFC 1982).
fn after(a: u16, b: u16) -> bool {
    (a.wrapping_sub(b) as i16) > 0
}

/// One remote agent's graph, up to `N` nodes.
#[derive(Debug, Clone)]
pub struct RemoteMap<const N: usize> {
    weights: WeightsTag,
    agent: Option<u8>,
    nodes: heapless::Vec<RemoteNode, N>,
    /// Sequences of the last three full messages seen, newest first.
    full: [Option<u16>; 3],
}

impl<const N: usize> RemoteMap<N> {
    /// An empty map that accepts features made by the weights tagged `weights`, from the first
    /// agent it hears (or only from `agent`).
    pub const fn new(weights: WeightsTag, agent: Option<u8>) -> Self {
        Self { weights, agent, nodes: heapless::Vec::new(), full: [None; 3] }
    }

    /// Forgets every node and follows `agent` (or the first agent heard) with `weights`, in
    /// place (a fresh map of 64 nodes is ≈ 10 KB: too much to build on a small stack).
    pub fn reset(&mut self, weights: WeightsTag, agent: Option<u8>) {
        self.weights = weights;
        self.agent = agent;
        self.nodes.clear();
        self.full = [None; 3];
    }

    /// The agent followed (once heard).
    pub fn agent(&self) -> Option<u8> {
        self.agent
    }

    /// Every node held, complete or not.
    pub fn nodes(&self) -> &[RemoteNode] {
        &self.nodes
    }

    /// Nodes whose whole feature has arrived.
    pub fn complete(&self) -> impl Iterator<Item = &RemoteNode> {
        self.nodes.iter().filter(|n| n.is_complete())
    }

    /// Checks `bytes` and applies it. With `key`, only frames signed with it are accepted and
    /// `guard` rejects replays. Nothing changes unless the result is `Ok`.
    pub fn apply<const S: usize>(
        &mut self,
        bytes: &[u8],
        key: Option<&MacKey>,
        guard: &mut ReplayGuard<S>,
    ) -> Result<ApplyReport, MessageError> {
        let frame = Frame::decode(bytes, key)?;
        let header = frame.header;
        if header.weights.0 != self.weights {
            return Err(MessageError::WeightsMismatch {
                theirs: header.weights.0,
                ours: self.weights,
            });
        }
        if self.agent.is_some_and(|a| a != header.agent) {
            return Err(MessageError::OtherAgent(header.agent));
        }
        for record in frame.records() {
            let scale = record?.meta.scale();
            if !(scale.is_finite() && scale > 0.0) {
                return Err(MessageError::BadScale);
            }
        }
        if let (Some(_), Some(timestamp)) = (key, frame.timestamp) {
            guard.accept(header.agent, timestamp).map_err(MessageError::Replay)?;
        }
        // Accepted: from here on state changes.
        self.agent = Some(header.agent);
        let sequence = header.sequence();
        let mut report = ApplyReport { sequence, fragment: header.fragment, ..Default::default() };
        if !header.is_delta() && self.full[0] != Some(sequence) {
            let is_newer = self.full[0].is_none_or(|newest| after(sequence, newest));
            if is_newer {
                self.full = [Some(sequence), self.full[0], self.full[1]];
                report.removed = self.remove_stale();
            }
        }
        let parts = header.parts() as u8;
        for record in frame.records().flatten() {
            report.records += 1;
            let id = record.meta.id;
            let bit = 1u8 << record.index;
            let held = self.nodes.iter().position(|n| n.id == id);
            let node = match held {
                Some(i) => &mut self.nodes[i],
                None => {
                    let fresh = RemoteNode {
                        id,
                        center: record.meta.center(),
                        footprint: record.meta.footprint(),
                        feature: Feature { values: [0; FEATURE], scale: record.meta.scale() },
                        parts,
                        received: 0,
                        sequence,
                        refreshed: sequence,
                    };
                    if self.nodes.push(fresh).is_err() {
                        report.dropped += 1;
                        continue;
                    }
                    let last = self.nodes.len() - 1;
                    &mut self.nodes[last]
                }
            };
            if after(node.sequence, sequence) {
                report.stale += 1;
                continue;
            }
            if after(sequence, node.sequence) || node.parts != parts {
                // Newer values (or another split): earlier parts no longer belong with them.
                node.received = 0;
                node.parts = parts;
                node.feature.values = [0; FEATURE];
            }
            node.sequence = sequence;
            node.center = record.meta.center();
            node.footprint = record.meta.footprint();
            node.feature.scale = record.meta.scale();
            let start = usize::from(record.index) * record.len;
            if let Some(slot) = node.feature.values.get_mut(start..start + record.len) {
                slot.copy_from_slice(&record.values[..record.len]);
            }
            node.received |= bit;
            if !header.is_delta() || after(sequence, node.refreshed) {
                node.refreshed = sequence;
            }
            report.applied += 1;
        }
        Ok(report)
    }

    /// Drops nodes not refreshed since the oldest of the last three full messages.
    fn remove_stale(&mut self) -> usize {
        let Some(oldest) = self.full[2] else { return 0 };
        let before = self.nodes.len();
        self.nodes.retain(|n| !after(oldest, n.refreshed));
        before - self.nodes.len()
    }
}
