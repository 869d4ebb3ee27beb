//! Benchmarks and checks for the fabrics controller.
//!
//! `rgf-bench golden FILE.json [--json]` compares against a reference golden file;
//! `rgf-bench fabrics --obstacles K [--spheres full|reference] [--json]` times the step.

use clap::{Parser, Subcommand};
use rgf_controller::golden::Golden;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser, Debug)]
#[command(
    name = "rgf-bench",
    about = "RGF fabrics benchmarks and reference checks"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// Compare q̈ and rollouts with a reference golden file (rgf-fabrics-golden/1).
    Golden {
        /// The golden file.
        file: PathBuf,
        /// Folder holding the URDF the file names (default: deploy/dinova).
        #[arg(long)]
        urdf_dir: Option<PathBuf>,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
}

fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.cmd {
        Cmd::Golden {
            file,
            urdf_dir,
            json,
        } => {
            let dir = urdf_dir.unwrap_or_else(|| repo_root().join("deploy/dinova"));
            let g = match Golden::load(&file, &dir) {
                Ok(g) => g,
                Err(e) => {
                    eprintln!("error: {e}");
                    return ExitCode::from(2);
                }
            };
            let rep = match g.check() {
                Ok(r) => r,
                Err(e) => {
                    eprintln!("error: {e}");
                    return ExitCode::from(2);
                }
            };
            if json {
                println!(
                    "{}",
                    serde_json::to_string(&rep).expect("report serializes")
                );
            } else {
                println!("{}: {rep:#?}", g.name);
            }
            if rep.failures > 0 {
                ExitCode::FAILURE
            } else {
                ExitCode::SUCCESS
            }
        }
    }
}
