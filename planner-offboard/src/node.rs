//! `rgf-planner node`: the receding-horizon planner as a ROS 2 node.
//!
//! Subscribes the robot's joint states, the grasp candidate (`rgf_msgs/GraspCandidate` with
//! the object's approach interval, or a bare `PoseStamped` with the configured one), the
//! obstacles and the other robots' collision spheres; at `cycle.rate_hz` runs the
//! [`PlannerCycle`] (the simulator's too) from the latest state (warm-started) and publishes
//! the end-effector subgoal (or, after a long run without a plan, a recovery subgoal) (`rgf_msgs/Subgoal` for the
//! controller, `geometry_msgs/PoseStamped` for everyone), the waypoints
//! (`trajectory_msgs/JointTrajectory`), RViz markers and diagnostics. Topic names and QoS
//! are in `deploy/dinova/planner.toml` and the README.

mod markers;
mod task;

use markers::markers;
use nalgebra::Vector3;
use rgf_planner::config::NodeConfig;
use rgf_planner::cycle::{
    candidate_from_msg, candidate_from_pose, hand_touch, joint_state, subgoal_msg, Decision,
    PlannerCycle,
};
use rgf_planner::kin::{Config, Kinematics, JOINTS};
use rgf_planner::receding::GraspCandidate;
use rgf_planner::recovery::RecoveryStats;
use rgf_planner::task::drive::Step;
use rgf_ros::mio::{Events, Interest, Poll, Token};
use rgf_ros::msgs::builtin::Duration as RosDuration;
use rgf_ros::msgs::builtin::{self, system_now_ns};
use rgf_ros::msgs::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus, KeyValue};
use rgf_ros::msgs::geometry_msgs::{Pose, PoseStamped};
use rgf_ros::msgs::rgf::{
    CollisionSpheres, GraspCandidate as CandidateMsg, ObstacleArray, Subgoal,
};
use rgf_ros::msgs::sensor_msgs::JointState;
use rgf_ros::msgs::std_msgs::Header;
use rgf_ros::msgs::trajectory_msgs::{JointTrajectory, JointTrajectoryPoint};
use rgf_ros::msgs::visualization_msgs::MarkerArray;
use rgf_ros::node::{domain_id, qos, RosNode};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};
use task::{TaskLink, TaskReport};

/// Command-line arguments of `rgf-planner node`.
#[derive(clap::Args, Debug)]
pub struct NodeArgs {
    /// The planner config.
    #[arg(long, default_value = "deploy/dinova/planner.toml")]
    pub config: PathBuf,
    /// This robot's namespace (overrides `[ros] namespace`).
    #[arg(long)]
    pub ns: Option<String>,
    /// Another robot whose collision spheres are obstacles (repeatable; adds to `[ros] peers`).
    #[arg(long = "peer")]
    pub peers: Vec<String>,
    /// Stop after this many seconds.
    #[arg(long)]
    pub duration: Option<f64>,
    /// Print one JSON summary at the end.
    #[arg(long)]
    pub json: bool,
}

/// What the node did, printed at the end with `--json`.
#[derive(Debug, Default, serde::Serialize)]
pub struct NodeReport {
    /// Namespace.
    pub namespace: String,
    /// Domain.
    pub domain_id: u16,
    /// Cycles run.
    pub cycles: u64,
    /// Cycles skipped: no fresh state.
    pub no_state: u64,
    /// Cycles skipped: no candidate.
    pub no_candidate: u64,
    /// Grasp candidates accepted.
    pub candidates_received: u64,
    /// Joint states accepted.
    pub states_received: u64,
    /// Subgoals published.
    pub subgoals: u64,
    /// Cycles where the solver failed.
    pub failures: u64,
    /// Inputs rejected (non-finite, bad names, bad quaternion, wrong frame).
    pub rejected_inputs: u64,
    /// Solve time p50 (ms).
    pub solve_ms_p50: f64,
    /// Solve time max (ms).
    pub solve_ms_max: f64,
    /// Last seq.
    pub last_seq: u64,
    /// Publications DDS refused (subgoal, pose, trajectory, markers, diagnostics).
    pub publish_errors: u64,
    /// Recoveries after long runs without a plan (`[recovery]`).
    pub recovery: RecoveryStats,
    /// Pick and place (`[task]`, the `task` topic).
    pub task: TaskReport,
}

fn kv(k: &str, v: impl ToString) -> KeyValue {
    KeyValue {
        key: k.into(),
        value: v.to_string(),
    }
}

/// Joint positions in planner order from a JointState (by name).
fn state_from(js: &JointState) -> Option<Config> {
    joint_state(js).map(|(q, _)| q)
}

