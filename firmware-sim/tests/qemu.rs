//! The firmware on an emulated Cortex-M4F computes the same registrations as the host, bit for
//! bit, and its cost is measured. Needs `qemu-system-arm` (Debian package `qemu-system-arm`) and
//! `defmt-print` (`cargo install defmt-print`); `.ci/run` installs both.

use std::process::Command;

fn tools_available() -> bool {
    let runs =
        |tool: &str| Command::new(tool).arg("--version").output().is_ok_and(|o| o.status.success());
    runs("qemu-system-arm") && runs("defmt-print")
}

/// The runner's JSON report for `board`, or `None` (said on stderr) without QEMU.
fn report(board: &str) -> Option<serde_json::Value> {
    if !tools_available() {
        assert!(std::env::var_os("CI").is_none(), "CI must install qemu-system-arm, defmt-print");
        eprintln!("SKIPPED: qemu-system-arm or defmt-print is missing; this test did not run");
        return None;
    }
    let out = Command::new(env!("CARGO_BIN_EXE_sgreg-firmware-sim"))
        .args(["report", "--board", board, "--timeout", "240"])
        .output()
        .expect("the runner runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "report failed: {}", String::from_utf8_lossy(&out.stderr));
    Some(serde_json::from_str(&stdout).expect("the report is JSON"))
}

#[test]
fn firmware_under_qemu_matches_the_host_bit_for_bit_and_reports_its_cost() {
    let Some(report) = report("mps2-an386") else { return };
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
    // Both scenes ran and equal the host; the top level is the 40-node office floor.
    let scenes = report["scenes"].as_array().expect("scenes");
    assert_eq!(scenes.len(), 2, "{report:#}");
    assert!(scenes.iter().all(|s| s["equals_host"] == true), "{report:#}");
    assert_eq!((report["scene"].as_str(), report["nodes"].as_u64()), (Some("floor"), Some(40)));
    // The office floor registers: its pose is yaw 0.7 rad, t = (2.0, -3.0, 0.1) m.
    let t = &report["transform"];
    let x = t[0][3].as_f64().unwrap();
    assert!((x - 2.0).abs() < 0.1, "{report:#}");
    assert!(report["inliers"].as_u64().unwrap() >= 5);
}

/// The realistic small board: the firmware for 64-node graphs, weights and label table
/// included, links into the STM32F405's 1 MiB flash and 128 KiB RAM (the linker fails
/// otherwise), runs there, and keeps static RAM plus peak stack within 96 KiB.
#[test]
fn firmware_fits_and_runs_on_the_netduino_plus_2() {
    let Some(report) = report("netduinoplus2") else { return };
    assert_eq!(report["board"], "netduinoplus2");
    assert_eq!(report["equals_host"], true, "{report:#}");
    assert_eq!(report["node_capacity"], 64, "{report:#}");
    let bytes = |key: &str| report[key].as_u64().unwrap_or(u64::MAX);
    assert!(bytes("flash_bytes") <= 1 << 20, "{report:#}");
    let ram = bytes("static_ram_bytes") + bytes("peak_stack_bytes");
    assert!(ram <= 96 * 1024, "static RAM + peak stack {ram} B > 96 KiB: {report:#}");
}
