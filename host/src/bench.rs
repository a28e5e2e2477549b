//! `sgreg bench`: register every pair of a pair set and report the published metrics.
//!
//! The registration measured is the one `--method` names (default: the learned encoder, see
//! [`crate::pipeline::CoarseMethod`]). A registration is *accepted* by the rule of
//! [`crate::pipeline::Registration::accepted`]; it *succeeds* when its RMSE is below 0.2 m
//! (RR), accepted or not. In coarse mode, IR and PIR are measured on the matched node centers;
//! in dense mode on the point (and node-center) correspondences given to the robust solve.

use std::collections::BTreeMap;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use nalgebra::Point3;

use crate::dense::link::LinkBytes;
use crate::io::{Pair, PairSet, read_scene};
use crate::metrics::{NodeOverlap, RMSE_THRESHOLD_M, inlier_ratio, rmse, rre_deg, rte_m, to_f64};
use crate::pipeline::{CoarseMethod, Workspace, ms, register};
/// Timed stages, in order.
pub const STAGES: [&str; 5] = ["read", "graph", "match", "pose", "total"];

/// Which registration to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Mode {
    /// Node matching and a pose from the matched boxes (from centers when a matched node has no
    /// box yaw, and always for --method label-clique).
    Coarse,
    /// Coarse, then point matching (spin images or FPFH) inside matched nodes and the robust
    /// back-end (learned coarse matches only).
    Dense,
}

/// The outcome of one pair.
#[derive(Debug, Clone, PartialEq)]
pub struct PairResult {
    /// Source scene.
    pub src: String,
    /// Reference scene.
    pub reference: String,
    /// Pair kind.
    pub kind: String,
    /// The system accepted its estimate.
    pub accepted: bool,
    /// RMSE < 0.2 m.
    pub success: bool,
    /// RMSE of the estimate, metres (infinite when no estimate).
    pub rmse_m: f64,
    /// Rotation error, degrees.
    pub rre_deg: f64,
    /// Translation error, metres.
    pub rte_m: f64,
    /// Predicted node matches with IoU ≥ 0.3.
    pub node_tp: usize,
    /// Other predicted node matches.
    pub node_fp: usize,
    /// Ground-truth node matches.
    pub node_gt: usize,
    /// IR over the correspondences, in [0, 1].
    pub ir: f64,
    /// PIR over the kept inliers, in [0, 1] (None when there are none).
    pub pir: Option<f64>,
    /// Milliseconds per stage of [`STAGES`].
    pub timing_ms: [f64; 5],
    /// Dense mode: what crossed the link, beside a whole-cloud method's bytes.
    pub link: Option<LinkBytes>,
}

/// Runs the benchmark over `set`, calling `progress` after each pair.
pub fn run(
    set: &PairSet,
    mode: Mode,
    method: CoarseMethod,
    learned: Option<&crate::learned::LearnedModel>,
    point_feature: crate::dense::PointFeature,
    fusion: &crate::shape::fusion::ShapeFusion,
    mut progress: impl FnMut(&PairResult),
) -> Result<Vec<PairResult>> {
    if mode == Mode::Dense && method != CoarseMethod::Learned {
        bail!("--mode dense starts from the learned encoder's node matches: use --method learned");
    }
    let mut workspace = Box::new(Workspace::new());
    let mut results = Vec::with_capacity(set.pairs.len());
    for pair in &set.pairs {
        let result = run_pair(pair, &mut workspace, mode, method, learned, point_feature, fusion)
            .with_context(|| format!("pair {}", pair.name()))?;
        progress(&result);
        results.push(result);
    }
    Ok(results)
}

/// What one registration gave, in the terms the metrics need.
struct Estimate {
    /// Predicted node matches, `(src id, ref id)`.
    node_ids: Vec<(u16, u16)>,
    /// `T_ref_src`, when there is one.
    pose: Option<crate::metrics::Transform64>,
    accepted: bool,
    /// Correspondences IR is measured on, and the inliers PIR is measured on.
    correspondences: Vec<(Point3<f32>, Point3<f32>)>,
    kept: Vec<(Point3<f32>, Point3<f32>)>,
    /// Milliseconds of the three middle [`STAGES`].
    stage_ms: [f64; 3],
    link: Option<LinkBytes>,
}

