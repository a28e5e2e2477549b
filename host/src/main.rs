//! `sgreg`: register two semantic scene graphs.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};

/// Register two robots' semantic scene graphs of the same indoor space: find the rigid
/// transform T_ref_src between their maps with no initial guess.
#[derive(Debug, Parser)]
#[command(name = "sgreg", version)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Register the sample office pair that ships with sgreg and compare with its ground truth.
    ///
    /// Runs the device pipeline of sgreg-core — edges, triplets, node descriptors, dual-softmax
    /// matching, GNC-TLS on the matched centers — and prints the matches, the pose and its
    /// error. Exits with status 1 when the registration misses RRE < 5° and RTE < 0.2 m.
    Demo {
        /// Also write the report as JSON to this file ("-" for standard output).
        #[arg(long, value_name = "FILE")]
        json: Option<PathBuf>,
    },
}

fn main() -> ExitCode {
    match run() {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}

fn run() -> Result<ExitCode> {
    match Cli::parse().command {
        Command::Demo { json } => {
            let report = sgreg_host::demo::run()?;
            match json.as_deref() {
                Some(path) if path.as_os_str() == "-" => println!("{:#}", report.to_json()),
                Some(path) => {
                    print!("{}", sgreg_host::demo::render(&report));
                    let text = serde_json::to_string_pretty(&report.to_json())?;
                    std::fs::write(path, text + "\n")
                        .with_context(|| format!("writing {}", path.display()))?;
                }
                None => print!("{}", sgreg_host::demo::render(&report)),
            }
            Ok(if report.success() { ExitCode::SUCCESS } else { ExitCode::FAILURE })
        }
    }
}
