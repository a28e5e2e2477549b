//! Readers and metrics on the real data in `$SGREG_DATA` (../shared/data). Without it these
//! tests print that they did not run.

use std::path::PathBuf;

use sgreg_host::io::{PairSet, read_scene};
use sgreg_host::metrics::NodeOverlap;

fn data() -> Option<PathBuf> {
    match std::env::var_os("SGREG_DATA") {
        Some(d) => Some(PathBuf::from(d)),
        None => {
            assert!(std::env::var_os("CI").is_none(), "CI must set SGREG_DATA");
            eprintln!("SKIPPED: SGREG_DATA is not set; the real-data tests did not run");
            None
        }
    }
}

#[test]
fn every_scannet_pair_reads_and_its_gt_matches_agree_with_node_iou() {
    let Some(root) = data() else { return };
    let set = PairSet::open(&root.join("scannet-pairs")).unwrap();
    assert_eq!(set.pairs.len(), 59);
    let kinds: std::collections::BTreeSet<_> = set.pairs.iter().map(|p| p.kind.as_str()).collect();
    assert_eq!(kinds.into_iter().collect::<Vec<_>>(), vec!["rescan", "split"]);
    let (mut agree, mut given) = (0, 0);
    for pair in set.pairs.iter().filter(|p| p.kind == "split") {
        let (src, reference) =
            (read_scene(&pair.src_dir).unwrap(), read_scene(&pair.ref_dir).unwrap());
        assert!(!src.nodes.is_empty() && !src.points.is_empty());
        let overlap = NodeOverlap::compute(&src, &reference, &pair.t_ref_src);
        let truth = pair.matches.as_ref().unwrap();
        given += truth.len();
        agree += truth.iter().filter(|m| overlap.gt_matches.contains(m)).count();
    }
    // Split pairs have exact instance matches; IoU-based GT must find nearly all of them.
    assert!(agree * 10 >= given * 9, "{agree} of {given} instance matches found by IoU");
}

#[test]
fn the_fmfusion_sample_reads_like_its_interchange_twin() {
    let Some(root) = data() else { return };
    let fm = PairSet::open(&root.join("fmfusion-sample")).unwrap();
    assert_eq!(fm.pairs.len(), 1);
    let pair = &fm.pairs[0];
    let fm_src = read_scene(&pair.src_dir).unwrap();
    let twin = read_scene(&root.join("scannet-pairs/scenes").join(&pair.src)).unwrap();
    assert_eq!(fm_src.nodes.len(), twin.nodes.len());
    let labels = |s: &sgreg_host::scene::Scene| {
        let mut v: Vec<_> = s.nodes.iter().map(|n| (n.id, n.label.clone())).collect();
        v.sort();
        v
    };
    assert_eq!(labels(&fm_src), labels(&twin));
}

#[test]
fn every_synthetic_label_is_a_class_of_scannet200_or_nyu40() {
    let Some(root) = data() else { return };
    let mut classes = std::collections::HashSet::new();
    for file in ["scannet200_classes.tsv", "nyu40_classes.tsv"] {
        let text = std::fs::read_to_string(root.join("vocab").join(file)).unwrap();
        classes
            .extend(text.lines().skip(1).filter_map(|l| l.split('\t').nth(1)).map(str::to_owned));
    }
    for label in sgreg_host::synth::labels() {
        assert!(classes.contains(label), "{label} is in neither list");
    }
}

#[test]
fn every_synthetic_correspondence_set_succeeds_with_an_exact_clique() {
    let Some(root) = data() else { return };
    let dir = root.join("corr-sets");
    let config = sgreg_host::corr_bench::CorrBenchConfig::single(0.06);
    let files: Vec<_> = sgreg_host::corr_bench::list_sets(&dir)
        .unwrap()
        .into_iter()
        .filter(|f| f.file_name().is_some_and(|n| !n.to_string_lossy().starts_with("real")))
        .collect();
    assert_eq!(files.len(), 40);
    for file in files {
        let r = sgreg_host::corr_bench::run_set(&file, &config).unwrap();
        assert!(r.success, "{}: RRE {} RTE {}", r.file, r.rre_deg, r.rte_m);
        assert!(r.exact, "{}: clique not proven maximum", r.file);
    }
}

