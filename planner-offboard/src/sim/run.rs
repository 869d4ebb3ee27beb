//! One simulated run of a scene, running the robot's own code paths on simulated time:
//!
//! * the world publishes what perception would ([`super::world`]: an `rgf_msgs/ObstacleArray`
//!   and each object's `rgf_msgs/GraspCandidate`); every robot publishes its proxy spheres
//!   through the bridge's [`proxies_msg`];
//! * each robot's planner is the node's [`PlannerCycle`] (10 Hz, `planner.toml`), fed those
//!   messages; its plan becomes the node's `rgf_msgs/Subgoal` ([`subgoal_msg`]); no plan,
//!   nothing sent;
//! * each robot's controller gets its inputs through the bridge's conversions
//!   ([`convert::obstacles`], [`convert::peer_spheres`], [`convert::subgoal`],
//!   [`convert::snapshot`]) and runs the RT loop's own body ([`loop_body`]: read the mock HAL
//!   — the real drivers over simulated devices —, tick, write) at 25 Hz. A HAL fault stops
//!   the robot's loop as on the robot; the run reports it as that robot's outcome.
//!
//! Decentralized: a robot knows the others only from their published spheres. Time is
//! simulated (20 ms grid) and the planner runs without its wall budget (`max_iter` bounds
//! it; cycles over the budget are counted), so a run is deterministic for its seed.
//!
//! Ground truth (the metrics) uses every collision sphere of the robot model against the
//! exact shapes: tables, people, static spheres and every sphere of every other robot.
//!
//! Why over 600 lines: one simulated run — setup, planner cycles, controller inputs, the tick loop
//! and its scoring — sharing the private per-robot state.

use super::pick::{self, Hand, Objects};
use super::result::{percentile, RobotResult, RunResult};
use super::scenario::Scene;
use super::score::{angle_between, robot_result, run_result, score_tick, RunEnd, Track};
use super::world::{candidate_msg, time_map, World};
use crate::config::NodeConfig;
use crate::cycle::{candidate_from_msg, hand_touch, subgoal_msg, Decision, PlannerCycle};
use crate::recovery::Behaviour;
use crate::task::drive::Step;
use nalgebra::{SVector, Vector3};
use rgf_controller::app::Setup;
use rgf_controller::kinematics::{self, Data};
use rgf_controller::model::Model;
use rgf_controller::proxies::Proxy;
use rgf_controller::ros::convert::{self, proxies_msg};
use rgf_controller::ros::gripper::lane_state_msg;
use rgf_controller::rt::input::InputLimits;
use rgf_controller::rt::{loop_body, Controller, Input, Source};
use rgf_controller::safety::score::reaction_time;
use rgf_hal::mock::gripper::MockGripper;
use rgf_hal::mock::MockRobot;
use rgf_hal::{Clock, Lifecycle, RobotState, SimClock, Time};
use rgf_ros::msgs::rgf::{CollisionSpheres, Subgoal as SubgoalMsg};
use rgf_ros::msgs::std_msgs::Header;
use serde::Serialize;
use std::collections::VecDeque;
use std::time::{Duration, Instant};

/// How the controller's subgoal is chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// Fabrics to the fixed grasp candidate (the subgoal is the candidate's pose).
    Vanilla,
    /// The planner adapts the grasp; the controller gets FK(q_T).
    Rgf,
    /// As `rgf`, but the controller is led through FK of the planned waypoints (a
    /// look-ahead carrot on the waypoint polyline), then to FK(q_T).
    RgfWaypoints,
}

impl Method {
    /// Name as on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Method::Vanilla => "vanilla",
            Method::Rgf => "rgf",
            Method::RgfWaypoints => "rgf-waypoints",
        }
    }
}

/// Simulator settings shared by every run.
#[derive(Debug, Clone)]
pub struct SimConfig {
    /// The planner's config (`planner.toml`, as the node reads it).
    pub node: NodeConfig,
    /// Look-ahead distance of `rgf-waypoints` (m).
    pub waypoint_lookahead_m: f64,
    /// Keep the per-tick trace (plots, MCAP).
    pub trace: bool,
}

