//! The experiments over real DDS (`rgf-sim --transport dds`): the deployed processes, not
//! the simulator's calls of their code.
//!
//! For each robot of a scene instance, `rgf-controller --hal mock` (the real drivers over
//! simulated devices, started at the robot's pose) and, in the RGF modes, `rgf-planner node`
//! run as separate processes on one DDS domain (`ROS_DOMAIN_ID`, inherited; set
//! `RGF_DDS_NETWORKS=127.0.0.1` to stay on loopback). This process plays the world, on the
//! wall clock:
//!
//! * it publishes what perception would, as the in-process simulator does
//!   ([`super::world`]): `/<ns>/obstacles` at 25 Hz (tables as boxes, people as capsules
//!   with their velocity, at the current time since the start) and `/<ns>/grasp` at 10 Hz;
//!   in vanilla mode it sends the candidate as `/<ns>/subgoal` itself, as the simulator's
//!   vanilla mode does;
//! * it subscribes every `/<ns>/joint_states` (and, with a planner, `/<ns>/subgoal`, to know
//!   what the controller was sent) and scores the run from them with the simulator's own
//!   ground truth (`sim::score`: forward kinematics of the full model against the exact
//!   shapes, not the proxies the robots exchange);
//! * the run ends as in process (all grasped, everyone stalled, or the scene's duration);
//!   then every child gets SIGTERM (SIGKILL after a grace time; a child is never left
//!   behind, also on an error) and its `--json` report is collected: a controller whose loop
//!   ended before the run did (a HAL fault: `hal: …`) is that robot's outcome −3, its
//!   refused and dropped inputs are counted in the robot's result.
//!
//! The clock starts when every controller has published its first joint state. Timing is
//! real, so a run is not reproducible to the tick as an in-process run is; what it shows
//! is that the deployed processes, over the wire, do what the simulator proves.
//!
//! Why over 600 lines: one file for the one experiment (start the processes, play the
//! world, collect their reports, score); splitting it would scatter a single sequence.

use super::result::{RobotResult, RunResult};
use super::run::{Method, SimConfig};
use super::scenario::{Scenario, Scene};
use super::score::{angle_between, robot_result, run_result, score_tick, RunEnd, Track};
use super::world::{candidate_msg, World};
use crate::cycle::{hand_touch, joint_state, subgoal_msg};
use rgf_controller::app::Setup;
use rgf_controller::ros::convert::{self, TimeMap};
use rgf_controller::safety::score::reaction_time;
use rgf_hal::Time;
use rgf_ros::msgs::builtin::{self, system_now_ns};
use rgf_ros::msgs::rgf::{GraspCandidate, ObstacleArray, Subgoal as SubgoalMsg};
use rgf_ros::msgs::sensor_msgs::JointState;
use rgf_ros::node::{qos, Publisher, RosNode, Subscription};
use rgf_ros::topics;
use serde::Serialize;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// Where the processes come from and how long they may take.
#[derive(Debug, Clone)]
pub struct DdsOptions {
    /// The folder holding `rgf-controller` and `rgf-planner` (beside `rgf-sim`).
    pub bin_dir: PathBuf,
    /// The controller config every robot's `rgf-controller` runs.
    pub controller_config: PathBuf,
    /// The planner config every robot's `rgf-planner node` runs.
    pub planner_config: PathBuf,
    /// The children's stderr goes to `<log_dir>/<ns>-<process>.log`.
    pub log_dir: PathBuf,
    /// How long the robots may take to come up (first joint state, first subgoal), s.
    pub startup_timeout_s: f64,
    /// The DDS domain (the children inherit `ROS_DOMAIN_ID`; this process joins the same).
    pub domain_id: u16,
}

/// SIGTERM to exit: longer than the controller's own stop grace (`[supervision]
/// stop_grace_s`), after which the child is killed.
const TERM_GRACE: Duration = Duration::from_secs(5);

/// One child process's end.
#[derive(Debug, Clone, Serialize)]
pub struct ProcessReport {
    /// `robot1/rgf-controller`, …
    pub name: String,
    /// How it ended (`exit status: 0`, `signal: 9 (SIGKILL)`, …).
    pub exit: String,
    /// Whether it had ended by itself before the run did.
    pub ended_early: bool,
    /// Its `--json` report (null if it printed none).
    pub report: serde_json::Value,
    /// Its stderr.
    pub log: PathBuf,
}