/// Coarse mode: IR and PIR over the matched node centers, stages graph / match / pose.
fn coarse_estimate(registration: &crate::pipeline::Registration) -> Estimate {
    let matches = &registration.matches;
    Estimate {
        node_ids: matches.iter().map(|m| (m.src_id, m.ref_id)).collect(),
        pose: registration.pose.as_ref().ok().map(|p| to_f64(&p.transform)),
        accepted: registration.accepted(),
        correspondences: matches.iter().map(|m| (m.src_center, m.ref_center)).collect(),
        kept: matches.iter().filter(|m| m.inlier).map(|m| (m.src_center, m.ref_center)).collect(),
        stage_ms: registration.stage_ms,
        link: None,
    }
}

/// Dense mode: IR and PIR over the point (and node-center) correspondences; stages coarse /
/// point features + matching / robust solve + ICP.
fn dense_estimate(dense: crate::dense::DenseRegistration) -> Estimate {
    let pairs = dense.correspondences.iter().zip(&dense.inliers);
    let kept = pairs.filter(|(_, inlier)| **inlier).map(|(c, _)| *c).collect();
    Estimate {
        node_ids: dense.coarse.matches.iter().map(|m| (m.src_id, m.ref_id)).collect(),
        pose: dense.pose.as_ref().map(to_f64),
        accepted: dense.accepted(),
        kept,
        correspondences: dense.correspondences,
        stage_ms: dense.stage_ms,
        link: Some(dense.link),
    }
}

fn run_pair(
    pair: &Pair,
    workspace: &mut Workspace,
    mode: Mode,
    method: CoarseMethod,
    learned: Option<&crate::learned::LearnedModel>,
    point_feature: crate::dense::PointFeature,
    fusion: &crate::shape::fusion::ShapeFusion,
) -> Result<PairResult> {
    let start = Instant::now();
    let src = read_scene(&pair.src_dir)?;
    let reference = read_scene(&pair.ref_dir)?;
    let read_ms = ms(start);
    // The total stops before figures only the report needs (the whole-cloud bytes).
    let (estimate, total_ms) = match mode {
        Mode::Coarse => {
            let estimate =
                coarse_estimate(&register(&src, &reference, workspace, method, learned, fusion)?);
            (estimate, ms(start))
        }
        Mode::Dense => {
            let learned = match learned {
                Some(l) => l,
                None => crate::pipeline::shipped_model()?,
            };
            let dense = crate::dense::register_dense_with(
                &src,
                &reference,
                workspace,
                learned,
                point_feature,
                fusion,
            )?;
            let mut estimate = dense_estimate(dense);
            let total_ms = ms(start);
            if let Some(link) = &mut estimate.link {
                link.whole_cloud = Some(crate::dense::link::whole_cloud_bytes(&reference));
            }
            (estimate, total_ms)
        }
    };

    let truth = &pair.t_ref_src;
    let overlap = NodeOverlap::compute(&src, &reference, truth);
    let (node_tp, node_fp) = overlap.score_predictions(&estimate.node_ids);
    let (rmse_m, rre, rte) = match &estimate.pose {
        Some(t) => (rmse(&src.points, t, truth), rre_deg(t, truth), rte_m(t, truth)),
        None => (f64::INFINITY, f64::INFINITY, f64::INFINITY),
    };
    let kept = &estimate.kept;
    let [a, b, c] = estimate.stage_ms;
    Ok(PairResult {
        src: pair.src.clone(),
        reference: pair.reference.clone(),
        kind: pair.kind.clone(),
        accepted: estimate.accepted,
        success: rmse_m < RMSE_THRESHOLD_M,
        rmse_m,
        rre_deg: rre,
        rte_m: rte,
        node_tp,
        node_fp,
        node_gt: overlap.gt_matches.len(),
        ir: inlier_ratio(&estimate.correspondences, truth),
        pir: (!kept.is_empty()).then(|| inlier_ratio(kept, truth)),
        timing_ms: [read_ms, a, b, c, total_ms],
        link: estimate.link,
    })
}

/// Aggregate metrics of a group of pairs; percentages 0–100.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// Pairs in the group.
    pub pairs: usize,
    /// Node recall, %.
    pub nr: f64,
    /// Node precision, %.
    pub np: f64,
    /// Mean inlier ratio, %.
    pub ir: f64,
    /// Mean PIR over pairs that kept inliers, %.
    pub pir: f64,
    /// Registration recall, %.
    pub rr: f64,
    /// False-accept rate among accepted pairs, %.
    pub far: f64,
    /// Median RTE of successes, metres.
    pub rte_m: Option<f64>,
    /// Median RRE of successes, degrees.
    pub rre_deg: Option<f64>,
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) })
}

fn percent(part: usize, whole: usize) -> f64 {
    if whole == 0 { 0.0 } else { 100.0 * part as f64 / whole as f64 }
}

