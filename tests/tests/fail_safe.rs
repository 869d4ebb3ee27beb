//! Fails safe and says why: the real `rgf-controller` binary on degenerate values (refused at
//! load, naming file and field; never a panic or a hang), a panic injected by the mock HAL
//! (drivers stopped, non-zero exit within 1 s), a wedged driver call (SIGTERM still ends
//! the process; the systemd watchdog pings stop), and the restart after a fault (starts
//! paused until an operator resumes).

use rgf_controller::supervisor;
use rgf_system_tests::{deployed_bin, last_json, ScratchDeploy};
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

fn controller() -> std::path::PathBuf {
    deployed_bin("rgf-controller", "rgf-controller")
}

/// A running child whose output lines are collected with their arrival times; killed on drop.
struct Run {
    child: Child,
    lines: Arc<Mutex<Vec<(Instant, String)>>>,
    readers: Vec<std::thread::JoinHandle<()>>,
    exit: Option<(Instant, Option<i32>)>,
}

impl Run {
    fn start(mut cmd: Command) -> Self {
        let mut child = cmd
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("start rgf-controller");
        let lines = Arc::new(Mutex::new(Vec::new()));
        let mut readers = Vec::new();
        let out: Box<dyn std::io::Read + Send> = Box::new(child.stdout.take().unwrap());
        let err: Box<dyn std::io::Read + Send> = Box::new(child.stderr.take().unwrap());
        for r in [out, err] {
            let lines = lines.clone();
            readers.push(std::thread::spawn(move || {
                for l in BufReader::new(r).lines().map_while(Result::ok) {
                    lines.lock().unwrap().push((Instant::now(), l));
                }
            }));
        }
        Self {
            child,
            lines,
            readers,
            exit: None,
        }
    }

