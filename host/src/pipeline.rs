//! Registration of two scenes read from disk, on top of the core's coarse pipeline:
//! scene → core graph → edges/triplets → node matches → pose from the matched boxes (or GNC on
//! the matched centers when the scenes carry no box yaw).

use std::time::Instant;

use anyhow::Result;
use nalgebra::Point3;
use sgreg_core::coarse::{CoarseConfig, CoarseWorkspace};
use sgreg_core::pose::GncResult;

use crate::labels::LabelVocabulary;
use crate::scene::Scene;
use crate::shape::fusion::ShapeFusion;

/// Node capacity used for real scenes (the device default); larger scenes keep the 64 nodes
/// with the most points (see [`Scene::to_graph`]).
pub const NODES: usize = 64;
/// Match capacity: mutual top-3.
pub const MATCHES: usize = 3 * NODES;
/// A match is *tight* when its boxes agree so well that its center bound
/// ([`sgreg_core::coarse::CenterBounds`]) is at most this, metres (extents within 5 cm).
pub const ACCEPT_TIGHT_BOUND_M: f32 = 0.2;
/// Tight GNC inliers needed to accept a registration whose matches carry center bounds.
///
/// Chosen on the training scenes (scene0000–0003), never on the validation scenes: every
/// training registration with ≥ 4 tight inliers succeeded (the wrong ones had ≤ 3, mostly
/// 0–1: a wrong pose is held up by large, partially seen objects whose loose bounds admit it).
pub const ACCEPT_MIN_TIGHT_INLIERS: usize = 4;
/// GNC inliers needed to accept a registration without center bounds (the label-only
/// baseline, one 0.5 m bound for all).
pub const ACCEPT_MIN_INLIERS: usize = 5;
/// Share of the correspondences given to GNC that it must keep to accept a registration
/// without center bounds.
pub const ACCEPT_MIN_INLIER_RATIO: f32 = 0.8;

/// Neighbour terms the host's encoder keeps: every (node, side) of a 64-node graph, so no
/// term is computed twice (the device keeps 32; results are the same either way).
pub const HOST_NEIGHBOUR_CACHE: usize = 2 * NODES;

/// The workspace of one registration (≈ 200 KB, reuse it across pairs).
pub type Workspace = CoarseWorkspace<NODES, MATCHES, HOST_NEIGHBOUR_CACHE>;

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
    /// The match's noise bound from the two boxes, metres (`None`: GNC's one bound).
    pub bound_m: Option<f32>,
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
    /// True when the matches carry center bounds (the registration used
    /// [`CoarseConfig::center_bounds`]).
    fn bounded(&self) -> bool {
        self.matches.iter().any(|m| m.bound_m.is_some())
    }

    /// GNC inliers whose bound is at most [`ACCEPT_TIGHT_BOUND_M`].
    pub fn tight_inliers(&self) -> usize {
        let tight = |m: &&NodeMatch| m.bound_m.is_some_and(|b| b <= ACCEPT_TIGHT_BOUND_M);
        self.matches.iter().filter(|m| m.inlier).filter(tight).count()
    }

    /// The system trusts its estimate: with center bounds, a pose with at least
    /// [`ACCEPT_MIN_TIGHT_INLIERS`] tight inliers; without, at least [`ACCEPT_MIN_INLIERS`]
    /// inliers that are at least [`ACCEPT_MIN_INLIER_RATIO`] of GNC's input.
    pub fn accepted(&self) -> bool {
        let Ok(pose) = &self.pose else { return false };
        if self.bounded() {
            self.tight_inliers() >= ACCEPT_MIN_TIGHT_INLIERS
        } else {
            pose.inlier_count >= ACCEPT_MIN_INLIERS && pose.inlier_ratio >= ACCEPT_MIN_INLIER_RATIO
        }
    }

    /// Why [`Self::accepted`] decided as it did, for a person.
    pub fn verdict(&self) -> String {
        match (self.accepted(), self.bounded()) {
            (true, true) => format!("accepted ({} tight inliers)", self.tight_inliers()),
            (true, false) => "accepted".to_owned(),
            (false, true) => format!(
                "not accepted ({} tight inliers, needs ≥ {ACCEPT_MIN_TIGHT_INLIERS}: inlier matches whose boxes agree within {ACCEPT_TIGHT_BOUND_M} m of bound)",
                self.tight_inliers()
            ),
            (false, false) => format!(
                "not accepted (needs ≥ {ACCEPT_MIN_INLIERS} GNC inliers and ≥ {:.0} % of GNC's input kept)",
                100.0 * ACCEPT_MIN_INLIER_RATIO
            ),
        }
    }
}

