//! `cargo xtask`: the project's automation (rust-analyzer's xtask pattern).
//!
//! - `cargo xtask verify` runs the verification scenarios and writes reports under
//!   `target/verify/`;
//! - `cargo xtask inspect <URDF>` prints a model summary or the loading error;
//! - `cargo xtask dynamics --urdf F --tip L --states S.json [--out O.json]` evaluates the
//!   kinematics and dynamics at given states, for diffing against other libraries.

#![allow(clippy::print_stdout)]

mod dynamics_cmd;
mod inspect;
mod verify;

use std::path::{Path, PathBuf};

use clap::{Parser, Subcommand};

/// The repository root (`xtask/..`).
pub fn project_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default()
}

#[derive(Parser)]
#[command(name = "cargo xtask", about = "rac automation")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run the verification scenarios and write reports.
    Verify(verify::Args),
    /// Print a summary of a URDF model (joints, limits, masses, frames) or its error.
    Inspect {
        /// The URDF file.
        urdf: PathBuf,
    },
    /// Evaluate kinematics and dynamics at the states of a JSON file.
    Dynamics(dynamics_cmd::Args),
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Verify(args) => verify::run(&args),
        Command::Inspect { urdf } => inspect::run(&urdf).map(|()| true),
        Command::Dynamics(args) => dynamics_cmd::run(&args).map(|()| true),
    };
    match result {
        Ok(true) => std::process::ExitCode::SUCCESS,
        Ok(false) => std::process::ExitCode::FAILURE,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