impl SimConfig {
    /// The simulator on a planner config.
    pub fn new(node: NodeConfig) -> Self {
        Self {
            node,
            waypoint_lookahead_m: 0.3,
            trace: true,
        }
    }

    /// The planner config the simulator runs: the node's, without the wall budget (a
    /// solve is bounded by `solver.max_iter`; the deployed budget is only measured).
    fn sim_node(&self) -> NodeConfig {
        let mut n = self.node.clone();
        n.solver.time_budget_ms = 60_000;
        n
    }
}

struct Bot {
    ns: String,
    hw: MockRobot,
    /// The hand, in the loop as on the robot.
    gripper: MockGripper,
    /// Pick and place: its task and what it carries (`None`: grasp only).
    hand: Option<Hand>,
    ctrl: Controller,
    cycle: Option<PlannerCycle>,
    /// Ground truth: the measured state, its kinematics, the grasp check.
    track: Track,
    state: RobotState,
    published: CollisionSpheres,
    pending: Option<SubgoalMsg>,
    seq: u64,
    last_seq: Option<u64>,
    solve_ms: Vec<f64>,
    step_us: Vec<f64>,
    cycles: usize,
    failures: usize,
    over_budget: usize,
    planner_rejected: usize,
    last_plan_error: Option<String>,
    /// When the planner last sent a subgoal (s).
    last_sent_s: Option<f64>,
    angles: Vec<(f64, f64)>,
}

/// Each robot's new bot: own HAL (own seed, start pose), own controller, own planner.
fn make_bots(
    setup: &Setup,
    cfg: &SimConfig,
    scene: &Scene,
    mode: Method,
) -> Result<(Vec<Bot>, Time), String> {
    let mut t_start = Time::ZERO;
    let mut bots = Vec::new();
    let node = cfg.sim_node();
    for (i, r) in scene.robots.iter().enumerate() {
        let mut hal = setup.hal.clone();
        hal.mock.seed = hal
            .mock
            .seed
            .wrapping_add(scene.seed.wrapping_mul(1_000_003))
            .wrapping_add(i as u64 * 7919);
        if let Some(a) = r.arm {
            hal.mock.arm.initial_positions = a;
        }
        let mut hw = MockRobot::from_config(&hal);
        let mut clock = SimClock::default();
        hw.configure(&mut clock)
            .map_err(|e| format!("{}: mock configure: {e}", r.namespace))?;
        hw.activate(&mut clock)
            .map_err(|e| format!("{}: mock activate: {e}", r.namespace))?;
        // The hand comes up beside the robot (its own clock, as concurrent drivers would):
        // the robot's start, and with it a grasp-only run, is what it was without a hand.
        let mut gripper = MockGripper::from_config(&hal);
        let mut hand_clock = SimClock::default();
        gripper
            .configure(&mut hand_clock)
            .and_then(|()| gripper.activate(&mut hand_clock))
            .map_err(|e| format!("{}: mock gripper: {e}", r.namespace))?;
        hw.place_base(r.start);
        t_start = t_start.max(clock.now());
        let cycle = match mode {
            Method::Vanilla => None,
            Method::Rgf | Method::RgfWaypoints => {
                let peers: Vec<String> = scene
                    .robots
                    .iter()
                    .filter(|p| p.namespace != r.namespace)
                    .map(|p| p.namespace.clone())
                    .collect();
                Some(PlannerCycle::new(&node, &r.namespace, &peers)?)
            }
        };
        bots.push(Bot {
            ns: r.namespace.clone(),
            hw,
            gripper,
            hand: match (node.task, pick::task_msg(scene, i)) {
                (Some(tc), Some(task)) => {
                    Some(Hand::new(tc, task).map_err(|e| format!("{}: {e}", r.namespace))?)
                }
                _ => None,
            },
            ctrl: setup.controller(),
            cycle,
            track: Track::new(
                &setup.model,
                r.object,
                reaction_time(&setup.loaded.config.rt),
            ),
            state: RobotState::default(),
            published: CollisionSpheres::default(),
            pending: None,
            seq: 0,
            last_seq: None,
            solve_ms: Vec::new(),
            step_us: Vec::new(),
            cycles: 0,
            failures: 0,
            over_budget: 0,
            planner_rejected: 0,
            last_plan_error: None,
            last_sent_s: None,
            angles: Vec::new(),
        });
    }
    Ok((bots, t_start))
}

