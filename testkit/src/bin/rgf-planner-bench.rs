//! The planner benchmark over a folder of problems (until this crate: `rgf-planner bench`,
//! same flags, same summary JSON):
//!
//! `rgf-planner-bench --dir DEV [--ref-cold REF.jsonl] [--ref-warm REF.jsonl] [--best TSV]
//! [--repeat K] [--out ALL.jsonl] [--enough-solved K] [--threads T] [--hessian exact|bfgs|cost]`
//!
//! Exits 1 when any answer is "solved" with an independently recomputed max violation above
//! the tolerance (`wrong_answers` > 0), 2 on an error.

use clap::Parser;
use rgf_hal::alloc_count::{count, CountingAlloc};
use rgf_planner::stdout::print_text;
use rgf_planner::SqpSettings;
use rgf_testkit::planner_bench::{run, BenchOptions};
use std::path::PathBuf;
use std::process::ExitCode;

/// Counts every allocation of this process (the summary's `allocations_total` and the
/// solver's allocations inside its iterations).
#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

/// Benchmark over a folder; prints a summary JSON.
#[derive(Parser)]
#[command(
    name = "rgf-planner-bench",
    about = "RGF grasp planner benchmark over a problem folder; prints a summary JSON"
)]
struct Cli {
    /// Folder with single_*.json and seq_*.json.
    #[arg(long)]
    dir: PathBuf,
    /// Reference cold results (ipopt_ref.py output .jsonl, its --log .tsv beside it).
    #[arg(long)]
    ref_cold: Option<PathBuf>,
    /// Reference warm results (.jsonl with .tsv beside it).
    #[arg(long)]
    ref_warm: Option<PathBuf>,
    /// Best-known objectives (results/*_multistart.tsv).
    #[arg(long)]
    best: Option<PathBuf>,
    /// Solve each problem K times and keep the fastest.
    #[arg(long, default_value_t = 1)]
    repeat: usize,
    /// Write all solution lines here.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Cold multi-start: stop after this many starts solved.
    #[arg(long)]
    enough_solved: Option<usize>,
    /// Worker threads for the cold multi-start.
    #[arg(long)]
    threads: Option<usize>,
    /// QP Hessian model.
    #[arg(long, value_enum, default_value_t = Hessian::Exact)]
    hessian: Hessian,
}

/// `--hessian`: the constraint-curvature model of the QP Hessian.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum Hessian {
    Exact,
    Bfgs,
    Cost,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let mut settings = SqpSettings::default();
    if let Some(k) = cli.enough_solved {
        settings.enough_solved = k;
    }
    if let Some(t) = cli.threads {
        settings.threads = t;
    }
    match cli.hessian {
        Hessian::Exact => {}
        Hessian::Bfgs => settings.hessian = rgf_planner::sqp::HessianMode::BlockBfgs,
        Hessian::Cost => settings.hessian = rgf_planner::sqp::HessianMode::CostOnly,
    }
    let a0 = count();
    let opt = BenchOptions {
        dir: cli.dir,
        ref_cold: cli.ref_cold,
        ref_warm: cli.ref_warm,
        best: cli.best,
        repeat: cli.repeat,
        out: cli.out,
        settings,
    };
    match run(&opt) {
        Ok((summary, _)) => {
            let mut summary = summary;
            summary["allocations_total"] = serde_json::json!(count() - a0);
            let text = serde_json::to_string_pretty(&summary).expect("json");
            if let Some(code) = print_text(&text) {
                return code;
            }
            let wrong = summary["wrong_answers"].as_u64().unwrap_or(u64::MAX);
            if wrong > 0 {
                eprintln!("error: {wrong} wrong answers (solved with max_violation > tolerance)");
                return ExitCode::from(1);
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}
