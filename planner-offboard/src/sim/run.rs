//! One simulated run of a scene: every robot is a mock HAL (the real drivers over simulated
//! devices) driven by its own 25 Hz [`Controller`] (the RT loop's tick logic) and, in the
//! RGF modes, its own 10 Hz [`RecedingPlanner`]. Decentralized: a robot learns about the
//! others only from the collision spheres they publish (a coarse proxy set per robot,
//! with velocities), never from their plans. Time is simulated (20 ms grid), so a run is
//! deterministic for its seed and runs much faster than real time.
//!
//! Ground truth (for the metrics) uses every collision sphere of the robot model against
//! the exact shapes: table boxes, person capsules/spheres, static spheres and every sphere
//! of every other robot.

use super::scenario::{PersonShape, Scene};
use crate::problem::Obstacle as PlanObstacle;
use crate::receding::{GraspCandidate, PlannerConfig, RecedingPlanner, RobotState as PlanState};
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use rgf_controller::app::Setup;
use rgf_controller::fabrics::{Obstacle, Shape, MAX_OBSTACLES};
use rgf_controller::kinematics::{self, Data};
use rgf_controller::model::Model;
use rgf_controller::rt::{Controller, Input, ObstacleSet, Subgoal};
use rgf_hal::error::Error as _;
use rgf_hal::mock::MockRobot;
use rgf_hal::{Clock, Lifecycle, Robot, RobotState, SimClock, Time};
use serde::Serialize;
use std::time::{Duration, Instant};

/// How the controller's subgoal is chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Mode {
    /// Fabrics to the fixed grasp candidate (the subgoal is the candidate's pose).
    Vanilla,
    /// The planner adapts the grasp; the controller gets FK(q_T).
    Rgf,
    /// As `rgf`, but the controller is led through FK of the planned waypoints (a
    /// look-ahead carrot on the waypoint polyline), then to FK(q_T).
    RgfWaypoints,
}

impl Mode {
    /// Name as on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Vanilla => "vanilla",
            Mode::Rgf => "rgf",
            Mode::RgfWaypoints => "rgf-waypoints",
        }
    }
}

/// Simulator settings shared by every run.
#[derive(Debug, Clone)]
pub struct SimConfig {
    /// Planner problem template (angle interval is set per object).
    pub planner: PlannerConfig,
    /// Planner rate (Hz); must divide the 50 Hz simulation grid.
    pub planner_hz: f64,
    /// Look-ahead distance of `rgf-waypoints` (m).
    pub waypoint_lookahead_m: f64,
    /// Radius of another robot's chassis in the planner (m), centred on its chassis_link.
    pub planner_robot_chassis_r: f64,
    /// Radius of another robot's wrist in the planner (m), centred on its upper_wrist_link.
    pub planner_robot_wrist_r: f64,
    /// Keep the per-tick trace (plots, MCAP).
    pub trace: bool,
    /// The planner's speed-and-separation horizon (s, `[safety]` of planner.toml): people
    /// are planned around at their protective radius (see [`crate::separation`]).
    pub moving_obstacle_horizon_s: f64,
}

impl Default for SimConfig {
    fn default() -> Self {
        let mut planner = PlannerConfig::default();
        // One thread (deterministic multi-start order), iteration-bounded: the wall budget
        // (2 s) is far above any cycle seen (0.36 s at worst) so that it never binds and a
        // seed gives the same run on any machine and under any load. (At 150 ms it bound on
        // a few pathological cycles and deadlock-3 seed 54 succeeded or stalled depending on
        // the machine's load.)
        planner.settings.threads = 1;
        planner.settings.time_budget = Duration::from_millis(2000);
        planner.settings.max_iter = 30;
        Self {
            planner,
            planner_hz: 10.0,
            waypoint_lookahead_m: 0.3,
            planner_robot_chassis_r: 0.7,
            planner_robot_wrist_r: 0.2,
            trace: true,
            moving_obstacle_horizon_s: 0.0,
        }
    }
}

/// A coarse sphere a robot publishes about itself (bounding sphere of some of its model
/// spheres, in a link frame).
#[derive(Debug, Clone, Copy)]
pub struct Proxy {
    /// Frame index.
    pub frame: usize,
    /// Centre in the frame.
    pub center: Vector3<f64>,
    /// Radius.
    pub radius: f64,
}