/// Forward kinematics at the measured state, and the proxy spheres it publishes.
fn publish(model: &Model<9>, proxies: &[Proxy], b: &mut Bot, now: Time) {
    b.track.observe(model, b.state.q, b.state.qd);
    let header = Header::new(time_map(now).to_ros(now), "world");
    b.published = proxies_msg(proxies, &b.track.kin, &b.ns, header);
}

/// One planner cycle of robot `i` (the node's, on simulated time).
#[allow(clippy::too_many_arguments)]
fn plan_cycle(
    model: &Model<9>,
    cfg: &SimConfig,
    scene: &Scene,
    world: &World,
    bots: &mut [Bot],
    i: usize,
    mode: Method,
    t: f64,
    now: Time,
) {
    let stamp = time_map(now).to_ros(now);
    let obj = &scene.objects[bots[i].track.object];
    let peers: Vec<CollisionSpheres> = (0..bots.len())
        .filter(|&j| j != i)
        .map(|j| bots[j].published.clone())
        .collect();
    let b = &mut bots[i];
    let validity = cfg.node.cycle.subgoal_validity_s;
    let constrained = cfg.node.cycle.orientation_constrained;
    let q = b.state.q;
    let radius = cfg.node.cycle.touch_radius_m;
    // Pick and place: the task's candidate this cycle, as the node's ([`pick`]).
    let mut task_goal = None;
    if let Some(h) = b.hand.as_mut() {
        let ee = model.ee_frame();
        let tool = (
            *b.track.kin.frame_position(ee),
            *b.track.kin.frame_rotation(ee),
        );
        let waiting = b.cycle.as_ref().is_some_and(|c| c.waiting());
        match h.begin(t, stamp, tool, waiting) {
            Step::Finished => return,
            Step::Hold(last) => {
                // Unplanned (the hand works, or the lift): the subgoal given, fresh.
                if let Some((p, r)) = last {
                    b.seq += 1;
                    let touch = hand_touch(Some(&h.driver.task), None, radius);
                    let m = subgoal_msg(b.seq, stamp, validity, (&p, &r), constrained, touch, &q);
                    b.pending = Some(m);
                }
                return;
            }
            Step::Plan(candidate) => task_goal = Some(candidate),
        }
    }
    let leading = b.hand.as_ref().map(|h| &h.driver.task);
    let touch = hand_touch(leading, Some(obj.position.into()), radius);
    let Some(cycle) = b.cycle.as_mut() else {
        // Vanilla: the candidate itself, re-sent at the planner's rate.
        b.seq += 1;
        if let (Some(c), Some(h)) = (task_goal, b.hand.as_mut()) {
            let r = rgf_controller::quat::to_rotation(c.orientation);
            let p = h.driver.planned(&Vector3::from(c.position), &r);
            let m = subgoal_msg(b.seq, stamp, validity, (&p, &r), constrained, touch, &q);
            b.pending = Some(m);
            return;
        }
        let m = subgoal_msg(
            b.seq,
            stamp,
            validity,
            (&obj.position, &obj.rotation),
            constrained,
            touch,
            &q,
        );
        b.pending = Some(m);
        return;
    };
    let base = Vector3::new(q[0], q[1], 0.3);
    let mut refused = usize::from(
        cycle
            .take_obstacles(t, &world.perception_msg(stamp), base)
            .is_err(),
    );
    for (k, m) in peers.iter().enumerate() {
        refused += usize::from(cycle.take_peer(k, t, m).is_err());
    }
    b.planner_rejected += refused;
    let cand = match (task_goal, candidate_from_msg(&candidate_msg(obj, stamp))) {
        (Some(c), _) => c,
        (None, Ok(c)) => c,
        (None, Err(_)) => {
            b.planner_rejected += 1;
            return;
        }
    };
    let w0 = Instant::now();
    let res = cycle.step(t, &q, &cand);
    let ms = w0.elapsed().as_secs_f64() * 1e3;
    // A yield skips the solver: no solve time to count.
    let yielding = matches!(
        res,
        Ok(Decision::Recover {
            mode: Behaviour::Yielding { .. },
            ..
        })
    );
    if !yielding {
        b.solve_ms.push(ms);
        b.over_budget += usize::from(ms > cfg.node.solver.time_budget_ms as f64);
    }
    b.cycles += 1;
    let sub = match res {
        Ok(Decision::Plan(sub)) => sub,
        Ok(Decision::Recover {
            mode,
            mut position,
            rotation,
            orientation_constrained,
        }) => {
            // As the node: the recovery subgoal.
            b.failures += 1;
            b.seq += 1;
            if let (Some(h), Some(_)) = (b.hand.as_mut(), task_goal) {
                position = h.driver.recovered(&mode, &position, &rotation);
            }
            let m = subgoal_msg(
                b.seq,
                stamp,
                validity,
                (&position, &rotation),
                orientation_constrained,
                touch,
                &q,
            );
            b.pending = Some(m);
            return;
        }
        Err(e) => {
            // As the node: no subgoal this cycle; the last one expires and the controller
            // holds.
            b.failures += 1;
            b.last_plan_error = Some(e.to_string());
            return;
        }
    };
    b.angles
        .push((t, angle_between(&sub.ee_rotation, &obj.rotation, 2)));
    let mut target = (sub.ee_position, sub.ee_rotation);
    if let (Some(_), Some(h)) = (task_goal, b.hand.as_mut()) {
        target.0 = h.driver.planned(&sub.ee_position, &sub.ee_rotation);
    } else if mode == Method::RgfWaypoints {
        let ee_frame = model.ee_frame();
        let ee = *b.track.kin.frame_position(ee_frame);
        let mut kin = Data::new(model);
        for wq in &sub.waypoints[1..] {
            kinematics::forward(model, &mut kin, &SVector::from(*wq), &SVector::zeros());
            let p = *kin.frame_position(ee_frame);
            if (p - ee).norm() >= cfg.waypoint_lookahead_m {
                target = (p, *kin.frame_rotation(ee_frame));
                break;
            }
        }
    }
    b.seq += 1;
    let m = subgoal_msg(
        b.seq,
        stamp,
        validity,
        (&target.0, &target.1),
        constrained,
        touch,
        &sub.q_final,
    );
    b.pending = Some(m);
}

