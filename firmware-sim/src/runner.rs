//! The host side of the firmware simulation.
//!
//! * `sgreg-firmware-sim` (no command) runs [`scenario`](crate::scenario) on the host and
//!   prints its result lines — what the firmware must print, bit for bit.
//! * `sgreg-firmware-sim report --board B` builds the firmware for board B, runs it in QEMU
//!   under a timeout with `-icount shift=0`, and prints a JSON report: flash and static RAM
//!   (from the ELF's sections), peak stack (painted stack), instructions per stage, the
//!   transform, the matches, and whether the firmware's result equals the host's.

use std::path::{Path, PathBuf};
use std::process::{Command as Process, ExitCode};

use anyhow::{Context, Result, bail, ensure};
use clap::{Parser, Subcommand, ValueEnum};
use object::{Object, ObjectSection};
use serde_json::json;
use sgreg_core::coarse::RemoteWorkspace;
use sgreg_core::message::RemoteMap;

use crate::scenario::{FLOOR, MATCHES, NODES, SCENES, Scene, Stage, run, write_summary};

#[derive(Parser)]
#[command(about = "sgreg-core as Cortex-M firmware under QEMU, and the same run on the host")]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// Print the host's result lines per scene (the default): the runs the firmware performs,
    /// on the host.
    Host,
    /// Build the firmware for a board, run it in QEMU (needs qemu-system-arm) and print a JSON
    /// report: flash_bytes, static_ram_bytes, peak_stack_bytes, instructions per stage,
    /// transform, matches and equals_host. Instructions are counted by SysTick under
    /// `-icount shift=0`, calibrated by a loop of known length: instructions, not cycles.
    Report {
        /// The emulated board.
        #[arg(long, value_enum, default_value_t = Board::Mps2An386)]
        board: Board,
        /// Also write the report to this file.
        #[arg(long, value_name = "FILE")]
        json: Option<PathBuf>,
        /// Seconds QEMU may run before it is stopped (a fault without a handler spins forever).
        #[arg(long, default_value_t = 300)]
        timeout: u64,
    },
    /// Send the reference agent's coarse message over a simulated radio link (MTU profile, bit
    /// rate, i.i.d. or bursty loss, reordering), repeated at 1 Hz, and register with what
    /// arrived after each message: bytes and airtime on air and the share of seeded trials that
    /// register, per loss rate.
    Link {
        /// Link profile: esp-now-v1, mavlink-encapsulated, mavlink-tunnel, ieee-802.15.4,
        /// esp-now-v2 or udp.
        #[arg(long, default_value = "esp-now-v1")]
        profile: String,
        /// Bits per second on air.
        #[arg(long, default_value_t = 1e6)]
        bitrate: f64,
        /// Frame loss rates to simulate, comma-separated, each in [0, 1].
        #[arg(long, value_delimiter = ',', default_value = "0,0.1,0.2,0.3,0.5")]
        loss: Vec<f64>,
        /// Mean length of a loss burst in frames (1: i.i.d. loss; more: Gilbert–Elliott).
        #[arg(long, default_value_t = 1.0)]
        burst: f64,
        /// Probability that two adjacent frames arrive swapped.
        #[arg(long, default_value_t = 0.1)]
        reorder: f64,
        /// Seeded trials per loss rate.
        #[arg(long, default_value_t = 100)]
        trials: usize,
        /// Seed of the first trial.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Also write the results as JSON to this file.
        #[arg(long, value_name = "FILE")]
        json: Option<PathBuf>,
    },
}

/// Boards QEMU emulates that the firmware has a memory layout for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Board {
    /// Arm MPS2+ AN386: Cortex-M4F, 4 MiB code, 4 MiB RAM.
    Mps2An386,
    /// Netduino Plus 2 (STM32F405): Cortex-M4F, 1 MiB flash, 128 KiB RAM — a realistic board.
    Netduinoplus2,
}

impl Board {
    fn machine(self) -> &'static str {
        match self {
            Self::Mps2An386 => "mps2-an386",
            Self::Netduinoplus2 => "netduinoplus2",
        }
    }

    /// `(flash, RAM)` bytes of the board's memory layout.
    fn memory(self) -> (u64, u64) {
        match self {
            Self::Mps2An386 => (4 << 20, 4 << 20),
            Self::Netduinoplus2 => (1 << 20, 128 << 10),
        }
    }
}