    /// Waits up to `timeout` for the exit; panics (a hang) when it does not come.
    fn wait(&mut self, timeout: Duration) -> (Instant, Option<i32>) {
        let t0 = Instant::now();
        loop {
            if let Some(st) = self.child.try_wait().expect("try_wait") {
                let e = (Instant::now(), st.code());
                self.exit = Some(e);
                for r in self.readers.drain(..) {
                    r.join().unwrap();
                }
                return e;
            }
            assert!(
                t0.elapsed() < timeout,
                "no exit within {timeout:?} (a hang); output so far:\n{}",
                self.text()
            );
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    fn text(&self) -> String {
        let l = self.lines.lock().unwrap();
        l.iter()
            .map(|(_, s)| s.as_str())
            .collect::<Vec<_>>()
            .join("\n")
    }

    /// When the first line containing `part` arrived.
    fn line_time(&self, part: &str) -> Option<Instant> {
        let l = self.lines.lock().unwrap();
        l.iter().find(|(_, s)| s.contains(part)).map(|(t, _)| *t)
    }

    fn signal(&self, sig: &str) {
        let st = Command::new("kill")
            .args([sig, &self.child.id().to_string()])
            .status()
            .expect("run kill");
        assert!(st.success(), "kill {sig} failed");
    }
}

impl Drop for Run {
    fn drop(&mut self) {
        if self.exit.is_none() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

fn run_to_end(args: &[&str], cwd: &Path, timeout: Duration) -> (Option<i32>, String) {
    let mut c = Command::new(controller());
    c.args(args).current_dir(cwd);
    let mut r = Run::start(c);
    let (_, code) = r.wait(timeout);
    (code, r.text())
}

/// The binary must refuse to start (exit 2, no panic) and name every part.
fn assert_refused(s: &ScratchDeploy, extra: &[&str], parts: &[&str]) {
    let mut args = vec!["--config", "controller.toml", "--no-ros", "--sim-time"];
    args.extend_from_slice(extra);
    let (code, out) = run_to_end(&args, &s.dir, Duration::from_secs(20));
    assert_eq!(code, Some(2), "expected exit 2:\n{out}");
    assert!(!out.contains("panicked"), "panicked:\n{out}");
    for p in parts {
        assert!(out.contains(p), "output lacks {p:?}:\n{out}");
    }
}

#[test]
fn degenerate_loop_rates_are_refused_at_load() {
    // 1e-300 Hz panicked converting the period; 1e-19 Hz slept for ever.
    for bad in ["1e-300", "1e-19", "0.5", "5000.0"] {
        let s = ScratchDeploy::new(&format!("rate-{bad}"));
        s.edit(
            "controller.toml",
            "rate_hz = 25.0",
            &format!("rate_hz = {bad}"),
        );
        assert_refused(
            &s,
            &["--duration", "1"],
            &["controller.toml", "loop.rate_hz"],
        );
    }
    // 2 Hz is inside [1, 1000] but its 0.5 s period outlasts the drivers' command timeouts.
    let s = ScratchDeploy::new("rate-2");
    s.edit("controller.toml", "rate_hz = 25.0", "rate_hz = 2.0");
    assert_refused(
        &s,
        &["--duration", "1"],
        &[
            "loop.rate_hz",
            "dingo.command_timeout_s",
            "kinova.command_timeout_s",
        ],
    );
}

#[test]
fn bad_initial_positions_are_refused_at_load() {
    // NaN panicked in KinovaArm::write (f64::clamp); 3.0 rad is beyond joint_3's 2.62 rad.
    for (bad, what) in [("nan", "joint_1 = NaN"), ("3.0", "joint_1 = 3")] {
        let s = ScratchDeploy::new(&format!("init-{bad}"));
        s.edit(
            "hal.toml",
            "initial_positions = [0.0, -0.28",
            &format!("initial_positions = [{bad}, -0.28"),
        );
        assert_refused(
            &s,
            &["--duration", "1"],
            &["hal.toml", "mock.arm.initial_positions", what],
        );
    }
}

#[test]
fn absurd_durations_are_refused() {
    // 1e300 s panicked converting to a Duration.
    let s = ScratchDeploy::new("duration");
    for bad in [
        "--duration=1e300",
        "--duration=inf",
        "--duration=-1",
        "--duration=0",
    ] {
        assert_refused(&s, &[bad], &["--duration"]);
    }
}

/// hal.toml with one scheduled mock fault, and a fault marker in the scratch directory.
fn with_fault(s: &ScratchDeploy, at_s: &str, kind: &str) {
    s.edit(
        "hal.toml",
        "faults = []",
        &format!("faults = [{{ at_s = {at_s}, kind = \"{kind}\" }}]"),
    );
    with_marker(s);
}

/// The fault marker in the scratch directory.
fn with_marker(s: &ScratchDeploy) {
    s.edit(
        "controller.toml",
        "fault_marker = \"/var/lib/rgf/controller.fault\"",
        "fault_marker = \"fault.marker\"",
    );
}

#[test]
fn a_panic_stops_the_drivers_and_exits_within_a_second() {
    let s = ScratchDeploy::new("panic");
    with_fault(&s, "0.5", "panic");
    let mut c = Command::new(controller());
    c.args([
        "--config",
        "controller.toml",
        "--no-ros",
        "--subgoal",
        "1.0,0.4,0.6",
        "--duration",
        "5",
    ])
    .current_dir(&s.dir);
    let mut r = Run::start(c);
    let (end, code) = r.wait(Duration::from_secs(10));
    let out = r.text();
    let panicked = r
        .line_time("injected panic")
        .unwrap_or_else(|| panic!("no panic message:\n{out}"));
    let after = end.duration_since(panicked);
    println!(
        "exit {code:?} {:.3} s after the panic message",
        after.as_secs_f64()
    );
    assert_eq!(code, Some(supervisor::PANIC_EXIT), "{out}");
    assert!(
        after < Duration::from_secs(1),
        "exit {after:?} after the panic:\n{out}"
    );
    assert!(
        out.contains("drivers deactivated (ramped to zero)"),
        "{out}"
    );
    let marker = std::fs::read_to_string(s.path("fault.marker")).expect("fault marker written");
    assert!(marker.contains("injected panic"), "{marker}");
}

/// Child side of [`a_panic_elsewhere_ends_a_wedged_process_within_a_second`]: the supervisor
/// as the binary installs it, a thread that panics, and a main thread that never returns.
#[test]
fn panic_deadline_child() {
    if std::env::var_os("RGF_PANIC_DEADLINE_CHILD").is_none() {
        return;
    }
    rgf_controller::logging::init();
    supervisor::install(supervisor::Settings {
        fault_marker: None,
        panic_exit: Duration::from_millis(600),
        stop_grace: Duration::from_secs(30),
    })
    .unwrap();
    supervisor::spawn(None).unwrap();
    std::thread::spawn(|| panic!("bridge thread: injected panic"));
    loop {
        std::thread::sleep(Duration::from_secs(3600));
    }
}

#[test]
fn a_panic_elsewhere_ends_a_wedged_process_within_a_second() {
    let mut c = Command::new(std::env::current_exe().unwrap());
    c.args([
        "--exact",
        "panic_deadline_child",
        "--nocapture",
        "--test-threads=1",
    ])
    .env("RGF_PANIC_DEADLINE_CHILD", "1");
    let mut r = Run::start(c);
    let (end, code) = r.wait(Duration::from_secs(10));
    let out = r.text();
    let panicked = r
        .line_time("injected panic")
        .unwrap_or_else(|| panic!("no panic message:\n{out}"));
    let after = end.duration_since(panicked);
    println!(
        "exit {code:?} {:.3} s after the panic message",
        after.as_secs_f64()
    );
    assert_eq!(code, Some(supervisor::PANIC_EXIT), "{out}");
    assert!(after < Duration::from_secs(1), "{after:?}:\n{out}");
    assert!(out.contains("did not end within 0.6 s of a panic"), "{out}");
}

#[test]
fn sigterm_ends_a_wedged_loop_and_the_watchdog_pings_stop() {
    use std::os::unix::net::UnixDatagram;
    let s = ScratchDeploy::new("hang");
    with_fault(&s, "0.5", "hang");
    s.edit(
        "controller.toml",
        "stop_grace_s = 3.0",
        "stop_grace_s = 0.5",
    );
    let sock = s.path("notify.sock");
    let rx = UnixDatagram::bind(&sock).unwrap();
    rx.set_read_timeout(Some(Duration::from_millis(20)))
        .unwrap();
    let mut c = Command::new(controller());
    c.args([
        "--config",
        "controller.toml",
        "--no-ros",
        "--subgoal",
        "1.0,0.4,0.6",
    ])
    .current_dir(&s.dir)
    .env("NOTIFY_SOCKET", &sock)
    .env("WATCHDOG_USEC", "200000");
    let t0 = Instant::now();
    let mut r = Run::start(c);
    let mut msgs: Vec<(f64, String)> = Vec::new();
    let mut buf = [0u8; 256];
    while t0.elapsed() < Duration::from_secs(3) {
        if let Ok(k) = rx.recv(&mut buf) {
            msgs.push((
                t0.elapsed().as_secs_f64(),
                String::from_utf8_lossy(&buf[..k]).into_owned(),
            ));
        }
    }
    let term = Instant::now();
    r.signal("-TERM");
    let (end, code) = r.wait(Duration::from_secs(5));
    let out = r.text();
    println!("notifications: {msgs:?}");
    println!(
        "exit {code:?} {:.3} s after SIGTERM",
        end.duration_since(term).as_secs_f64()
    );
    assert_eq!(
        msgs.first().map(|m| m.1.as_str()),
        Some("READY=1"),
        "{msgs:?}"
    );
    let pings: Vec<f64> = msgs
        .iter()
        .filter(|m| m.1 == "WATCHDOG=1")
        .map(|m| m.0)
        .collect();
    assert!(pings.len() >= 3, "too few pings {msgs:?}\n{out}");
    // The loop hangs 0.5 s after the first read: the pings end then; none in the last 1.5 s.
    let last = pings.last().copied().unwrap();
    assert!(last < 1.5, "pings went on after the loop wedged: {pings:?}");
    assert_eq!(code, Some(supervisor::FAULT_EXIT), "{out}");
    assert!(
        end.duration_since(term) < Duration::from_millis(1500),
        "{out}"
    );
    assert!(
        out.contains("did not end within 0.5 s of the stop signal"),
        "{out}"
    );
    let marker = std::fs::read_to_string(s.path("fault.marker")).expect("fault marker written");
    assert!(marker.contains("wedged"), "{marker}");
}

#[test]
fn after_a_fault_the_controller_starts_paused_until_resumed() {
    let s = ScratchDeploy::new("paused");
    with_fault(&s, "0.3", "arm_silent");
    let goal = ["--subgoal", "1.0,0.4,0.6"];
    let base = [
        "--config",
        "controller.toml",
        "--no-ros",
        "--sim-time",
        "--json",
    ];
    let args = |extra: &[&'static str]| {
        let mut a: Vec<&str> = base.to_vec();
        a.extend_from_slice(&goal);
        a.extend_from_slice(extra);
        a
    };
    // 1. The arm goes silent: a HAL fault stop, exit 1, recorded.
    let (code, out) = run_to_end(&args(&["--duration", "3"]), &s.dir, Duration::from_secs(30));
    assert_eq!(code, Some(1), "{out}");
    assert!(s.path("fault.marker").exists(), "no marker:\n{out}");
    // 2. Restarted without the fault: paused, the subgoal is ignored, the robot holds.
    s.edit(
        "hal.toml",
        "faults = [{ at_s = 0.3, kind = \"arm_silent\" }]",
        "faults = []",
    );
    let (code, out) = run_to_end(&args(&["--duration", "3"]), &s.dir, Duration::from_secs(30));
    assert_eq!(code, Some(0), "{out}");
    assert!(out.contains("PAUSED"), "{out}");
    let j = last_json(&out);
    println!("paused run: {j}");
    assert_eq!(j["started_paused"], true, "{j}");
    assert!(j["paused_subgoals"].as_u64().unwrap() > 0, "{j}");
    assert!(
        j["final_ee_error_m"].is_null(),
        "a subgoal was pursued: {j}"
    );
    assert!(
        s.path("fault.marker").exists(),
        "a paused run must keep the marker"
    );
    // 3. The operator resumes: the marker goes, the subgoal is reached.
    let (code, out) = run_to_end(
        &args(&["--duration", "3", "--resume"]),
        &s.dir,
        Duration::from_secs(30),
    );
    assert_eq!(code, Some(0), "{out}");
    let j = last_json(&out);
    println!("resumed run: {j}");
    assert_eq!(j["started_paused"], false, "{j}");
    assert!(j["final_ee_error_m"].as_f64().unwrap() < 0.01, "{j}");
    assert!(!s.path("fault.marker").exists());
    // 4. With start_paused_after_fault = false a marker does not pause.
    std::fs::write(s.path("fault.marker"), "reason = \"test\"\n").unwrap();
    s.edit(
        "controller.toml",
        "start_paused_after_fault = true",
        "start_paused_after_fault = false",
    );
    let (code, out) = run_to_end(&args(&["--duration", "3"]), &s.dir, Duration::from_secs(30));
    assert_eq!(code, Some(0), "{out}");
    assert_eq!(last_json(&out)["started_paused"], false, "{out}");
}

#[test]
fn sigusr1_resumes_a_paused_controller() {
    let s = ScratchDeploy::new("usr1");
    with_marker(&s);
    std::fs::write(s.path("fault.marker"), "reason = \"earlier fault\"\n").unwrap();
    let mut c = Command::new(controller());
    c.args([
        "--config",
        "controller.toml",
        "--no-ros",
        "--json",
        "--subgoal",
        "1.0,0.4,0.6",
        "--duration",
        "4",
    ])
    .current_dir(&s.dir);
    let mut r = Run::start(c);
    std::thread::sleep(Duration::from_millis(1000));
    r.signal("-USR1");
    let (_, code) = r.wait(Duration::from_secs(15));
    let out = r.text();
    assert_eq!(code, Some(0), "{out}");
    assert!(out.contains("resumed by the operator"), "{out}");
    let j = last_json(&out);
    println!("resumed by SIGUSR1: {j}");
    assert_eq!(j["started_paused"], true, "{j}");
    assert!(j["paused_subgoals"].as_u64().unwrap() > 0, "{j}");
    assert!(j["final_ee_error_m"].as_f64().unwrap() < 0.05, "{j}");
    assert!(!s.path("fault.marker").exists());
}

#[test]
fn record_fault_after_a_kill_systemd_reports() {
    let s = ScratchDeploy::new("stoppost");
    with_marker(&s);
    let record = |result: &str, code: &str, status: &str| {
        let out = Command::new(controller())
            .args(["record-fault", "controller.toml"])
            .current_dir(&s.dir)
            .env("SERVICE_RESULT", result)
            .env("EXIT_CODE", code)
            .env("EXIT_STATUS", status)
            .output()
            .unwrap();
        assert!(out.status.success(), "{out:?}");
    };
    record("success", "exited", "0");
    assert!(!s.path("fault.marker").exists());
    record("exit-code", "exited", "2");
    assert!(
        !s.path("fault.marker").exists(),
        "an invalid config is not a fault"
    );
    record("watchdog", "killed", "ABRT");
    let m = std::fs::read_to_string(s.path("fault.marker")).expect("marker");
    assert!(m.contains("SERVICE_RESULT=watchdog"), "{m}");
}