/// SIGTERM → the node has ended at the latest this long after (a cycle takes at most the
/// solver's time budget).
const STOP_GRACE: Duration = Duration::from_secs(2);

/// Runs the node until `--duration` elapses or `stop` is set (SIGINT/SIGTERM).
pub fn run(args: &NodeArgs, stop: &AtomicBool) -> Result<NodeReport, String> {
    let cfg = NodeConfig::load(&args.config).map_err(|e| e.to_string())?;
    let ns = args.ns.clone().unwrap_or_else(|| cfg.ros.namespace.clone());
    let mut peers = cfg.ros.peers.clone();
    peers.extend(args.peers.iter().cloned());
    let domain = domain_id(cfg.ros.domain_id)?;
    let mut cycle = PlannerCycle::new(&cfg, &ns, &peers)?;
    let mut kin = cycle.model().clone();
    let ee = kin
        .frame_index(&cfg.nlp.ee_frame)
        .ok_or_else(|| format!("no frame {}", cfg.nlp.ee_frame))?;
    let links: Vec<(usize, f64)> = cfg
        .nlp
        .collision_links
        .iter()
        .map(|l| kin.frame_index(&l.link).map(|f| (f, l.radius)))
        .collect::<Option<_>>()
        .ok_or("a collision link is not in the model")?;
    let t = &cfg.topics;
    let mut node = RosNode::new(&ns, "rgf_planner", domain)?;
    let mut state_sub = node.subscription::<JointState>(&t.joint_states, qos::sensor(1))?;
    let mut cand_sub = node.subscription::<PoseStamped>(&t.grasp_candidate, qos::reliable(1))?;
    let mut grasp_sub = node.subscription::<CandidateMsg>(&t.grasp, qos::reliable(1))?;
    let mut obs_sub = node.subscription::<ObstacleArray>(&t.obstacles, qos::sensor(1))?;
    let mut peer_subs = peers
        .iter()
        .map(|p| {
            node.subscription::<CollisionSpheres>(
                &format!("/{}/collision_spheres", p.trim_matches('/')),
                qos::sensor(1),
            )
        })
        .collect::<Result<Vec<_>, _>>()?;
    let sub_pub = node.publisher::<Subgoal>(&t.subgoal, qos::reliable(10))?;
    let ee_pub = node.publisher::<PoseStamped>(&t.ee_subgoal, qos::latched(1))?;
    let traj_pub = node.publisher::<JointTrajectory>(&t.planned_trajectory, qos::latched(1))?;
    let mark_pub = node.publisher::<MarkerArray>(&t.markers, qos::latched(1))?;
    let diag_pub = node.publisher::<DiagnosticArray>(&t.diagnostics, qos::reliable(10))?;
    // Sequence numbers keep increasing across restarts: they start at the start time (µs).
    let mut seq = (system_now_ns() / 1000) as u64;
    let mut task = TaskLink::new(&mut node, t, cfg.task, seq, cfg.cycle.state_timeout_s)?;

    let mut poll = Poll::new().map_err(|e| e.to_string())?;
    poll.registry()
        .register(&mut state_sub, Token(0), Interest::READABLE)
        .map_err(|e| e.to_string())?;
    poll.registry()
        .register(&mut cand_sub, Token(1), Interest::READABLE)
        .map_err(|e| e.to_string())?;
    poll.registry()
        .register(&mut obs_sub, Token(2), Interest::READABLE)
        .map_err(|e| e.to_string())?;
    poll.registry()
        .register(&mut grasp_sub, Token(3), Interest::READABLE)
        .map_err(|e| e.to_string())?;
    for (i, s) in peer_subs.iter_mut().enumerate() {
        poll.registry()
            .register(s, Token(4 + i), Interest::READABLE)
            .map_err(|e| e.to_string())?;
    }
    task.register(poll.registry(), (4 + peers.len(), 5 + peers.len()))?;
    let mut events = Events::with_capacity(16);

    if !args.json {
        println!(
            "rgf-planner node: {} on domain {domain}, {} Hz, peers {peers:?}",
            node.namespace, cfg.cycle.rate_hz
        );
    }
    let mut rep = NodeReport {
        namespace: ns.clone(),
        domain_id: domain,
        ..Default::default()
    };
    let mut solve_ms: Vec<f64> = Vec::new();
    let mut state: Option<(Config, Instant)> = None;
    let mut cand: Option<(GraspCandidate, Instant, Pose)> = None;
    let started = Instant::now();
    let secs = |t: Instant| t.duration_since(started).as_secs_f64();
    let until = args.duration.map(|d| started + Duration::from_secs_f64(d));
    let period = Duration::from_secs_f64(1.0 / cfg.cycle.rate_hz);
    let mut next = Instant::now() + period;
    let mut last_status = String::from("starting");
    while !stop.load(Ordering::Relaxed) && until.is_none_or(|u| Instant::now() < u) {
        if let Err(e) = poll.poll(
            &mut events,
            Some(next.saturating_duration_since(Instant::now())),
        ) {
            // EINTR (a signal) is the normal way out; anything else is worth a line.
            if e.kind() != std::io::ErrorKind::Interrupted {
                tracing::warn!("{ns}: poll: {e}");
            }
        }
        while let Ok(Some((js, _))) = state_sub.take() {
            match state_from(&js) {
                Some(q) => {
                    rep.states_received += 1;
                    state = Some((q, Instant::now()));
                }
                None => rep.rejected_inputs += 1,
            }
        }
        while let Ok(Some((p, _))) = cand_sub.take() {
            match candidate_from_pose(&p) {
                Ok(c) => {
                    rep.candidates_received += 1;
                    cand = Some((c, Instant::now(), p.pose));
                }
                Err(_) => rep.rejected_inputs += 1,
            }
        }
        while let Ok(Some((m, _))) = grasp_sub.take() {
            match candidate_from_msg(&m) {
                Ok(c) => {
                    rep.candidates_received += 1;
                    cand = Some((c, Instant::now(), m.pose));
                }
                Err(_) => rep.rejected_inputs += 1,
            }
        }
        let base = state.map_or(Vector3::zeros(), |(q, _)| Vector3::new(q[0], q[1], 0.3));
        while let Ok(Some((m, _))) = obs_sub.take() {
            if cycle
                .take_obstacles(secs(Instant::now()), &m, base)
                .is_err()
            {
                rep.rejected_inputs += 1;
            }
        }
        for (i, s) in peer_subs.iter().enumerate() {
            while let Ok(Some((m, _))) = s.take() {
                if cycle.take_peer(i, secs(Instant::now()), &m).is_err() {
                    rep.rejected_inputs += 1;
                }
            }
        }
        task.take(secs(Instant::now()), &ns);
        if task.running() {
            // The task owns the subgoal; after it, only a candidate newer than its end leads.
            cand = None;
        }
        if Instant::now() < next {
            continue;
        }
        next += period;
        if next < Instant::now() {
            next = Instant::now() + period;
        }
        rep.cycles += 1;
        let fresh_state =
            state.filter(|(_, t)| t.elapsed().as_secs_f64() <= cfg.cycle.state_timeout_s);
        let Some((q, _)) = fresh_state else {
            task.blind(secs(Instant::now()));
            rep.no_state += 1;
            last_status = "no fresh joint state".into();
            publish_diag(
                &diag_pub,
                &ns,
                DiagnosticStatus::WARN,
                &last_status,
                &mut rep,
            );
            continue;
        };
        // Pick and place: the task's candidate this cycle (the same driver as rgf-sim's).
        let tool = tool_pose(&mut kin, ee, &q);
        let now_s = secs(Instant::now());
        let task_cand = match task.begin(now_s, tool, cycle.waiting()) {
            Some(Step::Plan(c)) => Some(c),
            Some(Step::Hold(last)) => {
                // Unplanned (the hand works, or the lift): the subgoal given, fresh.
                if let Some((p, r)) = last {
                    seq += 1;
                    let (validity, constrained) = (
                        cfg.cycle.subgoal_validity_s,
                        cfg.cycle.orientation_constrained,
                    );
                    let driving = task.driver().map(|d| &d.task);
                    let touch = hand_touch(driving, None, cfg.cycle.touch_radius_m);
                    let at = builtin::Time::now();
                    let msg = subgoal_msg(seq, at, validity, (&p, &r), constrained, touch, &q);
                    send_subgoal(&sub_pub, msg, &mut rep);
                }
                task.publish_state();
                continue;
            }
            Some(Step::Finished) => {
                task.publish_state();
                last_status = "task ended".into();
                publish_diag(&diag_pub, &ns, DiagnosticStatus::OK, &last_status, &mut rep);
                continue;
            }
            None => None,
        };
        if cfg.cycle.candidate_timeout_s > 0.0 {
            cand =
                cand.filter(|(_, t, _)| t.elapsed().as_secs_f64() <= cfg.cycle.candidate_timeout_s);
        }
        let from_task = task_cand.map(|c| {
            let pose = Pose {
                position: c.position.into(),
                orientation: c.orientation.into(),
            };
            (c, Instant::now(), pose)
        });
        let Some((c, _, cand_pose)) = from_task.or(cand) else {
            if let Some((seq, placed, jobs)) = task.ended() {
                // Done, and nothing new asked: an outcome, not a warning.
                last_status = format!("task {seq} ended: {placed} of {jobs} placed");
                publish_diag(&diag_pub, &ns, DiagnosticStatus::OK, &last_status, &mut rep);
                continue;
            }
            rep.no_candidate += 1;
            last_status = "no grasp candidate".into();
            publish_diag(
                &diag_pub,
                &ns,
                DiagnosticStatus::WARN,
                &last_status,
                &mut rep,
            );
            continue;
        };
        let leading = task_cand.and(task.driver()).map(|d| &d.task);
        let touch = hand_touch(leading, Some(c.position), cfg.cycle.touch_radius_m);
        let t0 = Instant::now();
        match cycle.step(secs(t0), &q, &c) {
            Ok(Decision::Recover {
                mode,
                mut position,
                rotation,
                orientation_constrained,
            }) => {
                if let (Some(d), Some(_)) = (task.driver(), task_cand) {
                    position = d.recovered(&mode, &position, &rotation);
                }
                rep.failures += 1;
                seq += 1;
                let validity = cfg.cycle.subgoal_validity_s;
                let msg = subgoal_msg(
                    seq,
                    builtin::Time::now(),
                    validity,
                    (&position, &rotation),
                    orientation_constrained,
                    touch,
                    &q,
                );
                send_subgoal(&sub_pub, msg, &mut rep);
                rep.recovery = cycle.recovery_stats();
                let status = format!("no plan, recovering: {mode:?}");
                warn(status, "", &mut last_status, &ns, &diag_pub, &mut rep);
            }
            Ok(Decision::Plan(sg)) => {
                solve_ms.push(t0.elapsed().as_secs_f64() * 1e3);
                seq += 1;
                let stamp = builtin::Time::now();
                let position = match (task.driver(), task_cand) {
                    (Some(d), Some(_)) => d.planned(&sg.ee_position, &sg.ee_rotation),
                    _ => sg.ee_position,
                };
                let msg = subgoal_msg(
                    seq,
                    stamp,
                    cfg.cycle.subgoal_validity_s,
                    (&position, &sg.ee_rotation),
                    cfg.cycle.orientation_constrained,
                    touch,
                    &sg.q_final,
                );
                let pose = msg.pose;
                send_subgoal(&sub_pub, msg, &mut rep);
                let ee_sent = ee_pub.publish(PoseStamped {
                    header: Header::new(stamp, "world"),
                    pose,
                });
                rep.publish_errors += u64::from(ee_sent.is_err());
                let dt = 1.0 / (sg.waypoints.len().max(2) - 1) as f64;
                let traj = traj_pub.publish(JointTrajectory {
                    header: Header::new(stamp, ""),
                    joint_names: JOINTS.iter().map(|s| s.to_string()).collect(),
                    points: sg
                        .waypoints
                        .iter()
                        .enumerate()
                        .map(|(i, w)| JointTrajectoryPoint {
                            positions: w.to_vec(),
                            time_from_start: RosDuration::from_secs_f64(i as f64 * dt),
                            ..Default::default()
                        })
                        .collect(),
                });
                let markers = markers(
                    &mut kin,
                    ee,
                    &links,
                    &sg.waypoints,
                    &cand_pose,
                    &pose,
                    cycle.selected(),
                    stamp,
                );
                rep.publish_errors += u64::from(traj.is_err());
                rep.publish_errors += u64::from(mark_pub.publish(markers).is_err());
                last_status = format!(
                    "planned in {:.1} ms ({})",
                    solve_ms.last().unwrap(),
                    if sg.warm_started { "warm" } else { "cold" }
                );
                rep.solve_ms_p50 = quantile(&solve_ms, 0.5);
                rep.solve_ms_max = solve_ms.iter().cloned().fold(0.0, f64::max);
                publish_diag(&diag_pub, &ns, DiagnosticStatus::OK, &last_status, &mut rep);
            }
            Err(e) => {
                rep.failures += 1;
                let status = format!("no plan: {e}");
                let took = format!(" ({:.0} ms)", t0.elapsed().as_secs_f64() * 1e3);
                warn(status, &took, &mut last_status, &ns, &diag_pub, &mut rep);
            }
        }
        if task_cand.is_some() {
            task.publish_state();
        }
    }
    rep.solve_ms_p50 = quantile(&solve_ms, 0.5);
    rep.task = task.report;
    Ok(rep)
}

