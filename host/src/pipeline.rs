//! Registration of two scenes read from disk, on top of the core's coarse pipeline:
//! scene → core graph → edges/triplets → node matches → GNC on matched centers.

use std::time::Instant;

use anyhow::Result;
use nalgebra::Point3;
use sgreg_core::coarse::{CoarseConfig, CoarseWorkspace};
use sgreg_core::pose::GncResult;

use crate::labels::LabelVocabulary;
use crate::scene::Scene;

/// Node capacity used for real scenes (the device default); larger scenes keep the 64 nodes
/// with the most points (see [`Scene::to_graph`]).
pub const NODES: usize = 64;
/// Match capacity: mutual top-3.
pub const MATCHES: usize = 3 * NODES;
/// GNC inliers needed to accept a registration.
pub const ACCEPT_MIN_INLIERS: usize = 4;

/// The workspace of one registration (≈ 100 KB, reuse it across pairs).
pub type Workspace = CoarseWorkspace<NODES, MATCHES>;

/// A node match between the two scenes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NodeMatch {
    /// Source node id.
    pub src_id: u16,
    /// Reference node id.
    pub ref_id: u16,
    /// Source node center, source frame.
    pub src_center: Point3<f32>,
    /// Reference node center, reference frame.
    pub ref_center: Point3<f32>,
    /// Dual-softmax confidence.
    pub confidence: f32,
    /// Kept by GNC (false when no pose was found).
    pub inlier: bool,
}

/// What a coarse registration of two scenes produced.
#[derive(Debug, Clone)]
pub struct Registration {
    /// Node matches.
    pub matches: Vec<NodeMatch>,
    /// The pose, or why there is none.
    pub pose: Result<GncResult, sgreg_core::coarse::CoarseError>,
    /// Milliseconds of the graph, match and pose stages.
    pub stage_ms: [f64; 3],
}

impl Registration {
    /// The system trusts its estimate: a pose with at least [`ACCEPT_MIN_INLIERS`] inliers.
    pub fn accepted(&self) -> bool {
        self.pose.as_ref().is_ok_and(|p| p.inlier_count >= ACCEPT_MIN_INLIERS)
    }
}

/// Milliseconds since `since`.
pub(crate) fn ms(since: Instant) -> f64 {
    since.elapsed().as_secs_f64() * 1e3
}

/// Coarse registration of `src` onto `reference` (estimates `T_ref_src`).
pub fn register_coarse(
    src: &Scene,
    reference: &Scene,
    workspace: &mut Workspace,
) -> Result<Registration> {
    let t_graph = Instant::now();
    let mut vocabulary = LabelVocabulary::new();
    let (src_graph, _) = src.to_graph::<NODES>(&mut vocabulary)?;
    let (ref_graph, _) = reference.to_graph::<NODES>(&mut vocabulary)?;
    let config = CoarseConfig::default();
    workspace
        .prepare(&src_graph, &ref_graph, &vocabulary.classes())
        .map_err(|e| anyhow::anyhow!("building edges and triplets: {e}"))?;
    let graph_ms = ms(t_graph);

    let t_match = Instant::now();
    let found =
        workspace.match_nodes(&config).map_err(|e| anyhow::anyhow!("matching nodes: {e}"))?;
    let match_ms = ms(t_match);
    let [g_src, g_ref] = workspace.graphs();
    let mut matches: Vec<NodeMatch> = found
        .iter()
        .filter_map(|m| {
            let (a, b) = (
                g_src.nodes().get(usize::from(m.src))?,
                g_ref.nodes().get(usize::from(m.reference))?,
            );
            Some(NodeMatch {
                src_id: a.id,
                ref_id: b.id,
                src_center: a.center,
                ref_center: b.center,
                confidence: m.confidence,
                inlier: false,
            })
        })
        .collect();

    let t_pose = Instant::now();
    let solved = workspace.solve(found, &config);
    let pose_ms = ms(t_pose);
    let pose = solved.map(|r| {
        for (m, &inlier) in matches.iter_mut().zip(&r.inliers) {
            m.inlier = inlier;
        }
        r.pose
    });
    Ok(Registration { matches, pose, stage_ms: [graph_ms, match_ms, pose_ms] })
}