/// Milliseconds since `since`.
pub(crate) fn ms(since: Instant) -> f64 {
    since.elapsed().as_secs_f64() * 1e3
}

/// How node matches are proposed before the pose.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum CoarseMethod {
    /// The learned int8 encoder (the shipped weights), dual softmax, mutual top-3, then the pose
    /// from the matched boxes when every matched node has a box yaw (GNC on every match's
    /// centers if the boxes give no hypothesis); else the maximum clique of center-consistent
    /// matches, 2 × 1.0 m, and GNC on it.
    #[default]
    Learned,
    /// The core's training-free descriptors, dual softmax, mutual top-3, then the pose from the
    /// matched boxes when every matched node has a box yaw (else GNC on centers).
    Descriptor,
    /// Every same-label pair is a candidate; the maximum clique of pairwise-consistent
    /// candidates (centers, 2 × 1.0 m, DESIGN §5 coarse-only) is kept, and GNC on its centers.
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
/// `learned` is the model of [`CoarseMethod::Learned`] (the shipped weights when `None`), whose
/// scores `fusion` may add shape features to (the other methods refuse fusion).
pub fn register(
    src: &Scene,
    reference: &Scene,
    workspace: &mut Workspace,
    method: CoarseMethod,
    learned: Option<&crate::learned::LearnedModel>,
    fusion: &ShapeFusion,
) -> Result<Registration> {
    if method != CoarseMethod::Learned && fusion.descriptor.is_some() {
        anyhow::bail!("shape fusion adds to the learned encoder's scores: use --method learned");
    }
    match method {
        CoarseMethod::Learned => match learned {
            Some(model) => register_learned_with(src, reference, workspace, model, fusion),
            None => register_learned_with(src, reference, workspace, shipped_model()?, fusion),
        },
        CoarseMethod::Descriptor => register_coarse(src, reference, workspace),
        CoarseMethod::LabelClique => Ok(register_label_clique(src, reference)),
    }
}

/// Label-equality candidates pruned by an exact maximum clique on centers, then GNC-TLS on the
/// clique (4-DoF) with the same per-match center bounds as the learned path.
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
    let rule = CoarseConfig::default().center_bounds.unwrap_or_default();
    let bounds: Vec<f32> = clique
        .iter()
        .map(|&i| {
            let (a, b) = candidates[i];
            rule.bound([a.extent.x, a.extent.y], [b.extent.x, b.extent.y])
        })
        .collect();
    let (mut weights, mut inliers) = (vec![0.0; cp.len()], vec![false; cp.len()]);
    let pairs = Correspondences::new(&cp, &cq).with_bounds(&bounds);
    let pose = gnc_tls(&pairs, &GncConfig::default(), &mut weights, &mut inliers)
        .map_err(sgreg_core::coarse::CoarseError::Pose);
    let pose_ms = ms(t_pose);
    let matches = clique
        .iter()
        .zip(&inliers)
        .zip(&bounds)
        .map(|((&i, &inlier), &bound)| NodeMatch {
            src_id: candidates[i].0.id,
            ref_id: candidates[i].1.id,
            src_center: ps[i],
            ref_center: qs[i],
            confidence: 1.0,
            bound_m: Some(bound),
            inlier: inlier && pose.is_ok(),
        })
        .collect();
    Registration { matches, pose, stage_ms: [graph_ms, match_ms, pose_ms] }
}

