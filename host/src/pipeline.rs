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
pub const ACCEPT_MIN_INLIERS: usize = 5;
/// Share of the correspondences given to GNC that it must keep to accept a registration.
///
/// Chosen on the training scenes (scene0000–0003) and 40 unseen synthetic pairs, never on the
/// validation scenes: with 5 inliers and 80 % kept, none of the 39 registrations accepted
/// there failed. Coarse poses from a few partially seen objects are often 0.2–0.5 m off; this
/// rule declines them (a user then asks for dense refinement) instead of trusting them.
pub const ACCEPT_MIN_INLIER_RATIO: f32 = 0.8;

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
    /// The system trusts its estimate: a pose with at least [`ACCEPT_MIN_INLIERS`] inliers that
    /// are at least [`ACCEPT_MIN_INLIER_RATIO`] of GNC's input.
    pub fn accepted(&self) -> bool {
        self.pose.as_ref().is_ok_and(|p| {
            p.inlier_count >= ACCEPT_MIN_INLIERS && p.inlier_ratio >= ACCEPT_MIN_INLIER_RATIO
        })
    }
}

/// Milliseconds since `since`.
pub(crate) fn ms(since: Instant) -> f64 {
    since.elapsed().as_secs_f64() * 1e3
}

/// How node matches are proposed before the pose.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum CoarseMethod {
    /// The learned int8 encoder (the shipped weights), dual softmax, mutual top-3, then the
    /// maximum clique of center-consistent matches (2 × 1.0 m) and GNC on it.
    #[default]
    Learned,
    /// The core's training-free descriptors, dual softmax, mutual top-3, GNC.
    Descriptor,
    /// Every same-label pair is a candidate; the maximum clique of pairwise-consistent
    /// candidates (centers, 2 × 1.0 m, DESIGN §5 coarse-only) is kept.
    LabelClique,
}

/// Pairwise tolerance of the coarse-only clique on node centers, metres (δ = 1.0 m, edge < 2δ).
pub const CENTER_CLIQUE_THRESHOLD_M: f32 = 2.0;

/// The shipped model, parsed and hash-checked once per process.
pub(crate) fn shipped_model() -> Result<&'static crate::learned::LearnedModel> {
    static SHIPPED: std::sync::OnceLock<crate::learned::LearnedModel> = std::sync::OnceLock::new();
    if let Some(model) = SHIPPED.get() {
        return Ok(model);
    }
    let model = crate::learned::LearnedModel::shipped()?;
    Ok(SHIPPED.get_or_init(|| model))
}

/// Coarse registration of `src` onto `reference` (estimates `T_ref_src`) by `method`;
/// `learned` is the model of [`CoarseMethod::Learned`] (the shipped weights when `None`).
pub fn register(
    src: &Scene,
    reference: &Scene,
    workspace: &mut Workspace,
    method: CoarseMethod,
    learned: Option<&crate::learned::LearnedModel>,
) -> Result<Registration> {
    match method {
        CoarseMethod::Learned => match learned {
            Some(model) => register_learned(src, reference, workspace, model),
            None => register_learned(src, reference, workspace, shipped_model()?),
        },
        CoarseMethod::Descriptor => register_coarse(src, reference, workspace),
        CoarseMethod::LabelClique => Ok(register_label_clique(src, reference)),
    }
}