/// The published sphere set: per link, the bounding sphere of its collision spheres; a
/// link whose bounding sphere is larger than 0.25 m is split in two along its longest axis.
pub fn proxy_spheres(model: &Model<9>) -> Vec<Proxy> {
    let mut frames: Vec<usize> = model.spheres().iter().map(|s| s.frame).collect();
    frames.dedup();
    let mut out = Vec::new();
    let bound = |idx: &[usize]| -> Proxy {
        let sp = model.spheres();
        let c = idx.iter().map(|&i| sp[i].center).sum::<Vector3<f64>>() / idx.len() as f64;
        let r = idx
            .iter()
            .map(|&i| (sp[i].center - c).norm() + sp[i].radius)
            .fold(0.0, f64::max);
        Proxy {
            frame: sp[idx[0]].frame,
            center: c,
            radius: r,
        }
    };
    for f in frames {
        let idx: Vec<usize> = (0..model.spheres().len())
            .filter(|&i| model.spheres()[i].frame == f)
            .collect();
        let b = bound(&idx);
        if b.radius > 0.25 && idx.len() >= 2 {
            let sp = model.spheres();
            let spread = |k: usize| {
                let v: Vec<f64> = idx.iter().map(|&i| sp[i].center[k]).collect();
                v.iter().cloned().fold(f64::MIN, f64::max)
                    - v.iter().cloned().fold(f64::MAX, f64::min)
            };
            let k = (0..3)
                .max_by(|&a, &b| spread(a).total_cmp(&spread(b)))
                .unwrap_or(0);
            let (lo, hi): (Vec<usize>, Vec<usize>) =
                idx.iter().partition(|&&i| sp[i].center[k] < b.center[k]);
            for part in [lo, hi] {
                if !part.is_empty() {
                    out.push(bound(&part));
                }
            }
        } else {
            out.push(b);
        }
    }
    out
}

/// One trace sample of one robot (one controller tick).
#[derive(Debug, Clone, Serialize)]
pub struct Sample {
    /// Time since start (s).
    pub t: f64,
    /// Joint positions.
    pub q: [f64; 9],
    /// Joint velocities.
    pub qd: [f64; 9],
    /// Tool-frame position.
    pub ee: [f64; 3],
    /// Tool-frame orientation [x, y, z, w].
    pub ee_quat: [f64; 4],
    /// Current subgoal position, if any.
    pub subgoal: Option<[f64; 3]>,
    /// Current subgoal orientation [x, y, z, w], if any.
    pub subgoal_quat: Option<[f64; 4]>,
    /// True clearance to the nearest thing (m).
    pub clearance: f64,
}

/// Per-robot outcome and metrics of a run.
#[derive(Debug, Clone, Serialize)]
pub struct RobotResult {
    /// Namespace.
    pub namespace: String,
    /// 1 grasped with clearance >= 0, -1 collision, -2 not reached / deadlock.
    pub success: i32,
    /// First time the grasp held, as commanded: tool at the object within the position
    /// tolerance, aligned, approach inside the object's interval and within the angle
    /// tolerance of the subgoal's approach (s).
    pub time_to_grasp_s: Option<f64>,
    /// First time a valid grasp pose held, whatever the subgoal (the approach anywhere in
    /// the object's interval): a controller that ends at the object in another pose than
    /// the one it was sent counts here but not as a success (s).
    pub any_pose_grasp_s: Option<f64>,
    /// Smallest true clearance to anything (m).
    pub min_clearance_m: f64,
    /// … to tables.
    pub min_clearance_table_m: f64,
    /// … to other robots.
    pub min_clearance_robots_m: f64,
    /// … to people and static spheres.
    pub min_clearance_obstacles_m: f64,
    /// Tool-frame path length (m).
    pub ee_path_length_m: f64,
    /// Base path length (m).
    pub base_path_length_m: f64,
    /// Final tool-to-grasp-point distance (m).
    pub final_position_error_m: f64,
    /// Final angle between the tool's approach axis and the candidate's (rad).
    pub final_tool_angle_rad: f64,
    /// Planner cycles run.
    pub planner_cycles: usize,
    /// Cycles without a solution (the previous subgoal was kept).
    pub planner_failures: usize,
    /// Planner solve wall time, median (ms).
    pub planner_solve_ms_p50: Option<f64>,
    /// … 95th percentile (ms).
    pub planner_solve_ms_p95: Option<f64>,
    /// … max (ms).
    pub planner_solve_ms_max: Option<f64>,
    /// Inputs the controller rejected.
    pub controller_rejected_inputs: u64,
    /// Fabric steps that failed (answered with a deceleration).
    pub controller_step_errors: u64,
    /// Controller tick wall time (fabric step + input checks), median (µs).
    pub controller_step_us_p50: f64,
    /// … max (µs).
    pub controller_step_us_max: f64,
    /// Approach angle of the subgoal w.r.t. the candidate at the first subgoal (rad).
    pub grasp_angle_first_rad: Option<f64>,
    /// … at the end (rad).
    pub grasp_angle_final_rad: Option<f64>,
    /// Total variation of the approach angle over the run (rad).
    pub grasp_angle_variation_rad: f64,
    /// (t, angle) at every planner cycle (rad); empty in batch results.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub grasp_angle_series: Vec<(f64, f64)>,
}

