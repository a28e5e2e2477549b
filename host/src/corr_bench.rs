//! `sgreg corr-bench`: the robust back-end on every correspondence set of a folder.
//!
//! Per set: the hybrid solve (its path, time and error against the ground truth); and, for the
//! report, the compatibility graph and exact maximum clique at the first pyramid level, timed
//! on their own (on the GNC path the solve does not need them, and `total_ms` excludes them).
//!
//! With `repeats` > 1 every set is solved that many times. Every run must give the first run's
//! answer (transform, path, inliers, cliques, search counts); otherwise the bench stops with an
//! error that names the set, the run and where the answers part. Each time column is its own
//! median over the runs (the lower middle for an even count, so two runs give the faster one),
//! so the columns of a row may come from different runs. A busy machine moves the medians less
//! than a single run's times; later runs also find warm caches, which the first one does not.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use sgreg_core::pose::Model;

use crate::io::read_corr_set;
use crate::metrics::{is_success, rre_deg, rte_m, to_f64};
use crate::pipeline::ms;
use crate::robust::{
    Clique, HybridConfig, HybridResult, SolvePath, Timing, compatibility_graph, max_clique, solve,
};

/// One row of the report.
#[derive(Debug, Clone, PartialEq)]
pub struct CorrResult {
    /// File name.
    pub file: String,
    /// Correspondences.
    pub n: usize,
    /// True inlier ratio, when the set has an `.inliers` file.
    pub inlier_ratio: Option<f64>,
    /// `gnc` or `clique`.
    pub path: &'static str,
    /// Maximum clique size at the first level.
    pub clique_size: usize,
    /// Whether that clique is proven maximum.
    pub exact: bool,
    /// Graph build, ms (the median over the runs, as are the other times).
    pub graph_ms: f64,
    /// Maximum clique, ms.
    pub clique_ms: f64,
    /// GNC time inside the solve, ms.
    pub gnc_ms: f64,
    /// The whole hybrid solve, ms.
    pub total_ms: f64,
    /// Runs the times are medians of.
    pub repeats: usize,
    /// Rotation error, degrees.
    pub rre_deg: f64,
    /// Translation error, metres.
    pub rte_m: f64,
    /// RRE < 5° and RTE < 0.2 m.
    pub success: bool,
}

/// Settings of the run.
#[derive(Debug, Clone, PartialEq)]
pub struct CorrBenchConfig {
    /// GNC noise bound and pyramid δ, metres.
    pub noise_bound: f32,
    /// Pyramid levels as multiples of the noise bound (`[1.0]`: one level at the bound).
    pub levels: Vec<f32>,
    /// Use rayon for graphs.
    pub parallel: bool,
    /// Runs per set (at least one); each time is its median over the runs.
    pub repeats: usize,
}

impl CorrBenchConfig {
    /// One pyramid level at `noise_bound` metres, single thread, one run per set.
    pub fn single(noise_bound: f32) -> Self {
        Self { noise_bound, levels: vec![1.0], parallel: false, repeats: 1 }
    }
}

/// The times of one run of a set, ms.
struct Run {
    graph_ms: f64,
    clique_ms: f64,
    gnc_ms: f64,
    total_ms: f64,
}

/// The median of `values`, which are not empty (the middle one; the lower middle for an even
/// count).
fn median(mut values: Vec<f64>) -> f64 {
    values.sort_by(f64::total_cmp);
    values[(values.len() - 1) / 2]
}

/// What a run answered, as text: the hybrid result without its times, and the clique. Text
/// rather than `==`, which takes −0.0 for 0.0 and never matches a NaN: Debug prints every
/// float in its shortest exact form, so equal text means equal bits (bar NaN payloads, which
/// fail the set's error bounds anyway).
fn answer(result: &HybridResult, clique: &Clique) -> String {
    format!("{:?} {clique:?}", HybridResult { timing: Timing::default(), ..result.clone() })
}