/// Summarises `results`.
pub fn summarise(results: &[&PairResult]) -> Summary {
    let sum = |f: fn(&PairResult) -> usize| results.iter().map(|r| f(r)).sum::<usize>();
    let (tp, fp, gt) = (sum(|r| r.node_tp), sum(|r| r.node_fp), sum(|r| r.node_gt));
    let accepted: Vec<_> = results.iter().filter(|r| r.accepted).collect();
    let successes: Vec<_> = results.iter().filter(|r| r.success).collect();
    let pirs: Vec<f64> = results.iter().filter_map(|r| r.pir).collect();
    let mean = |v: &[f64]| if v.is_empty() { 0.0 } else { v.iter().sum::<f64>() / v.len() as f64 };
    Summary {
        pairs: results.len(),
        nr: percent(tp, gt),
        np: percent(tp, tp + fp),
        ir: 100.0 * mean(&results.iter().map(|r| r.ir).collect::<Vec<_>>()),
        pir: 100.0 * mean(&pirs),
        rr: percent(successes.len(), results.len()),
        far: percent(accepted.iter().filter(|r| !r.success).count(), accepted.len()),
        rte_m: median(successes.iter().map(|r| r.rte_m).collect()),
        rre_deg: median(successes.iter().map(|r| r.rre_deg).collect()),
    }
}

/// Summaries overall and per pair kind (sorted by kind).
pub fn summaries(results: &[PairResult]) -> (Summary, BTreeMap<String, Summary>) {
    let all: Vec<&PairResult> = results.iter().collect();
    let mut kinds: BTreeMap<String, Vec<&PairResult>> = BTreeMap::new();
    for r in results {
        kinds.entry(r.kind.clone()).or_default().push(r);
    }
    (summarise(&all), kinds.into_iter().map(|(k, v)| (k, summarise(&v))).collect())
}

fn summary_json(s: &Summary) -> serde_json::Value {
    serde_json::json!({
        "pairs": s.pairs, "NR": s.nr, "NP": s.np, "IR": s.ir, "PIR": s.pir, "RR": s.rr,
        "FAR": s.far, "RTE_m": s.rte_m, "RRE_deg": s.rre_deg,
    })
}

/// The JSON report: overall summary keys, `per_kind`, `timing_ms` and `per_pair`.
pub fn to_json(results: &[PairResult]) -> serde_json::Value {
    let (all, kinds) = summaries(results);
    let mut json = summary_json(&all);
    json["per_kind"] = kinds.iter().map(|(k, s)| (k.clone(), summary_json(s))).collect();
    json["timing_ms"] = STAGES
        .iter()
        .enumerate()
        .map(|(i, stage)| {
            let v: Vec<f64> = results.iter().map(|r| r.timing_ms[i]).collect();
            let max = v.iter().copied().fold(0.0, f64::max);
            (stage.to_string(), serde_json::json!({ "median": median(v), "max": max }))
        })
        .collect();
    let finite = |v: f64| v.is_finite().then_some(v);
    json["per_pair"] = results
        .iter()
        .map(|r| {
            let mut pair = serde_json::json!({
                "src": r.src, "ref": r.reference, "kind": r.kind, "accepted": r.accepted,
                "success": r.success, "rmse_m": finite(r.rmse_m), "rre_deg": finite(r.rre_deg),
                "rte_m": finite(r.rte_m), "node_tp": r.node_tp, "node_fp": r.node_fp,
                "node_gt": r.node_gt,
            });
            if let Some(link) = &r.link {
                pair["link_bytes"] = link_json(link);
            }
            pair
        })
        .collect();
    if let Some(total) = link_total(results) {
        json["link_bytes"] = link_json(&total);
    }
    json
}

fn link_json(link: &LinkBytes) -> serde_json::Value {
    serde_json::json!({
        "coarse": link.coarse, "dense": link.dense, "total": link.total(),
        "dense_points": link.dense_points, "whole_cloud": link.whole_cloud,
    })
}

/// Link bytes summed over the pairs that report them (dense mode).
fn link_total(results: &[PairResult]) -> Option<LinkBytes> {
    let links: Vec<&LinkBytes> = results.iter().filter_map(|r| r.link.as_ref()).collect();
    (!links.is_empty()).then(|| LinkBytes {
        coarse: links.iter().map(|l| l.coarse).sum(),
        dense: links.iter().map(|l| l.dense).sum(),
        dense_points: links.iter().map(|l| l.dense_points).sum(),
        whole_cloud: links.iter().map(|l| l.whole_cloud).sum::<Option<usize>>(),
    })
}

