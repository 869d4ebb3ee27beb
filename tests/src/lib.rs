//! Shared helpers for the system tests: repository paths, the deploy setup, and a HAL
//! wrapper that injects faults and records commands.

use rgf_controller::app::Setup;
use rgf_hal::mock::{Fault, MockRobot};
use rgf_hal::{Clock, ErrorType, Lifecycle, LifecycleState, Robot, RobotState, Time, ROBOT_DOF};
use std::path::PathBuf;

/// Path of a file under the repository root.
pub fn repo(path: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join(path)
}

/// The last line of a process's output that is a JSON object (the binaries print their
/// `--json` summary last), parsed; panics naming the output when there is none.
pub fn last_json(out: &str) -> serde_json::Value {
    let line = out
        .lines()
        .rev()
        .find(|l| l.starts_with('{'))
        .unwrap_or_else(|| panic!("no JSON in {out:?}"));
    serde_json::from_str(line).unwrap_or_else(|e| panic!("bad JSON {line:?}: {e}"))
}

/// Whether `python3` can import `modules` (e.g. `"mcap.reader, mcap_ros2.decoder"`), for a
/// test that talks to an independent Python peer. When it cannot, the test is to skip
/// (this prints why, naming the `pip` packages) — except under CI (`CI` set, as `.ci/run`
/// does), where this panics: there a missing peer is a broken setup, not a skip.
pub fn python_peer(modules: &str, pip: &str) -> bool {
    let ok = std::process::Command::new("python3")
        .args(["-c", &format!("import {modules}")])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !ok {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI needs `pip install {pip}` (python3 cannot import {modules})"
        );
        eprintln!("skipped: python3 cannot import {modules} (pip install {pip})");
    }
    ok
}

/// The deploy setup (controller.toml and everything it names).
pub fn setup() -> Setup {
    Setup::load(&repo("deploy/dinova/controller.toml")).expect("deploy config is valid")
}

/// The mock robot, with a fault injected at a given time and every command recorded.
#[derive(Debug)]
pub struct Faulty {
    /// The mock robot.
    pub inner: MockRobot,
    /// Faults to inject, with their times.
    pub faults: Vec<(Time, Fault)>,
    /// Every write: (time, command).
    pub writes: Vec<(Time, [f64; ROBOT_DOF])>,
}

impl Faulty {
    /// Wraps a mock robot built from the deploy HAL config.
    pub fn new(setup: &Setup, faults: Vec<(Time, Fault)>) -> Self {
        Self {
            inner: MockRobot::from_config(&setup.hal),
            faults,
            writes: Vec::with_capacity(10_000),
        }
    }
}

impl ErrorType for Faulty {
    type Error = <MockRobot as ErrorType>::Error;
}

impl Lifecycle for Faulty {
    fn lifecycle_state(&self) -> LifecycleState {
        self.inner.lifecycle_state()
    }
    fn configure(&mut self, clock: &mut dyn Clock) -> Result<(), Self::Error> {
        self.inner.configure(clock)
    }
    fn activate(&mut self, clock: &mut dyn Clock) -> Result<(), Self::Error> {
        self.inner.activate(clock)
    }
    fn deactivate(&mut self, clock: &mut dyn Clock) -> Result<(), Self::Error> {
        self.inner.deactivate(clock)
    }
    fn shutdown(&mut self, clock: &mut dyn Clock) -> Result<(), Self::Error> {
        self.inner.shutdown(clock)
    }
}

impl Robot for Faulty {
    fn read(&mut self, now: Time) -> Result<RobotState, Self::Error> {
        let due: Vec<Fault> = self
            .faults
            .iter()
            .filter(|(t, _)| *t <= now)
            .map(|(_, f)| *f)
            .collect();
        self.faults.retain(|(t, _)| *t > now);
        for f in due {
            self.inner.inject(f);
        }
        self.inner.read(now)
    }
    fn write(&mut self, now: Time, qd: &[f64; ROBOT_DOF]) -> Result<(), Self::Error> {
        self.writes.push((now, *qd));
        self.inner.write(now, qd)
    }
}
