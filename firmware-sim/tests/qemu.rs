//! The firmware on an emulated Cortex-M4F computes the same registration as the host, bit for
//! bit. Needs `qemu-system-arm` (Debian package `qemu-system-arm`; `.ci/run` installs it).

use std::path::PathBuf;
use std::process::Command;

fn qemu_available() -> bool {
    Command::new("qemu-system-arm").arg("--version").output().is_ok_and(|o| o.status.success())
}

#[test]
fn firmware_under_qemu_matches_the_host_bit_for_bit() {
    if !qemu_available() {
        assert!(std::env::var_os("CI").is_none(), "CI must install qemu-system-arm");
        eprintln!("SKIPPED: qemu-system-arm is not installed; this test did not run");
        return;
    }
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    // A separate target directory: the outer `cargo test` may still hold the workspace's lock.
    let target_dir = root.join("target").join("firmware-qemu");
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let build = Command::new(cargo)
        .current_dir(&root)
        .args([
            "build",
            "--release",
            "-p",
            "sgreg-firmware-sim",
            "--target",
            "thumbv7em-none-eabihf",
        ])
        .arg("--target-dir")
        .arg(&target_dir)
        .status()
        .expect("cargo runs");
    assert!(build.success(), "firmware build failed");
    let image = target_dir.join("thumbv7em-none-eabihf/release/sgreg-firmware-sim");
    let qemu = Command::new("timeout")
        .args(["120", "qemu-system-arm", "-machine", "mps2-an386", "-cpu", "cortex-m4"])
        .args(["-nographic", "-monitor", "none", "-serial", "none"])
        .args(["-semihosting-config", "enable=on,target=native", "-kernel"])
        .arg(&image)
        .output()
        .expect("qemu runs");
    assert!(qemu.status.success(), "firmware exited with {:?}", qemu.status);
    let host = Command::new(env!("CARGO_BIN_EXE_sgreg-firmware-sim")).output().expect("host run");
    assert!(host.status.success());
    let (on_mcu, on_host) =
        (String::from_utf8_lossy(&qemu.stdout), String::from_utf8_lossy(&host.stdout));
    assert!(on_mcu.contains("pose_bits"), "firmware printed: {on_mcu}");
    assert_eq!(on_mcu, on_host);
}