/// The controller inputs robot `i` receives this tick, through the bridge's conversions.
fn controller_inputs(
    bots: &mut [Bot],
    i: usize,
    world: &World,
    lim: &InputLimits,
    now: Time,
) -> VecDeque<Input> {
    let map = time_map(now);
    let mut inputs = VecDeque::new();
    let perception = world.perception_msg(map.to_ros(now));
    let peers: Vec<CollisionSpheres> = (0..bots.len())
        .filter(|&j| j != i)
        .map(|j| bots[j].published.clone())
        .collect();
    let b = &mut bots[i];
    let mut refused = 0u64;
    match convert::obstacles(&perception, &map, lim)
        .and_then(|o| convert::snapshot(Source::Perception, &o, &map, lim))
    {
        Ok(s) => inputs.push_back(Input::Obstacles(s)),
        Err(_) => refused += 1,
    }
    for (k, m) in peers.iter().enumerate() {
        let set = convert::peer_spheres(m, &map, lim)
            .and_then(|o| convert::snapshot(Source::Peer(k as u8), &o, &map, lim));
        match set {
            Ok(s) => inputs.push_back(Input::Obstacles(s)),
            Err(_) => refused += 1,
        }
    }
    if let Some(m) = b.pending.take() {
        match convert::subgoal(&m, &map, b.last_seq, lim) {
            Ok(s) => {
                b.last_seq = Some(s.seq);
                b.track.current = s.rotation().map(|r| (s.position, r));
                inputs.push_back(Input::Subgoal(s));
            }
            Err(_) => refused += 1,
        }
    }
    if let Some(h) = b.hand.as_mut() {
        if let Some(m) = h.pending.take() {
            match rgf_controller::ros::gripper::request(&m, &map, h.last_seq, lim) {
                Ok(r) => {
                    h.last_seq = Some(r.seq);
                    inputs.push_back(Input::Gripper(r));
                }
                Err(_) => refused += 1,
            }
        }
    }
    b.ctrl.stats.rejected_inputs += refused;
    inputs
}

