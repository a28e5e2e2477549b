//! Coarse-to-fine registration on the host (DESIGN §5): coarse node matches from the learned
//! encoder, then, per matched node pair, point descriptors (spin images, or FPFH) matched with
//! the core's Sinkhorn (dustbin) and mutual top-3; the global set is thinned (NMS, per-voxel
//! top-k), joined with the node-center pairs and solved by the hybrid robust back-end with
//! geometric verification.

pub mod fpfh;
pub mod link;
mod memo;
mod point_match;
mod refine;
pub mod spin;

use std::time::Instant;

use anyhow::Result;
use nalgebra::Point3;
use sgreg_core::pose::{Model, Transform};

use crate::dense_message::DENSE_VOXEL_M;
use crate::learned::LearnedModel;
use crate::message_stats::full_message;
use crate::metrics::to_f64;
use crate::pipeline::{Registration, Workspace, ms, register_learned_with};
use crate::robust::thinning::{NMS_RADIUS_M, VOXEL_M, nms, voxel_top_k};
use crate::robust::verify::{
    Cloud, ICP_MAX_DISTANCE_M, ICP_VOXEL_M, VERIFY_VOXEL_M, verification_score_sampled,
};
use crate::robust::{HybridConfig, solve, solve_verified};
use crate::scene::Scene;
use crate::shape::fusion::ShapeFusion;
use fpfh::FeatureCloud;
use link::{LinkBytes, request_points};
use point_match::{PointScores, match_points, node_samples};
use refine::Refiner;
use sgreg_core::message::profile::ESP_NOW_V1;

/// Points sampled per node: the published K_p = 256 (DESIGN §5). Measured at 128 instead: the
/// point matching takes about half its ≈ 55 ms per ScanNet pair, and on the 59 pairs RR goes
/// 98.3 → 100 %, FAR stays 0, IR 47.3 → 32.7 %, PIR 96.6 → 97.3 %, median RTE 0.47 → 0.69 cm;
/// the whole registration stays above 50 ms either way, so the published value is kept.
pub const POINTS_PER_NODE: usize = 256;
/// Mutual top-k of the point assignment.
pub const POINT_TOP_K: usize = 3;
/// Smallest accepted point-match confidence.
pub const POINT_CONFIDENCE: f32 = 0.05;
/// Descriptor distance → score: `score = DESCRIPTOR_GAIN · (μ − d) / σ`, with
/// `d = ‖f_a − f_b‖` and μ, σ its mean and deviation over the node pair (so the dustbin score
/// of 1 sits about half a deviation above the mean).
pub const DESCRIPTOR_GAIN: f32 = 2.0;
/// Sinkhorn iterations for point matching (the node-level default is 100). On the 59 ScanNet
/// pairs 10, 20 and 30 give bit-identical registrations (the mutual top-3 and the order of the
/// confidences no longer change); 5 and 3 move a few pairs' RMSE by under 0.5 mm and leave
/// RR, FAR, IR and PIR as they are (measured in the log domain, where each iteration cost two
/// exponentials per entry; on exp(S) an iteration is two multiply-add passes).
pub const POINT_SINKHORN_ITERATIONS: usize = 3;
/// Per-voxel cap of the thinned point correspondences.
pub const PER_VOXEL: usize = 4;
/// Global cap of the thinned correspondences.
pub const MAX_CORRESPONDENCES: usize = 1500;
/// GNC noise bound of the dense solve, metres.
pub const DENSE_NOISE_BOUND_M: f32 = 0.1;
/// Largest pair distance of the fine ICP, metres.
pub const FINE_ICP_MAX_DISTANCE_M: f64 = 0.15;
/// Source points the fine verification of a candidate pose reads at most (a fixed stride
/// through the 5 cm cloud of 10–20 k points; all of them were a quarter of the solve time).
/// Measured on the 59 ScanNet pairs together with [`ROUGH_VERIFY_POINTS`] and
/// `ICP_MAX_SOURCE_POINTS` (1500/1000/1500, 1000/600/1000, 800/500/800, 600/400/600,
/// 400/250/400): RR 98.3 %, FAR 0, IR 47.3 % and PIR 96.6–96.7 % at every setting, the
/// median success RTE 0.4–0.5 cm, a few low-overlap pairs' RMSE moving by millimetres; the
/// solve takes 20 → 11 ms from the first to the fourth, which is kept (the last saves nothing
/// more).
pub const FINE_VERIFY_POINTS: usize = 600;
/// Source points (20 cm cloud) the rough verification ranking the node-pair poses reads at most.
pub const ROUGH_VERIFY_POINTS: usize = 400;
/// A node pair proposes its own pose when it has at least this many point matches.
pub const MIN_LOCAL_MATCHES: usize = 8;
/// Node-pair poses that join the global and the coarse pose, best rough verification first.
pub const NODE_CANDIDATES: usize = 2;
/// A candidate pose competes on verification only with at least this share of the best
/// candidate's correspondence inliers (verification alone can prefer a pose that lays the
/// source on one remote object).
pub const MIN_SUPPORT_SHARE: f64 = 0.5;
/// Accept a dense estimate with at least this many inlier correspondences.
pub const DENSE_ACCEPT_MIN_INLIERS: usize = 30;

