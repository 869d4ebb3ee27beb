//! Degenerate values are refused at load, every error at once: the real binaries
//! (`rgf-controller check-config`, `rgf-planner check-config`, `rgf-sim --check`,
//! `rgf-bench golden`) on a private copy of `deploy/` with one thing (or one thing per file)
//! broken. Each must exit 2 naming the file and the field; none may panic or hang.

use rgf_system_tests::{deployed_bin, repo, ScratchDeploy};
use std::path::Path;
use std::process::{Command, Output};

fn run(bin: &str, package: &str, args: &[&str], cwd: &Path) -> (Option<i32>, String, String) {
    let out: Output = Command::new(deployed_bin(bin, package))
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("start binary");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn refused(bin: &str, package: &str, args: &[&str], cwd: &Path, parts: &[&str]) -> String {
    let (code, out, err) = run(bin, package, args, cwd);
    assert_eq!(
        code,
        Some(2),
        "expected exit 2 from {bin} {args:?}\n{out}\n{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    for p in parts {
        assert!(
            err.contains(p),
            "{bin} {args:?}: stderr lacks {p:?}:\n{err}"
        );
    }
    err
}

fn controller_refuses(s: &ScratchDeploy, parts: &[&str]) -> String {
    refused(
        "rgf-controller",
        "rgf-controller",
        &["check-config", "controller.toml"],
        &s.dir,
        parts,
    )
}

fn planner_refuses(s: &ScratchDeploy, parts: &[&str]) -> String {
    refused(
        "rgf-planner",
        "rgf-planner",
        &["check-config", "planner.toml"],
        &s.dir,
        parts,
    )
}

#[test]
fn the_deploy_configs_are_valid() {
    let s = ScratchDeploy::new("valid");
    let (code, out, err) = run(
        "rgf-planner",
        "rgf-planner",
        &["check-config", "planner.toml"],
        &s.dir,
    );
    assert_eq!(code, Some(0), "{out}\n{err}");
    assert!(out.contains("valid"), "{out}");
    for sc in ["deadlock-2", "human-walk"] {
        let file = repo(&format!("deploy/scenarios/{sc}.toml"));
        let (code, out, err) = run(
            "rgf-sim",
            "rgf-planner",
            &[
                "--scenario",
                file.to_str().unwrap(),
                "--config",
                "controller.toml",
                "--planner-config",
                "planner.toml",
                "--check",
            ],
            &s.dir,
        );
        assert_eq!(code, Some(0), "{sc}: {out}\n{err}");
        assert!(out.contains("valid"), "{out}");
    }
}

#[test]
fn huge_timeouts_and_gains_are_refused() {
    for (file, from, to, field) in [
        (
            "controller.toml",
            "subgoal_timeout_s = 1.0",
            "subgoal_timeout_s = 1e300",
            "loop.subgoal_timeout_s: 1e300",
        ),
        (
            "controller.toml",
            "state_timeout_s = 0.2",
            "state_timeout_s = 1e300",
            "loop.state_timeout_s",
        ),
        (
            "controller.toml",
            "max_age_s = 0.5",
            "max_age_s = 1e300",
            "input.max_age_s",
        ),
        (
            "controller.toml",
            "gain = 20.0",
            "gain = 1e300",
            "fabrics.attractor.gain",
        ),
        (
            "controller.toml",
            "beta_close = 30.0",
            "beta_close = 1e300",
            "fabrics.damper.beta_close",
        ),
        (
            "controller.toml",
            "geometry_gain = 2.0",
            "geometry_gain = 1e300",
            "fabrics.collision.geometry_gain",
        ),
        (
            "hal.toml",
            "command_timeout_s = 0.25",
            "command_timeout_s = 1e300",
            "dingo.command_timeout_s",
        ),
        (
            "hal.toml",
            "state_timeout_s = 0.1",
            "state_timeout_s = 1e300",
            "kinova.state_timeout_s",
        ),
        (
            "hal.toml",
            "activate_timeout_s = 2.0",
            "activate_timeout_s = 1e300",
            "kinova.activate_timeout_s",
        ),
        (
            "hal.toml",
            "puma_command_timeout_s = 0.5",
            "puma_command_timeout_s = 1e300",
            "mock.base.puma_command_timeout_s",
        ),
        (
            "hal.toml",
            "position_gain = 10.0",
            "position_gain = 1e300",
            "mock.arm.position_gain",
        ),
    ] {
        let s = ScratchDeploy::new(&format!("huge-{}", field.replace([' ', '='], "")));
        s.edit(file, from, to);
        controller_refuses(&s, &[file, field]);
    }
}

#[test]
fn a_huge_sphere_is_refused() {
    // A radius of 1e6 m was accepted (min clearance -999999 m, exit 0).
    let s = ScratchDeploy::new("sphere");
    s.edit("robot.toml", "radius = 0.1725", "radius = 1e6");
    controller_refuses(&s, &["robot.toml", "sphere[0].radius", "(0, 2] m"]);
}

/// The `<joint name="joint_6" ...> ... </joint>` element of the deploy URDF.
fn joint_element(urdf: &str, name: &str) -> String {
    let start = urdf
        .find(&format!("<joint name=\"{name}\""))
        .expect("joint in URDF");
    let end = start + urdf[start..].find("</joint>").expect("joint end") + "</joint>".len();
    urdf[start..end].to_owned()
}

#[test]
fn a_duplicated_urdf_joint_is_refused() {
    let s = ScratchDeploy::new("dup-joint");
    let urdf = std::fs::read_to_string(s.path("dingo_kinova.urdf")).unwrap();
    let j6 = joint_element(&urdf, "joint_6");
    s.edit("dingo_kinova.urdf", &j6, &format!("{j6}\n  {j6}"));
    controller_refuses(
        &s,
        &["dingo_kinova.urdf", "joint \"joint_6\"", "defined twice"],
    );
}

#[test]
fn a_continuous_arm_joint_is_refused() {
    // The arm driver takes its position limits from the URDF: a continuous joint has none.
    let s = ScratchDeploy::new("continuous");
    s.edit(
        "dingo_kinova.urdf",
        "<joint name=\"joint_1\" type=\"revolute\">",
        "<joint name=\"joint_1\" type=\"continuous\">",
    );
    controller_refuses(
        &s,
        &[
            "dingo_kinova.urdf: joint \"joint_1\" <limit>: the joint is continuous",
            "needs finite ones",
        ],
    );
}

/// The planner plans with the robot model planner.toml's `robot` names, read from disk (it
/// was once built into the binary, so an edited model reached the controller and not the
/// planner): a broken sphere in the scratch robot.toml is reported by the planner, and a
/// `robot` naming no file is refused naming the key.
#[test]
fn the_planner_reads_the_model_planner_toml_names() {
    let s = ScratchDeploy::new("planner-model");
    s.edit("robot.toml", "radius = 0.1725", "radius = 1e6");
    planner_refuses(&s, &["robot.toml", "sphere[0].radius"]);
    let s = ScratchDeploy::new("planner-no-model");
    s.edit(
        "planner.toml",
        "robot = \"robot.toml\"",
        "robot = \"gone.toml\"",
    );
    planner_refuses(&s, &["gone.toml"]);
}

#[test]
fn every_bad_planner_value_is_refused() {
    for (from, to, field) in [
        (
            "time_budget_ms = 80",
            "time_budget_ms = 0",
            "solver.time_budget_ms",
        ),
        (
            "angle = [0.0, 1.5707963267948966]",
            "angle = [2.0, 1.0]",
            "nlp.angle: [2, 1]",
        ),
        (
            // The NLP's interval is unsigned: a negative bound would fail every cycle.
            "angle = [0.0, 1.5707963267948966]",
            "angle = [-0.5, 1.0]",
            "nlp.angle[0]: -0.5 must be in [0, 3.14",
        ),
        (
            "radius = 0.5",
            "radius = -0.6",
            "nlp.collision_links[0].radius",
        ),
        (
            "max_obstacles = 10 ",
            "max_obstacles = 0",
            "nlp.max_obstacles",
        ),
        ("max_iter = 30 ", "max_iter = 0 ", "solver.max_iter"),
        (
            "align_tolerance = 0.01",
            "align_tolerance = -0.01",
            "nlp.align_tolerance",
        ),
        ("rate_hz = 10.0", "rate_hz = 1e-300", "cycle.rate_hz"),
        (
            "ee_frame = \"tool_frame\"",
            "ee_frame = \"tool\"",
            "nlp.ee_frame: \"tool\" is not a frame of the robot model",
        ),
    ] {
        let s = ScratchDeploy::new(&format!("planner-{}", field.len()));
        s.edit("planner.toml", from, to);
        planner_refuses(&s, &["planner.toml", field]);
    }
}

/// `rgf-sim --check` on a scenario copied into the scratch directory and edited.
fn sim_check(s: &ScratchDeploy, scenario: &str, edits: &[(&str, &str)], parts: &[&str]) -> String {
    let text = std::fs::read_to_string(repo(&format!("deploy/scenarios/{scenario}"))).unwrap();
    std::fs::write(s.path(scenario), text).unwrap();
    for (from, to) in edits {
        s.edit(scenario, from, to);
    }
    refused(
        "rgf-sim",
        "rgf-planner",
        &[
            "--scenario",
            scenario,
            "--config",
            "controller.toml",
            "--planner-config",
            "planner.toml",
            "--check",
        ],
        &s.dir,
        parts,
    )
}

#[test]
fn scenario_starts_out_of_range_are_refused() {
    let s = ScratchDeploy::new("scenario-far");
    sim_check(
        &s,
        "deadlock-2.toml",
        &[("start = [-1.6, 0.0, 0.0]", "start = [-100.0, 0.0, 0.0]")],
        &["deadlock-2.toml", "robot[0]", "start"],
    );
    // Inside ±9 m, but the randomized start can leave the base joints' ±10 m.
    let s = ScratchDeploy::new("scenario-rand");
    sim_check(
        &s,
        "deadlock-2.toml",
        &[
            ("start = [-1.6, 0.0, 0.0]", "start = [-8.9, 0.0, 0.0]"),
            ("robot_xy_m = ", "robot_xy_m = 2.0 #"),
        ],
        &[
            "deadlock-2.toml",
            "robot[0]",
            "robot[0].start[0]: -8.9",
            "randomize.robot_xy_m",
        ],
    );
    let s = ScratchDeploy::new("scenario-arm");
    sim_check(
        &s,
        "deadlock-2.toml",
        &[(
            "start = [-1.6, 0.0, 0.0]",
            "start = [-1.6, 0.0, 0.0]\narm = [0.0, 3.0, 1.3, 0.0, 0.0, 0.0]",
        )],
        &[
            "deadlock-2.toml",
            "robot[0].arm[1]: 3 is outside joint_2's limits",
        ],
    );
}

#[test]
fn a_zero_planner_budget_is_refused() {
    // `rgf-sim --planner-budget-ms 0` (and `time_budget_ms = 0`, which planner.toml used to
    // accept) panicked "at least one start ran" in sqp.rs. rgf-sim now reads the solver
    // settings from planner.toml, the node's file: a zero budget or iteration bound there is
    // refused by both, naming the field.
    let file = repo("deploy/scenarios/deadlock-2.toml");
    for (key, bad) in [
        ("time_budget_ms = 80", "time_budget_ms = 0"),
        ("max_iter = 30 ", "max_iter = 0 "),
    ] {
        let s = ScratchDeploy::new("budget");
        s.edit("planner.toml", key, bad);
        let field = format!("solver.{}", bad.split(' ').next().unwrap());
        refused(
            "rgf-sim",
            "rgf-planner",
            &[
                "--scenario",
                file.to_str().unwrap(),
                "--config",
                "controller.toml",
                "--planner-config",
                "planner.toml",
            ],
            &s.dir,
            &["planner.toml", &field],
        );
    }
}

#[test]
fn every_error_in_every_file_is_printed() {
    // One error in each of controller.toml, robot.toml, the URDF's limits and hal.toml: all
    // four are printed (an error in controller.toml used to hide the others).
    let s = ScratchDeploy::new("all-controller");
    s.edit("controller.toml", "rate_hz = 25.0", "rate_hz = 1e-300")
        .edit("controller.toml", "priority = 80", "priority = 100")
        .edit("robot.toml", "radius = 0.1725", "radius = 1e6")
        .edit("hal.toml", "wheel_radius_m = 0.05", "wheel_radius_m = 0.0")
        .edit(
            "hal.toml",
            "command_timeout_s = 0.2 ",
            "command_timeout_s = 1e300 ",
        );
    let err = controller_refuses(
        &s,
        &[
            "controller.toml: loop.rate_hz",
            "controller.toml: loop.priority",
            "robot.toml: sphere[0].radius",
            "hal.toml: dingo.wheel_radius_m: must be > 0",
            "hal.toml: kinova.command_timeout_s: must be at most 2 s",
        ],
    );
    assert!(err.contains("5 error(s)"), "{err}");

    // controller.toml does not even parse (unknown key): robot.toml and hal.toml are still
    // checked, through the paths it names.
    let s = ScratchDeploy::new("all-unparsed");
    s.edit(
        "controller.toml",
        "rate_hz = 25.0",
        "rate_hz = 25.0\nrate = 1",
    )
    .edit("robot.toml", "radius = 0.1725", "radius = 1e6")
    .edit("hal.toml", "wheel_radius_m = 0.05", "wheel_radius_m = 0.0");
    controller_refuses(
        &s,
        &[
            "unknown field `rate`",
            "sphere[0].radius",
            "dingo.wheel_radius_m",
        ],
    );

    // rgf-planner check-config: every planner.toml error, and what the model lacks.
    let s = ScratchDeploy::new("all-planner");
    s.edit("planner.toml", "time_budget_ms = 80", "time_budget_ms = 0")
        .edit("planner.toml", "max_obstacles = 10 ", "max_obstacles = 0")
        .edit(
            "planner.toml",
            "link = \"upper_wrist_link\"",
            "link = \"wrist\"",
        );
    let err = planner_refuses(
        &s,
        &[
            "solver.time_budget_ms",
            "nlp.max_obstacles",
            "nlp.collision_links[1].link: \"wrist\"",
        ],
    );
    assert!(err.contains("3 error(s)"), "{err}");

    // rgf-sim --check: one error in the scenario, controller.toml, robot.toml, hal.toml and
    // planner.toml, and one bad flag: all six are printed.
    let s = ScratchDeploy::new("all-sim");
    s.edit("controller.toml", "priority = 80", "priority = 100")
        .edit("robot.toml", "radius = 0.1725", "radius = 1e6")
        .edit("hal.toml", "wheel_radius_m = 0.05", "wheel_radius_m = 0.0")
        .edit("planner.toml", "max_iter = 30 ", "max_iter = 0 ");
    let text = std::fs::read_to_string(repo("deploy/scenarios/deadlock-2.toml")).unwrap();
    std::fs::write(s.path("sc.toml"), text).unwrap();
    s.edit(
        "sc.toml",
        "start = [-1.6, 0.0, 0.0]",
        "start = [-100.0, 0.0, 0.0]",
    );
    let err = refused(
        "rgf-sim",
        "rgf-planner",
        &[
            "--scenario",
            "sc.toml",
            "--config",
            "controller.toml",
            "--planner-config",
            "planner.toml",
            "--threads",
            "0",
            "--check",
        ],
        &s.dir,
        &[
            "sc.toml: robot[0]",
            "controller.toml: loop.priority",
            "robot.toml: sphere[0].radius",
            "hal.toml: dingo.wheel_radius_m: must be > 0",
            "planner.toml: solver.max_iter",
            "--threads",
        ],
    );
    assert!(err.contains("6 error(s)"), "{err}");
}

/// The trimmed golden file in the repo, with `edit` applied to its JSON.
fn golden_with(s: &ScratchDeploy, edit: impl FnOnce(&mut serde_json::Value)) -> String {
    let text = std::fs::read_to_string(repo("testdata/golden/golden_small.json")).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    edit(&mut v);
    std::fs::write(s.path("golden.json"), v.to_string()).unwrap();
    "golden.json".into()
}

#[test]
fn degenerate_golden_files_are_refused() {
    let s = ScratchDeploy::new("golden");
    let dir = repo("deploy/dinova");
    let dir = dir.to_str().unwrap();
    // The trimmed file itself compares cleanly.
    let f = golden_with(&s, |_| {});
    let (code, out, err) = run(
        "rgf-bench",
        "rgf-testkit",
        &["golden", &f, "--urdf-dir", dir],
        &s.dir,
    );
    assert_eq!(code, Some(0), "{out}\n{err}");
    for (what, field, edit) in [
        (
            "dt = 0",
            "rollouts[0].dt",
            Box::new(|v: &mut serde_json::Value| v["rollouts"][0]["dt"] = 0.0.into())
                as Box<dyn FnOnce(&mut serde_json::Value)>,
        ),
        (
            "no samples",
            "samples: empty",
            Box::new(|v: &mut serde_json::Value| v["samples"] = serde_json::json!([])),
        ),
    ] {
        let f = golden_with(&s, edit);
        let (code, out, err) = run(
            "rgf-bench",
            "rgf-testkit",
            &["golden", &f, "--urdf-dir", dir],
            &s.dir,
        );
        assert_ne!(code, Some(0), "{what} accepted:\n{out}\n{err}");
        assert!(!err.contains("panicked"), "{err}");
        assert!(
            err.contains("golden.json") && err.contains(field),
            "{what}: {err}"
        );
    }
}