/// The report as a table for a person.
pub fn render(results: &[PairResult]) -> String {
    use std::fmt::Write;
    let (all, kinds) = summaries(results);
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{:<10} {:>5} {:>6} {:>6} {:>6} {:>6} {:>6} {:>6} {:>8} {:>8}",
        "kind", "pairs", "NR%", "NP%", "IR%", "PIR%", "RR%", "FAR%", "RTE(m)", "RRE(°)"
    );
    let opt = |v: Option<f64>, p: usize| v.map_or("-".to_owned(), |v| format!("{v:.p$}"));
    let mut row = |name: &str, s: &Summary| {
        let _ = writeln!(
            out,
            "{:<10} {:>5} {:>6.1} {:>6.1} {:>6.1} {:>6.1} {:>6.1} {:>6.1} {:>8} {:>8}",
            name,
            s.pairs,
            s.nr,
            s.np,
            s.ir,
            s.pir,
            s.rr,
            s.far,
            opt(s.rte_m, 3),
            opt(s.rre_deg, 2)
        );
    };
    for (kind, s) in &kinds {
        row(kind, s);
    }
    row("all", &all);
    let _ = writeln!(out, "\ntiming (ms)  {}", STAGES.map(|s| format!("{s:>14}")).join(""));
    for (label, pick) in [("median", true), ("max", false)] {
        let cells: Vec<String> = (0..STAGES.len())
            .map(|i| {
                let v: Vec<f64> = results.iter().map(|r| r.timing_ms[i]).collect();
                let x = if pick {
                    median(v).unwrap_or(0.0)
                } else {
                    v.iter().copied().fold(0.0, f64::max)
                };
                format!("{x:>14.3}")
            })
            .collect();
        let _ = writeln!(out, "{label:<12} {}", cells.join(""));
    }
    if let Some(total) = link_total(results) {
        let whole = total.whole_cloud.unwrap_or(0);
        let pairs = results.iter().filter(|r| r.link.is_some()).count().max(1) as f64;
        let kb = |b: usize| b as f64 / pairs / 1000.0;
        let _ = writeln!(
            out,
            "\nlink per pair (mean): coarse {:.1} kB + dense {:.1} kB ({:.0} points) = {:.1} kB, \
             against {:.1} kB for the whole reference cloud at 5 cm as f32 xyz ({:.1} % of it)",
            kb(total.coarse),
            kb(total.dense),
            total.dense_points as f64 / pairs,
            kb(total.total()),
            kb(whole),
            100.0 * total.total() as f64 / whole.max(1) as f64,
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn result(
        kind: &str,
        accepted: bool,
        rmse_m: f64,
        tp: usize,
        fp: usize,
        gt: usize,
    ) -> PairResult {
        PairResult {
            src: "a".into(),
            reference: "b".into(),
            kind: kind.into(),
            accepted,
            success: rmse_m < RMSE_THRESHOLD_M,
            rmse_m,
            rre_deg: rmse_m * 10.0,
            rte_m: rmse_m,
            node_tp: tp,
            node_fp: fp,
            node_gt: gt,
            ir: 0.5,
            pir: accepted.then_some(1.0),
            timing_ms: [1.0; 5],
            link: None,
        }
    }

    #[test]
    fn summary_counts_recall_precision_and_false_accepts() {
        let results = [
            result("split", true, 0.05, 4, 1, 5),   // accepted, registered
            result("split", true, 0.90, 1, 3, 5),   // accepted, wrong: a false accept
            result("rescan", false, 0.50, 0, 2, 4), // rejected, wrong
            result("rescan", true, 0.10, 3, 0, 4),  // accepted, registered
        ];
        let (all, kinds) = summaries(&results);
        assert_eq!(all.pairs, 4);
        assert!((all.nr - 100.0 * 8.0 / 18.0).abs() < 1e-9);
        assert!((all.np - 100.0 * 8.0 / 14.0).abs() < 1e-9);
        assert_eq!(all.rr, 50.0);
        assert!((all.far - 100.0 / 3.0).abs() < 1e-9, "1 of 3 accepted fails RR");
        assert!((all.rte_m.unwrap() - 0.075).abs() < 1e-12, "median RTE of the two successes");
        assert_eq!(all.pir, 100.0);
        assert_eq!(kinds["rescan"].far, 0.0);
        assert_eq!(kinds["split"].rr, 50.0);
        let json = to_json(&results);
        assert_eq!(json["per_kind"]["split"]["pairs"], 2);
        assert_eq!(json["timing_ms"]["total"]["median"], 1.0);
    }
}
