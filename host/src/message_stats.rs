//! `sgreg message-stats`: what sgreg's messages cost on real scenes — per scene of a pair set,
//! the coarse message (learned int8 features, shipped weights) on every link profile, and the
//! dense message of all its nodes' points.

use std::collections::BTreeSet;
use std::path::PathBuf;

use anyhow::{Context, Result};
use serde_json::json;
use sgreg_core::encode::Feature;
use sgreg_core::graph::Node;
use sgreg_core::message::profile::{ESP_NOW_V1, UDP};
use sgreg_core::message::{
    CoarseSender, MessageSummary, PROFILES, Profile, SendError, SenderConfig, weights_tag,
};

use crate::dense_message::{DenseMessage, NodePoints};
use crate::io::{PairSet, read_scene};
use crate::learned::LearnedModel;
use crate::pipeline::{NODES, Workspace};
use crate::scene::Scene;
use sgreg_core::graph::SceneGraph;

/// The published system's coarse cost per node (f32 features, f64 centers), bytes.
pub const SGREG_PUBLISHED_BYTES_PER_NODE: f64 = 540.0;

/// One full coarse message on one profile: `(profile name, frames, bytes)`.
pub type ProfileCost = (&'static str, usize, usize);

/// Costs of one scene.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneCost {
    /// Scene folder name.
    pub scene: String,
    /// Nodes sent.
    pub nodes: usize,
    /// Frames and bytes of one full coarse message per profile, in [`PROFILES`] order.
    pub per_profile: Vec<ProfileCost>,
    /// Dense message bytes (all nodes, UDP MTU).
    pub dense_bytes: usize,
    /// Points in it (5 cm voxels).
    pub dense_points: usize,
}

impl SceneCost {
    /// Bytes of the coarse message on ESP-NOW v1, the reference link.
    pub fn coarse_bytes(&self) -> usize {
        self.per_profile.iter().find(|p| p.0 == ESP_NOW_V1.name).map_or(0, |p| p.2)
    }

    /// Coarse bytes per node, frame overhead included.
    pub fn bytes_per_node(&self) -> f64 {
        self.coarse_bytes() as f64 / self.nodes.max(1) as f64
    }
}

/// The scene's full coarse message on every profile: `(profile, frames, bytes)`, with the
/// scene graph it was built from.
pub fn coarse_cost(
    scene: &Scene,
    learned: &LearnedModel,
) -> Result<(SceneGraph<NODES>, Vec<ProfileCost>)> {
    let resolve = |label: &str| Ok(learned.resolve(label).0);
    let (graph, _) = scene.to_graph_by::<NODES>(resolve)?;
    let mut workspace = Workspace::new();
    workspace
        .prepare(&graph, &graph, &learned.classes)
        .map_err(|e| anyhow::anyhow!("{}: edges and triplets: {e}", scene.name))?;
    workspace
        .encode(&learned.model)
        .map_err(|e| anyhow::anyhow!("{}: encoding: {e}", scene.name))?;
    let (nodes, features) = (workspace.graphs()[0].nodes(), workspace.features()[0]);
    let tag = weights_tag(&learned.model);
    let mut per_profile = Vec::new();
    for profile in PROFILES {
        let summary = full_message(nodes, features, tag, profile)
            .map_err(|e| anyhow::anyhow!("{}: {}: {e}", scene.name, profile.name))?;
        per_profile.push((profile.name, summary.frames, summary.bytes));
    }
    Ok((graph, per_profile))
}

/// Frames and bytes of one full coarse message of `nodes` with their `features` on `profile`.
pub fn full_message(
    nodes: &[Node],
    features: &[Feature],
    tag: sgreg_core::message::WeightsTag,
    profile: Profile,
) -> Result<MessageSummary, SendError> {
    let mut sender = CoarseSender::<NODES>::new(SenderConfig::new(1, tag));
    let mut buf = vec![0u8; profile.mtu];
    sender.send(nodes, features, profile, 0, None, &mut buf, |_| {})
}

