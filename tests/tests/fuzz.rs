//! The fuzz bodies of every decoder and loader, run on the stable toolchain in `cargo test`
//! (`rgf_system_tests::fuzz`): the corpus, then a fixed number of seeded mutations per
//! target, so a run repeats exactly. Any panic, or an input taking more than 2 s of CPU
//! time, fails the test, naming the target, the message and the input. Longer runs:
//! `rgf-fuzz --seconds 600`.

use rgf_system_tests::fuzz::{run, targets, Budget};

/// Inputs per target: the text loaders cost 0.3–0.5 ms an input, the binary decoders
/// 2–25 µs, so these get ten times more; about 50 s in all on this machine.
fn inputs(target: &str) -> u64 {
    match target {
        "puma_decode" | "controller_cdr" | "planner_cdr" => 400_000,
        _ => 40_000,
    }
}

#[test]
fn no_decoder_or_loader_panics_or_hangs_on_mutated_input() {
    let mut failed = Vec::new();
    for t in targets() {
        let st = run(&t, 1, Budget::Inputs(inputs(t.name)));
        eprintln!(
            "{}: {} inputs in {:.1} s, slowest {:.3} s (CPU), {} findings",
            t.name,
            st.inputs,
            st.seconds,
            st.slowest_s,
            st.findings.len()
        );
        for f in st.findings.iter().take(3) {
            let shown = String::from_utf8_lossy(&f.input[..f.input.len().min(400)]).into_owned();
            failed.push(format!(
                "{}: {}\n  input ({} bytes): {shown:?}",
                f.target,
                f.message,
                f.input.len()
            ));
        }
    }
    assert!(failed.is_empty(), "findings:\n{}", failed.join("\n"));
}
