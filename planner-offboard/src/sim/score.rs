//! Ground truth of a run, one function for every way a scene is run: the in-process
//! simulator ([`super::run`]) and the DDS world process ([`super::dds`]) both keep one
//! [`Track`] per robot, feed it the robot's measured joint state each controller tick, and
//! score the tick with [`score_tick`]; [`robot_result`] and [`run_outcome`] turn the tracks
//! into the shared [`RunResult`] shape.
//!
//! Clearances use every collision sphere of the full robot model (not the inflated proxies
//! the robots publish to each other) against the exact shapes of the world — tables,
//! people, static spheres — and every sphere of every other robot. Each contact is also
//! classed once, at its first sample, by the safety benchmark's rule
//! ([`onset_cause`]): whether the robot caused it.

use super::result::{Hold, RobotResult, RunResult, Sample};
use super::run::Method;
use super::scenario::Scene;
use super::world::World;
use nalgebra::{Matrix3, SVector, Vector3};
use rgf_controller::kinematics::{self, Data};
use rgf_controller::model::Model;
use rgf_controller::safety::score::{onset_cause, stopping_time, Cause};
use serde::Serialize;
use std::collections::VecDeque;
use std::time::Instant;

/// Most contact onsets a robot's result lists (all are counted).
const MAX_ONSETS: usize = 20;
/// Measured velocities are kept this long for the stopping time at a motion change (s):
/// longer than any stopping time of the robot.
const HISTORY_S: f64 = 10.0;

/// One contact at its first sample: what a person reads to tell why it happened.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ContactOnset {
    /// When (s).
    pub t_s: f64,
    /// The robot's collision sphere (model index).
    pub sphere: usize,
    /// What it touched: `table k`, `sphere k`, `person k`, `robot k` (scene order).
    pub with: String,
    /// Its class (`rgf_controller::safety::score`).
    pub cause: Cause,
    /// The sphere's speed toward what it touched (m/s).
    pub own_speed_in_mps: f64,
    /// … and the other's toward the sphere (m/s).
    pub other_speed_in_mps: f64,
    /// A person's last motion change before it (set off, turned, stopped): how long before
    /// (s), and the robot's stopping time then (s).
    pub change: Option<(f64, f64)>,
}

/// One robot's ground truth over a run.
pub(crate) struct Track {
    /// Index of the robot's object in the scene.
    pub object: usize,
    /// Measured joint positions and velocities (model order).
    pub q: [f64; 9],
    /// … velocities.
    pub qd: [f64; 9],
    /// Forward kinematics of the full model at the measured state.
    pub kin: Data<9>,
    /// The subgoal the controller was last sent (position, rotation), if it has one.
    pub current: Option<([f64; 3], Matrix3<f64>)>,
    /// The task's phase this tick, if the robot runs one (for the trace).
    pub phase: Option<crate::task::Phase>,
    /// The robot's loop ended (a HAL fault, the process exited): why, and when (s).
    pub fault: Option<(String, f64)>,
    /// Grasped as commanded.
    pub grasp: Hold,
    /// The looser criterion: a valid grasp pose anywhere in the object's interval.
    pub any_pose: Hold,
    /// The per-tick trace (when kept).
    pub trace: Vec<Sample>,
    /// Smallest clearance to tables, other robots, other obstacles (m).
    pub min_c: [f64; 3],
    /// Contacts the robot caused ([`onset_cause`], counted once per contact).
    pub robot_caused: u64,
    /// Contacts it would have caused but for a person's motion change within its stopping
    /// time (`Cause::Unforeseen`).
    pub unforeseen: u64,
    /// The first [`MAX_ONSETS`] contacts, at their first sample.
    pub onsets: Vec<ContactOnset>,
    /// The reaction part of its stopping time (s).
    reaction_s: f64,
    /// Measured (time, velocities) of the last [`HISTORY_S`].
    history: VecDeque<(f64, [f64; 9])>,
    /// Per sphere–obstacle pair (`world.obstacles()` order), then per sphere pair with
    /// every other robot: whether the pair is in contact.
    in_contact: Vec<bool>,
    ee_len: f64,
    base_len: f64,
    last_ee: Option<Vector3<f64>>,
    last_base: Option<[f64; 2]>,
    moving_at: f64,
}

