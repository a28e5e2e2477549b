//! `sgreg bench`: register every pair of a pair set and report the published metrics.
//!
//! The registration measured is, until the learned encoder lands, the documented baseline: the
//! core's device pipeline with its training-free node descriptor (edges → triplets →
//! descriptors → dual softmax → mutual top-3 → GNC-TLS on the matched centers, 4-DoF, noise
//! bound 0.5 m). A registration is *accepted* when GNC keeps at least
//! [`ACCEPT_MIN_INLIERS`] matches; it *succeeds* when its RMSE is below 0.2 m (RR). In coarse
//! mode, IR and PIR are measured on the matched node centers.

use std::collections::BTreeMap;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use sgreg_core::coarse::{CoarseConfig, CoarseWorkspace};

use crate::io::{Pair, PairSet, read_scene};
use crate::labels::LabelVocabulary;
use crate::metrics::{NodeOverlap, RMSE_THRESHOLD_M, inlier_ratio, rmse, rre_deg, rte_m, to_f64};

/// Node capacity used for real scenes (the device default; larger scenes keep their 64 nodes
/// with the most points).
pub const NODES: usize = 64;
const MATCHES: usize = 3 * NODES;
/// GNC inliers needed to accept a registration.
pub const ACCEPT_MIN_INLIERS: usize = 4;
/// Timed stages, in order.
pub const STAGES: [&str; 5] = ["read", "graph", "match", "pose", "total"];

/// Which registration to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Mode {
    /// Node matching and a pose from matched centers.
    Coarse,
    /// Coarse, then point matching inside matched nodes (not built yet).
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
}

/// Runs the benchmark over `set`, calling `progress` after each pair.
pub fn run(
    set: &PairSet,
    mode: Mode,
    mut progress: impl FnMut(&PairResult),
) -> Result<Vec<PairResult>> {
    if mode == Mode::Dense {
        bail!(
            "--mode dense needs the dense point-matching pipeline, which is not built yet; use --mode coarse"
        );
    }
    let mut workspace = Box::new(CoarseWorkspace::<NODES, MATCHES>::new());
    let mut results = Vec::with_capacity(set.pairs.len());
    for pair in &set.pairs {
        let result =
            run_pair(pair, &mut workspace).with_context(|| format!("pair {}", pair.name()))?;
        progress(&result);
        results.push(result);
    }
    Ok(results)
}

fn ms(since: Instant) -> f64 {
    since.elapsed().as_secs_f64() * 1e3
}

fn run_pair(pair: &Pair, workspace: &mut CoarseWorkspace<NODES, MATCHES>) -> Result<PairResult> {
    let start = Instant::now();
    let src = read_scene(&pair.src_dir)?;
    let reference = read_scene(&pair.ref_dir)?;
    let read_ms = ms(start);

    let t_graph = Instant::now();
    let mut vocabulary = LabelVocabulary::new();
    let (src_graph, _) = src.to_graph::<NODES>(&mut vocabulary)?;
    let (ref_graph, _) = reference.to_graph::<NODES>(&mut vocabulary)?;
    let classes = vocabulary.classes();
    let config = CoarseConfig::default();
    workspace.prepare(&src_graph, &ref_graph, &classes).map_err(|e| anyhow::anyhow!("{e}"))?;
    let graph_ms = ms(t_graph);

    let t_match = Instant::now();
    let matches = workspace.match_nodes(&config).map_err(|e| anyhow::anyhow!("{e}"))?;
    let match_ms = ms(t_match);

    let [g_src, g_ref] = workspace.graphs();
    let ids: Vec<(u16, u16)> = matches
        .iter()
        .filter_map(|m| {
            Some((
                g_src.nodes().get(usize::from(m.src))?.id,
                g_ref.nodes().get(usize::from(m.reference))?.id,
            ))
        })
        .collect();
    let centers: Vec<_> = matches
        .iter()
        .filter_map(|m| {
            Some((
                g_src.nodes().get(usize::from(m.src))?.center,
                g_ref.nodes().get(usize::from(m.reference))?.center,
            ))
        })
        .collect();

    let t_pose = Instant::now();
    let solved = workspace.solve(matches, &config);
    let pose_ms = ms(t_pose);
    let total_ms = ms(start);

    let overlap = NodeOverlap::compute(&src, &reference, &pair.t_ref_src);
    let (node_tp, node_fp) = overlap.score_predictions(&ids);
    let ir = inlier_ratio(&centers, &pair.t_ref_src);
    let (accepted, estimate, pir) = match &solved {
        Ok(r) => {
            let kept: Vec<_> =
                centers.iter().zip(&r.inliers).filter(|(_, k)| **k).map(|(c, _)| *c).collect();
            let pir = (!kept.is_empty()).then(|| inlier_ratio(&kept, &pair.t_ref_src));
            (r.pose.inlier_count >= ACCEPT_MIN_INLIERS, Some(to_f64(&r.pose.transform)), pir)
        }
        Err(_) => (false, None, None),
    };
    let (rmse_m, rre, rte) = match &estimate {
        Some(t) => (
            rmse(&src.points, t, &pair.t_ref_src),
            rre_deg(t, &pair.t_ref_src),
            rte_m(t, &pair.t_ref_src),
        ),
        None => (f64::INFINITY, f64::INFINITY, f64::INFINITY),
    };
    Ok(PairResult {
        src: pair.src.clone(),
        reference: pair.reference.clone(),
        kind: pair.kind.clone(),
        accepted,
        success: rmse_m < RMSE_THRESHOLD_M,
        rmse_m,
        rre_deg: rre,
        rte_m: rte,
        node_tp,
        node_fp,
        node_gt: overlap.gt_matches.len(),
        ir,
        pir,
        timing_ms: [read_ms, graph_ms, match_ms, pose_ms, total_ms],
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
            serde_json::json!({
                "src": r.src, "ref": r.reference, "kind": r.kind, "accepted": r.accepted,
                "success": r.success, "rmse_m": finite(r.rmse_m), "rre_deg": finite(r.rre_deg),
                "rte_m": finite(r.rte_m), "node_tp": r.node_tp, "node_fp": r.node_fp,
                "node_gt": r.node_gt,
            })
        })
        .collect();
    json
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
    out
}