/// Everything a run produced.
#[derive(Debug, Clone, Serialize)]
pub struct RunResult {
    /// Scenario name.
    pub scenario: String,
    /// Mode.
    pub mode: Mode,
    /// Seed.
    pub seed: u64,
    /// 1 if every robot grasped, -1 if any collided, -2 otherwise.
    pub success: i32,
    /// Simulated time (s).
    pub sim_time_s: f64,
    /// Wall time (s).
    pub wall_time_s: f64,
    /// When the last person stopped (s), if any person.
    pub people_stop_s: Option<f64>,
    /// Per robot.
    pub robots: Vec<RobotResult>,
    /// Per-robot trace (not serialized).
    #[serde(skip)]
    pub trace: Vec<Vec<Sample>>,
    /// People positions [x, y] per robot-trace sample time (not serialized).
    #[serde(skip)]
    pub people_trace: Vec<Vec<[f64; 2]>>,
}

/// A condition that must hold for `hold_s` without a break; `at` is when it began to hold
/// that long (s), and once set it stays.
#[derive(Debug, Clone, Copy, Default)]
struct Hold {
    since: Option<f64>,
    at: Option<f64>,
}

impl Hold {
    fn update(&mut self, ok: bool, t: f64, hold_s: f64) {
        if self.at.is_some() {
            return;
        }
        if ok {
            let since = *self.since.get_or_insert(t);
            if t - since >= hold_s - 1e-9 {
                self.at = Some(since);
            }
        } else {
            self.since = None;
        }
    }
}

struct Bot {
    ns: String,
    hw: MockRobot,
    ctrl: Controller,
    planner: Option<RecedingPlanner>,
    kin: Data<9>,
    object: usize,
    state: RobotState,
    proxies: Vec<(Vector3<f64>, f64)>,
    proxy_vel: Vec<Vector3<f64>>,
    pending: Option<([f64; 3], Matrix3<f64>)>,
    current: Option<([f64; 3], Matrix3<f64>)>,
    seq: u64,
    /// Grasped as commanded.
    grasp: Hold,
    /// The looser criterion: a valid grasp pose anywhere in the object's interval.
    any_pose: Hold,
    trace: Vec<Sample>,
    solve_ms: Vec<f64>,
    step_us: Vec<f64>,
    cycles: usize,
    failures: usize,
    angles: Vec<(f64, f64)>,
    min_c: [f64; 3],
    ee_len: f64,
    base_len: f64,
    last_ee: Option<Vector3<f64>>,
    last_base: Option<[f64; 2]>,
    moving_at: f64,
}

fn quat_xyzw(r: &Matrix3<f64>) -> [f64; 4] {
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r));
    [q.i, q.j, q.k, q.w]
}

fn quat_wxyz(r: &Matrix3<f64>) -> [f64; 4] {
    let [x, y, z, w] = quat_xyzw(r);
    [w, x, y, z]
}

fn percentile(v: &[f64], p: f64) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let k = ((s.len() - 1) as f64 * p).round() as usize;
    Some(s[k])
}

