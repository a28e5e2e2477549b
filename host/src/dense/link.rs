//! What crosses the link in dense mode: the reference agent's coarse message, then, for the
//! reference nodes the coarse matches name, a dense message of their points (DESIGN §5). The
//! registering agent keeps its own whole cloud; the reference side is rebuilt from the chunks
//! it receives, exactly as decoded (5 cm voxels, 1 mm offsets).

use std::collections::BTreeMap;

use anyhow::{Context, Result, ensure};
use nalgebra::Point3;
use sgreg_core::message::profile::UDP;

use crate::dense_message::{DENSE_VOXEL_M, DenseMessage, DenseReceiver};
use crate::scene::Scene;
use crate::voxel::voxel_count;

/// Agent id of the reference side in the simulated exchange.
const REFERENCE_AGENT: u8 = 2;
/// Bytes of one point as a whole-cloud method sends it (three f32).
pub const RAW_POINT_BYTES: usize = 12;

/// Received points per reference node id, reference frame.
pub type NodeClouds = BTreeMap<u16, Vec<Point3<f32>>>;

/// Bytes on the link for one dense registration, beside a whole-cloud method's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LinkBytes {
    /// The reference graph's full coarse message on ESP-NOW v1, frame overhead included.
    pub coarse: usize,
    /// The dense message of the requested nodes (UDP-sized chunks, headers and CRCs included).
    pub dense: usize,
    /// Points the dense message carried.
    pub dense_points: usize,
    /// The whole reference cloud at 5 cm voxels as three f32 per point (what KISS-Matcher and
    /// other whole-cloud registrations need on the link): a comparison figure the registration
    /// itself never needs, so it is `None` until a report asks [`whole_cloud_bytes`].
    pub whole_cloud: Option<usize>,
}

impl LinkBytes {
    /// Coarse plus dense bytes.
    pub fn total(&self) -> usize {
        self.coarse + self.dense
    }
}

/// Bytes of the whole `reference` cloud at 5 cm voxels as three f32 per point.
pub fn whole_cloud_bytes(reference: &Scene) -> usize {
    voxel_count(&reference.points, f64::from(DENSE_VOXEL_M)) * RAW_POINT_BYTES
}

/// The reference nodes `requested` (ids, deduplicated) sent as a dense message over UDP-sized
/// chunks and decoded again: the points the registering agent gets per node, with the bytes it
/// cost beside `coarse_bytes` (the reference's full coarse message).
pub fn request_points(
    reference: &Scene,
    requested: &[u16],
    coarse_bytes: usize,
) -> Result<(NodeClouds, LinkBytes)> {
    let mut ids = requested.to_vec();
    ids.sort_unstable();
    ids.dedup();
    let known: Vec<(u16, Point3<f32>)> = ids
        .iter()
        .filter_map(|&id| reference.nodes.iter().find(|n| n.id == id))
        .map(|n| (n.id, n.center))
        .collect();
    let nodes = reference.dense_points(&known);
    let request = 1;
    let message = DenseMessage::encode(REFERENCE_AGENT, request, &nodes, UDP.mtu)
        .with_context(|| format!("{}: dense message", reference.name))?;
    let mut receiver = DenseReceiver::new(request);
    for chunk in &message.chunks {
        receiver.apply(chunk).with_context(|| format!("{}: dense chunk", reference.name))?;
    }
    ensure!(receiver.is_complete(), "{}: dense message incomplete", reference.name);
    let bytes = LinkBytes {
        coarse: coarse_bytes,
        dense: message.bytes(),
        dense_points: message.points,
        whole_cloud: None,
    };
    Ok((receiver.nodes(), bytes))
}