/// A run over DDS: the result in the simulator's shape, and the processes' own reports.
#[derive(Debug, Clone, Serialize)]
pub struct DdsRun {
    /// The run, scored as in process.
    #[serde(flatten)]
    pub result: RunResult,
    /// Every child's end and report.
    pub processes: Vec<ProcessReport>,
}

/// A child process; SIGKILLed and reaped if dropped while running.
struct Child {
    name: String,
    child: std::process::Child,
    stdout: Option<std::thread::JoinHandle<String>>,
    log: PathBuf,
    exit: Option<ExitStatus>,
    report: serde_json::Value,
}

impl Child {
    fn spawn(name: String, mut cmd: Command, log: PathBuf) -> Result<Self, String> {
        let err = std::fs::File::create(&log).map_err(|e| format!("{}: {e}", log.display()))?;
        let mut child = cmd
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(err)
            .spawn()
            .map_err(|e| format!("starting {name} ({:?}): {e}", cmd.get_program()))?;
        let mut out = child.stdout.take().ok_or("no stdout pipe")?;
        let stdout = std::thread::Builder::new()
            .name("child-stdout".into())
            .spawn(move || {
                let mut s = String::new();
                // A read error ends the output; the report is then missing, and said so.
                if out.read_to_string(&mut s).is_err() {
                    s.clear();
                }
                s
            })
            .map_err(|e| format!("stdout reader of {name}: {e}"))?;
        Ok(Self {
            name,
            child,
            stdout: Some(stdout),
            log,
            exit: None,
            report: serde_json::Value::Null,
        })
    }

    /// Whether it has ended (reaped).
    fn ended(&mut self) -> Result<bool, String> {
        if self.exit.is_none() {
            self.exit = self
                .child
                .try_wait()
                .map_err(|e| format!("{}: wait: {e}", self.name))?;
        }
        Ok(self.exit.is_some())
    }