/// The tool pose at `q` (the task's observation).
fn tool_pose(
    kin: &mut rgf_planner::controller_kin::ControllerKin,
    ee: usize,
    q: &Config,
) -> (Vector3<f64>, nalgebra::Matrix3<f64>) {
    let (mut p, mut j) = (Vector3::zeros(), rgf_planner::kin::Jac3::zeros());
    kin.update(q);
    kin.point(ee, &mut p, &mut j);
    (p, kin.rotation(ee))
}

/// A warning status: logged (with `detail`) when it differs from the last one, kept as
/// the last one, and published as a WARN diagnostic.
fn warn(
    status: String,
    detail: &str,
    last: &mut String,
    ns: &str,
    diag: &rgf_ros::node::Publisher<DiagnosticArray>,
    r: &mut NodeReport,
) {
    if status != *last {
        tracing::warn!("{ns}: {status}{detail}");
    }
    *last = status;
    publish_diag(diag, ns, DiagnosticStatus::WARN, last, r);
}

/// Publishes a subgoal and counts it, or the refusal.
fn send_subgoal(p: &rgf_ros::node::Publisher<Subgoal>, msg: Subgoal, r: &mut NodeReport) {
    let seq = msg.seq;
    if p.publish(msg).is_ok() {
        r.subgoals += 1;
        r.last_seq = seq;
    } else {
        r.publish_errors += 1;
    }
}