/// Measures one scene.
pub fn scene_cost(scene: &Scene, learned: &LearnedModel) -> Result<SceneCost> {
    let (graph, per_profile) = coarse_cost(scene, learned)?;
    let ids: Vec<(u16, nalgebra::Point3<f32>)> =
        graph.nodes().iter().map(|n| (n.id, n.center)).collect();
    let nodes: Vec<NodePoints> = scene.dense_points(&ids);
    let dense = DenseMessage::encode(1, 0, &nodes, UDP.mtu)
        .with_context(|| format!("{}: dense message", scene.name))?;
    Ok(SceneCost {
        scene: scene.name.clone(),
        nodes: graph.len(),
        per_profile,
        dense_bytes: dense.bytes(),
        dense_points: dense.points,
    })
}

/// Every distinct scene of a pair set, in path order.
pub fn run(set: &PairSet, learned: &LearnedModel) -> Result<Vec<SceneCost>> {
    let dirs: BTreeSet<PathBuf> =
        set.pairs.iter().flat_map(|p| [p.src_dir.clone(), p.ref_dir.clone()]).collect();
    let bar = indicatif::ProgressBar::new(dirs.len() as u64);
    let costs = dirs
        .iter()
        .map(|dir| {
            bar.inc(1);
            let scene = read_scene(dir).with_context(|| format!("reading {}", dir.display()))?;
            scene_cost(&scene, learned)
        })
        .collect();
    bar.finish_and_clear();
    costs
}

/// JSON: a list with `scene, nodes, coarse_bytes, bytes_per_node, frames` (by profile),
/// `bytes` (coarse bytes by profile), `dense_bytes, dense_points`.
pub fn to_json(costs: &[SceneCost]) -> serde_json::Value {
    costs
        .iter()
        .map(|c| {
            let frames: serde_json::Map<_, _> =
                c.per_profile.iter().map(|p| (p.0.to_string(), json!(p.1))).collect();
            let bytes: serde_json::Map<_, _> =
                c.per_profile.iter().map(|p| (p.0.to_string(), json!(p.2))).collect();
            json!({
                "scene": c.scene,
                "nodes": c.nodes,
                "coarse_bytes": c.coarse_bytes(),
                "bytes_per_node": c.bytes_per_node(),
                "frames": frames,
                "bytes": bytes,
                "dense_bytes": c.dense_bytes,
                "dense_points": c.dense_points,
            })
        })
        .collect()
}

/// A table per scene and a summary against the published system.
pub fn render(costs: &[SceneCost]) -> String {
    let mut out = format!("{:<24} {:>5} {:>8} {:>6}", "scene", "nodes", "coarse B", "B/node");
    for p in PROFILES {
        out += &format!(" {:>10}", p.name.split('-').next().unwrap_or(p.name));
    }
    out += &format!(" {:>9} {:>7}\n", "dense B", "points");
    for c in costs {
        out += &format!(
            "{:<24} {:>5} {:>8} {:>6.1}",
            c.scene,
            c.nodes,
            c.coarse_bytes(),
            c.bytes_per_node()
        );
        for p in &c.per_profile {
            out += &format!(" {:>10}", format!("{}f/{}B", p.1, p.2));
        }
        out += &format!(" {:>9} {:>7}\n", c.dense_bytes, c.dense_points);
    }
    let nodes: usize = costs.iter().map(|c| c.nodes).sum();
    let worst = costs.iter().map(SceneCost::bytes_per_node).fold(0.0, f64::max);
    out += &format!(
        "\n{} scenes, {nodes} nodes; coarse on {} ({} B frames): worst {worst:.1} B/node",
        costs.len(),
        ESP_NOW_V1.name,
        ESP_NOW_V1.mtu
    );
    for p in PROFILES {
        let bytes: usize = costs
            .iter()
            .flat_map(|c| c.per_profile.iter().filter(|q| q.0 == p.name))
            .map(|q| q.2)
            .sum();
        out += &format!("\n  {:<22} {:>7.1} B/node", p.name, bytes as f64 / nodes.max(1) as f64);
    }
    let dense: usize = costs.iter().map(|c| c.dense_bytes).sum();
    let points: usize = costs.iter().map(|c| c.dense_points).sum();
    out += &format!(
        "\npublished SG-Reg: ≈ {SGREG_PUBLISHED_BYTES_PER_NODE:.0} B/node; dense: {:.2} B/point over {points} points\n",
        dense as f64 / points.max(1) as f64
    );
    out
}