/// What a dense registration produced.
pub struct DenseRegistration {
    /// The coarse stage it started from.
    pub coarse: Registration,
    /// `T_ref_src`, when the robust solve found one.
    pub pose: Option<Transform>,
    /// Point (and node-center) correspondences given to the solver, source ↔ reference.
    pub correspondences: Vec<(Point3<f32>, Point3<f32>)>,
    /// Inlier flag per correspondence under the final pose.
    pub inliers: Vec<bool>,
    /// Milliseconds: coarse, point features + matching, robust solve + ICP.
    pub stage_ms: [f64; 3],
    /// What crossed the link: the coarse message and the requested nodes' points.
    pub link: LinkBytes,
}

impl DenseRegistration {
    /// Inlier correspondences of the final pose.
    pub fn inlier_count(&self) -> usize {
        self.inliers.iter().filter(|&&b| b).count()
    }

    /// The system trusts its estimate: ≥ [`DENSE_ACCEPT_MIN_INLIERS`] inliers.
    pub fn accepted(&self) -> bool {
        self.pose.is_some() && self.inlier_count() >= DENSE_ACCEPT_MIN_INLIERS
    }
}

/// Which point descriptor matches points inside matched nodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum PointFeature {
    /// Fast point feature histograms (33-d).
    Fpfh,
    /// Spin images (48-d): the default. Chosen on 2026-12-20, when on the training scenes they
    /// registered 46 / 46 pairs against FPFH's 45 / 46, kept more of the solver's inliers right
    /// (96.6 % against 93.9 % on all pairs) and took about a sixth of FPFH's time per pair.
    #[default]
    Spin,
}

impl PointFeature {
    /// The descriptor of cloud point `i`.
    pub(crate) fn describe(self, cloud: &mut FeatureCloud, i: usize) -> Vec<f32> {
        let mut out = Vec::with_capacity(self.len());
        self.describe_into(cloud, i, &mut out);
        out
    }

    /// Appends the descriptor of cloud point `i` to `out` (no allocation per point).
    pub(crate) fn describe_into(self, cloud: &mut FeatureCloud, i: usize, out: &mut Vec<f32>) {
        match self {
            Self::Fpfh => out.extend_from_slice(&cloud.fpfh(i)),
            Self::Spin => out.extend_from_slice(&cloud.spin_image(i)),
        }
    }

    /// Descriptor length.
    pub(crate) fn len(self) -> usize {
        match self {
            Self::Fpfh => fpfh::FPFH_DIM,
            Self::Spin => spin::SPIN_DIM,
        }
    }
}

/// Registers `src` onto `reference`: coarse with the default shape fusion, then dense with the
/// default point descriptor.
pub fn register_dense(
    src: &Scene,
    reference: &Scene,
    workspace: &mut Workspace,
    learned: &LearnedModel,
) -> Result<DenseRegistration> {
    let fusion = ShapeFusion::default();
    register_dense_with(src, reference, workspace, learned, PointFeature::default(), &fusion)
}