/// Person obstacle shapes at a position.
fn person_shapes(
    p: &super::scenario::ScenePerson,
    xy: [f64; 2],
) -> Vec<(Shape, Vector3<f64>, f64)> {
    let r = p.radius;
    match p.shape {
        PersonShape::Capsule => vec![(
            Shape::Capsule {
                a: Vector3::new(xy[0], xy[1], r),
                b: Vector3::new(xy[0], xy[1], p.height - r),
                radius: r,
            },
            Vector3::new(xy[0], xy[1], 0.5 * p.height),
            r,
        )],
        PersonShape::Spheres => {
            let n = ((p.height - 2.0 * r) / r).ceil().max(0.0) as usize + 1;
            (0..n)
                .map(|k| {
                    let z = r + (p.height - 2.0 * r) * k as f64 / (n.max(2) - 1) as f64;
                    let c = Vector3::new(xy[0], xy[1], z);
                    (
                        Shape::Sphere {
                            center: c,
                            radius: r,
                        },
                        c,
                        r,
                    )
                })
                .collect()
        }
    }
}

/// Runs one scene.
pub fn run(
    setup: &Setup,
    proxies: &[Proxy],
    cfg: &SimConfig,
    scene: &Scene,
    mode: Mode,
) -> RunResult {
    let wall0 = Instant::now();
    let model = &setup.model;
    let ee_frame = model.ee_frame();
    let chassis = model.frame_index("chassis_link").expect("dinova model");
    let wrist = model.frame_index("upper_wrist_link").expect("dinova model");
    let dt_ctrl = 0.04;
    let ctrl_every = 2; // 20 ms grid
    let plan_every = ((50.0 / cfg.planner_hz).round() as u64).max(1);
    let succ = &scene.success;

    // Robots: own HAL (own seed, start pose), own controller, own planner.
    let mut t_start = Time::ZERO;
    let mut bots: Vec<Bot> = scene
        .robots
        .iter()
        .enumerate()
        .map(|(i, r)| {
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
            hw.configure(&mut clock).expect("mock configure");
            hw.activate(&mut clock).expect("mock activate");
            hw.base_mut().set_pose(r.start);
            t_start = t_start.max(clock.now());
            let planner = (mode != Mode::Vanilla).then(|| {
                let mut pc = cfg.planner.clone();
                pc.angle = scene.objects[r.object].angle;
                RecedingPlanner::dinova(pc).expect("embedded model")
            });
            Bot {
                ns: r.namespace.clone(),
                hw,
                ctrl: setup.controller(),
                planner,
                kin: Data::new(model),
                object: r.object,
                state: RobotState::default(),
                proxies: vec![(Vector3::zeros(), 0.0); proxies.len()],
                proxy_vel: vec![Vector3::zeros(); proxies.len()],
                pending: None,
                current: None,
                seq: 0,
                grasp: Hold::default(),
                any_pose: Hold::default(),
                trace: Vec::new(),
                solve_ms: Vec::new(),
                step_us: Vec::new(),
                cycles: 0,
                failures: 0,
                angles: Vec::new(),
                min_c: [f64::INFINITY; 3],
                ee_len: 0.0,
                base_len: 0.0,
                last_ee: None,
                last_base: None,
                moving_at: 0.0,
            }
        })
        .collect();
    let t0 = t_start + Duration::from_millis(40);
    // First reads: every robot's state and proxies are known before the first tick.
    for b in bots.iter_mut() {
        if let Ok(s) = b.hw.read(t0) {
            b.state = s;
        }
        update_proxies(model, proxies, b, 0.0);
    }
    let people_stop = scene
        .people
        .iter()
        .map(|p| p.stop_time())
        .fold(None, |a: Option<f64>, x| Some(a.map_or(x, |a| a.max(x))));
    let tables: Vec<Obstacle> = scene
        .tables
        .iter()
        .map(|t| {
            Obstacle::fixed(Shape::Box {
                center: t.center,
                rotation: t.rotation(),
                half_extents: t.half_extents,
            })
        })
        .collect();
    // Tables for the planner: spheres along the long axis at chassis height.
    let mut plan_tables: Vec<PlanObstacle> = Vec::new();
    for t in &scene.tables {
        let h = t.half_extents;
        let (long, short, axis) = if h.x >= h.y {
            (h.x, h.y, t.rotation().column(0).into_owned())
        } else {
            (h.y, h.x, t.rotation().column(1).into_owned())
        };
        // A stadium inset by 0.15 m on every side (the planner's 0.6 m chassis sphere
        // reaches 0.17 m beyond the real chassis front): radius short − 0.15, centres on
        // the long axis up to long − short from the middle (a square table is one sphere).
        let r = (short - 0.15).max(0.1);
        let span = (long - short).max(0.0);
        let n = if span > 0.0 {
            (2.0 * span / r).ceil() as usize + 1
        } else {
            1
        };
        for k in 0..n {
            let s = -span + 2.0 * span * k as f64 / (n - 1).max(1) as f64;
            let c = Vector3::new(t.center.x, t.center.y, 0.015) + axis * s;
            plan_tables.push(PlanObstacle {
                center: [c.x, c.y, c.z],
                radius: r,
            });
        }
    }
    let mut people_trace: Vec<Vec<[f64; 2]>> = Vec::new();
    let n_steps = (scene.duration_s * 50.0).round() as u64;
    let mut end_t = scene.duration_s;
    for step in 0..=n_steps {
        let t = step as f64 * 0.02;
        let now = t0 + Duration::from_millis(step * 20);
        let people: Vec<([f64; 2], [f64; 2])> = scene.people.iter().map(|p| p.at(t)).collect();

        // Planner cycles (10 Hz).
        if step % plan_every == 0 {
            for i in 0..bots.len() {
                if bots[i].grasp.at.is_some() {
                    continue;
                }
                let obj = &scene.objects[bots[i].object];
                match mode {
                    Mode::Vanilla => {
                        bots[i].pending = Some((obj.position.into(), obj.rotation));
                    }
                    Mode::Rgf | Mode::RgfWaypoints => {
                        let own = [bots[i].state.q[0], bots[i].state.q[1]];
                        let mut obs: Vec<PlanObstacle> = plan_tables.clone();
                        for (j, o) in bots.iter().enumerate() {
                            if j == i {
                                continue;
                            }
                            let c = o.kin.frame_position(chassis);
                            let w = o.kin.frame_position(wrist);
                            obs.push(PlanObstacle {
                                center: [c.x, c.y, c.z],
                                radius: cfg.planner_robot_chassis_r,
                            });
                            obs.push(PlanObstacle {
                                center: [w.x, w.y, w.z],
                                radius: cfg.planner_robot_wrist_r,
                            });
                        }
                        for (p, (xy, v)) in scene.people.iter().zip(&people) {
                            // Scenario values are validated finite: the radius exists.
                            let radius = crate::separation::protective_radius(
                                p.radius,
                                [v[0], v[1], 0.0],
                                cfg.moving_obstacle_horizon_s,
                            )
                            .unwrap_or(p.radius);
                            for z in [0.015, 0.5, 0.9] {
                                obs.push(PlanObstacle {
                                    center: [xy[0], xy[1], z],
                                    radius,
                                });
                            }
                        }
                        for (c, r) in &scene.spheres {
                            obs.push(PlanObstacle {
                                center: [c.x, c.y, c.z],
                                radius: *r,
                            });
                        }
                        let d = |o: &PlanObstacle| {
                            (o.center[0] - own[0]).hypot(o.center[1] - own[1]) - o.radius
                        };
                        obs.sort_by(|a, b| d(a).total_cmp(&d(b)));
                        obs.truncate(crate::problem::MAX_OBSTACLES);
                        let cand = GraspCandidate {
                            position: obj.position.into(),
                            orientation: obj.quat_xyzw(),
                        };
                        let q = bots[i].state.q;
                        let b = &mut bots[i];
                        let Some(planner) = b.planner.as_mut() else {
                            continue;
                        };
                        let w0 = Instant::now();
                        let res = planner.update(&PlanState { q }, &cand, &obs);
                        b.solve_ms.push(w0.elapsed().as_secs_f64() * 1e3);
                        b.cycles += 1;
                        match res {
                            Ok(sub) => {
                                let theta = sub
                                    .ee_rotation
                                    .column(2)
                                    .dot(&obj.rotation.column(2))
                                    .clamp(-1.0, 1.0)
                                    .acos();
                                b.angles.push((t, theta));
                                let mut target = (sub.ee_position.into(), sub.ee_rotation);
                                if mode == Mode::RgfWaypoints {
                                    let ee = *b.kin.frame_position(ee_frame);
                                    for wq in &sub.waypoints[1..] {
                                        kinematics::forward(
                                            model,
                                            &mut b.kin,
                                            &nalgebra::SVector::from(*wq),
                                            &nalgebra::SVector::zeros(),
                                        );
                                        let p = *b.kin.frame_position(ee_frame);
                                        if (p - ee).norm() >= cfg.waypoint_lookahead_m {
                                            target = (p.into(), *b.kin.frame_rotation(ee_frame));
                                            break;
                                        }
                                    }
                                    // Restore the kinematics of the measured state.
                                    kinematics::forward(
                                        model,
                                        &mut b.kin,
                                        &nalgebra::SVector::from(b.state.q),
                                        &nalgebra::SVector::from(b.state.qd),
                                    );
                                }
                                b.pending = Some(target);
                            }
                            Err(e) => {
                                if std::env::var_os("RGF_SIM_DEBUG").is_some() && b.failures == 0 {
                                    let p = planner.problem(&PlanState { q }, &cand, &obs);
                                    eprintln!(
                                        "{}: {e}\n{}",
                                        b.ns,
                                        serde_json::to_string(&p).unwrap_or_default()
                                    );
                                }
                                // As the planner node: no subgoal this cycle; the last one
                                // expires and the controller holds.
                                b.failures += 1;
                            }
                        }
                    }
                }
            }
        }

        if step % ctrl_every != 0 {
            continue;
        }
        // Controller ticks (25 Hz): the obstacle snapshot each robot sees.
        let mut world: Vec<Obstacle> = tables.clone();
        for (c, r) in &scene.spheres {
            world.push(Obstacle::fixed(Shape::Sphere {
                center: *c,
                radius: *r,
            }));
        }
        for (p, (xy, v)) in scene.people.iter().zip(&people) {
            for (shape, _, _) in person_shapes(p, *xy) {
                world.push(Obstacle {
                    shape,
                    velocity: Vector3::new(v[0], v[1], 0.0),
                    acceleration: Vector3::zeros(),
                });
            }
        }
        let published: Vec<Vec<Obstacle>> = bots
            .iter()
            .map(|b| {
                b.proxies
                    .iter()
                    .zip(&b.proxy_vel)
                    .map(|((c, r), v)| Obstacle {
                        shape: Shape::Sphere {
                            center: *c,
                            radius: *r,
                        },
                        velocity: *v,
                        acceleration: Vector3::zeros(),
                    })
                    .collect()
            })
            .collect();
        for i in 0..bots.len() {
            let b = &mut bots[i];
            let base = Vector3::new(b.state.q[0], b.state.q[1], 0.3);
            let mut obs: Vec<Obstacle> = world.clone();
            for (j, p) in published.iter().enumerate() {
                if j != i {
                    obs.extend_from_slice(p);
                }
            }
            if obs.len() > MAX_OBSTACLES {
                let d = |o: &Obstacle| o.shape.distance(&base).core;
                obs.sort_by(|a, b| d(a).total_cmp(&d(b)));
                obs.truncate(MAX_OBSTACLES);
            }
            let mut set = heapless::Vec::new();
            for o in obs {
                let _ = set.push(o);
            }
            b.ctrl.handle(
                now,
                Input::Obstacles(ObstacleSet {
                    stamp: now,
                    obstacles: set,
                }),
            );
            if let Some((p, r)) = b.pending.take() {
                b.seq += 1;
                let mut sg = Subgoal::at(b.seq, now, 0.5, p);
                sg.orientation = Some(quat_wxyz(&r));
                b.ctrl.handle(now, Input::Subgoal(sg));
                b.current = Some((p, r));
            }
            let read = b.hw.read(now).map_err(|e| e.kind());
            if let Ok(s) = &read {
                b.state = *s;
            }
            let w0 = Instant::now();
            let cmd = b.ctrl.tick(now, read.as_ref().map_err(|k| *k));
            b.step_us.push(w0.elapsed().as_secs_f64() * 1e6);
            let _ = b.hw.write(now, &cmd);
            update_proxies(model, proxies, b, dt_ctrl);
        }

        // Ground truth: clearances, grasp check, paths.
        let mut clear: Vec<f64> = vec![f64::INFINITY; bots.len()];
        let centers: Vec<Vec<Vector3<f64>>> =
            bots.iter().map(|b| sphere_centers(model, &b.kin)).collect();
        let radii: Vec<f64> = model.spheres().iter().map(|s| s.radius).collect();
        for i in 0..bots.len() {
            for j in i + 1..bots.len() {
                let mut m = f64::INFINITY;
                for (a, ra) in centers[i].iter().zip(&radii) {
                    for (bb, rb) in centers[j].iter().zip(&radii) {
                        m = m.min((a - bb).norm() - ra - rb);
                    }
                }
                bots[i].min_c[1] = bots[i].min_c[1].min(m);
                bots[j].min_c[1] = bots[j].min_c[1].min(m);
                clear[i] = clear[i].min(m);
                clear[j] = clear[j].min(m);
            }
        }
        let mut any_moving = false;
        for (i, b) in bots.iter_mut().enumerate() {
            // Instantaneous clearance to static things and people for the trace.
            let sp = &centers[i];
            let (mut c_t, mut c_o) = (f64::INFINITY, f64::INFINITY);
            for (k, s) in model.spheres().iter().enumerate() {
                for o in &tables {
                    let d = o.shape.distance(&sp[k]);
                    c_t = c_t.min(d.core - d.core_radius - s.radius);
                }
                for (p, (xy, _)) in scene.people.iter().zip(&people) {
                    for (shape, _, _) in person_shapes(p, *xy) {
                        let d = shape.distance(&sp[k]);
                        c_o = c_o.min(d.core - d.core_radius - s.radius);
                    }
                }
                for (c, r) in &scene.spheres {
                    c_o = c_o.min((sp[k] - c).norm() - r - s.radius);
                }
            }
            b.min_c[0] = b.min_c[0].min(c_t);
            b.min_c[2] = b.min_c[2].min(c_o);
            clear[i] = clear[i].min(c_t).min(c_o);
            let ee = *b.kin.frame_position(ee_frame);
            let rot = *b.kin.frame_rotation(ee_frame);
            let obj = &scene.objects[b.object];
            if let Some(l) = b.last_ee {
                b.ee_len += (ee - l).norm();
            }
            let bxy = [b.state.q[0], b.state.q[1]];
            if let Some(l) = b.last_base {
                b.base_len += (bxy[0] - l[0]).hypot(bxy[1] - l[1]);
            }
            b.last_ee = Some(ee);
            b.last_base = Some(bxy);
            let pos_ok = (ee - obj.position).norm() <= succ.position_tolerance_m;
            let tol = succ.angle_tolerance_rad;
            let align = rot
                .column(0)
                .dot(&obj.rotation.column(0))
                .clamp(-1.0, 1.0)
                .acos();
            let theta = rot
                .column(2)
                .dot(&obj.rotation.column(2))
                .clamp(-1.0, 1.0)
                .acos();
            let ori_ok = align <= tol && theta >= obj.angle[0] - tol && theta <= obj.angle[1] + tol;
            // Grasped as commanded: the tool's approach axis also within tolerance of the
            // subgoal it was sent (vanilla: the fixed candidate; RGF: the planner's grasp),
            // so a controller that drifts to some other pose is not credited with it.
            let as_sent = b.current.is_some_and(|(_, r)| {
                rot.column(2).dot(&r.column(2)).clamp(-1.0, 1.0).acos() <= tol
            });
            b.any_pose.update(pos_ok && ori_ok, t, succ.hold_s);
            if b.grasp.at.is_none() {
                b.grasp.update(pos_ok && ori_ok && as_sent, t, succ.hold_s);
                let v_ee = b.kin.frame(ee_frame).velocity.norm();
                let v_base = b.state.qd[0].hypot(b.state.qd[1]);
                if v_ee > succ.stall_speed_mps || v_base > succ.stall_speed_mps {
                    b.moving_at = t;
                }
                if t - b.moving_at < succ.stall_s {
                    any_moving = true;
                }
            }
            if cfg.trace {
                b.trace.push(Sample {
                    t,
                    q: b.state.q,
                    qd: b.state.qd,
                    ee: ee.into(),
                    ee_quat: quat_xyzw(&rot),
                    subgoal: b.current.map(|c| c.0),
                    subgoal_quat: b.current.map(|c| quat_xyzw(&c.1)),
                    clearance: clear[i],
                });
            }
        }
        if cfg.trace {
            people_trace.push(people.iter().map(|p| p.0).collect());
        }
        let all_done = bots.iter().all(|b| b.grasp.at.is_some());
        // A robot waiting for a person is not stalled: its stall clock starts when the
        // last person stops.
        let people_still = people_stop.is_none_or(|s| t >= s + succ.stall_s);
        if all_done || (!any_moving && people_still) {
            end_t = t;
            break;
        }
    }

    let robots: Vec<RobotResult> = bots
        .iter()
        .map(|b| {
            let obj = &scene.objects[b.object];
            let min_all = b.min_c.iter().cloned().fold(f64::INFINITY, f64::min);
            let success = if min_all < 0.0 {
                -1
            } else if b.grasp.at.is_some() {
                1
            } else {
                -2
            };
            let variation = b.angles.windows(2).map(|w| (w[1].1 - w[0].1).abs()).sum();
            RobotResult {
                namespace: b.ns.clone(),
                success,
                time_to_grasp_s: b.grasp.at,
                any_pose_grasp_s: b.any_pose.at,
                min_clearance_m: min_all,
                min_clearance_table_m: b.min_c[0],
                min_clearance_robots_m: b.min_c[1],
                min_clearance_obstacles_m: b.min_c[2],
                ee_path_length_m: b.ee_len,
                base_path_length_m: b.base_len,
                final_position_error_m: (b.kin.frame_position(ee_frame) - obj.position).norm(),
                final_tool_angle_rad: b
                    .kin
                    .frame_rotation(ee_frame)
                    .column(2)
                    .dot(&obj.rotation.column(2))
                    .clamp(-1.0, 1.0)
                    .acos(),
                planner_cycles: b.cycles,
                planner_failures: b.failures,
                planner_solve_ms_p50: percentile(&b.solve_ms, 0.5),
                planner_solve_ms_p95: percentile(&b.solve_ms, 0.95),
                planner_solve_ms_max: percentile(&b.solve_ms, 1.0),
                controller_rejected_inputs: b.ctrl.stats.rejected_inputs,
                controller_step_errors: b.ctrl.stats.step_errors,
                controller_step_us_p50: percentile(&b.step_us, 0.5).unwrap_or(0.0),
                controller_step_us_max: percentile(&b.step_us, 1.0).unwrap_or(0.0),
                grasp_angle_first_rad: b
                    .angles
                    .first()
                    .map(|a| a.1)
                    .or((mode == Mode::Vanilla).then_some(0.0)),
                grasp_angle_final_rad: b
                    .angles
                    .last()
                    .map(|a| a.1)
                    .or((mode == Mode::Vanilla).then_some(0.0)),
                grasp_angle_variation_rad: variation,
                grasp_angle_series: b.angles.clone(),
            }
        })
        .collect();
    let success = if robots.iter().any(|r| r.success == -1) {
        -1
    } else if robots.iter().all(|r| r.success == 1) {
        1
    } else {
        -2
    };
    RunResult {
        scenario: scene.name.clone(),
        mode,
        seed: scene.seed,
        success,
        sim_time_s: end_t,
        wall_time_s: wall0.elapsed().as_secs_f64(),
        people_stop_s: people_stop,
        robots,
        trace: bots.into_iter().map(|b| b.trace).collect(),
        people_trace,
    }
}

fn sphere_centers(model: &Model<9>, kin: &Data<9>) -> Vec<Vector3<f64>> {
    model
        .spheres()
        .iter()
        .map(|s| {
            let f = kin.frame(s.frame);
            f.position + f.rotation * s.center
        })
        .collect()
}

/// Recomputes a robot's kinematics at its measured state and its published spheres
/// (velocity by finite difference over `dt`; 0 on the first call).
fn update_proxies(model: &Model<9>, proxies: &[Proxy], b: &mut Bot, dt: f64) {
    kinematics::forward(
        model,
        &mut b.kin,
        &nalgebra::SVector::from(b.state.q),
        &nalgebra::SVector::from(b.state.qd),
    );
    for (k, p) in proxies.iter().enumerate() {
        let f = b.kin.frame(p.frame);
        let c = f.position + f.rotation * p.center;
        b.proxy_vel[k] = if dt > 0.0 {
            (c - b.proxies[k].0) / dt
        } else {
            Vector3::zeros()
        };
        b.proxies[k] = (c, p.radius);
    }
}
