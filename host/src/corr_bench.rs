//! `sgreg corr-bench`: the robust back-end on every correspondence set of a folder.
//!
//! Per set: the hybrid solve (its path, time and error against the ground truth); and, for the
//! report, the compatibility graph and exact maximum clique at the first pyramid level, timed
//! on their own (on the GNC path the solve does not need them, and `total_ms` excludes them).
//!
//! With `repeats` > 1 every set is solved that many times: each time is the median run's, and
//! every run must give the same answer (transform, path, inliers, cliques) or the set fails as
//! non-deterministic. The median is less at the mercy of a busy machine than a single run.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use sgreg_core::pose::Model;

use crate::io::read_corr_set;
use crate::metrics::{is_success, rre_deg, rte_m, to_f64};
use crate::pipeline::ms;
use crate::robust::{
    HybridConfig, HybridResult, SolvePath, Timing, compatibility_graph, max_clique, solve,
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
    /// Graph build, ms.
    pub graph_ms: f64,
    /// Maximum clique, ms.
    pub clique_ms: f64,
    /// GNC time inside the solve, ms.
    pub gnc_ms: f64,
    /// The whole hybrid solve, ms.
    pub total_ms: f64,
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
    /// Extra pyramid levels as multiples of the noise bound (the first level is 1×).
    pub levels: Vec<f32>,
    /// Use rayon for graphs.
    pub parallel: bool,
    /// Runs per set (at least one); times are the median run's.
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

/// The median of `values` (the middle one; the lower middle for an even count).
fn median(mut values: Vec<f64>) -> f64 {
    values.sort_by(f64::total_cmp);
    values.get(values.len().saturating_sub(1) / 2).copied().unwrap_or(0.0)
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
    let mut runs = Vec::new();
    let mut first = None;
    for run in 0..config.repeats.max(1) {
        let result = solve(&set.src, &set.reference, &hybrid)
            .with_context(|| format!("solving {}", path.display()))?;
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
        // What the run answered: the Debug text of the result without its times, and of the
        // clique (equal text, equal bits: Debug prints each float's shortest exact form).
        let answer = format!(
            "{:?} {:?}",
            HybridResult { timing: Timing::default(), ..result.clone() },
            clique
        );
        if let Some((_, _, ref expected)) = first {
            if &answer != expected {
                bail!(
                    "{}: run {} gave another answer than run 1 (not deterministic)",
                    path.display(),
                    run + 1
                );
            }
        } else {
            first = Some((result, clique, answer));
        }
        runs.push(Run { graph_ms, clique_ms, gnc_ms: timing.gnc_ms, total_ms: timing.total_ms });
    }
    let Some((result, clique, _)) = first else { bail!("{}: no run", path.display()) };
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
            })
        })
        .collect()
}

/// A table for a person.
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
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_is_the_middle_value_and_the_lower_middle_for_even_counts() {
        assert_eq!(median(vec![3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(vec![4.0, 1.0, 3.0, 2.0]), 2.0);
        assert_eq!(median(vec![5.5]), 5.5);
        assert_eq!(median(Vec::new()), 0.0);
    }
}
