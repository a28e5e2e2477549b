//! The hybrid robust estimator of DESIGN §5: GNC-TLS on every correspondence first; when its
//! inlier ratio is below the switch (0.3), a pyramid of compatibility graphs, an exact maximum
//! clique per level (each level's clique is the next level's lower bound), GNC on each clique
//! of ≥ 3, and the candidate that explains the most correspondences.

use std::time::Instant;

use nalgebra::Point3;
use sgreg_core::pose::{
    Correspondences, GncConfig, GncResult, Model, PoseError, Transform, gnc_tls,
};

use super::clique::{Clique, max_clique};
use super::compat::compatibility_graphs;
use super::verify::{Cloud, VERIFY_VOXEL_M, verification_score};
use crate::metrics::to_f64;
use crate::pipeline::ms;

/// Settings of the hybrid solve.
#[derive(Debug, Clone, PartialEq)]
pub struct HybridConfig {
    /// GNC noise bound `c̄`, metres; also the inlier distance when choosing a candidate.
    pub noise_bound: f32,
    /// Transform family.
    pub model: Model,
    /// Use the clique path when GNC's inlier ratio is below this.
    pub switch_ratio: f32,
    /// Pyramid levels δ, metres, tight to loose: edges when the distance difference < 2δ.
    pub deltas: Vec<f32>,
    /// Smallest clique solved with GNC.
    pub min_clique: usize,
    /// Build graphs with rayon (results are identical either way).
    pub parallel: bool,
    /// Cap on clique search nodes (`u64::MAX`: none). The synthetic sets need ≤ 20; dense
    /// real FPFH graphs can need far more, and then the clique found is reported as not exact.
    pub node_limit: u64,
}

impl Default for HybridConfig {
    fn default() -> Self {
        Self {
            noise_bound: 0.5,
            model: Model::FourDof,
            switch_ratio: 0.3,
            deltas: vec![0.2, 0.3],
            min_clique: 3,
            parallel: true,
            node_limit: 10_000,
        }
    }
}

/// Which path produced the pose.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SolvePath {
    /// GNC on all correspondences was good enough.
    Gnc,
    /// The pyramid of maximum cliques.
    Clique,
}

/// Milliseconds spent per step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Timing {
    /// Building compatibility graphs.
    pub graph_ms: f64,
    /// Maximum cliques.
    pub clique_ms: f64,
    /// GNC solves.
    pub gnc_ms: f64,
    /// Everything.
    pub total_ms: f64,
}

/// What the hybrid solve found.
#[derive(Debug, Clone, PartialEq)]
pub struct HybridResult {
    /// `T_ref_src`.
    pub transform: Transform,
    /// The path taken.
    pub path: SolvePath,
    /// Residual below the noise bound, per correspondence.
    pub inliers: Vec<bool>,
    /// Share of inliers.
    pub inlier_ratio: f32,
    /// The largest clique of the pyramid (empty on the GNC path).
    pub clique: Vec<usize>,
    /// False when a clique search hit its node limit.
    pub exact: bool,
    /// Time per step.
    pub timing: Timing,
}

fn gnc(
    src: &[Point3<f32>],
    reference: &[Point3<f32>],
    config: &HybridConfig,
) -> Result<(GncResult, Vec<bool>), PoseError> {
    let gnc_config =
        GncConfig { noise_bound: config.noise_bound, model: config.model, ..GncConfig::default() };
    let (mut weights, mut inliers) = (vec![0.0; src.len()], vec![false; src.len()]);
    let result =
        gnc_tls(&Correspondences::new(src, reference), &gnc_config, &mut weights, &mut inliers)?;
    Ok((result, inliers))
}

/// Inlier mask of `t` over all pairs.
fn inliers_of(
    t: &Transform,
    src: &[Point3<f32>],
    reference: &[Point3<f32>],
    bound: f32,
) -> Vec<bool> {
    src.iter().zip(reference).map(|(p, q)| (q - t * p).norm() < bound).collect()
}

