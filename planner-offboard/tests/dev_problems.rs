//! Dev problems end to end: blocked and infeasible ones, the CLI's output checked by the
//! planner set's independent checker (if python3 and numpy are available; CI requires them),
//! allocations inside the SQP iterations counted, the settings reaching the solver. Solved
//! answers verified by an independent recomputation (rgf-testkit's `ChainModel`) are
//! rgf-testkit's `tests/planner_oracle.rs`.

mod common;

use common::{load, solver, DATA};
use rgf_planner::alloc_count::{count, CountingAlloc};
use rgf_planner::controller_kin::ControllerKin;
use rgf_planner::{Solver, SqpSettings, Status};
use std::path::Path;
use std::process::Command;

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

/// The planner set (a copy in the repository: `testdata/PROVENANCE.md`).
const SET: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../testdata/planner-set");
#[test]
fn blocked_single_rotates_the_grasp() {
    let p = &load("single_006.json")[0];
    let sol = solver().solve(p, None).unwrap();
    assert_eq!(sol.status, Status::Solved);
    let z_ee = sol.ee_rotation.column(2).into_owned();
    let o = p.grasp.orientation;
    let rg = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
        o[3], o[0], o[1], o[2],
    ));
    let theta = z_ee
        .dot(&(rg * nalgebra::Vector3::z()))
        .clamp(-1.0, 1.0)
        .acos();
    assert!(
        theta >= 0.9127 - 1e-6,
        "approach angle {theta} below the proven bound"
    );
}

#[test]
fn infeasible_singles_are_not_solved() {
    let mut s = solver();
    for name in ["single_001.json", "single_026.json"] {
        let sol = s.solve(&load(name)[0], None).unwrap();
        assert_ne!(sol.status, Status::Solved, "{name}");
        assert!(sol.max_violation > 1e-4, "{name}");
    }
}

#[test]
fn no_allocation_inside_sqp_iterations_after_first_solve() {
    let p = &load("single_000.json")[0];
    // one thread: the counter is global, a helper thread's spawn would be counted too
    let settings = SqpSettings {
        threads: 1,
        time_budget: std::time::Duration::from_secs(2),
        ..SqpSettings::default()
    };
    let mut s = Solver::new(ControllerKin::dinova().unwrap(), settings);
    s.solve(p, None).unwrap();
    let a0 = count();
    let sol = s.solve(p, None).unwrap();
    let total = count() - a0;
    eprintln!(
        "second solve: {total} allocations in total, {} inside SQP iterations, {} of them inside Clarabel",
        sol.iteration_allocations, sol.qp_allocations
    );
    assert_eq!(
        sol.iteration_allocations - sol.qp_allocations,
        0,
        "planner code allocated inside iterations"
    );
}

/// The solver tuning lives in `SqpSettings` (not the environment) and reaches the solver: a
/// QP limited to 2 interior-point iterations does at most 2 per QP, and the Hessian's
/// convexification changes the iterates.
#[test]
fn settings_fields_reach_the_solver() {
    let p = &load("single_006.json")[0];
    let run = |settings: SqpSettings| {
        let settings = SqpSettings {
            threads: 1,
            time_budget: std::time::Duration::from_secs(2),
            ..settings
        };
        Solver::new(ControllerKin::dinova().unwrap(), settings)
            .solve(p, None)
            .unwrap()
    };
    let base = run(SqpSettings::default());
    eprintln!(
        "default: {} SQP iterations, {} QPs, {} Clarabel iterations",
        base.iterations, base.qp_solves, base.qp_iterations
    );
    assert!(base.qp_iterations > 2 * base.qp_solves, "{base:?}");
    let mut capped = SqpSettings::default();
    capped.qp.max_iter = 2;
    let capped = run(capped);
    assert!(
        capped.qp_iterations <= 2 * capped.qp_solves,
        "{} Clarabel iterations in {} QPs",
        capped.qp_iterations,
        capped.qp_solves
    );
    let mut clipped = SqpSettings::default();
    clipped.convexification.sigma = 0.0;
    let clipped = run(clipped);
    eprintln!(
        "sigma 0: {} SQP iterations, objective {} (default {})",
        clipped.iterations, clipped.objective, base.objective
    );
    assert_ne!(
        (clipped.iterations, clipped.objective.to_bits()),
        (base.iterations, base.objective.to_bits()),
        "sigma = 0 changed nothing"
    );
}

/// The CLI on a sequence, its output verified by the planner set's tools/check.py.
#[test]
fn cli_output_passes_the_independent_checker() {
    let exe = env!("CARGO_BIN_EXE_rgf-planner");
    let prob = format!("{DATA}/seq_00.json");
    let out = Command::new(exe)
        .args(["solve", "--problem", &prob])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    assert_eq!(text.lines().count(), 20);
    for l in text.lines() {
        let v: serde_json::Value = serde_json::from_str(l).unwrap();
        assert_eq!(v["format"], "rgf-grasp-solution/1");
        assert_eq!(v["status"], "solved");
    }
    let checker = Path::new(SET).join("tools/check.py");
    let py_ok = Command::new("python3")
        .args(["-c", "import numpy"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !py_ok {
        // CI installs numpy (.ci/run): there the checker must run, not skip.
        assert!(
            std::env::var_os("CI").is_none(),
            "CI needs `pip install numpy` for {}",
            checker.display()
        );
        eprintln!(
            "SKIPPED the checker: python3 cannot import numpy ({})",
            checker.display()
        );
        return;
    }
    let sol = std::env::temp_dir().join(format!("rgf-planner-check-{}.jsonl", std::process::id()));
    std::fs::write(&sol, &text).unwrap();
    let o = Command::new("python3")
        .arg(&checker)
        .args(["--problem", &prob, "--solution"])
        .arg(&sol)
        .arg("--quiet")
        .output()
        .unwrap();
    let _ = std::fs::remove_file(&sol);
    assert!(
        o.status.success(),
        "check.py: {}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn cli_rejects_unknown_fields_naming_them() {
    let exe = env!("CARGO_BIN_EXE_rgf-planner");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(format!("{DATA}/single_000.json")).unwrap())
            .unwrap();
    v["grasp"]["aproach_axis"] = serde_json::json!("z");
    let f = std::env::temp_dir().join(format!("rgf-planner-bad-{}.json", std::process::id()));
    std::fs::write(&f, v.to_string()).unwrap();
    let out = Command::new(exe)
        .args(["solve", "--problem"])
        .arg(&f)
        .output()
        .unwrap();
    let _ = std::fs::remove_file(&f);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("aproach_axis"));
}