/// The core's matches (node indices of the prepared graphs) as matches between node ids, with
/// the bounds `config` gives them.
fn node_matches(
    workspace: &Workspace,
    found: &[sgreg_core::matching::Match],
    config: &CoarseConfig,
) -> Vec<NodeMatch> {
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
                bound_m: config.center_bounds.map(|rule| rule.bound(a.footprint(), b.footprint())),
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
    let mut matches = node_matches(workspace, &found, &config);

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
/// graphs and matches nodes (dual softmax, mutual top-3); the core solves the pose from every
/// match's boxes when each matched node has a box yaw ([`sgreg_core::pose::register_boxes_in_maps`];
/// GNC-TLS on every match's centers if the boxes give no hypothesis). Otherwise the host keeps
/// the maximum clique of matches whose center distances agree within
/// [`CENTER_CLIQUE_THRESHOLD_M`] (DESIGN §5) and the core runs GNC-TLS on its centers.
pub fn register_learned(
    src: &Scene,
    reference: &Scene,
    workspace: &mut Workspace,
    learned: &crate::learned::LearnedModel,
) -> Result<Registration> {
    register_learned_with(src, reference, workspace, learned, &ShapeFusion::OFF)
}

/// [`register_learned`] with node shape features fused into the match scores as `fusion`
/// says ([`crate::shape::fusion`]; [`ShapeFusion::OFF`] is [`register_learned`]).
pub fn register_learned_with(
    src: &Scene,
    reference: &Scene,
    workspace: &mut Workspace,
    learned: &crate::learned::LearnedModel,
    fusion: &ShapeFusion,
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
    let found = match fusion.descriptor {
        None => workspace
            .match_nodes_learned(&learned.model, &config)
            .map_err(|e| anyhow::anyhow!("matching nodes: {e}"))?,
        Some(descriptor) => crate::shape::fusion::match_nodes_fused(
            src,
            reference,
            workspace,
            learned,
            &config,
            descriptor,
            fusion.weight,
        )?,
    };
    let match_ms = ms(t_match);
    let mut matches = node_matches(workspace, &found, &config);

    let t_pose = Instant::now();
    // The box pose scores every match robustly; a clique on center distances first would drop
    // cut walls and cabinets whose centers disagree by metres along their length (on the
    // training scenes with FPFH shape fusion: 45 / 46 registered and 3.4 % false accepts with
    // the clique, 46 / 46 and none without). The clique stays for GNC on centers.
    let clique: Vec<usize> = if workspace.solves_on_boxes(&found, &config) {
        (0..found.len()).collect()
    } else {
        let ps: Vec<Point3<f32>> = matches.iter().map(|m| m.src_center).collect();
        let qs: Vec<Point3<f32>> = matches.iter().map(|m| m.ref_center).collect();
        max_clique(&compatibility_graph(&ps, &qs, CENTER_CLIQUE_THRESHOLD_M, false), &[], 100_000)
            .vertices
    };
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

#[cfg(test)]
mod tests {
    use super::*;

    fn registration(bounds: &[Option<f32>], inliers: usize) -> Registration {
        let matches = bounds
            .iter()
            .enumerate()
            .map(|(i, &bound_m)| NodeMatch {
                src_id: i as u16,
                ref_id: i as u16,
                src_center: Point3::origin(),
                ref_center: Point3::origin(),
                confidence: 1.0,
                bound_m,
                inlier: i < inliers,
            })
            .collect();
        let pose = GncResult {
            transform: sgreg_core::pose::Transform::identity(),
            inlier_count: inliers,
            inlier_ratio: inliers as f32 / bounds.len() as f32,
            iterations: 0,
            converged: true,
        };
        Registration { matches, pose: Ok(pose), stage_ms: [0.0; 3] }
    }

    #[test]
    fn bounded_registrations_are_accepted_on_tight_inliers_only() {
        // Six inliers, but only three with boxes that agree: not enough.
        let loose = [Some(0.1), Some(0.15), Some(0.2), Some(0.9), Some(1.5), Some(2.0)];
        let r = registration(&loose, 6);
        assert_eq!(r.tight_inliers(), 3);
        assert!(!r.accepted(), "{}", r.verdict());
        // Four tight inliers among eight matches.
        let tight = [Some(0.1); 8];
        let r = registration(&tight, 4);
        assert!(r.accepted(), "{}", r.verdict());
        assert!(r.verdict().contains("4 tight inliers"));
    }

    #[test]
    fn unbounded_registrations_keep_the_inlier_count_and_ratio_rule() {
        assert!(registration(&[None; 6], 5).accepted());
        assert!(!registration(&[None; 6], 4).accepted());
        assert!(!registration(&[None; 8], 5).accepted(), "5 of 8 is below 80 %");
    }
}