/// Label-equality candidates pruned by an exact maximum clique on centers, then GNC-TLS on the
/// clique (noise bound 0.5 m, 4-DoF).
pub fn register_label_clique(src: &Scene, reference: &Scene) -> Registration {
    use crate::robust::{compatibility_graph, max_clique};
    use sgreg_core::pose::{Correspondences, GncConfig, gnc_tls};
    let t_graph = Instant::now();
    // Floors and ceilings are not objects to match (the core's exact class names).
    let names = sgreg_core::graph::ClassNames::DEFAULT;
    let skipped = |label: &str| names.floor.contains(&label) || names.ceiling.contains(&label);
    let mut candidates = Vec::new();
    for a in src.nodes.iter().filter(|n| !skipped(&n.label)) {
        for b in reference.nodes.iter().filter(|n| n.label == a.label) {
            candidates.push((a, b));
        }
    }
    let ps: Vec<Point3<f32>> = candidates.iter().map(|(a, _)| a.center).collect();
    let qs: Vec<Point3<f32>> = candidates.iter().map(|(_, b)| b.center).collect();
    let graph = compatibility_graph(&ps, &qs, CENTER_CLIQUE_THRESHOLD_M, false);
    let graph_ms = ms(t_graph);
    let t_match = Instant::now();
    let clique = max_clique(&graph, &[], 100_000).vertices;
    let match_ms = ms(t_match);
    let t_pose = Instant::now();
    let (cp, cq): (Vec<_>, Vec<_>) = clique.iter().map(|&i| (ps[i], qs[i])).unzip();
    let (mut weights, mut inliers) = (vec![0.0; cp.len()], vec![false; cp.len()]);
    let pose =
        gnc_tls(&Correspondences::new(&cp, &cq), &GncConfig::default(), &mut weights, &mut inliers)
            .map_err(sgreg_core::coarse::CoarseError::Pose);
    let pose_ms = ms(t_pose);
    let matches = clique
        .iter()
        .zip(&inliers)
        .map(|(&i, &inlier)| NodeMatch {
            src_id: candidates[i].0.id,
            ref_id: candidates[i].1.id,
            src_center: ps[i],
            ref_center: qs[i],
            confidence: 1.0,
            inlier: inlier && pose.is_ok(),
        })
        .collect();
    Registration { matches, pose, stage_ms: [graph_ms, match_ms, pose_ms] }
}

/// The core's matches (node indices of the prepared graphs) as matches between node ids.
fn node_matches(workspace: &Workspace, found: &[sgreg_core::matching::Match]) -> Vec<NodeMatch> {
    let [g_src, g_ref] = workspace.graphs();
    found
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
        .collect()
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
    let mut matches = node_matches(workspace, &found);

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

/// Coarse registration with the learned encoder (estimates `T_ref_src`): the core encodes both
/// graphs and matches nodes (dual softmax, mutual top-3); the host keeps the maximum clique of
/// matches whose center distances agree within [`CENTER_CLIQUE_THRESHOLD_M`] (DESIGN §5), and
/// the core's GNC-TLS solves on it.
pub fn register_learned(
    src: &Scene,
    reference: &Scene,
    workspace: &mut Workspace,
    learned: &crate::learned::LearnedModel,
) -> Result<Registration> {
    use crate::robust::{compatibility_graph, max_clique};
    let t_graph = Instant::now();
    let resolve = |label: &str| Ok(learned.resolve(label).0);
    let (src_graph, _) = src.to_graph_by::<NODES>(resolve)?;
    let (ref_graph, _) = reference.to_graph_by::<NODES>(resolve)?;
    let config = CoarseConfig::default();
    workspace
        .prepare(&src_graph, &ref_graph, &learned.classes)
        .map_err(|e| anyhow::anyhow!("building edges and triplets: {e}"))?;
    let graph_ms = ms(t_graph);

    let t_match = Instant::now();
    let found = workspace
        .match_nodes_learned(&learned.model, &config)
        .map_err(|e| anyhow::anyhow!("matching nodes: {e}"))?;
    let match_ms = ms(t_match);
    let mut matches = node_matches(workspace, &found);

    let t_pose = Instant::now();
    let ps: Vec<Point3<f32>> = matches.iter().map(|m| m.src_center).collect();
    let qs: Vec<Point3<f32>> = matches.iter().map(|m| m.ref_center).collect();
    let clique =
        max_clique(&compatibility_graph(&ps, &qs, CENTER_CLIQUE_THRESHOLD_M, false), &[], 100_000)
            .vertices;
    let kept: heapless::Vec<sgreg_core::matching::Match, MATCHES> =
        clique.iter().filter_map(|&i| found.get(i).copied()).collect();
    let solved = workspace.solve(kept, &config);
    let pose_ms = ms(t_pose);
    let pose = solved.map(|r| {
        for (&i, &inlier) in clique.iter().zip(&r.inliers) {
            if let Some(m) = matches.get_mut(i) {
                m.inlier = inlier;
            }
        }
        r.pose
    });
    Ok(Registration { matches, pose, stage_ms: [graph_ms, match_ms, pose_ms] })
}