/// Registers `src` onto `reference`: coarse (with `fusion`'s shape features in node
/// matching), then dense with the point descriptor `feature`.
pub fn register_dense_with(
    src: &Scene,
    reference: &Scene,
    workspace: &mut Workspace,
    learned: &LearnedModel,
    feature: PointFeature,
    fusion: &ShapeFusion,
) -> Result<DenseRegistration> {
    let start = Instant::now();
    let coarse = register_learned_with(src, reference, workspace, learned, fusion)?;
    let coarse_ms = ms(start);

    let t_match = Instant::now();
    // The reference side as it arrives over the link: only the matched nodes' points.
    let requested: Vec<u16> = coarse.matches.iter().map(|m| m.ref_id).collect();
    // The reference's coarse message, as the coarse stage encoded it.
    let tag = sgreg_core::message::weights_tag(&learned.model);
    let [_, ref_nodes] = workspace.graphs();
    let message = full_message(ref_nodes.nodes(), workspace.features()[1], tag, ESP_NOW_V1)
        .map_err(|e| anyhow::anyhow!("{}: coarse message: {e}", reference.name))?;
    let (received, link) = request_points(reference, &requested, message.bytes)?;
    let remote: Vec<Point3<f32>> = received.values().flatten().copied().collect();
    let local = &src.points;
    // One 5 cm voxelisation per side: the point features' cloud and the fine ICP's.
    let fine = [local, &remote].map(|points| Cloud::new(points, f64::from(DENSE_VOXEL_M)));
    let mut clouds = fine.each_ref().map(|c| {
        FeatureCloud::new(c.points.iter().map(|p| p.cast::<f32>()).collect(), DENSE_VOXEL_M)
    });
    let mut scores = Box::new(PointScores::new());
    let src_ids: Vec<u16> = coarse.matches.iter().map(|m| m.src_id).collect();
    let own = src.points_of_nodes(&src_ids);
    let (mut ps, mut qs, mut conf) = (Vec::new(), Vec::new(), Vec::new());
    // Where each node pair's point matches start in `ps` / `qs`.
    let mut groups = Vec::with_capacity(coarse.matches.len() + 1);
    // A node in several matches (mutual top-3) is sampled once.
    let mut samples: [std::collections::BTreeMap<u16, Vec<usize>>; 2] = Default::default();
    for m in &coarse.matches {
        groups.push(ps.len());
        let [own_samples, ref_samples] = &mut samples;
        let a = own_samples
            .entry(m.src_id)
            .or_insert_with(|| node_samples(&own[&m.src_id], &clouds[0]));
        let b = ref_samples.entry(m.ref_id).or_insert_with(|| {
            received.get(&m.ref_id).map_or_else(Vec::new, |p| node_samples(p, &clouds[1]))
        });
        for (i, j, c) in match_points(&mut clouds, a, b, &mut scores, feature) {
            ps.push(clouds[0].points[i]);
            qs.push(clouds[1].points[j]);
            conf.push(c * m.confidence);
        }
    }
    groups.push(ps.len());
    let kept = nms(&ps, &conf, NMS_RADIUS_M);
    let kept = voxel_top_k(&ps, &conf, &kept, VOXEL_M, PER_VOXEL, MAX_CORRESPONDENCES);
    let mut correspondences: Vec<(Point3<f32>, Point3<f32>)> =
        kept.iter().map(|&i| (ps[i], qs[i])).collect();
    correspondences.extend(coarse.matches.iter().map(|m| (m.src_center, m.ref_center)));
    let match_ms = ms(t_match);

    let t_solve = Instant::now();
    let (a, b): (Vec<_>, Vec<_>) = correspondences.iter().copied().unzip();
    // The coarser clouds from the 5 cm ones (centroids of centroids; a third of the raw
    // points to sort).
    let verify = clouds.each_ref().map(|c| Cloud::new(&c.points, VERIFY_VOXEL_M));
    let config = HybridConfig {
        noise_bound: DENSE_NOISE_BOUND_M,
        model: Model::FourDof,
        parallel: false,
        node_limit: 2_000,
        ..HybridConfig::default()
    };
    let solved = solve_verified(&a, &b, &config, Some((&verify[0], &verify[1]))).ok();
    let coarse_icp = clouds.each_ref().map(|c| Cloud::new(&c.points, ICP_VOXEL_M));
    let dense_pose = solved.as_ref().map(|s| s.transform);
    // Candidates: the global solve's pose, the coarse pose, and the best few (by verification on
    // the coarse ICP clouds) of one pose per node pair from its own point matches, which a wrong
    // node match elsewhere cannot pull. Each is refined by ICP coarse to fine (the published
    // 20 cm / 0.5 m, then 5 cm voxels within 15 cm) and competes raw and refined on fine
    // verification (ICP can slide along repeated structure).
    // A node pair's pose is GNC on its own matches: a pair GNC cannot explain ranks low on
    // rough verification anyway, and the clique pyramid on every such pair cost more than the
    // global solve.
    let local_config = HybridConfig { switch_ratio: 0.0, ..config.clone() };
    let per_node = groups.windows(2).filter(|w| w[1] - w[0] >= MIN_LOCAL_MATCHES).filter_map(|w| {
        solve(&ps[w[0]..w[1]], &qs[w[0]..w[1]], &local_config).ok().map(|s| s.transform)
    });
    let [src_icp, ref_icp] = &coarse_icp;
    let rough = |t: &Transform| {
        let (reach, voxel) = (ICP_MAX_DISTANCE_M, ICP_VOXEL_M);
        verification_score_sampled(src_icp, ref_icp, &to_f64(t), reach, voxel, ROUGH_VERIFY_POINTS)
    };
    let mut ranked: Vec<(f64, Transform)> = per_node.map(|t| (rough(&t), t)).collect();
    ranked.sort_by(|a, b| b.0.total_cmp(&a.0));
    // The global and the coarse pose always compete; the best node-pair poses join them.
    let coarse_pose = coarse.pose.as_ref().ok().map(|p| p.transform);
    let fixed: Vec<Transform> = dense_pose.into_iter().chain(coarse_pose).collect();
    let fixed_len = fixed.len();
    let mut shortlist: Vec<Transform> = Vec::new();
    for t in fixed.into_iter().chain(ranked.into_iter().map(|(_, t)| t)) {
        let distinct = |s: &Transform| {
            let (a, b) = (to_f64(s), to_f64(&t));
            crate::metrics::rte_m(&a, &b) > 0.1 || crate::metrics::rre_deg(&a, &b) > 1.0
        };
        if shortlist.len() >= fixed_len + NODE_CANDIDATES {
            break;
        }
        if shortlist.iter().all(distinct) {
            shortlist.push(t);
        }
    }
    let score = |t: &Transform| {
        let (voxel, reach) = (f64::from(DENSE_VOXEL_M), FINE_ICP_MAX_DISTANCE_M);
        verification_score_sampled(&fine[0], &fine[1], &to_f64(t), reach, voxel, FINE_VERIFY_POINTS)
    };
    let inlier_flags = |t: &Transform| -> Vec<bool> {
        a.iter().zip(&b).map(|(p, q)| (q - t * p).norm() < DENSE_NOISE_BOUND_M).collect()
    };
    let support = |t: &Transform| inlier_flags(t).iter().filter(|&&i| i).count();
    let refiner = Refiner { coarse: &coarse_icp, fine: &fine };
    let scored: Vec<(f64, usize, Transform)> =
        refiner.candidates(&shortlist).into_iter().map(|t| (score(&t), support(&t), t)).collect();
    // A pose the correspondences hardly support is not trusted on verification alone.
    let most = scored.iter().map(|c| c.1).max().unwrap_or(0);
    let pose = scored
        .into_iter()
        .filter(|c| c.1 as f64 >= MIN_SUPPORT_SHARE * most as f64)
        .fold(None, |best: Option<(f64, Transform)>, c| match best {
            Some(b) if b.0 >= c.0 => Some(b),
            _ => Some((c.0, c.2)),
        })
        .map(|(_, t)| t);
    let inliers = pose.as_ref().map_or_else(|| vec![false; a.len()], inlier_flags);
    Ok(DenseRegistration {
        coarse,
        pose,
        correspondences,
        inliers,
        stage_ms: [coarse_ms, match_ms, ms(t_solve)],
        link,
    })
}
