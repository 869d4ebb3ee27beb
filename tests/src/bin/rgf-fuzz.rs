//! `rgf-fuzz`: a longer run of the fuzz driver (`rgf_system_tests::fuzz`) on the stable
//! toolchain. Prints one line per target; writes each finding's input to `--out`.
//!
//! ```text
//! cargo run --release -p rgf-system-tests --bin rgf-fuzz -- --seconds 600 --seed 7
//! cargo run --release -p rgf-system-tests --bin rgf-fuzz -- --seconds 60 --target deploy_toml
//! cargo run -p rgf-system-tests --bin rgf-fuzz -- --target planner_cdr --replay FILE   # panics as found
//! ```

use rgf_system_tests::fuzz::{run, targets, Budget};
use std::process::ExitCode;
use std::time::Duration;

fn main() -> ExitCode {
    let mut seconds = 60.0f64;
    let mut seed = 1u64;
    let mut only: Option<String> = None;
    let mut out = std::path::PathBuf::from("target/fuzz-findings");
    let mut replay: Option<std::path::PathBuf> = None;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut val = || args.next().unwrap_or_default();
        let ok = match a.as_str() {
            "--seconds" => val().parse().map(|v| seconds = v).is_ok(),
            "--seed" => val().parse().map(|v| seed = v).is_ok(),
            "--target" => {
                only = Some(val());
                true
            }
            "--replay" => {
                replay = Some(val().into());
                true
            }
            "--out" => {
                out = val().into();
                true
            }
            _ => false,
        };
        if !ok || !seconds.is_finite() || seconds <= 0.0 {
            eprintln!(
                "usage: rgf-fuzz [--seconds S] [--seed N] [--target NAME] [--out DIR] (bad {a:?})"
            );
            return ExitCode::from(2);
        }
    }
    let all = targets();
    if let Some(o) = &only {
        if !all.iter().any(|t| t.name == o) {
            let names: Vec<_> = all.iter().map(|t| t.name).collect();
            eprintln!("no target {o:?}; targets: {names:?}");
            return ExitCode::from(2);
        }
    }
    if let Some(file) = replay {
        let Some(t) = all
            .iter()
            .find(|t| only.as_ref().is_some_and(|o| o == t.name))
        else {
            eprintln!("--replay needs --target");
            return ExitCode::from(2);
        };
        let input = match std::fs::read(&file) {
            Ok(b) => b,
            Err(e) => {
                eprintln!("error: {}: {e}", file.display());
                return ExitCode::FAILURE;
            }
        };
        // Without the driver's catch: a panic shows its backtrace (RUST_BACKTRACE=1).
        (t.body)()(&input);
        println!("{}: {} bytes ran without a finding", t.name, input.len());
        return ExitCode::SUCCESS;
    }
    let mut findings = 0usize;
    for t in all
        .iter()
        .filter(|t| only.as_ref().is_none_or(|o| o == t.name))
    {
        let st = run(t, seed, Budget::Time(Duration::from_secs_f64(seconds)));
        println!(
            "{}: {} inputs in {:.0} s ({:.0}/s), slowest {:.3} s (CPU), {} findings — {}",
            t.name,
            st.inputs,
            st.seconds,
            st.inputs as f64 / st.seconds.max(1e-9),
            st.slowest_s,
            st.findings.len(),
            t.covers
        );
        for (i, f) in st.findings.iter().enumerate() {
            if let Err(e) = std::fs::create_dir_all(&out) {
                eprintln!("error: {}: {e}", out.display());
                return ExitCode::FAILURE;
            }
            let p = out.join(format!("{}-{seed}-{i}.bin", f.target));
            if let Err(e) = std::fs::write(&p, &f.input) {
                eprintln!("error: {}: {e}", p.display());
                return ExitCode::FAILURE;
            }
            if i < 5 {
                println!("  finding: {} (input: {})", f.message, p.display());
            }
        }
        findings += st.findings.len();
    }
    if findings == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}