impl Track {
    /// A robot reaching for `object`, whose stopping time has a reaction part of
    /// `reaction_s` (`rgf_controller::safety::score::reaction_time`).
    pub fn new(model: &Model<9>, object: usize, reaction_s: f64) -> Self {
        Self {
            object,
            q: [0.0; 9],
            qd: [0.0; 9],
            kin: Data::new(model),
            current: None,
            phase: None,
            fault: None,
            grasp: Hold::default(),
            any_pose: Hold::default(),
            trace: Vec::new(),
            min_c: [f64::INFINITY; 3],
            robot_caused: 0,
            unforeseen: 0,
            onsets: Vec::new(),
            reaction_s,
            history: VecDeque::new(),
            in_contact: Vec::new(),
            ee_len: 0.0,
            base_len: 0.0,
            last_ee: None,
            last_base: None,
            moving_at: 0.0,
        }
    }

    /// Takes a measured state and runs forward kinematics of the full model at it.
    pub fn observe(&mut self, model: &Model<9>, q: [f64; 9], qd: [f64; 9]) {
        self.q = q;
        self.qd = qd;
        kinematics::forward(model, &mut self.kin, &SVector::from(q), &SVector::from(qd));
    }
}

/// What one scored tick says about the run.
pub(crate) struct TickScore {
    /// Every robot has grasped.
    pub all_grasped: bool,
    /// Some robot that has not grasped moved within the stall window.
    pub any_moving: bool,
}

/// Angle between column `col` of two rotations (rad).
pub(crate) fn angle_between(a: &Matrix3<f64>, b: &Matrix3<f64>, col: usize) -> f64 {
    a.column(col).dot(&b.column(col)).clamp(-1.0, 1.0).acos()
}

/// Every collision sphere's centre and world velocity.
fn sphere_motion(model: &Model<9>, kin: &Data<9>) -> Vec<(Vector3<f64>, Vector3<f64>)> {
    model
        .spheres()
        .iter()
        .map(|s| {
            let f = kin.frame(s.frame);
            let v = kinematics::point_velocity(kin, s.frame, &s.center);
            (f.position + f.rotation * s.center, v)
        })
        .collect()
}

impl Track {
    /// Records the state of contact `pair` this tick; at a contact's first sample, classes
    /// it (`onset`), counts it by class and keeps the first [`MAX_ONSETS`].
    fn contact(&mut self, pair: usize, inside: bool, onset: impl FnOnce(&Self) -> ContactOnset) {
        let was = std::mem::replace(&mut self.in_contact[pair], inside);
        if !inside || was {
            return;
        }
        let o = onset(self);
        match o.cause {
            Cause::Robot => self.robot_caused += 1,
            Cause::Unforeseen => self.unforeseen += 1,
            Cause::Obstacle => {}
        }
        if self.onsets.len() < MAX_ONSETS {
            self.onsets.push(o);
        }
    }

    /// The robot's stopping time at `tc` (s): from its velocities measured at the last
    /// tick at or before it (none kept: the reaction alone).
    fn stopping_at(&self, model: &Model<9>, tc: f64) -> f64 {
        self.history
            .iter()
            .rev()
            .find(|(ts, _)| *ts <= tc)
            .map_or(self.reaction_s, |(_, qd)| {
                stopping_time(model, qd, self.reaction_s)
            })
    }
}