/// Runs one scene. `proxies`: the model's published sphere set
/// ([`rgf_controller::proxies::proxy_spheres`]).
pub fn run(
    setup: &Setup,
    proxies: &[Proxy],
    cfg: &SimConfig,
    scene: &Scene,
    mode: Method,
) -> Result<RunResult, String> {
    let wall0 = Instant::now();
    let model = &setup.model;
    let lim = setup.input_limits();
    let plan_every = ((50.0 / cfg.node.cycle.rate_hz).round() as u64).max(1);
    let (mut bots, t_start) = make_bots(setup, cfg, scene, mode)?;
    let t0 = t_start + Duration::from_millis(40);
    // First reads: every robot's state and spheres are known before the first tick.
    for b in bots.iter_mut() {
        b.state = rgf_hal::Robot::read(&mut b.hw, t0)
            .map_err(|e| format!("{}: first read: {e}", b.ns))?;
        publish(model, proxies, b, t0);
    }
    let people_stop = scene
        .people
        .iter()
        .map(|p| p.stop_time())
        .fold(None, |a: Option<f64>, x| Some(a.map_or(x, |a| a.max(x))));
    let mut people_trace: Vec<Vec<[f64; 2]>> = Vec::new();
    let mut objects = Objects::new(scene, model);
    let n_steps = (scene.duration_s * 50.0).round() as u64;
    let mut end_t = scene.duration_s;
    for step in 0..=n_steps {
        let t = step as f64 * 0.02;
        let now = t0 + Duration::from_millis(step * 20);
        let mut world = World::at(scene, t);
        world.objects = objects.lying();
        if step % plan_every == 0 {
            for i in 0..bots.len() {
                let working = match &bots[i].hand {
                    Some(h) => h.driver.running(),
                    None => bots[i].track.grasp.at.is_none(),
                };
                if working && bots[i].track.fault.is_none() {
                    plan_cycle(model, cfg, scene, &world, &mut bots, i, mode, t, now);
                    if bots[i].pending.is_some() {
                        bots[i].last_sent_s = Some(t);
                    }
                }
            }
        }
        if step % 2 != 0 {
            continue;
        }
        for i in 0..bots.len() {
            if bots[i].track.fault.is_some() {
                continue; // the loop has ended; the drivers' own timeouts stop the devices
            }
            let mut inputs = controller_inputs(&mut bots, i, &world, &lim, now);
            let b = &mut bots[i];
            let w0 = Instant::now();
            let out = loop_body(&mut b.ctrl, &mut b.hw, &mut b.gripper, now, &mut || {
                inputs.pop_front()
            });
            b.step_us.push(w0.elapsed().as_secs_f64() * 1e6);
            if let Some(s) = out.state {
                b.state = s;
            }
            if let Some(h) = b.hand.as_mut() {
                // What the bridge publishes on gripper_state this tick.
                let (g, seq) = (b.ctrl.gripper.state(), b.ctrl.gripper.last_seq());
                h.state = Some(lane_state_msg(&g, seq, time_map(now).to_ros(now)));
            }
            if b.ctrl.is_stopped() {
                let why = b
                    .ctrl
                    .stop_reason()
                    .map_or("stopped".into(), |r| r.to_string());
                b.track.fault = Some((why, t));
            }
        }
        for (k, b) in bots.iter_mut().enumerate() {
            publish(model, proxies, b, now);
            if let Some(h) = b.hand.as_mut() {
                let ee = model.ee_frame();
                let tool = (
                    *b.track.kin.frame_position(ee),
                    *b.track.kin.frame_rotation(ee),
                );
                let held = b.ctrl.gripper.state().is_some_and(|g| g.held);
                h.objects_tick(k, &mut objects, tool, &mut b.gripper, held);
                b.track.phase = h.driver.task.current().map(|c| c.1);
            }
        }
        if bots.iter().any(|b| b.hand.is_some()) {
            let robots: Vec<_> = bots
                .iter()
                .map(|b| (&b.track.kin, b.hand.as_ref().and_then(|h| h.working())))
                .collect();
            objects.score_tick(t, model, &world, &robots);
        }
        let mut tracks: Vec<&mut Track> = bots.iter_mut().map(|b| &mut b.track).collect();
        let done = score_tick(model, scene, &world, &mut tracks, cfg.trace, t);
        if cfg.trace {
            people_trace.push(world.people_xy.iter().map(|p| p.0).collect());
        }
        let people_still = people_stop.is_none_or(|s| t >= s + scene.success.stall_s);
        // With pick and place, done when every task has ended (or its loop has); a working
        // task is not a stall (its phase timeouts bound it).
        let tasks_working = bots.iter().any(|b| {
            b.track.fault.is_none() && b.hand.as_ref().is_some_and(|h| h.driver.running())
        });
        let finished = if bots.iter().any(|b| b.hand.is_some()) {
            bots.iter().all(|b| {
                b.track.fault.is_some()
                    || b.hand
                        .as_ref()
                        .map_or(b.track.grasp.at.is_some(), |h| !h.driver.running())
            })
        } else {
            done.all_grasped
        };
        if finished || (!done.any_moving && people_still && !tasks_working) {
            end_t = t;
            break;
        }
    }
    Ok(finish(
        model,
        scene,
        mode,
        bots,
        &objects,
        end_t,
        wall0,
        people_stop,
        people_trace,
    ))
}