pub fn main() -> ExitCode {
    let cli = Cli::parse();
    let outcome = match cli.command.unwrap_or(Command::Host) {
        Command::Host => SCENES.iter().try_for_each(|scene| {
            println!("scene {}", scene.name);
            host_lines(scene).map(|lines| print!("{lines}"))
        }),
        Command::Report { board, json, timeout } => report(board, json.as_deref(), timeout),
        Command::Link { profile, bitrate, loss, burst, reorder, trials, seed, json } => {
            let config = crate::link::LinkConfig {
                profile,
                bitrate_bps: bitrate,
                burst,
                reorder,
                trials,
                seed,
            };
            link(&config, &loss, json.as_deref())
        }
    };
    match outcome {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// The result lines of `scene`'s run on the host.
fn host_lines(scene: &Scene) -> Result<String> {
    let mut workspace = Box::new(RemoteWorkspace::<NODES, MATCHES>::new());
    let mut remote = Box::new(RemoteMap::<NODES>::new([0; 2], None));
    let summary =
        run(scene, &mut workspace, &mut remote, |_| {}).map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut lines = String::new();
    write_summary(&mut lines, &summary)?;
    Ok(lines)
}

fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The firmware's target directory: `.ci/run` builds the MPS2-AN386 image there before the
/// tests, so the runner's build of it is a no-op, and the Netduino image reuses every
/// dependency built for it. (Not the workspace's `target/`: an outer `cargo test` holds that
/// directory's lock while the tests run.)
const FIRMWARE_TARGET_DIR: &str = "target/firmware";

/// Builds the firmware image for `board`; the path of a copy of it that only this board's
/// builds write.
///
/// Both boards build into [`FIRMWARE_TARGET_DIR`] and so into one output path; an exclusive
/// lock on a file there, held from the build until the image is copied out, keeps runners
/// started at the same time (the two firmware tests) from copying each other's image.
fn build_firmware(board: Board) -> Result<PathBuf> {
    let root = workspace_root();
    let target_dir = root.join(FIRMWARE_TARGET_DIR);
    std::fs::create_dir_all(&target_dir)
        .with_context(|| format!("creating {}", target_dir.display()))?;
    let lock_path = target_dir.join("sgreg-runner.lock");
    let lock = std::fs::File::create(&lock_path)
        .with_context(|| format!("creating {}", lock_path.display()))?;
    lock.lock().with_context(|| format!("locking {}", lock_path.display()))?;
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let mut build = Process::new(cargo);
    build
        .current_dir(&root)
        .args(["build", "--release", "-p", "sgreg-firmware-sim"])
        .args(["--target", "thumbv7em-none-eabihf", "--target-dir"])
        .arg(&target_dir);
    if board == Board::Netduinoplus2 {
        build.args(["--features", "netduinoplus2"]);
    }
    let status = build.status().context("running cargo build for the firmware")?;
    ensure!(status.success(), "the firmware build for {} failed", board.machine());
    let built = target_dir.join("thumbv7em-none-eabihf/release/sgreg-firmware-sim");
    let image = target_dir.join(format!("sgreg-firmware-sim-{}.elf", board.machine()));
    std::fs::copy(&built, &image)
        .with_context(|| format!("copying {} to {}", built.display(), image.display()))?;
    drop(lock);
    Ok(image)
}

/// `(flash, static RAM)` bytes of a cortex-m-rt image: flash holds the vector table, code,
/// read-only data and the initial values of .data; static RAM is .data, .bss and .uninit.
fn image_sizes(elf: &[u8]) -> Result<(u64, u64)> {
    let file = object::File::parse(elf).context("parsing the firmware ELF")?;
    let size = |name: &str| file.section_by_name(name).map_or(0, |s| s.size());
    let flash = size(".vector_table") + size(".text") + size(".rodata") + size(".data");
    let ram = size(".data") + size(".bss") + size(".uninit");
    ensure!(flash > 0, "the ELF has no .text: not a cortex-m-rt image");
    Ok((flash, ram))
}

/// What the firmware logged.
#[derive(Debug, Default)]
struct FirmwareOutput {
    /// `(ticks, instructions)` of the calibration loop.
    calibration: (u64, u64),
    scenes: Vec<SceneOutput>,
    stack: u64,
}

/// What the firmware logged for one scene.
#[derive(Debug, Default)]
struct SceneOutput {
    name: String,
    stage_ticks: Vec<(String, u64)>,
    result_lines: String,
}

/// Parses the firmware's log as `defmt-print` decoded it.
fn parse_output(text: &str) -> Result<FirmwareOutput> {
    let mut out = FirmwareOutput::default();
    for line in text.lines() {
        let fields: Vec<&str> = line.split_whitespace().collect();
        let number = |i: usize| -> Result<u64> {
            fields.get(i).context("missing field")?.parse().with_context(|| format!("in {line:?}"))
        };
        let first = fields.first().copied();
        match first {
            Some("calibration") => out.calibration = (number(1)?, number(2)?),
            Some("scene") => {
                let name = fields.get(1).context("scene without a name")?.to_string();
                out.scenes.push(SceneOutput { name, ..SceneOutput::default() });
            }
            Some("stack") => out.stack = number(1)?,
            Some("error:") => bail!("the firmware failed: {line}"),
            Some("stage" | "result") => {
                let scene =
                    out.scenes.last_mut().with_context(|| format!("{line:?} before a scene"))?;
                if first == Some("stage") {
                    let name = fields.get(1).context("stage without a name")?;
                    scene.stage_ticks.push((name.to_string(), number(2)?));
                } else {
                    scene.result_lines += line;
                    scene.result_lines.push('\n');
                }
            }
            _ => {}
        }
    }
    ensure!(out.calibration.0 > 0, "the firmware logged no calibration:\n{text}");
    Ok(out)
}

/// Decodes the firmware's defmt log (the raw bytes it wrote over semihosting) with
/// `defmt-print`, which reads the format strings from the ELF.
fn decode_log(elf: &Path, log: &[u8]) -> Result<String> {
    use std::io::Write as _;
    let mut child = Process::new("defmt-print")
        .args(["--log-format", "{s}", "-e"])
        .arg(elf)
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .context("running defmt-print (install it with `cargo install defmt-print`)")?;
    let mut stdin = child.stdin.take().context("defmt-print's stdin")?;
    let bytes = log.to_vec();
    // Written from a thread, so a full stdout pipe cannot block the write.
    let writer = std::thread::spawn(move || stdin.write_all(&bytes));
    let output = child.wait_with_output().context("waiting for defmt-print")?;
    writer.join().map_err(|_| anyhow::anyhow!("the defmt-print writer panicked"))??;
    ensure!(
        output.status.success(),
        "defmt-print failed: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    Ok(String::from_utf8_lossy(&output.stdout).into_owned())
}

/// The 3×4 transform from the `result pose_bits` line.
fn transform(result_lines: &str) -> Option<Vec<Vec<f32>>> {
    let line = result_lines.lines().find(|l| l.starts_with("result pose_bits"))?;
    let values: Vec<f32> = line
        .split_whitespace()
        .skip(2)
        .map(|h| u32::from_str_radix(h, 16).map(f32::from_bits))
        .collect::<Result<_, _>>()
        .ok()?;
    (values.len() == 12).then(|| values.chunks(4).map(<[f32]>::to_vec).collect())
}

fn field(result_lines: &str, key: &str) -> Option<u64> {
    result_lines.lines().find_map(|l| {
        let fields: Vec<&str> = l.split_whitespace().collect();
        let at = fields.iter().position(|f| *f == key)?;
        fields.get(at + 1)?.parse().ok()
    })
}

fn report(board: Board, json_path: Option<&Path>, timeout: u64) -> Result<()> {
    let image = build_firmware(board)?;
    let elf = std::fs::read(&image).with_context(|| format!("reading {}", image.display()))?;
    let (flash, static_ram) = image_sizes(&elf)?;
    let mut qemu = Process::new("timeout");
    qemu.arg(timeout.to_string()).args(["qemu-system-arm", "-machine", board.machine()]);
    if board == Board::Mps2An386 {
        qemu.args(["-cpu", "cortex-m4"]);
    }
    let output = qemu
        .args(["-nographic", "-monitor", "none", "-serial", "none", "-icount", "shift=0"])
        .args(["-semihosting-config", "enable=on,target=native", "-kernel"])
        .arg(&image)
        .output()
        .context("running qemu-system-arm (Debian package qemu-system-arm)")?;
    let text = decode_log(&image, &output.stdout)?;
    ensure!(output.status.success(), "QEMU exited with {}:\n{text}", output.status);
    let fw = parse_output(&text)?;
    let (cal_ticks, cal_instructions) = fw.calibration;
    let instructions = |ticks: u64| {
        ((u128::from(ticks) * u128::from(cal_instructions)) / u128::from(cal_ticks)) as u64
    };
    let mut scenes = Vec::new();
    for scene in &SCENES {
        let logged = fw.scenes.iter().find(|s| s.name == scene.name);
        let logged = logged.with_context(|| format!("the firmware ran no scene {}", scene.name))?;
        for stage in Stage::ALL {
            let reported = logged.stage_ticks.iter().any(|(name, _)| name == stage.name());
            ensure!(reported, "scene {}: no stage {}:\n{text}", scene.name, stage.name());
        }
        let mut per_stage = serde_json::Map::new();
        let mut total = 0;
        for (name, ticks) in &logged.stage_ticks {
            per_stage.insert(name.clone(), instructions(*ticks).into());
            total += instructions(*ticks);
        }
        per_stage.insert("total".into(), total.into());
        let lines = &logged.result_lines;
        scenes.push(json!({
            "scene": scene.name,
            "nodes": field(lines, "nodes"),
            "remote_nodes": field(lines, "remote"),
            "frames": field(lines, "frames"),
            "instructions": per_stage,
            "transform": transform(lines),
            "matches": field(lines, "matches"),
            "inliers": field(lines, "inliers"),
            "equals_host": *lines == host_lines(scene)?,
        }));
    }
    let (flash_size, ram_size) = board.memory();
    // The top level repeats the 40-node floor, the size the device budgets are stated for.
    let main = scenes.iter().find(|s| s["scene"] == FLOOR.name).cloned().unwrap_or_default();
    let report = json!({
        "board": board.machine(),
        "flash_bytes": flash,
        "flash_capacity_bytes": flash_size,
        "static_ram_bytes": static_ram,
        "peak_stack_bytes": fw.stack,
        "ram_used_bytes": static_ram + fw.stack,
        "ram_capacity_bytes": ram_size,
        "node_capacity": NODES,
        "instructions_per_tick": cal_instructions as f64 / cal_ticks as f64,
        "scene": main["scene"],
        "nodes": main["nodes"],
        "remote_nodes": main["remote_nodes"],
        "frames": main["frames"],
        "instructions": main["instructions"],
        "transform": main["transform"],
        "matches": main["matches"],
        "inliers": main["inliers"],
        "equals_host": scenes.iter().all(|s| s["equals_host"] == true),
        "scenes": scenes,
    });
    let text = serde_json::to_string_pretty(&report)?;
    println!("{text}");
    if let Some(path) = json_path {
        std::fs::write(path, &text).with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

fn link(config: &crate::link::LinkConfig, losses: &[f64], json_path: Option<&Path>) -> Result<()> {
    ensure!(losses.iter().all(|l| (0.0..=1.0).contains(l)), "--loss: every rate must be in [0, 1]");
    ensure!(config.burst >= 1.0, "--burst: the mean burst length is at least 1 frame");
    ensure!(config.bitrate_bps > 0.0, "--bitrate must be positive");
    ensure!((0.0..=1.0).contains(&config.reorder), "--reorder must be in [0, 1]");
    let results = crate::link::simulate(config, losses)?;
    print!("{}", crate::link::render(config, &results));
    if let Some(path) = json_path {
        let text = serde_json::to_string_pretty(&crate::link::to_json(config, &results))?;
        std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn firmware_output_parses_and_bad_output_is_an_error() {
        let text = "calibration 50000 2000002\nscene office\nstage setup 10\nstage encode 2000\n\
                    result matches 3 inliers 2\nresult pose_bits 3f800000 00000000 00000000 \
                    00000000 00000000 3f800000 00000000 00000000 00000000 00000000 3f800000 \
                    40000000\nscene floor\nstage setup 12\nstack 4096\n";
        let out = parse_output(text).unwrap();
        assert_eq!(out.calibration, (50000, 2000002));
        assert_eq!(out.scenes.len(), 2);
        let office = &out.scenes[0];
        assert_eq!(office.name, "office");
        assert_eq!(office.stage_ticks[1], ("encode".to_string(), 2000));
        assert_eq!(out.scenes[1].stage_ticks, vec![("setup".to_string(), 12)]);
        assert_eq!(out.stack, 4096);
        assert_eq!(field(&office.result_lines, "inliers"), Some(2));
        assert_eq!(transform(&office.result_lines).unwrap()[2][3], 2.0);
        assert!(parse_output("calibration 1 2\nstage setup 10\n").is_err(), "stage before a scene");
        assert!(parse_output("calibration 1 2\nscene a\nstage setup x\n").is_err());
        assert!(parse_output("error: weights\n").is_err());
        assert!(parse_output("nothing\n").is_err());
    }
}