/// Solves for `T_ref_src` from `src[i] ↔ reference[i]`; clique candidates are chosen by how
/// many correspondences they explain.
pub fn solve(
    src: &[Point3<f32>],
    reference: &[Point3<f32>],
    config: &HybridConfig,
) -> Result<HybridResult, PoseError> {
    solve_verified(src, reference, config, None)
}

/// [`solve`], choosing among clique candidates by the geometric verification score of the two
/// clouds `(source, reference)` when they are given (DESIGN §5).
pub fn solve_verified(
    src: &[Point3<f32>],
    reference: &[Point3<f32>],
    config: &HybridConfig,
    clouds: Option<(&Cloud, &Cloud)>,
) -> Result<HybridResult, PoseError> {
    let start = Instant::now();
    let mut timing = Timing::default();
    let t_gnc = Instant::now();
    let first = gnc(src, reference, config);
    timing.gnc_ms += ms(t_gnc);
    if let Ok((result, inliers)) = &first
        && result.inlier_ratio >= config.switch_ratio
    {
        timing.total_ms = ms(start);
        return Ok(HybridResult {
            transform: result.transform,
            path: SolvePath::Gnc,
            inliers: inliers.clone(),
            inlier_ratio: result.inlier_ratio,
            clique: Vec::new(),
            exact: true,
            timing,
        });
    }
    // GNC's inliers seed the first level's lower bound when they form a clique there.
    let mut known: Vec<usize> = match &first {
        Ok((_, inliers)) => (0..inliers.len()).filter(|&i| inliers[i]).collect(),
        Err(_) => Vec::new(),
    };
    // (score, transform, inlier mask) of the best candidate so far.
    let mut best: Option<(f64, Transform, Vec<bool>)> = None;
    let mut largest: Vec<usize> = Vec::new();
    let mut exact = true;
    // Every level's graph from one pass over the pairs (the distances are shared).
    let t_graph = Instant::now();
    let thresholds: Vec<f32> = config.deltas.iter().map(|delta| 2.0 * delta).collect();
    let graphs = compatibility_graphs(src, reference, &thresholds, config.parallel);
    timing.graph_ms += ms(t_graph);
    for graph in &graphs {
        let t_clique = Instant::now();
        let Clique { vertices, exact: level_exact, .. } =
            max_clique(graph, &known, config.node_limit);
        timing.clique_ms += ms(t_clique);
        exact &= level_exact;
        if vertices.len() > largest.len() {
            largest = vertices.clone();
        }
        if vertices.len() >= config.min_clique {
            let (ps, qs): (Vec<_>, Vec<_>) =
                vertices.iter().map(|&i| (src[i], reference[i])).unzip();
            let t_gnc = Instant::now();
            let solved = gnc(&ps, &qs, config);
            timing.gnc_ms += ms(t_gnc);
            if let Ok((result, _)) = solved {
                let mask = inliers_of(&result.transform, src, reference, config.noise_bound);
                let count = mask.iter().filter(|&&b| b).count();
                let score = match clouds {
                    Some((a, b)) => verification_score(
                        a,
                        b,
                        &to_f64(&result.transform),
                        VERIFY_VOXEL_M,
                        VERIFY_VOXEL_M,
                    ),
                    None => count as f64,
                };
                if best.as_ref().is_none_or(|b| score > b.0) {
                    best = Some((score, result.transform, mask));
                }
            }
        }
        known = vertices;
    }
    timing.total_ms = ms(start);
    match best {
        Some((_, transform, inliers)) => Ok(HybridResult {
            transform,
            path: SolvePath::Clique,
            inlier_ratio: inliers.iter().filter(|&&b| b).count() as f32 / src.len().max(1) as f32,
            inliers,
            clique: largest,
            exact,
            timing,
        }),
        // No clique of ≥ 3: fall back to GNC's answer, or its error.
        None => first.map(|(result, inliers)| HybridResult {
            transform: result.transform,
            path: SolvePath::Gnc,
            inliers,
            inlier_ratio: result.inlier_ratio,
            clique: largest,
            exact,
            timing,
        }),
    }
}