#[allow(clippy::too_many_arguments)]
fn finish(
    model: &Model<9>,
    scene: &Scene,
    mode: Method,
    bots: Vec<Bot>,
    objects: &Objects,
    end_t: f64,
    wall0: Instant,
    people_stop: Option<f64>,
    people_trace: Vec<Vec<[f64; 2]>>,
) -> RunResult {
    let robots: Vec<RobotResult> = bots
        .iter()
        .enumerate()
        .map(|(k, b)| {
            let variation = b.angles.windows(2).map(|w| (w[1].1 - w[0].1).abs()).sum();
            let st = &b.ctrl.stats;
            let vanilla_angle = (mode == Method::Vanilla).then_some(0.0);
            RobotResult {
                planner_cycles: b.cycles,
                planner_failures: b.failures,
                recovery: b
                    .cycle
                    .as_ref()
                    .map(|c| c.recovery_stats())
                    .unwrap_or_default(),
                planner_over_budget: b.over_budget,
                planner_rejected_inputs: b.planner_rejected,
                planner_last_error: b.last_plan_error.clone(),
                final_hold_s: (b.track.grasp.at.is_none() && b.track.fault.is_none())
                    .then(|| end_t - b.last_sent_s.unwrap_or(0.0)),
                planner_solve_ms_p50: percentile(&b.solve_ms, 0.5),
                planner_solve_ms_p95: percentile(&b.solve_ms, 0.95),
                planner_solve_ms_max: percentile(&b.solve_ms, 1.0),
                controller_rejected_inputs: st.rejected_inputs,
                controller_step_errors: st.step_errors,
                controller_limited_ticks: st.limited_ticks,
                controller_obstacles_dropped: st.obstacles_dropped,
                controller_perception_stale_ticks: st.perception_stale_ticks,
                controller_step_us_p50: percentile(&b.step_us, 0.5).unwrap_or(0.0),
                controller_step_us_max: percentile(&b.step_us, 1.0).unwrap_or(0.0),
                grasp_angle_first_rad: b.angles.first().map(|a| a.1).or(vanilla_angle),
                grasp_angle_final_rad: b.angles.last().map(|a| a.1).or(vanilla_angle),
                grasp_angle_variation_rad: variation,
                grasp_angle_series: b.angles.clone(),
                pick: b.hand.as_ref().map(|h| pick::result(scene, objects, h, k)),
                ..robot_result(model, scene, &b.ns, &b.track)
            }
        })
        .map(pick::success)
        .collect();
    let trace = bots.into_iter().map(|b| b.track.trace).collect();
    let end = RunEnd {
        t: end_t,
        people_stop,
        people_trace,
    };
    run_result(scene, mode, robots, trace, end, wall0)
}
