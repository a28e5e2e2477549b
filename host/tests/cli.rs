//! The `sgreg` binary as a user runs it.

use std::process::Command;

fn sgreg(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_sgreg")).args(args).output().expect("sgreg runs")
}

#[test]
fn demo_prints_a_successful_registration() {
    let out = sgreg(&["demo"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("success (RRE < 5°, RTE < 0.2 m)"), "{text}");
    assert!(text.contains("T_ref_src"));
}

#[test]
fn demo_json_is_machine_readable() {
    let out = sgreg(&["demo", "--json", "-"]);
    assert!(out.status.success());
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(json["success"], true);
    assert!(json["rte_m"].as_f64().unwrap() < 0.2);
    assert_eq!(json["t_ref_src"].as_array().unwrap().len(), 4);
}

#[test]
fn demo_json_to_an_unwritable_path_is_a_clear_error() {
    let out = sgreg(&["demo", "--json", "/nonexistent-dir/report.json"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.contains("writing /nonexistent-dir/report.json"), "{err}");
}

#[test]
fn help_explains_the_commands() {
    let out = sgreg(&["--help"]);
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("demo") && text.contains("T_ref_src"), "{text}");
}

#[test]
fn register_dense_mode_needs_the_learned_method() {
    let args = ["register", "/nonexistent/src", "/nonexistent/ref", "--mode", "dense"];
    let out = sgreg(&[&args[..], &["--method", "descriptor"]].concat());
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.contains("--mode dense") && err.contains("--method learned"), "{err}");
}

#[test]
fn shape_fusion_is_off_by_default_and_refused_by_the_other_methods() {
    let dir = tempfile::tempdir().unwrap();
    let set = dir.path().join("set");
    let set = set.to_str().unwrap();
    assert!(sgreg(&["synth", set, "--pairs", "2", "--seed", "5"]).status.success());
    // The default is off (what the device computes), for every method.
    for method in ["learned", "descriptor"] {
        let out = sgreg(&["bench", set, "--method", method]);
        assert!(out.status.success(), "{method}: {}", String::from_utf8_lossy(&out.stderr));
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(text.contains("shape fusion: off"), "{method}: {text}");
    }
    let out = sgreg(&["bench", set, "--shape-fusion", "spin"]);
    assert!(String::from_utf8_lossy(&out.stdout).contains("shape fusion: spin, w = 4"));
    let out = sgreg(&["bench", set, "--method", "descriptor", "--shape-fusion", "spin"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.contains("shape fusion") && err.contains("--method learned"), "{err}");
    let out = sgreg(&["bench", set, "--shape-fusion", "fpfh", "--shape-weight", "NaN"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.contains("shape weight NaN is not finite"), "{err}");
}
