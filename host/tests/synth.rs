//! The synthetic generator: seeded, readable by the readers, and consistent with the metrics.

use std::process::Command;

use sgreg_host::io::{PairSet, read_scene};
use sgreg_host::metrics::NodeOverlap;
use sgreg_host::synth::{SynthConfig, generate, write_pair_set};

fn config(pairs: usize) -> SynthConfig {
    SynthConfig { seed: 7, pairs, ..SynthConfig::default() }
}

#[test]
fn same_seed_same_bytes_other_seed_other_rooms() {
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    write_pair_set(a.path(), "s_", &generate(&config(3))).unwrap();
    write_pair_set(b.path(), "s_", &generate(&config(3))).unwrap();
    for file in [
        "pairs.txt",
        "gt/s_0001_ov30_a-s_0001_ov30_b.txt",
        "scenes/s_0002_ov50_b/points.ply",
        "scenes/s_0000_ov15_a/nodes.csv",
    ] {
        assert_eq!(
            std::fs::read(a.path().join(file)).unwrap(),
            std::fs::read(b.path().join(file)).unwrap(),
            "{file}"
        );
    }
    let other = generate(&SynthConfig { seed: 8, ..config(3) });
    assert_ne!(other[0].reference, generate(&config(3))[0].reference);
}

#[test]
fn generated_pairs_read_back_and_their_matches_agree_with_node_iou() {
    let dir = tempfile::tempdir().unwrap();
    let pairs = generate(&config(8));
    write_pair_set(dir.path(), "s_", &pairs).unwrap();
    let set = PairSet::open(dir.path()).unwrap();
    assert_eq!(set.pairs.len(), 8);
    let (mut agree, mut given) = (0, 0);
    for (pair, generated) in set.pairs.iter().zip(&pairs) {
        assert_eq!(pair.kind, "synth");
        let (src, reference) =
            (read_scene(&pair.src_dir).unwrap(), read_scene(&pair.ref_dir).unwrap());
        assert_eq!(src.nodes.len(), generated.src.nodes.len());
        assert_eq!(src.points.len(), generated.src.points.len());
        // Points survive the file round trip exactly; the ground truth to 1e-9.
        assert_eq!(src.points, generated.src.points);
        assert!(
            (pair.t_ref_src.to_homogeneous() - generated.t_ref_src.to_homogeneous()).abs().max()
                < 1e-8
        );
        let overlap = NodeOverlap::compute(&src, &reference, &pair.t_ref_src);
        let truth = pair.matches.as_ref().unwrap();
        given += truth.len();
        agree += truth.iter().filter(|m| overlap.of(m.0, m.1) > 0.0).count();
    }
    assert!(given > 40, "{given} matches over 8 pairs");
    assert!(
        agree * 10 >= given * 9,
        "{agree} of {given} generator matches overlap under the ground truth"
    );
}

#[test]
fn more_overlap_means_more_shared_nodes() {
    let pairs = generate(&SynthConfig { overlaps: vec![0.15, 0.7], ..config(16) });
    let share = |band: f32| {
        let v: Vec<f64> = pairs
            .iter()
            .filter(|p| p.overlap == band)
            .map(|p| p.matches.len() as f64 / p.src.nodes.len().min(p.reference.nodes.len()) as f64)
            .collect();
        v.iter().sum::<f64>() / v.len() as f64
    };
    assert!(share(0.7) > share(0.15) + 0.2, "{} vs {}", share(0.7), share(0.15));
}

#[test]
fn bench_runs_on_a_synthetic_set_and_writes_the_published_keys() {
    let dir = tempfile::tempdir().unwrap();
    write_pair_set(dir.path(), "s_", &generate(&config(4))).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_sgreg"))
        .arg("bench")
        .arg(dir.path())
        .args(["--json", "-"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in [
        "pairs",
        "NR",
        "NP",
        "IR",
        "PIR",
        "RR",
        "FAR",
        "RTE_m",
        "RRE_deg",
        "per_kind",
        "timing_ms",
        "per_pair",
    ] {
        assert!(json.get(key).is_some(), "missing {key}");
    }
    assert_eq!(json["pairs"], 4);
    assert!(json["timing_ms"]["total"]["median"].as_f64().unwrap() > 0.0);
    let pair = &json["per_pair"][0];
    for key in [
        "src", "ref", "kind", "accepted", "success", "rmse_m", "rre_deg", "rte_m", "node_tp",
        "node_fp", "node_gt",
    ] {
        assert!(pair.get(key).is_some(), "per_pair misses {key}");
    }
    let rr = json["RR"].as_f64().unwrap();
    assert!((0.0..=100.0).contains(&rr));
    let clique = Command::new(env!("CARGO_BIN_EXE_sgreg"))
        .arg("bench")
        .arg(dir.path())
        .args(["--method", "label-clique", "--json", "-"])
        .output()
        .unwrap();
    assert!(clique.status.success(), "{}", String::from_utf8_lossy(&clique.stderr));
    let clique: serde_json::Value = serde_json::from_slice(&clique.stdout).unwrap();
    assert_eq!(clique["pairs"], 4);
    assert!(clique["per_pair"].as_array().unwrap().iter().all(|p| p["node_tp"].as_u64().is_some()));
    let bench = |args: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_sgreg")).arg("bench").arg(dir.path()).args(args).output()
    };
    let dense = bench(&["--mode", "dense", "--json", "-"]).unwrap();
    assert!(dense.status.success(), "{}", String::from_utf8_lossy(&dense.stderr));
    let dense: serde_json::Value = serde_json::from_slice(&dense.stdout).unwrap();
    assert_eq!(dense["pairs"], 4);
    assert!((0.0..=100.0).contains(&dense["RR"].as_f64().unwrap()));
    // Dense mode starts from the learned encoder's matches.
    let other = bench(&["--mode", "dense", "--method", "descriptor"]).unwrap();
    assert_eq!(other.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&other.stderr).contains("--method learned"));
}

#[test]
fn register_reads_two_scene_folders_and_scores_against_gt() {
    let dir = tempfile::tempdir().unwrap();
    write_pair_set(dir.path(), "s_", &generate(&config(2))).unwrap();
    let set = PairSet::open(dir.path()).unwrap();
    let pair = &set.pairs[1];
    let gt = dir.path().join("gt").join(format!("{}.txt", pair.name()));
    let out = Command::new(env!("CARGO_BIN_EXE_sgreg"))
        .arg("register")
        .args([&pair.src_dir, &pair.ref_dir])
        .arg("--gt")
        .arg(&gt)
        .args(["--json", "-"])
        .output()
        .unwrap();
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(out.status.success(), json["accepted"].as_bool().unwrap());
    assert!(json["matches"].as_array().is_some());
    if json.get("t_ref_src").is_some() {
        assert!(json["rre_deg"].as_f64().is_some() && json["rmse_m"].as_f64().is_some());
    }
    let missing = Command::new(env!("CARGO_BIN_EXE_sgreg"))
        .args(["register", "/nonexistent/a", "/nonexistent/b"])
        .output()
        .unwrap();
    assert_eq!(missing.status.code(), Some(2));
    let err = String::from_utf8_lossy(&missing.stderr);
    assert!(
        err.contains("reading scene /nonexistent/a") && err.contains("not a scene folder"),
        "{err}"
    );
}