    /// SIGTERM, then SIGKILL after `grace`; reaped.
    fn terminate(&mut self, grace: Duration) -> Result<(), String> {
        if self.ended()? {
            return Ok(());
        }
        // SAFETY: kill(2) on our own child's pid, which has not been reaped (try_wait said
        // it runs), so the pid cannot have been reused.
        let rc = unsafe { libc::kill(self.child.id() as libc::pid_t, libc::SIGTERM) };
        if rc != 0 {
            return Err(format!(
                "{}: SIGTERM: {}",
                self.name,
                std::io::Error::last_os_error()
            ));
        }
        let t0 = Instant::now();
        while !self.ended()? {
            if t0.elapsed() > grace {
                self.child
                    .kill()
                    .map_err(|e| format!("{}: SIGKILL: {e}", self.name))?;
                self.exit = Some(
                    self.child
                        .wait()
                        .map_err(|e| format!("{}: wait: {e}", self.name))?,
                );
                break;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        Ok(())
    }

    /// Its `--json` report (the last line of stdout that parses); call once it has ended.
    fn report(&mut self) -> &serde_json::Value {
        if let Some(h) = self.stdout.take() {
            let out = h.join().unwrap_or_default();
            self.report = out
                .lines()
                .rev()
                .find_map(|l| serde_json::from_str(l.trim()).ok())
                .unwrap_or(serde_json::Value::Null);
        }
        &self.report
    }

    fn exit_text(&self) -> String {
        self.exit.map_or("running".into(), |e| e.to_string())
    }
}

impl Drop for Child {
    fn drop(&mut self) {
        if self.exit.is_none() {
            // Best effort on an error path: the child must not outlive the run.
            if self.child.kill().is_ok() {
                self.exit = self.child.wait().ok();
            }
        }
    }
}

/// A robot's side of the run: its processes, its topics, its ground truth.
struct Robot {
    ns: String,
    controller: Child,
    planner: Option<Child>,
    obstacles: Publisher<ObstacleArray>,
    grasp: Publisher<GraspCandidate>,
    subgoal_out: Option<Publisher<SubgoalMsg>>,
    subgoal_in: Option<Subscription<SubgoalMsg>>,
    states: Subscription<JointState>,
    last_seq: Option<u64>,
    seq: u64,
    up: bool,
    track: Track,
    publish_errors: u64,
    /// (t, approach angle w.r.t. the candidate) of every subgoal the planner sent.
    angles: Vec<(f64, f64)>,
    controller_early: bool,
    planner_early: bool,
}

fn csv(v: &[f64]) -> String {
    v.iter()
        .map(|x| format!("{x}"))
        .collect::<Vec<_>>()
        .join(",")
}

/// Starts robot `i`'s processes and topics.
#[allow(clippy::too_many_arguments)]
fn start_robot(
    node: &mut RosNode,
    opts: &DdsOptions,
    setup: &Setup,
    scene: &Scene,
    mode: Method,
    i: usize,
    child_duration_s: f64,
) -> Result<Robot, String> {
    let r = &scene.robots[i];
    let ns = r.namespace.clone();
    let peers: Vec<&str> = scene
        .robots
        .iter()
        .filter(|o| o.namespace != ns)
        .map(|o| o.namespace.as_str())
        .collect();
    let duration = format!("{child_duration_s}");
    let mut c = Command::new(opts.bin_dir.join("rgf-controller"));
    c.arg("--config")
        .arg(&opts.controller_config)
        .args(["--hal", "mock", "--json", "--resume", "--ns", &ns])
        .args(["--duration", &duration])
        .args(["--mock-pose", &csv(&r.start)]);
    if let Some(a) = r.arm {
        c.args(["--mock-arm", &csv(&a)]);
    }
    for p in &peers {
        c.args(["--peer", p]);
    }
    let log = |what: &str| opts.log_dir.join(format!("{ns}-{what}.log"));
    let controller = Child::spawn(format!("{ns}/rgf-controller"), c, log("rgf-controller"))?;
    let planner = match mode {
        Method::Vanilla => None,
        Method::Rgf => {
            let mut c = Command::new(opts.bin_dir.join("rgf-planner"));
            c.arg("node")
                .arg("--config")
                .arg(&opts.planner_config)
                .args(["--ns", &ns, "--json", "--duration", &duration]);
            for p in &peers {
                c.args(["--peer", p]);
            }
            Some(Child::spawn(
                format!("{ns}/rgf-planner"),
                c,
                log("rgf-planner"),
            )?)
        }
        Method::RgfWaypoints => return Err("rgf-waypoints has no node: not over DDS".into()),
    };
    let abs = |t: &str| format!("/{ns}/{t}");
    let subgoal_out = match mode {
        Method::Vanilla => Some(node.publisher(&abs(topics::SUBGOAL), qos::reliable(10))?),
        _ => None,
    };
    let subgoal_in = match mode {
        Method::Vanilla => None,
        _ => Some(node.subscription(&abs(topics::SUBGOAL), qos::reliable(10))?),
    };
    Ok(Robot {
        obstacles: node.publisher(&abs(topics::OBSTACLES), qos::sensor(1))?,
        grasp: node.publisher(&abs(topics::GRASP), qos::reliable(1))?,
        states: node.subscription(&abs(topics::JOINT_STATES), qos::sensor(1))?,
        subgoal_out,
        subgoal_in,
        ns,
        controller,
        planner,
        last_seq: None,
        seq: (system_now_ns() / 1000) as u64,
        up: false,
        track: Track::new(
            &setup.model,
            r.object,
            reaction_time(&setup.loaded.config.rt),
        ),
        publish_errors: 0,
        angles: Vec::new(),
        controller_early: false,
        planner_early: false,
    })
}

impl Robot {
    /// Takes every joint state and subgoal that arrived; the newest state is observed.
    fn drain(
        &mut self,
        setup: &Setup,
        scene: &Scene,
        map: &TimeMap,
        lim: &rgf_controller::rt::input::InputLimits,
        t: f64,
    ) {
        let mut newest = None;
        while let Ok(Some((js, _))) = self.states.take() {
            if let Some((q, qd)) = joint_state(&js) {
                newest = Some((q, qd.unwrap_or([0.0; 9])));
            }
        }
        if let Some((q, qd)) = newest {
            self.up = true;
            self.track.observe(&setup.model, q, qd);
        }
        if let Some(sub) = &self.subgoal_in {
            while let Ok(Some((m, _))) = sub.take() {
                // What the controller accepts, through its own conversion.
                if let Ok(s) = convert::subgoal(&m, map, self.last_seq, lim) {
                    self.last_seq = Some(s.seq);
                    self.track.current = s.rotation().map(|r| (s.position, r));
                    if let Some((_, r)) = self.track.current {
                        let obj = &scene.objects[self.track.object];
                        self.angles.push((t, angle_between(&r, &obj.rotation, 2)));
                    }
                }
            }
        }
    }

    /// Whether a process ended by itself; a controller's end is the robot's loop ending
    /// (its stop reason is the robot's fault).
    fn check_children(&mut self, t: f64) -> Result<(), String> {
        if !self.controller_early && self.controller.ended()? {
            self.controller_early = true;
            let exit = self.controller.exit_text();
            let why = self
                .controller
                .report()
                .get("stop_reason")
                .and_then(|s| s.as_str())
                .map_or_else(|| format!("rgf-controller ended ({exit})"), str::to_string);
            self.track.fault = Some((why, t));
        }
        if let Some(p) = &mut self.planner {
            if !self.planner_early && p.ended()? {
                self.planner_early = true;
            }
        }
        Ok(())
    }

    /// Publishes perception; on a planner cycle also the candidate — or, in vanilla mode,
    /// the candidate as the subgoal, as the simulator's vanilla mode sends it.
    fn publish(&mut self, scene: &Scene, cfg: &SimConfig, perception: &ObstacleArray, cycle: bool) {
        let mut errors = u64::from(self.obstacles.publish(perception.clone()).is_err());
        if cycle {
            let stamp = builtin::Time::now();
            let obj = &scene.objects[self.track.object];
            errors += u64::from(self.grasp.publish(candidate_msg(obj, stamp)).is_err());
            if let Some(p) = &self.subgoal_out {
                self.seq += 1;
                let m = subgoal_msg(
                    self.seq,
                    stamp,
                    cfg.node.cycle.subgoal_validity_s,
                    (&obj.position, &obj.rotation),
                    cfg.node.cycle.orientation_constrained,
                    hand_touch(
                        None,
                        Some(obj.position.into()),
                        cfg.node.cycle.touch_radius_m,
                    ),
                    &self.track.q,
                );
                errors += u64::from(p.publish(m).is_err());
                self.track.current = Some((obj.position.into(), obj.rotation));
            }
        }
        self.publish_errors += errors;
    }

    /// Ends its processes (SIGTERM, then SIGKILL) and collects their reports.
    fn stop(&mut self) -> Result<Vec<ProcessReport>, String> {
        let mut out = Vec::new();
        let early = [self.controller_early, self.planner_early];
        let children = std::iter::once(&mut self.controller).chain(self.planner.as_mut());
        for (c, early) in children.zip(early) {
            c.terminate(TERM_GRACE)?;
            out.push(ProcessReport {
                name: c.name.clone(),
                exit: c.exit_text(),
                ended_early: early,
                report: c.report().clone(),
                log: c.log.clone(),
            });
        }
        Ok(out)
    }
}

fn count(v: &serde_json::Value, path: &[&str]) -> u64 {
    path.iter()
        .try_fold(v, |v, k| v.get(k))
        .and_then(|x| x.as_u64())
        .unwrap_or(0)
}

fn number(v: &serde_json::Value, key: &str) -> Option<f64> {
    v.get(key).and_then(|x| x.as_f64())
}

/// A robot's result: the ground truth, with the counters from its processes' reports.
fn result_of(setup: &Setup, scene: &Scene, r: &Robot, procs: &[ProcessReport]) -> RobotResult {
    let ctrl = procs
        .first()
        .map_or(&serde_json::Value::Null, |p| &p.report);
    let plan = procs.get(1).map(|p| &p.report);
    let mut res = robot_result(&setup.model, scene, &r.ns, &r.track);
    // Inputs refused anywhere on the controller's side: by the bridge's checks or the loop.
    let bridge = |k: &str| count(ctrl, &["ros", "counters", k]);
    let bridge_refused: u64 = ["subgoals", "obstacles", "peer_spheres"]
        .iter()
        .map(|k| {
            let (got, took) = (
                bridge(&format!("{k}_received")),
                bridge(&format!("{k}_accepted")),
            );
            got.saturating_sub(took)
        })
        .sum::<u64>()
        + bridge("queue_full");
    res.controller_rejected_inputs = count(ctrl, &["rejected_inputs"]) + bridge_refused;
    res.controller_step_errors = count(ctrl, &["step_errors"]);
    res.controller_limited_ticks = count(ctrl, &["limited_ticks"]);
    res.controller_obstacles_dropped = count(ctrl, &["obstacles_dropped"]);
    res.controller_perception_stale_ticks = count(ctrl, &["perception_stale_ticks"]);
    res.controller_step_us_p50 = number(ctrl, "step_us_p50").unwrap_or(0.0);
    res.controller_step_us_max = number(ctrl, "step_us_max").unwrap_or(0.0);
    if res.hal_fault.is_none() && count(ctrl, &["write_errors"]) > 0 {
        res.hal_fault = Some(format!(
            "{} HAL write errors",
            count(ctrl, &["write_errors"])
        ));
        if res.success != -1 {
            res.success = -3;
        }
    }
    let vanilla_angle = plan.is_none().then_some(0.0);
    res.grasp_angle_first_rad = r.angles.first().map(|a| a.1).or(vanilla_angle);
    res.grasp_angle_final_rad = r.angles.last().map(|a| a.1).or(vanilla_angle);
    res.grasp_angle_variation_rad = r.angles.windows(2).map(|w| (w[1].1 - w[0].1).abs()).sum();
    if let Some(p) = plan {
        res.planner_cycles = count(p, &["cycles"]) as usize;
        res.planner_failures = count(p, &["failures"]) as usize;
        res.recovery = crate::recovery::RecoveryStats {
            relaxed: count(p, &["recovery", "relaxed"]),
            yields: count(p, &["recovery", "yields"]),
            recovery_cycles: count(p, &["recovery", "recovery_cycles"]),
        };
        res.planner_rejected_inputs = count(p, &["rejected_inputs"]) as usize;
        res.planner_solve_ms_p50 = number(p, "solve_ms_p50");
        res.planner_solve_ms_max = number(p, "solve_ms_max");
    }
    res
}

/// Runs one scene instance over DDS on `node` (this process's participant).
pub fn run(
    node: &mut RosNode,
    setup: &Setup,
    cfg: &SimConfig,
    opts: &DdsOptions,
    scene: &Scene,
    mode: Method,
) -> Result<DdsRun, String> {
    let wall0 = Instant::now();
    std::fs::create_dir_all(&opts.log_dir)
        .map_err(|e| format!("{}: {e}", opts.log_dir.display()))?;
    let child_duration = scene.duration_s + opts.startup_timeout_s + 10.0;
    let mut robots = Vec::new();
    for i in 0..scene.robots.len() {
        robots.push(start_robot(
            node,
            opts,
            setup,
            scene,
            mode,
            i,
            child_duration,
        )?);
    }
    let result = drive(setup, cfg, opts, scene, &mut robots);
    // Every child ends here, on success or error.
    let mut processes = Vec::new();
    let mut stop_errors = Vec::new();
    let mut results = Vec::new();
    for r in robots.iter_mut() {
        match r.stop() {
            Ok(p) => {
                results.push(result_of(setup, scene, r, &p));
                processes.extend(p);
            }
            Err(e) => stop_errors.push(e),
        }
    }
    let end = result?;
    if !stop_errors.is_empty() {
        return Err(stop_errors.join("; "));
    }
    for r in &robots {
        if r.publish_errors > 0 {
            return Err(format!(
                "{}: {} publications DDS refused",
                r.ns, r.publish_errors
            ));
        }
    }
    let trace = robots
        .iter_mut()
        .map(|r| std::mem::take(&mut r.track.trace))
        .collect();
    let result = run_result(scene, mode, results, trace, end, wall0);

    Ok(DdsRun { result, processes })
}

/// The world's loop: waits for the controllers, then publishes and scores at 50 / 25 Hz
/// until the run ends.
fn drive(
    setup: &Setup,
    cfg: &SimConfig,
    opts: &DdsOptions,
    scene: &Scene,
    robots: &mut [Robot],
) -> Result<RunEnd, String> {
    let lim = setup.input_limits();
    let plan_every = ((50.0 / cfg.node.cycle.rate_hz).round() as u64).max(1);
    let people_stop = scene
        .people
        .iter()
        .map(|p| p.stop_time())
        .fold(None, |a: Option<f64>, x| Some(a.map_or(x, |a| a.max(x))));
    let clock = Instant::now();
    let loop_now = |at: Instant| Time::from_duration(at.duration_since(clock));
    let tick = Duration::from_millis(20);
    // Until every robot is up — its controller has published a joint state and its
    // planner (if any) sent a first subgoal — the world at t = 0 is published and nothing
    // is scored. A planner that has not planned by the startup timeout does not hold the
    // start back (its robot holds, and is scored so).
    let world0 = World::at(scene, 0.0);
    let mut next = Instant::now();
    let mut k = 0u64;
    let ready = |r: &Robot| r.up && (r.subgoal_in.is_none() || r.track.current.is_some());
    while !robots.iter().all(ready) {
        if clock.elapsed().as_secs_f64() > opts.startup_timeout_s {
            let late: Vec<&str> = robots
                .iter()
                .filter(|r| !r.up)
                .map(|r| r.ns.as_str())
                .collect();
            if late.is_empty() {
                break;
            }
            return Err(format!(
                "no joint state from {late:?} within {} s (logs in {})",
                opts.startup_timeout_s,
                opts.log_dir.display()
            ));
        }
        let map = TimeMap::new(system_now_ns(), loop_now(Instant::now()));
        let perception = world0.perception_msg(builtin::Time::now());
        for r in robots.iter_mut() {
            r.drain(setup, scene, &map, &lim, 0.0);
            r.check_children(0.0)?;
            if r.controller_early {
                return Err(format!(
                    "{}: rgf-controller ended before the start: {} (log {})",
                    r.ns,
                    r.track.fault.as_ref().map_or("", |f| f.0.as_str()),
                    r.controller.log.display()
                ));
            }
            if k.is_multiple_of(2) {
                r.publish(scene, cfg, &perception, k.is_multiple_of(plan_every));
            }
        }
        k += 1;
        next += tick;
        std::thread::sleep(next.saturating_duration_since(Instant::now()));
    }
    let start = Instant::now();
    let mut people_trace = Vec::new();
    let n_steps = (scene.duration_s * 50.0).round() as u64;
    let mut next = start;
    for step in 0..=n_steps {
        std::thread::sleep(next.saturating_duration_since(Instant::now()));
        next += tick;
        let t = start.elapsed().as_secs_f64();
        let world = World::at(scene, t);
        let perception = world.perception_msg(builtin::Time::now());
        let map = TimeMap::new(system_now_ns(), loop_now(Instant::now()));
        for r in robots.iter_mut() {
            r.drain(setup, scene, &map, &lim, t);
            r.check_children(t)?;
            if step % 2 == 0 && !r.controller_early {
                let planning = step % plan_every == 0 && r.track.grasp.at.is_none();
                r.publish(scene, cfg, &perception, planning);
            }
        }
        if step % 2 != 0 {
            continue;
        }
        let mut tracks: Vec<&mut Track> = robots.iter_mut().map(|r| &mut r.track).collect();
        let done = score_tick(&setup.model, scene, &world, &mut tracks, cfg.trace, t);
        if cfg.trace {
            people_trace.push(world.people_xy.iter().map(|p| p.0).collect());
        }
        let people_still = people_stop.is_none_or(|s| t >= s + scene.success.stall_s);
        if done.all_grasped || (!done.any_moving && people_still) {
            return Ok(RunEnd {
                t,
                people_stop,
                people_trace,
            });
        }
    }
    Ok(RunEnd {
        t: start.elapsed().as_secs_f64(),
        people_stop,
        people_trace,
    })
}

/// Runs seeds `seed..seed + n` of `scenario` one after the other on one participant;
/// `done()` after each run (a progress bar).
#[allow(clippy::too_many_arguments)]
pub fn run_batch(
    setup: &Setup,
    cfg: &SimConfig,
    opts: &DdsOptions,
    scenario: &Scenario,
    mode: Method,
    seed: u64,
    n: usize,
    done: &dyn Fn(),
) -> Result<Vec<DdsRun>, String> {
    let mut node = RosNode::new("", "rgf_world", opts.domain_id)?;
    (0..n)
        .map(|k| {
            let r = scenario
                .scene(
                    &setup.model,
                    setup.hal.mock.arm.initial_positions,
                    seed + k as u64,
                )
                .and_then(|scene| run(&mut node, setup, cfg, opts, &scene, mode));
            done();
            r
        })
        .collect()
}

/// The folder of the running executable (where cargo puts the workspace's binaries).
pub fn bin_dir() -> Result<PathBuf, String> {
    let exe = std::env::current_exe().map_err(|e| format!("current executable: {e}"))?;
    exe.parent()
        .map(Path::to_path_buf)
        .ok_or_else(|| format!("{}: no parent folder", exe.display()))
}