/// Where two answers part: about 80 characters of each from a little before the first byte
/// that differs (answers run to tens of KB).
fn first_difference(expected: &str, got: &str) -> String {
    let at = expected.bytes().zip(got.bytes()).take_while(|(a, b)| a == b).count();
    let excerpt = |s: &str| {
        let start = s.floor_char_boundary(at.saturating_sub(20));
        let end = s.ceil_char_boundary((start + 80).min(s.len()));
        s[start..end].to_owned()
    };
    format!("run 1: …{}… this run: …{}…", excerpt(expected), excerpt(got))
}

/// The `*.txt` sets of `dir`, sorted by name.
pub fn list_sets(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("reading {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "txt"))
        .collect();
    files.sort();
    Ok(files)
}

/// Runs one set `config.repeats` times (at least once).
pub fn run_set(path: &Path, config: &CorrBenchConfig) -> Result<CorrResult> {
    let set = read_corr_set(path)?;
    let model = if set.kind == "4dof" { Model::FourDof } else { Model::Se3 };
    let deltas: Vec<f32> = config.levels.iter().map(|l| l * config.noise_bound).collect();
    let hybrid = HybridConfig {
        noise_bound: config.noise_bound,
        model,
        deltas,
        parallel: config.parallel,
        ..HybridConfig::default()
    };
    let repeats = config.repeats.max(1);
    let mut runs = Vec::with_capacity(repeats);
    let mut first: Option<(HybridResult, Clique, String)> = None;
    for run in 1..=repeats {
        let result = solve(&set.src, &set.reference, &hybrid)
            .with_context(|| format!("solving {} (run {run})", path.display()))?;
        let t_graph = Instant::now();
        let graph = compatibility_graph(
            &set.src,
            &set.reference,
            2.0 * config.noise_bound,
            config.parallel,
        );
        let graph_ms = ms(t_graph);
        let t_clique = Instant::now();
        let clique = max_clique(&graph, &[], hybrid.node_limit);
        let clique_ms = ms(t_clique);
        let timing = result.timing;
        let got = answer(&result, &clique);
        match &first {
            Some((_, _, expected)) if *expected != got => bail!(
                "{}: run {run} gave a different answer from run 1 (not deterministic); {}",
                path.display(),
                first_difference(expected, &got)
            ),
            Some(_) => {}
            None => first = Some((result, clique, got)),
        }
        runs.push(Run { graph_ms, clique_ms, gnc_ms: timing.gnc_ms, total_ms: timing.total_ms });
    }
    let (result, clique, _) = first.expect("at least one run");
    let median_of = |f: fn(&Run) -> f64| median(runs.iter().map(f).collect());

    let estimate = to_f64(&result.transform);
    let (rre, rte) = (rre_deg(&estimate, &set.t_ref_src), rte_m(&estimate, &set.t_ref_src));
    Ok(CorrResult {
        file: path.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default(),
        n: set.src.len(),
        inlier_ratio: set.inlier_ratio(),
        path: match result.path {
            SolvePath::Gnc => "gnc",
            SolvePath::Clique => "clique",
        },
        clique_size: clique.vertices.len(),
        exact: clique.exact && result.exact,
        graph_ms: median_of(|r| r.graph_ms),
        clique_ms: median_of(|r| r.clique_ms),
        gnc_ms: median_of(|r| r.gnc_ms),
        total_ms: median_of(|r| r.total_ms),
        repeats,
        rre_deg: rre,
        rte_m: rte,
        success: is_success(rre, rte),
    })
}

/// JSON rows with the keys of the issue.
pub fn to_json(results: &[CorrResult]) -> serde_json::Value {
    results
        .iter()
        .map(|r| {
            serde_json::json!({
                "file": r.file, "n": r.n, "path": r.path, "clique_size": r.clique_size,
                "graph_ms": r.graph_ms, "clique_ms": r.clique_ms, "gnc_ms": r.gnc_ms,
                "total_ms": r.total_ms, "rre_deg": r.rre_deg, "rte_m": r.rte_m,
                "success": r.success, "inlier_ratio": r.inlier_ratio, "exact": r.exact,
                "repeats": r.repeats,
            })
        })
        .collect()
}

/// A table for a person, with a footer saying when its times are medians of repeated runs.
pub fn render(results: &[CorrResult]) -> String {
    use std::fmt::Write;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{:<36} {:>5} {:>6} {:>6} {:>6} {:>8} {:>8} {:>8} {:>8} {:>7} {:>7} ok",
        "file", "N", "inl%", "path", "clique", "graph", "clique", "gnc", "total", "RRE°", "RTE m"
    );
    for r in results {
        let ratio = r.inlier_ratio.map_or("-".to_owned(), |v| format!("{:.1}", 100.0 * v));
        let _ = writeln!(
            out,
            "{:<36} {:>5} {:>6} {:>6} {:>6} {:>8.3} {:>8.3} {:>8.3} {:>8.3} {:>7.3} {:>7.3} {}",
            r.file,
            r.n,
            ratio,
            r.path,
            r.clique_size,
            r.graph_ms,
            r.clique_ms,
            r.gnc_ms,
            r.total_ms,
            r.rre_deg,
            r.rte_m,
            if r.success { "✓" } else { "✗" }
        );
    }
    let ok = results.iter().filter(|r| r.success).count();
    let max = |f: fn(&CorrResult) -> f64| results.iter().map(f).fold(0.0, f64::max);
    let _ = writeln!(
        out,
        "\n{ok}/{} succeeded; max clique {:.3} ms, max graph {:.3} ms, max total {:.3} ms; all cliques exact: {}",
        results.len(),
        max(|r| r.clique_ms),
        max(|r| r.graph_ms),
        max(|r| r.total_ms),
        results.iter().all(|r| r.exact)
    );
    let repeats = results.iter().map(|r| r.repeats).max().unwrap_or(1);
    if repeats > 1 {
        let _ = writeln!(
            out,
            "times are each set's medians of {repeats} runs, column by column; every run gave the same answer"
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use sgreg_core::pose::Transform;

    #[test]
    fn median_is_the_middle_value_and_the_lower_middle_for_even_counts() {
        assert_eq!(median(vec![3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(vec![4.0, 1.0, 3.0, 2.0]), 2.0);
        assert_eq!(median(vec![5.5]), 5.5);
    }

    /// An answer that holds every field of the result but its times, and of the clique.
    #[test]
    fn answers_ignore_times_and_tell_every_other_difference() {
        let result = HybridResult {
            transform: Transform::identity(),
            path: SolvePath::Clique,
            inliers: vec![true, false, true],
            inlier_ratio: 2.0 / 3.0,
            clique: vec![0, 2],
            exact: true,
            timing: Timing { graph_ms: 1.0, clique_ms: 2.0, gnc_ms: 3.0, total_ms: 6.0 },
        };
        let clique = Clique { vertices: vec![0, 2], exact: true, nodes: 5, lower_bound: 2 };
        let base = answer(&result, &clique);
        let slower =
            HybridResult { timing: Timing { total_ms: 60.0, ..result.timing }, ..result.clone() };
        assert_eq!(answer(&slower, &clique), base, "times are not part of the answer");
        let mut negative_zero = result.clone();
        negative_zero.transform.translation.vector.x = -0.0;
        let mut one_inlier_less = result.clone();
        one_inlier_less.inliers[2] = false;
        let gnc = HybridResult { path: SolvePath::Gnc, ..result.clone() };
        for (what, other) in
            [("−0.0", &negative_zero), ("an inlier", &one_inlier_less), ("the path", &gnc)]
        {
            assert_ne!(answer(other, &clique), base, "{what}");
        }
        let more_nodes = Clique { nodes: 6, ..clique.clone() };
        assert_ne!(answer(&result, &more_nodes), base, "the search's node count");
        let difference = first_difference(&base, &answer(&gnc, &clique));
        assert!(difference.contains("Clique") && difference.contains("Gnc"), "{difference}");
    }
}
