//! `rgf-controller check-config FILE` on every kind of bad deploy config: each is refused
//! with a non-zero exit and a message naming the file and the field; the deploy config is
//! accepted. The controller itself refuses to start on an invalid config.
//!
//! Each test copies `deploy/dinova/` into its own temporary directory, breaks one thing and
//! runs the real binary. When this test is cross-compiled and run under qemu (see
//! `.cargo/config.toml`), the aarch64 binary is started through `qemu-aarch64-static` too:
//! set `RGF_EXE_RUNNER` (e.g. `"qemu-aarch64-static -L /usr/aarch64-linux-gnu"`), or it is
//! used by itself when the kernel cannot execute the binary directly.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_rgf-controller");
const FILES: [&str; 4] = [
    "controller.toml",
    "robot.toml",
    "hal.toml",
    "dingo_kinova.urdf",
];

fn deploy_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/dinova")
}

/// A private copy of `deploy/dinova/`, removed on drop.
struct Scratch {
    dir: PathBuf,
}

impl Scratch {
    fn new(name: &str) -> Self {
        let dir =
            std::env::temp_dir().join(format!("rgf-check-config-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        for f in FILES {
            std::fs::copy(deploy_dir().join(f), dir.join(f)).unwrap();
        }
        Self { dir }
    }

    fn path(&self, file: &str) -> PathBuf {
        self.dir.join(file)
    }

    fn controller(&self) -> PathBuf {
        self.path("controller.toml")
    }

    /// Replaces the first `from` in `file` by `to`; `from` must be there, so a change of
    /// the deploy files cannot turn a test into a no-op.
    fn edit(&self, file: &str, from: &str, to: &str) -> &Self {
        let p = self.path(file);
        let text = std::fs::read_to_string(&p).unwrap();
        assert!(
            text.contains(from),
            "{file} no longer contains {from:?}: update this test"
        );
        std::fs::write(&p, text.replacen(from, to, 1)).unwrap();
        self
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

fn command(args: &[&std::ffi::OsStr]) -> Command {
    match std::env::var("RGF_EXE_RUNNER") {
        Ok(r) if !r.trim().is_empty() => {
            let mut w = r.split_whitespace();
            let mut c = Command::new(w.next().unwrap());
            c.args(w).arg(BIN).args(args);
            c
        }
        _ => {
            let mut c = Command::new(BIN);
            c.args(args);
            c
        }
    }
}

/// Runs the binary; returns (exit code, stdout, stderr).
fn run(args: &[&std::ffi::OsStr]) -> (i32, String, String) {
    let out: Output = match command(args).output() {
        Ok(o) => o,
        // ENOEXEC: an aarch64 build run under user-mode qemu on another host.
        Err(e) if e.raw_os_error() == Some(8) && cfg!(target_arch = "aarch64") => {
            Command::new("qemu-aarch64-static")
                .args(["-L", "/usr/aarch64-linux-gnu"])
                .arg(BIN)
                .args(args)
                .output()
                .expect("start rgf-controller under qemu-aarch64-static")
        }
        Err(e) => panic!("cannot start {BIN}: {e}"),
    };
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn check_config(file: &Path) -> (i32, String, String) {
    run(&["check-config".as_ref(), file.as_os_str()])
}

/// `check-config` must refuse `file` (exit 2) and its stderr must contain every part.
fn assert_refused(file: &Path, parts: &[&str]) -> String {
    let (code, out, err) = check_config(file);
    assert_eq!(
        code,
        2,
        "expected exit 2 for {}\nstdout: {out}\nstderr: {err}",
        file.display()
    );
    for p in parts {
        assert!(err.contains(p), "stderr lacks {p:?}:\n{err}");
    }
    assert!(
        err.contains("the controller will not start"),
        "no closing line:\n{err}"
    );
    err
}

#[test]
fn deploy_config_is_valid() {
    let (code, out, err) = check_config(&deploy_dir().join("controller.toml"));
    assert_eq!(code, 0, "stdout: {out}\nstderr: {err}");
    for p in [
        "valid",
        "robot: 9 DoF",
        "31 collision spheres",
        "Pumas",
        "namespace /",
    ] {
        assert!(out.contains(p), "summary lacks {p:?}:\n{out}");
    }
}

#[test]
fn missing_file() {
    let s = Scratch::new("missing");
    let gone = s.path("no-such-controller.toml");
    assert_refused(&gone, &["no-such-controller.toml", "cannot read"]);
}

#[test]
fn missing_referenced_files() {
    let s = Scratch::new("missing-ref");
    s.edit(
        "controller.toml",
        "robot = \"robot.toml\"",
        "robot = \"robot2.toml\"",
    )
    .edit(
        "controller.toml",
        "hal = \"hal.toml\"",
        "hal = \"hal2.toml\"",
    );
    assert_refused(&s.controller(), &["robot2.toml", "hal2.toml"]);

    let s = Scratch::new("missing-urdf");
    s.edit(
        "robot.toml",
        "urdf = \"dingo_kinova.urdf\"",
        "urdf = \"gone.urdf\"",
    );
    assert_refused(&s.controller(), &["gone.urdf"]);
}

#[test]
fn toml_syntax_error() {
    let s = Scratch::new("syntax");
    s.edit("controller.toml", "rate_hz = 25.0", "rate_hz = = 25.0");
    assert_refused(&s.controller(), &["controller.toml", "rate_hz", "line"]);
}

#[test]
fn unknown_key() {
    let s = Scratch::new("unknown");
    s.edit(
        "controller.toml",
        "rate_hz = 25.0",
        "rate_hz = 25.0\nrate_hz_max = 30.0",
    );
    assert_refused(
        &s.controller(),
        &["controller.toml", "unknown field", "rate_hz_max"],
    );
}

#[test]
fn missing_key() {
    let s = Scratch::new("missing-key");
    s.edit("controller.toml", "state_timeout_s = 0.2", "");
    assert_refused(&s.controller(), &["controller.toml", "state_timeout_s"]);
}

#[test]
fn loop_rate_out_of_range() {
    for bad in ["0.0", "-25.0", "20000.0", "nan"] {
        let s = Scratch::new(&format!("rate{bad}"));
        s.edit(
            "controller.toml",
            "rate_hz = 25.0",
            &format!("rate_hz = {bad}"),
        );
        assert_refused(&s.controller(), &["controller.toml", "loop.rate_hz"]);
    }
}

/// A lag longer than the governor's reference history (64 periods) is refused, naming the
/// key, rather than modelled short: 0.2 s at 500 Hz is 100 periods. (Each value alone is
/// in its range.)
#[test]
fn braking_lag_longer_than_the_governor_models() {
    let s = Scratch::new("lag-periods");
    s.edit("controller.toml", "rate_hz = 25.0", "rate_hz = 500.0");
    assert_refused(
        &s.controller(),
        &[
            "controller.toml",
            "loop.braking_lag_s",
            "100 control periods",
        ],
    );
}

#[test]
fn other_out_of_range_values() {
    for (from, to, field) in [
        ("priority = 80", "priority = 100", "loop.priority"),
        (
            "state_timeout_s = 0.2",
            "state_timeout_s = 0.0",
            "loop.state_timeout_s",
        ),
        ("domain_id = 0", "domain_id = 300", "ros.domain_id"),
        (
            "workspace_max = [10.0, 10.0, 1.5]",
            "workspace_max = [10.0, 10.0, -1.0]",
            "input.workspace_min[2]",
        ),
    ] {
        let s = Scratch::new(field);
        s.edit("controller.toml", from, to);
        assert_refused(&s.controller(), &["controller.toml", field]);
    }
}

#[test]
fn bad_namespace() {
    for bad in ["", "robot-1", "1robot", "robot/1"] {
        let s = Scratch::new(&format!("ns{}", bad.len()));
        s.edit(
            "controller.toml",
            "namespace = \"robot1\"",
            &format!("namespace = {bad:?}"),
        );
        assert_refused(&s.controller(), &["controller.toml", "ros.namespace"]);
    }
}

#[test]
fn robot_config_missing_link() {
    let s = Scratch::new("robot-link");
    s.edit(
        "robot.toml",
        "link = \"forearm_link\"",
        "link = \"elbow_link\"",
    );
    assert_refused(
        &s.controller(),
        &["robot.toml", "sphere[", "].link", "elbow_link"],
    );

    let s = Scratch::new("robot-ee");
    s.edit(
        "robot.toml",
        "end_effector = \"tool_frame\"",
        "end_effector = \"tool\"",
    );
    assert_refused(
        &s.controller(),
        &["robot.toml", "model.end_effector", "tool"],
    );
}

#[test]
fn robot_config_other_errors() {
    // A joint the URDF does not have.
    let s = Scratch::new("robot-joint");
    s.edit("robot.toml", "\"joint_6\"]", "\"joint_7\"]");
    assert_refused(
        &s.controller(),
        &["robot.toml", "model.joints[8]", "joint_7"],
    );
    // Wrong number of acceleration limits.
    let s = Scratch::new("robot-acc");
    s.edit("robot.toml", "0.86, 8.6, 8.6]", "0.86, 8.6]");
    assert_refused(&s.controller(), &["robot.toml", "limits.acceleration"]);
    // A non-positive sphere radius.
    let s = Scratch::new("robot-radius");
    s.edit("robot.toml", "radius = 0.1725", "radius = -0.1725");
    assert_refused(&s.controller(), &["robot.toml", "sphere[0].radius"]);
    // An unknown key.
    let s = Scratch::new("robot-unknown");
    s.edit(
        "robot.toml",
        "root = \"world\"",
        "root = \"world\"\nbase = \"world\"",
    );
    assert_refused(&s.controller(), &["robot.toml", "unknown field", "base"]);
}

#[test]
fn hal_config_errors() {
    for (from, to, field) in [
        (
            "front_left = { device = 2,",
            "front_left = { device = 64,",
            "dingo.front_left",
        ),
        (
            "front_left = { device = 2,",
            "front_left = { device = 3,",
            "dingo.front_right.device: device number 3 used twice",
        ),
        (
            "wheel_radius_m = 0.05",
            "wheel_radius_m = 0.0",
            "dingo.wheel_radius_m",
        ),
        (
            "command_mode = \"trajectory\"",
            "command_mode = \"torque\"",
            "kinova.command_mode",
        ),
        (
            "interface = \"vcan0\"",
            "interface = \"\"",
            "dingo.interface",
        ),
        ("seed = 42", "seed = 42\nsneed = 1", "sneed"),
        ("driver = \"can\"", "driver = \"ethercat\"", "base.driver"),
        (
            "trajectory_topic = \"/joint_trajectory_controller/joint_trajectory\"",
            "trajectory_topic = \"/joint trajectory\"",
            "kinova.trajectory_topic",
        ),
        // The arm's acceleration limits moved to robot.toml: an old hal.toml is told so.
        (
            "command_mode = \"trajectory\"",
            "command_mode = \"trajectory\"\nmax_acceleration = [0.86, 0.43, 0.34, 0.86, 8.6, 8.6]",
            "moved to robot.toml",
        ),
        ("gear_ratio = 24.0", "gear_ratio = 24.0.0", "gear_ratio"),
    ] {
        let s = Scratch::new(&format!("hal-{}", field.replace(' ', "_")));
        s.edit("hal.toml", from, to);
        assert_refused(&s.controller(), &["hal.toml", field]);
    }
}

#[test]
fn hal_limits_looser_than_urdf() {
    let s = Scratch::new("hal-vel");
    s.edit(
        "hal.toml",
        "max_velocity = [0.5, 0.5, 0.5, 0.5, 0.5, 0.5]",
        "max_velocity = [0.5, 0.5, 2.0, 0.5, 0.5, 0.5]",
    );
    assert_refused(
        &s.controller(),
        &[
            "hal.toml",
            "kinova.max_velocity[2]",
            "URDF velocity limit",
            "joint_3",
        ],
    );

    // The base driver's body-frame limits may only be stricter than the URDF's.
    let s = Scratch::new("hal-base-vel");
    s.edit(
        "hal.toml",
        "max_velocity = [1.3, 1.3, 4.0]",
        "max_velocity = [1.3, 1.5, 4.0]",
    );
    assert_refused(
        &s.controller(),
        &[
            "hal.toml: dingo.max_velocity[1]: 1.5 m/s exceeds the URDF velocity limit 1.3 m/s of base_y",
        ],
    );

    // The arm driver's position limits are the URDF's: hal.toml may not have its own.
    let s = Scratch::new("hal-pos");
    s.edit(
        "hal.toml",
        "trajectory_horizon_s = 0.12",
        "position_max = [2.6896, 2.6197, 2.6197, 2.6002, 2.5302, 3.0]\ntrajectory_horizon_s = 0.12",
    );
    assert_refused(
        &s.controller(),
        &["hal.toml: kinova.position_max: moved to the URDF"],
    );
}

#[test]
fn every_error_is_reported() {
    // One error in robot.toml and one in hal.toml: both are printed.
    let s = Scratch::new("two");
    s.edit(
        "robot.toml",
        "link = \"forearm_link\"",
        "link = \"elbow_link\"",
    )
    .edit("hal.toml", "wheel_radius_m = 0.05", "wheel_radius_m = 0.0");
    let err = assert_refused(&s.controller(), &["elbow_link", "dingo.wheel_radius_m"]);
    assert!(err.contains("2 error(s)"), "{err}");
}

#[test]
fn controller_refuses_to_start_on_invalid_config() {
    let s = Scratch::new("run");
    s.edit("controller.toml", "rate_hz = 25.0", "rate_hz = 0.0");
    let cfg = s.controller();
    let (code, out, err) = run(&[
        "--config".as_ref(),
        cfg.as_os_str(),
        "--hal".as_ref(),
        "mock".as_ref(),
        "--sim-time".as_ref(),
        "--duration".as_ref(),
        "0.1".as_ref(),
        "--no-ros".as_ref(),
    ]);
    assert_eq!(code, 2, "stdout: {out}\nstderr: {err}");
    assert!(
        err.contains("loop.rate_hz") && err.contains("refusing to start"),
        "{err}"
    );
    assert!(out.is_empty(), "the loop must not have run: {out}");
}