/// Ground truth of one tick at `t` (s): clearances, the grasp check, paths, the trace.
pub(crate) fn score_tick(
    model: &Model<9>,
    scene: &Scene,
    world: &World,
    tracks: &mut [&mut Track],
    trace: bool,
    t: f64,
) -> TickScore {
    let succ = &scene.success;
    let ee_frame = model.ee_frame();
    let mut clear: Vec<f64> = vec![f64::INFINITY; tracks.len()];
    let motion: Vec<Vec<(Vector3<f64>, Vector3<f64>)>> = tracks
        .iter()
        .map(|b| sphere_motion(model, &b.kin))
        .collect();
    let radii: Vec<f64> = model.spheres().iter().map(|s| s.radius).collect();
    let (n_s, n_o, n_r) = (radii.len(), world.obstacles().count(), tracks.len());
    for b in tracks.iter_mut() {
        b.in_contact.resize(n_s * (n_o + n_r * n_s), false);
    }
    for i in 0..n_r {
        for j in i + 1..n_r {
            let mut m = f64::INFINITY;
            for (ka, ((pa, va), ra)) in motion[i].iter().zip(&radii).enumerate() {
                for (kb, ((pb, vb), rb)) in motion[j].iter().zip(&radii).enumerate() {
                    let gap = (pa - pb).norm() - ra - rb;
                    m = m.min(gap);
                    // Each robot judged with the other as the moving obstacle; n from b to a.
                    let n = (pa - pb).try_normalize(1e-12).unwrap_or_else(Vector3::z);
                    let (a_in, b_in) = (-n.dot(va), n.dot(vb));
                    let pair_i = n_s * n_o + (j * n_s + ka) * n_s + kb;
                    let pair_j = n_s * n_o + (i * n_s + kb) * n_s + ka;
                    let onset = |sphere, other: usize, own, theirs| ContactOnset {
                        t_s: t,
                        sphere,
                        with: format!("robot {other}"),
                        cause: onset_cause(true, own, theirs, None),
                        own_speed_in_mps: own,
                        other_speed_in_mps: theirs,
                        change: None,
                    };
                    tracks[i].contact(pair_i, gap < 0.0, |_| onset(ka, j, a_in, b_in));
                    tracks[j].contact(pair_j, gap < 0.0, |_| onset(kb, i, b_in, a_in));
                }
            }
            tracks[i].min_c[1] = tracks[i].min_c[1].min(m);
            tracks[j].min_c[1] = tracks[j].min_c[1].min(m);
            clear[i] = clear[i].min(m);
            clear[j] = clear[j].min(m);
        }
    }
    let n_t = world.tables.len();
    let mut any_moving = false;
    for (i, b) in tracks.iter_mut().enumerate() {
        b.history.push_back((t, b.qd));
        while b.history.front().is_some_and(|(ts, _)| *ts < t - HISTORY_S) {
            b.history.pop_front();
        }
        let (mut c_t, mut c_o) = (f64::INFINITY, f64::INFINITY);
        for (k, s) in model.spheres().iter().enumerate() {
            let (p, v) = motion[i][k];
            for (o_i, o) in world.obstacles().enumerate() {
                let d = o.shape.distance(&p);
                let gap = d.core - d.core_radius - s.radius;
                if o_i < n_t {
                    c_t = c_t.min(gap);
                } else {
                    c_o = c_o.min(gap);
                }
                let person = world.person_of(o_i).map(|k| &scene.people[k]);
                let (own_in, obst_in) = (-d.normal.dot(&v), d.normal.dot(&o.velocity));
                b.contact(k * n_o + o_i, gap < 0.0, |b| {
                    let change = person
                        .and_then(|p| p.last_change(t))
                        .map(|tc| (t - tc, b.stopping_at(model, tc)));
                    ContactOnset {
                        t_s: t,
                        sphere: k,
                        with: world.obstacle_name(o_i),
                        cause: onset_cause(person.is_some(), own_in, obst_in, change),
                        own_speed_in_mps: own_in,
                        other_speed_in_mps: obst_in,
                        change,
                    }
                });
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
        let bxy = [b.q[0], b.q[1]];
        if let Some(l) = b.last_base {
            b.base_len += (bxy[0] - l[0]).hypot(bxy[1] - l[1]);
        }
        b.last_ee = Some(ee);
        b.last_base = Some(bxy);
        let pos_ok = (ee - obj.position).norm() <= succ.position_tolerance_m;
        let tol = succ.angle_tolerance_rad;
        let align = angle_between(&rot, &obj.rotation, 0);
        let theta = angle_between(&rot, &obj.rotation, 2);
        let ori_ok = align <= tol && theta >= obj.angle[0] - tol && theta <= obj.angle[1] + tol;
        // Grasped as commanded: the tool's approach axis also within tolerance of the
        // subgoal it was sent (vanilla: the fixed candidate; RGF: the planner's grasp), so a
        // controller that drifts to some other pose is not credited with it.
        let as_sent = b
            .current
            .is_some_and(|(_, r)| angle_between(&rot, &r, 2) <= tol);
        b.any_pose.update(pos_ok && ori_ok, t, succ.hold_s);
        if b.grasp.at.is_none() {
            b.grasp.update(pos_ok && ori_ok && as_sent, t, succ.hold_s);
            let v_ee = b.kin.frame(ee_frame).velocity.norm();
            let v_base = b.qd[0].hypot(b.qd[1]);
            if v_ee > succ.stall_speed_mps || v_base > succ.stall_speed_mps {
                b.moving_at = t;
            }
            if t - b.moving_at < succ.stall_s && b.fault.is_none() {
                any_moving = true;
            }
        }
        if trace {
            b.trace.push(Sample {
                t,
                q: b.q,
                qd: b.qd,
                ee: ee.into(),
                ee_quat: rgf_controller::quat::from_rotation(&rot),
                subgoal: b.current.map(|c| c.0),
                subgoal_quat: b.current.map(|c| rgf_controller::quat::from_rotation(&c.1)),
                clearance: clear[i],
                phase: b.phase,
            });
        }
    }
    TickScore {
        all_grasped: tracks.iter().all(|b| b.grasp.at.is_some()),
        any_moving,
    }
}

/// A robot's result from its track: the outcome (1 grasped, −1 collision, −3 stopped by a
/// HAL fault, −2 not reached), the ground-truth metrics; the planner and controller
/// counters are left at zero for the caller, which knows where they come from.
pub(crate) fn robot_result(
    model: &Model<9>,
    scene: &Scene,
    namespace: &str,
    b: &Track,
) -> RobotResult {
    let ee_frame = model.ee_frame();
    let obj = &scene.objects[b.object];
    let min_all = b.min_c.iter().cloned().fold(f64::INFINITY, f64::min);
    let success = if min_all < 0.0 {
        -1
    } else if b.fault.is_some() {
        -3
    } else if b.grasp.at.is_some() {
        1
    } else {
        -2
    };
    RobotResult {
        namespace: namespace.to_string(),
        success,
        hal_fault: b.fault.as_ref().map(|f| f.0.clone()),
        hal_fault_s: b.fault.as_ref().map(|f| f.1),
        time_to_grasp_s: b.grasp.at,
        any_pose_grasp_s: b.any_pose.at,
        min_clearance_m: min_all,
        min_clearance_table_m: b.min_c[0],
        min_clearance_robots_m: b.min_c[1],
        min_clearance_obstacles_m: b.min_c[2],
        robot_caused_contacts: b.robot_caused,
        unforeseen_contacts: b.unforeseen,
        contact_onsets: b.onsets.clone(),
        ee_path_length_m: b.ee_len,
        base_path_length_m: b.base_len,
        final_position_error_m: (b.kin.frame_position(ee_frame) - obj.position).norm(),
        final_tool_angle_rad: angle_between(b.kin.frame_rotation(ee_frame), &obj.rotation, 2),
        ..RobotResult::default()
    }
}

/// How a run ended: when (s since the start), when the last person stopped, and the
/// people's trace.
pub(crate) struct RunEnd {
    pub t: f64,
    pub people_stop: Option<f64>,
    pub people_trace: Vec<Vec<[f64; 2]>>,
}

/// The run's result from its robots' results and traces.
pub(crate) fn run_result(
    scene: &Scene,
    mode: Method,
    robots: Vec<RobotResult>,
    trace: Vec<Vec<Sample>>,
    end: RunEnd,
    wall0: Instant,
) -> RunResult {
    RunResult {
        scenario: scene.name.clone(),
        mode,
        seed: scene.seed,
        success: run_outcome(&robots),
        sim_time_s: end.t,
        wall_time_s: wall0.elapsed().as_secs_f64(),
        people_stop_s: end.people_stop,
        robots,
        trace,
        people_trace: end.people_trace,
    }
}

/// The run's outcome from its robots': −1 if any collided, −3 if any was stopped by a HAL
/// fault, 1 if all grasped, −2 otherwise.
fn run_outcome(robots: &[RobotResult]) -> i32 {
    if robots.iter().any(|r| r.success == -1) {
        -1
    } else if robots.iter().any(|r| r.success == -3) {
        -3
    } else if robots.iter().all(|r| r.success == 1) {
        1
    } else {
        -2
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::scenario::Scenario;
    use rgf_controller::app::Setup;

    fn repo(p: &str) -> std::path::PathBuf {
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("..")
            .join(p)
    }

    /// The deployed setup and seed 1 of `table-far-side`: one table, one robot.
    fn table_scene() -> (Setup, Scene) {
        let setup = Setup::load(&repo("deploy/dinova/controller.toml")).unwrap();
        let sc = Scenario::load(&repo("deploy/scenarios/table-far-side.toml")).unwrap();
        (setup, sc.instantiate(1))
    }

    /// A robot placed so one of its model spheres overlaps the table is scored as a
    /// collision; moved clear, it is not. The clearance is checked against an independent
    /// computation: the distance from every sphere centre to the table box, by clamping.
    #[test]
    fn clearance_against_the_exact_table() {
        let (setup, scene) = table_scene();
        let model = &setup.model;
        let world = World::at(&scene, 0.0);
        let table = &scene.tables[0];
        let mut q = [0.0; 9];
        q[0] = table.center.x;
        q[1] = table.center.y; // the base under the table: inside it
        let mut inside_track = Track::new(model, 0, 0.1);
        inside_track.observe(model, q, [0.0; 9]);
        score_tick(model, &scene, &world, &mut [&mut inside_track], false, 0.0);
        let oracle = |kin: &Data<9>| {
            let r = table.rotation();
            model
                .spheres()
                .iter()
                .map(|s| {
                    let f = kin.frame(s.frame);
                    let c = f.position + f.rotation * s.center;
                    let local = r.transpose() * (c - table.center);
                    let out =
                        Vector3::from_fn(|i, _| (local[i].abs() - table.half_extents[i]).max(0.0));
                    out.norm() - s.radius
                })
                .fold(f64::INFINITY, f64::min)
        };
        let inside = oracle(&inside_track.kin);
        assert!(inside < 0.0, "the oracle sees the overlap: {inside}");
        assert!(inside_track.min_c[0] < 0.0);
        assert_eq!(robot_result(model, &scene, "r", &inside_track).success, -1);

        let mut far = q;
        far[0] = table.center.x + 5.0;
        let mut clear = Track::new(model, 0, 0.1);
        clear.observe(model, far, [0.0; 9]);
        score_tick(model, &scene, &world, &mut [&mut clear], false, 0.0);
        let expect = oracle(&clear.kin);
        assert!(expect > 0.0);
        assert!(
            (clear.min_c[0] - expect).abs() < 1e-9,
            "{} vs {expect}",
            clear.min_c[0]
        );
        assert_eq!(robot_result(model, &scene, "r", &clear).success, -2);
    }

    /// A robot driving into a person at 0.5 m/s, faster than the person's 0.2 m/s: robot-
    /// caused when the person has walked steadily for longer than the robot's stopping
    /// time; unforeseen when the person turned 0.1 s before (the stopping time is 0.1 s of
    /// reaction plus 0.5 s braking the base at 1 m/s²). Counted apart, listed as onsets.
    #[test]
    fn a_contact_after_a_persons_turn_within_the_stopping_time_is_unforeseen() {
        let (setup, mut scene) = table_scene();
        let model = &setup.model;
        let origin = scene.tables[0].center.xy() + nalgebra::Vector2::new(5.0, 3.0);
        let (x0, y) = (origin.x, origin.y);
        scene.people = vec![crate::sim::person::ScenePerson {
            path: vec![[x0, y], [x0 + 1.0, y]],
            closed: true,
            laps: 3.0,
            speed: 0.2,
            start_delay_s: 0.0,
            radius: 0.25,
            height: 1.75,
            shape: crate::sim::scenario::PersonShape::Capsule,
        }];
        // The person turns at x0 + 1 at t = 5 s.
        let contact_at = |t: f64| {
            let mut track = Track::new(model, 0, 0.1);
            let mut qd = [0.0; 9];
            qd[0] = 0.5;
            // A tick before, far from everything, at the same speed.
            let mut far = [0.0; 9];
            (far[0], far[1]) = (x0 - 10.0, y - 10.0);
            track.observe(model, far, qd);
            score_tick(
                model,
                &scene,
                &World::at(&scene, t - 0.2),
                &mut [&mut track],
                false,
                t - 0.2,
            );
            let (xy, _) = scene.people[0].at(t);
            let mut q = [0.0; 9];
            (q[0], q[1]) = (xy[0] - 0.2, xy[1]);
            track.observe(model, q, qd);
            score_tick(
                model,
                &scene,
                &World::at(&scene, t),
                &mut [&mut track],
                false,
                t,
            );
            track
        };
        let steady = contact_at(2.5);
        assert!(steady.robot_caused > 0 && steady.unforeseen == 0);
        let o = &steady.onsets[0];
        assert_eq!((o.with.as_str(), o.cause), ("person 0", Cause::Robot));
        assert!((o.change.unwrap().0 - 2.5).abs() < 1e-9, "{o:?}");
        let turned = contact_at(5.1);
        assert!(
            turned.unforeseen > 0 && turned.robot_caused == 0,
            "{:?}",
            turned.onsets
        );
        let o = &turned.onsets[0];
        assert_eq!(o.cause, Cause::Unforeseen);
        let (since, stop) = o.change.unwrap();
        assert!(
            (since - 0.1).abs() < 1e-9 && (stop - 0.6).abs() < 1e-9,
            "{o:?}"
        );
        let r = robot_result(model, &scene, "r", &turned);
        assert_eq!(
            (r.robot_caused_contacts, r.unforeseen_contacts),
            (0, turned.unforeseen)
        );
    }

    /// Who caused a contact: a robot driving into another at rest caused it, the one at
    /// rest did not; both are collisions. A robot inside the (static) table caused it.
    #[test]
    fn the_robot_that_drives_in_caused_the_contact() {
        let (setup, scene) = table_scene();
        let model = &setup.model;
        let world = World::at(&scene, 0.0);
        let table = &scene.tables[0];
        let mut q = [0.0; 9];
        (q[0], q[1]) = (table.center.x + 5.0, table.center.y);
        let mut at_rest = Track::new(model, 0, 0.1);
        at_rest.observe(model, q, [0.0; 9]);
        let (mut q_in, mut qd_in) = (q, [0.0; 9]);
        q_in[0] -= 0.3; // chassis spheres overlap
        qd_in[0] = 0.5; // driving toward the one at rest
        let mut driving = Track::new(model, 0, 0.1);
        driving.observe(model, q_in, qd_in);
        let mut caused = Vec::new();
        for t in [0.0, 0.04, 0.08] {
            let mut both = [&mut at_rest, &mut driving];
            score_tick(model, &scene, &world, &mut both, false, t);
            caused.push(driving.robot_caused);
        }
        assert!(at_rest.min_c[1] < 0.0 && driving.min_c[1] < 0.0);
        assert_eq!(at_rest.robot_caused, 0);
        assert!(caused[1] > 0, "{caused:?}");
        // Counted once per contact, not per tick: the third tick adds nothing.
        assert_eq!(caused[2], caused[1]);

        let mut under = q;
        (under[0], under[1]) = (table.center.x, table.center.y);
        let mut inside = Track::new(model, 0, 0.1);
        inside.observe(model, under, [0.0; 9]);
        score_tick(model, &scene, &world, &mut [&mut inside], false, 0.0);
        assert!(inside.robot_caused > 0);
    }
}