fn quantile(v: &[f64], p: f64) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    s[((s.len() - 1) as f64 * p).round() as usize]
}

fn publish_diag(
    p: &rgf_ros::node::Publisher<DiagnosticArray>,
    ns: &str,
    level: u8,
    message: &str,
    r: &mut NodeReport,
) {
    let sent = p.publish(DiagnosticArray {
        header: Header::new(builtin::Time::now(), ""),
        status: vec![DiagnosticStatus {
            level,
            name: format!("{ns}/rgf_planner: receding horizon"),
            message: message.into(),
            hardware_id: ns.into(),
            values: vec![
                kv("cycles", r.cycles),
                kv("subgoals", r.subgoals),
                kv("failures", r.failures),
                kv("no_state", r.no_state),
                kv("no_candidate", r.no_candidate),
                kv("rejected_inputs", r.rejected_inputs),
                kv("solve_ms_p50", r.solve_ms_p50),
                kv("solve_ms_max", r.solve_ms_max),
                kv("last_seq", r.last_seq),
                kv("relaxed", r.recovery.relaxed),
                kv("yields", r.recovery.yields),
            ],
        }],
    });
    r.publish_errors += u64::from(sent.is_err());
}

/// `rgf-planner node`: runs until `--duration` or SIGINT/SIGTERM (the controller's
/// supervisor: a signal asks for the end, the report is printed; a node that has not ended
/// [`STOP_GRACE`] after it, or after a panic, is ended by the supervisor thread); prints a
/// summary.
pub fn main(args: &NodeArgs) -> std::process::ExitCode {
    use rgf_controller::supervisor;
    rgf_controller::logging::init();
    let installed = supervisor::install(supervisor::Settings {
        fault_marker: None,
        panic_exit: Duration::from_secs(1),
        stop_grace: STOP_GRACE,
    })
    .and_then(|()| supervisor::spawn(None));
    if let Err(e) = installed {
        tracing::error!("{e}");
        return std::process::ExitCode::from(2);
    }
    match run(args, supervisor::stop_flag()) {
        Ok(r) => {
            if args.json {
                println!("{}", serde_json::to_string(&r).expect("report serializes"));
            } else {
                println!(
                    "{} cycles, {} subgoals, {} failures, {} without state, {} without candidate; solve p50 {:.1} ms, max {:.1} ms",
                    r.cycles, r.subgoals, r.failures, r.no_state, r.no_candidate, r.solve_ms_p50, r.solve_ms_max
                );
            }
            std::process::ExitCode::SUCCESS
        }
        Err(e) => {
            tracing::error!("{e}");
            std::process::ExitCode::from(2)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rgf_planner::kin::NQ;

    #[test]
    fn state_by_name() {
        let mut js = JointState {
            name: JOINTS.iter().rev().map(|s| s.to_string()).collect(),
            position: (0..NQ).map(|i| i as f64).collect(),
            ..Default::default()
        };
        let q = state_from(&js).unwrap();
        assert_eq!(q[0], (NQ - 1) as f64);
        js.position[0] = f64::NAN;
        assert!(state_from(&js).is_none());
        js.name.pop();
        assert!(state_from(&js).is_none());
    }
}