/// The real 3DMatch FPFH set (5,678 correspondences, 3.7 % inliers) is solved, and its
/// compatibility graph's maximum clique is proven within the hybrid's default node limit.
#[test]
fn the_real_fpfh_set_succeeds_with_a_proven_maximum_clique() {
    let Some(root) = data() else { return };
    let file = root.join("corr-sets/real_3dmatch_redkitchen_fpfh.txt");
    let config = sgreg_host::corr_bench::CorrBenchConfig::single(0.1);
    let r = sgreg_host::corr_bench::run_set(&file, &config).unwrap();
    assert!(r.success, "RRE {} RTE {}", r.rre_deg, r.rte_m);
    assert!(r.exact, "clique of {} not proven maximum", r.clique_size);
}

/// Repeated runs of a set answer alike (the run would fail otherwise) and report what one run
/// reports, bar the times: on a clique-path set (N = 1000, 5 % inliers) and a GNC-path one.
#[test]
fn repeated_corr_bench_runs_give_the_single_runs_answer() {
    let Some(root) = data() else { return };
    for (name, path) in [("se3_N1000_r05.txt", "clique"), ("4dof_N1000_r90.txt", "gnc")] {
        let file = root.join("corr-sets").join(name);
        let once = sgreg_host::corr_bench::run_set(
            &file,
            &sgreg_host::corr_bench::CorrBenchConfig::single(0.06),
        )
        .unwrap();
        let config = sgreg_host::corr_bench::CorrBenchConfig {
            repeats: 3,
            ..sgreg_host::corr_bench::CorrBenchConfig::single(0.06)
        };
        let thrice = sgreg_host::corr_bench::run_set(&file, &config).unwrap();
        assert_eq!((once.path, once.repeats, thrice.repeats), (path, 1, 3), "{name}");
        let untimed = |r: &sgreg_host::corr_bench::CorrResult| sgreg_host::corr_bench::CorrResult {
            graph_ms: 0.0,
            clique_ms: 0.0,
            gnc_ms: 0.0,
            total_ms: 0.0,
            repeats: 0,
            ..r.clone()
        };
        assert_eq!(untimed(&once), untimed(&thrice), "{name}");
        for r in [&once, &thrice] {
            assert!(
                r.graph_ms > 0.0 && r.clique_ms > 0.0 && r.gnc_ms > 0.0 && r.gnc_ms <= r.total_ms,
                "{name}: every time is measured, GNC within the solve: {r:?}"
            );
        }
    }
}

#[test]
fn message_stats_on_the_scannet_pairs_stays_at_or_under_150_bytes_per_node() {
    let Some(root) = data() else { return };
    let out = std::env::temp_dir().join(format!("sgreg-message-stats-{}.json", std::process::id()));
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_sgreg"))
        .args(["message-stats", root.join("scannet-pairs").to_str().unwrap(), "--json"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(status.status.success(), "{}", String::from_utf8_lossy(&status.stderr));
    let rows: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    let rows = rows.as_array().unwrap();
    assert!(rows.len() > 50);
    for row in rows {
        for key in [
            "scene",
            "nodes",
            "coarse_bytes",
            "bytes_per_node",
            "frames",
            "dense_bytes",
            "dense_points",
        ] {
            assert!(row.get(key).is_some(), "missing {key}");
        }
        assert!(row["bytes_per_node"].as_f64().unwrap() <= 150.0, "{row}");
        let frames = &row["frames"];
        for profile in
            ["esp-now-v1", "mavlink-encapsulated", "mavlink-tunnel", "ieee-802.15.4", "udp"]
        {
            assert!(frames[profile].as_u64().unwrap() >= 1, "{profile}");
        }
        assert!(row["dense_bytes"].as_u64().unwrap() <= 7 * row["dense_points"].as_u64().unwrap());
    }
    let _ = std::fs::remove_file(out);
}
