//! Shared helpers for the system tests: repository paths, the deploy setup, a HAL
//! wrapper that injects faults and records commands, and fakes of the robot's ROS 2 side
//! ([`fake_kortex`]: ros2_kortex's arm and the Clearpath base; [`fake_gripper`]: ros2_kortex's
//! gripper controller).

pub mod fake_gripper;
pub mod fake_kortex;
pub mod fuzz;

use rgf_controller::app::Setup;
use rgf_hal::mock::gripper::MockGripper;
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

/// The deploy HAL's mock gripper, configured and activated on `clock`.
pub fn active_gripper(setup: &Setup, clock: &mut dyn Clock) -> MockGripper {
    let mut g = MockGripper::from_config(&setup.hal);
    g.configure(clock).expect("mock gripper configures");
    g.activate(clock).expect("mock gripper activates");
    g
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
    /// The base's measured yaw (rad) at each write: the controller turns the world-frame
    /// base command into the body frame at it, where the Dingo driver ramps.
    pub write_yaws: Vec<f64>,
    yaw: f64,
}

impl Faulty {
    /// Wraps a mock robot built from the deploy HAL config.
    pub fn new(setup: &Setup, faults: Vec<(Time, Fault)>) -> Self {
        Self {
            inner: MockRobot::from_config(&setup.hal),
            faults,
            writes: Vec::with_capacity(10_000),
            write_yaws: Vec::with_capacity(10_000),
            yaw: 0.0,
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
        let state = self.inner.read(now)?;
        self.yaw = state.q[2];
        Ok(state)
    }
    fn write(&mut self, now: Time, qd: &[f64; ROBOT_DOF]) -> Result<(), Self::Error> {
        self.writes.push((now, *qd));
        self.write_yaws.push(self.yaw);
        self.inner.write(now, qd)
    }
}

/// A binary of this workspace as the system tests run it, built once per test process
/// (`cargo build -p package --bin name --profile test`, a no-op when fresh, so a test never
/// runs a stale binary). The test profile optimises (opt-level 1, dependencies 2) and
/// shares the dependencies the tests themselves were built with, so nothing but the
/// workspace crates is built again. The tests run the processes against the wall clock
/// with the shipped configs; an unoptimised build solved the planner's problems some
/// hundred times slower than release and missed the shipped 80 ms budget on CI's two
/// loaded cores (deadlock-3 over DDS, 62 of 68 cycles, 2026-12-21).
pub fn deployed_bin(name: &str, package: &str) -> PathBuf {
    use std::collections::HashSet;
    use std::sync::Mutex;
    static BUILT: Mutex<Option<HashSet<String>>> = Mutex::new(None);
    let target = std::env::current_exe()
        .expect("test executable path")
        .ancestors()
        .nth(3)
        .expect("target/<profile>/deps/<test>")
        .to_path_buf();
    let mut built = BUILT.lock().unwrap_or_else(|e| e.into_inner());
    if built
        .get_or_insert_with(HashSet::new)
        .insert(name.to_owned())
    {
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let st = std::process::Command::new(cargo)
            .args([
                "build",
                "-q",
                "-p",
                package,
                "--bin",
                name,
                "--profile",
                "test",
            ])
            .env("CARGO_TARGET_DIR", &target)
            .current_dir(repo(""))
            .status()
            .expect("run cargo build");
        assert!(
            st.success(),
            "cargo build -p {package} --bin {name} --profile test failed"
        );
    }
    target.join("debug").join(name)
}

/// A private copy of `deploy/dinova/` (controller, robot, HAL configs and the URDF) to
/// break one thing in; removed on drop.
#[derive(Debug)]
pub struct ScratchDeploy {
    /// The directory.
    pub dir: PathBuf,
}

impl ScratchDeploy {
    /// A fresh copy named after `name` (unique per test process).
    pub fn new(name: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("rgf-scratch-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("create scratch dir");
        for f in [
            "controller.toml",
            "robot.toml",
            "hal.toml",
            "dingo_kinova.urdf",
            "planner.toml",
        ] {
            std::fs::copy(repo("deploy/dinova").join(f), dir.join(f)).expect("copy deploy file");
        }
        Self { dir }
    }

    /// A file in the copy.
    pub fn path(&self, file: &str) -> PathBuf {
        self.dir.join(file)
    }

    /// Replaces the first `from` in `file` by `to`; `from` must be there, so a change of
    /// the deploy files cannot turn a test into a no-op.
    pub fn edit(&self, file: &str, from: &str, to: &str) -> &Self {
        let p = self.path(file);
        let text = std::fs::read_to_string(&p).expect("read scratch file");
        assert!(
            text.contains(from),
            "{file} no longer contains {from:?}: update this test"
        );
        std::fs::write(&p, text.replacen(from, to, 1)).expect("write scratch file");
        self
    }
}

impl Drop for ScratchDeploy {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// A child process of a system test: killed (SIGKILL) when dropped, so a failing test
/// leaves nothing running.
#[derive(Debug)]
pub struct Running {
    child: Option<std::process::Child>,
    name: String,
}

impl Running {
    /// Spawns `cmd` (stdout piped, stdin null, stderr inherited), named `name` in panics.
    pub fn spawn(name: &str, mut cmd: std::process::Command) -> Self {
        use std::process::Stdio;
        let child = cmd
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .unwrap_or_else(|e| panic!("spawn {name}: {e}"));
        Self {
            child: Some(child),
            name: name.into(),
        }
    }

    /// A binary of this workspace ([`deployed_bin`]) on ROS_DOMAIN_ID `domain`, DDS on
    /// loopback only, run from the repository root with `args`.
    pub fn deployed(bin: &str, package: &str, domain: u16, args: &[&str]) -> Self {
        let mut c = std::process::Command::new(deployed_bin(bin, package));
        c.env("ROS_DOMAIN_ID", domain.to_string())
            .env("RGF_DDS_NETWORKS", "127.0.0.1")
            .current_dir(repo(""))
            .args(args);
        Self::spawn(bin, c)
    }

    /// Its exit status, if it has exited.
    pub fn exited(&mut self) -> Option<std::process::ExitStatus> {
        self.child
            .as_mut()
            .and_then(|c| c.try_wait().ok().flatten())
    }

    /// SIGTERM (a requested stop), a bounded wait for the exit, and what it printed.
    pub fn terminate(self, within: std::time::Duration) -> String {
        let id = self.child.as_ref().expect("running").id();
        let st = std::process::Command::new("kill")
            .args(["-TERM", &id.to_string()])
            .status()
            .expect("kill");
        assert!(st.success(), "kill -TERM {}", self.name);
        self.output(within)
    }

    /// A bounded wait for its own exit, and what it printed (killed and a panic after
    /// `within`).
    pub fn output(mut self, within: std::time::Duration) -> String {
        use std::io::Read;
        let mut c = self.child.take().expect("running");
        let t0 = std::time::Instant::now();
        while c.try_wait().expect("wait").is_none() {
            if t0.elapsed() > within {
                let _ = c.kill();
                let _ = c.wait();
                panic!("{} did not exit within {within:?}", self.name);
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        let mut s = String::new();
        c.stdout
            .take()
            .expect("piped")
            .read_to_string(&mut s)
            .expect("read stdout");
        s
    }
}

impl Drop for Running {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}
