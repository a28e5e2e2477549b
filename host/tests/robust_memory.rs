//! Heap memory of the robust solve at N = 2000 (issue: under 16 MB). A test binary of its own:
//! dhat's allocator counts every allocation of the process, so nothing else may run beside it.

use std::io::Write;

use sgreg_core::pose::Model;
use sgreg_host::corr_bench::{CorrBenchConfig, list_sets, run_set};
use sgreg_host::robust::synthetic::corr_set;
use sgreg_host::robust::{HybridConfig, compatibility_graph, max_clique, solve};

#[global_allocator]
static ALLOC: dhat::Alloc = dhat::Alloc;

/// The limit, bytes.
const LIMIT: usize = 16_000_000;

#[test]
fn the_solve_at_2000_correspondences_stays_under_16_mb() {
    let mut peaks = Vec::new();
    // Synthetic sets at 5, 30 and 90 % inliers, with and without a decoy cluster, through the
    // hybrid solve (pyramid δ = 0.2 and 0.3 m, the defaults) and, as corr-bench times them,
    // the graph and the exact clique at 2 × 0.06 m whatever path the solve took.
    for (inliers, decoys) in [(100, 0), (600, 0), (1800, 0), (100, 90), (600, 360)] {
        for se3 in [false, true] {
            let bytes = heap_peak(|| {
                let (src, reference, _) = corr_set(21, 2000, inliers, decoys, se3);
                // Single thread, as the issue measures (rayon's pool would count too).
                let config = HybridConfig {
                    model: if se3 { Model::Se3 } else { Model::FourDof },
                    parallel: false,
                    ..HybridConfig::default()
                };
                solve(&src, &reference, &config).expect("the synthetic set solves");
                let graph = compatibility_graph(&src, &reference, 0.12, false);
                assert!(max_clique(&graph, &[], u64::MAX).exact);
            });
            peaks
                .push((format!("synthetic, {inliers} inliers, {decoys} decoys, se3 {se3}"), bytes));
        }
    }
    // The shared data's N = 2000 sets, run as corr-bench runs them.
    match std::env::var_os("SGREG_DATA") {
        Some(data) => {
            let dir = std::path::Path::new(&data).join("corr-sets");
            let config = CorrBenchConfig::single(0.06);
            let sets: Vec<_> = list_sets(&dir)
                .expect("the corr-sets folder")
                .into_iter()
                .filter(|p| p.to_string_lossy().contains("_N2000_"))
                .collect();
            assert_eq!(sets.len(), 10, "the 4-DoF and SE(3) sets at N = 2000");
            for path in sets {
                let name = path.file_name().map(|f| f.to_string_lossy().into_owned());
                let bytes = heap_peak(|| {
                    let result = run_set(&path, &config).expect("the set solves");
                    assert!(result.success && result.exact, "{}", result.file);
                });
                peaks.push((name.unwrap_or_default(), bytes));
            }
        }
        None => {
            assert!(std::env::var_os("CI").is_none(), "CI must set SGREG_DATA");
            // Straight to stderr: the test harness hides `eprintln!` of a passing test.
            let _ = writeln!(
                std::io::stderr(),
                "SKIPPED in part: SGREG_DATA is not set; only the synthetic N = 2000 sets ran"
            );
        }
    }
    for (name, bytes) in &peaks {
        eprintln!("{name}: heap peak {:.2} MB", *bytes as f64 / 1e6);
    }
    let (name, worst) = peaks.iter().max_by_key(|(_, b)| *b).expect("sets were run");
    assert!(*worst < LIMIT, "{name}: heap peak {worst} B");
}

/// The largest heap size while `work` runs (inputs included), bytes.
fn heap_peak(work: impl FnOnce()) -> usize {
    let _profiler = dhat::Profiler::builder().testing().build();
    work();
    dhat::HeapStats::get().max_bytes
}
