//! The firmware on an emulated Cortex-M4F computes the same registration as the host, bit for
//! bit, and its cost is measured. Needs `qemu-system-arm` (Debian package `qemu-system-arm`;
//! `.ci/run` installs it).

use std::process::Command;

fn qemu_available() -> bool {
    Command::new("qemu-system-arm").arg("--version").output().is_ok_and(|o| o.status.success())
}

#[test]
fn firmware_under_qemu_matches_the_host_bit_for_bit_and_reports_its_cost() {
    if !qemu_available() {
        assert!(std::env::var_os("CI").is_none(), "CI must install qemu-system-arm");
        eprintln!("SKIPPED: qemu-system-arm is not installed; this test did not run");
        return;
    }
    let out = Command::new(env!("CARGO_BIN_EXE_sgreg-firmware-sim"))
        .args(["report", "--board", "mps2-an386", "--timeout", "240"])
        .output()
        .expect("the runner runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "report failed: {}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = serde_json::from_str(&stdout).expect("the report is JSON");
    assert_eq!(report["equals_host"], true, "{report:#}");
    assert_eq!(report["board"], "mps2-an386");
    for key in ["flash_bytes", "static_ram_bytes", "peak_stack_bytes"] {
        assert!(report[key].as_u64().is_some_and(|v| v > 0), "{key}: {report:#}");
    }
    let instructions = &report["instructions"];
    let stage = |name: &str| instructions[name].as_u64().unwrap_or(0);
    for name in ["setup", "receive", "encode", "match", "pose"] {
        assert!(stage(name) > 0, "stage {name}: {report:#}");
    }
    let sum: u64 = ["setup", "receive", "encode", "match", "pose"].iter().map(|n| stage(n)).sum();
    assert_eq!(stage("total"), sum);
    // The sample office registers: its pose is yaw 0.7 rad, t = (2.0, -3.0, 0.1) m.
    let t = &report["transform"];
    let x = t[0][3].as_f64().unwrap();
    assert!((x - 2.0).abs() < 0.1, "{report:#}");
    assert!(report["inliers"].as_u64().unwrap() >= 5);
}
