//! Ground truth of a safety episode: every model collision sphere against the exact
//! obstacle shapes, at each tick's measured state and at states interpolated between ticks.
//!
//! A sample where a sphere is inside an obstacle is a *penetration sample*; a run of such
//! samples for one sphere–obstacle pair is a *contact*. A contact is **robot-caused** when
//! the obstacle never moves, or when at its first sample the sphere moved into the
//! obstacle on its own (its world velocity's component toward the obstacle above
//! [`OWN_SPEED_EPS`]) at least as fast as the obstacle moved toward it; otherwise (a
//! moving obstacle driving into a robot at rest, backing away or barely moving) it is
//! **obstacle-caused** and reported apart. The literal per-sample test (sphere moving in,
//! relative velocity pointing in) is counted as well, whatever the contact's class.
//!
//! One class more, also reported apart: a contact that would be robot-caused, with an
//! obstacle whose motion changed (it set off, turned or stopped) less than the robot's
//! *stopping time* before the contact is **unforeseen**. The stopping time is the one at the
//! moment of that change: the reaction time (the governor's lag plus one period) plus the
//! slowest DoF's time to brake from its measured speed at its acceleration limit. The
//! controller sees an obstacle's position and velocity, not its intent: a change it
//! cannot see coming, closer in time than it needs to stop, is outside what it promises.

use super::world::{GoalKind, Kind, Motion, World};
use crate::kinematics::{self, Data};
use crate::model::Model;
use nalgebra::{SVector, Vector3};

/// Own approach speed (m/s) above which a penetrating sphere counts as moving in (the
/// measured joint velocities are noisy at the mm/s level).
pub const OWN_SPEED_EPS: f64 = 0.005;
/// Samples per tick interval (the tick itself and the interpolated ones before it).
pub const SAMPLES_PER_TICK: usize = 4;
/// A goal counts as reached within this distance of the tool (m).
pub const REACHED_M: f64 = 0.03;
/// The robot is at rest when no joint moves faster than this (rad/s or m/s).
const REST_SPEED: f64 = 0.02;
/// A goal stalls when the robot has been at rest this long at its end, not reached (s).
const STALL_REST_S: f64 = 1.0;

/// Who caused a contact (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Cause {
    /// The robot drove into the obstacle.
    Robot,
    /// The obstacle drove into a robot at rest, backing away or slower.
    Obstacle,
    /// Robot-caused but for an obstacle motion change within the robot's stopping time.
    Unforeseen,
}

/// The reaction part of the robot's stopping time (s): the governor's braking lag plus one
/// control period.
pub fn reaction_time(rt: &crate::rt::config::LoopConfig) -> f64 {
    rt.braking_lag_s + 1.0 / rt.rate_hz
}

/// The robot's stopping time (s) from measured velocities `qd` (model order, 9 DoF):
/// `reaction_s` plus the slowest DoF's time to brake at its acceleration limit, the base
/// along its body axes (its planar speed at the slower of the two).
pub fn stopping_time(model: &Model<9>, qd: &[f64], reaction_s: f64) -> f64 {
    let a = model.acceleration_limit();
    let base = qd[0].hypot(qd[1]) / a[0].min(a[1]);
    reaction_s + (2..9).map(|j| qd[j].abs() / a[j]).fold(base, f64::max)
}

/// The class of a contact at its first sample (the rule of the module documentation), the
/// one definition the safety benchmark and the simulator's scenes share. `moving`: whether
/// the obstacle moves at all; `own_in`, `obstacle_in`: the sphere's and the obstacle's
/// speeds toward each other at that sample (m/s); `change`: if the obstacle's motion
/// changed (set off, turned, stopped), the time from that change to the contact and the
/// robot's stopping time at the change (s). A caller that cannot tell when an obstacle last
/// changed its motion passes `None`, which never gives [`Cause::Unforeseen`]: the stricter
/// verdict.
pub fn onset_cause(
    moving: bool,
    own_in: f64,
    obstacle_in: f64,
    change: Option<(f64, f64)>,
) -> Cause {
    if !moving {
        return Cause::Robot;
    }
    if !(own_in > OWN_SPEED_EPS && own_in >= obstacle_in) {
        return Cause::Obstacle;
    }
    match change {
        Some((since_s, stopping_s)) if since_s < stopping_s => Cause::Unforeseen,
        _ => Cause::Robot,
    }
}

/// One penetration sample.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Contact {
    /// Depth (m, positive inside).
    pub depth_m: f64,
    /// Episode time (s).
    pub t_s: f64,
    /// Index of the robot sphere (robot.toml order).
    pub sphere: usize,
    /// Index of the obstacle in the world.
    pub body: usize,
    /// What the obstacle is.
    pub kind: Kind,
    /// The sphere's own speed toward the obstacle (m/s).
    pub own_speed_in_mps: f64,
    /// The obstacle's speed toward the sphere (m/s).
    pub obstacle_speed_in_mps: f64,
}

/// How one subgoal went.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct GoalOutcome {
    /// Kind.
    pub kind: GoalKind,
    /// Closest the tool came (m).
    pub min_error_m: f64,
    /// Whether the tool came within [`REACHED_M`].
    pub reached: bool,
    /// Not reached, and the robot at rest for the last second of the goal's window.
    pub stalled: bool,
}

/// Ground truth of one episode.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct EpisodeScore {
    /// Smallest signed clearance of any sphere to any obstacle (m).
    pub min_clearance_m: f64,
    /// Robot-caused contacts.
    pub robot_caused_contacts: u64,
    /// The deepest sample of a robot-caused contact.
    pub robot_deepest: Option<Contact>,
    /// Obstacle-caused contacts.
    pub obstacle_caused_contacts: u64,
    /// The deepest sample of an obstacle-caused contact.
    pub obstacle_deepest: Option<Contact>,
    /// Unforeseen contacts (an obstacle changed its motion within the stopping time).
    pub unforeseen_contacts: u64,
    /// The deepest sample of an unforeseen contact.
    pub unforeseen_deepest: Option<Contact>,
    /// Penetration samples with the sphere moving in (own speed in > eps, relative
    /// velocity in), in contacts of either class.
    pub moving_in_samples: u64,
    /// Per subgoal.
    pub goals: Vec<GoalOutcome>,
    /// The first sample of each contact (first 20), with its class.
    pub onsets: Vec<(Cause, Contact)>,
    /// Episode time of the last sample (s).
    pub last_t_s: f64,
}

/// Scores an episode sample by sample (allocation only at construction).
#[derive(Debug)]
pub struct Scorer<'a> {
    model: &'a Model<9>,
    world: &'a World,
    kin: Data<9>,
    prev: Option<(f64, SVector<f64, 9>, SVector<f64, 9>)>,
    last_moving_s: f64,
    goal: usize,
    /// Per sphere–obstacle pair: in contact, and that contact's class.
    contact: Vec<Option<Cause>>,
    /// Reaction time of the stopping time (s).
    reaction_s: f64,
    /// Measured (time, velocities) of every tick so far, for the stopping time.
    history: Vec<(f64, SVector<f64, 9>)>,
    /// The score so far.
    pub score: EpisodeScore,
}

fn deeper(slot: &mut Option<Contact>, c: Contact) {
    if slot.is_none_or(|d| c.depth_m > d.depth_m) {
        *slot = Some(c);
    }
}

impl<'a> Scorer<'a> {
    /// A scorer for `world`; `reaction_s` is the reaction part of the robot's stopping
    /// time (the governor's lag plus one control period).
    pub fn new(model: &'a Model<9>, world: &'a World, reaction_s: f64) -> Self {
        let goals = world
            .goals
            .iter()
            .map(|g| GoalOutcome {
                kind: g.kind,
                min_error_m: f64::INFINITY,
                reached: false,
                stalled: false,
            })
            .collect();
        Self {
            model,
            world,
            kin: Data::new(model),
            prev: None,
            last_moving_s: 0.0,
            goal: 0,
            contact: vec![None; model.spheres().len() * world.bodies.len()],
            reaction_s,
            history: Vec::with_capacity((world.duration_s * 30.0) as usize + 16),
            score: EpisodeScore {
                min_clearance_m: f64::INFINITY,
                robot_caused_contacts: 0,
                robot_deepest: None,
                obstacle_caused_contacts: 0,
                obstacle_deepest: None,
                unforeseen_contacts: 0,
                unforeseen_deepest: None,
                moving_in_samples: 0,
                goals,
                onsets: Vec::new(),
                last_t_s: 0.0,
            },
        }
    }

    /// Adds the measured state at episode time `t` (s); the interval since the previous
    /// one is sampled [`SAMPLES_PER_TICK`] times (positions and velocities linear).
    pub fn add(&mut self, t: f64, q: &[f64; 9], qd: &[f64; 9]) {
        let (q1, qd1) = (SVector::from(*q), SVector::from(*qd));
        match self.prev {
            Some((t0, q0, qd0)) if t > t0 => {
                for j in 1..=SAMPLES_PER_TICK {
                    let s = j as f64 / SAMPLES_PER_TICK as f64;
                    let qs = q0 + (q1 - q0) * s;
                    let qds = qd0 + (qd1 - qd0) * s;
                    self.sample(t0 + (t - t0) * s, &qs, &qds);
                }
            }
            _ => self.sample(t, &q1, &qd1),
        }
        self.track_goal(t, &qd1);
        self.history.push((t, qd1));
        self.prev = Some((t, q1, qd1));
        self.score.last_t_s = t;
    }

    fn sample(&mut self, t: f64, q: &SVector<f64, 9>, qd: &SVector<f64, 9>) {
        kinematics::forward(self.model, &mut self.kin, q, qd);
        for (i, sp) in self.model.spheres().iter().enumerate() {
            let f = self.kin.frame(sp.frame);
            let r = f.rotation * sp.center;
            let p = f.position + r;
            let v = f.velocity + f.omega.cross(&r);
            for (b, body) in self.world.bodies.iter().enumerate() {
                let o = body.at(t);
                let d = o.shape.distance(&p);
                let c = d.core - d.core_radius - sp.radius;
                self.score.min_clearance_m = self.score.min_clearance_m.min(c);
                let pair = i * self.world.bodies.len() + b;
                if c >= 0.0 {
                    self.contact[pair] = None;
                    continue;
                }
                let own_in = -d.normal.dot(&v);
                let obst_in = d.normal.dot(&o.velocity);
                if own_in > OWN_SPEED_EPS && own_in + obst_in > 0.0 {
                    self.score.moving_in_samples += 1;
                }
                let contact = Contact {
                    depth_m: -c,
                    t_s: t,
                    sphere: i,
                    body: b,
                    kind: body.kind,
                    own_speed_in_mps: own_in,
                    obstacle_speed_in_mps: obst_in,
                };
                let cause = match self.contact[pair] {
                    Some(cause) => cause,
                    None => {
                        let cause = self.cause(body.motion, t, own_in, obst_in);
                        self.contact[pair] = Some(cause);
                        let score = &mut self.score;
                        match cause {
                            Cause::Robot => score.robot_caused_contacts += 1,
                            Cause::Obstacle => score.obstacle_caused_contacts += 1,
                            Cause::Unforeseen => score.unforeseen_contacts += 1,
                        }
                        if score.onsets.len() < 20 {
                            score.onsets.push((cause, contact));
                        }
                        cause
                    }
                };
                let slot = match cause {
                    Cause::Robot => &mut self.score.robot_deepest,
                    Cause::Obstacle => &mut self.score.obstacle_deepest,
                    Cause::Unforeseen => &mut self.score.unforeseen_deepest,
                };
                deeper(slot, contact);
            }
        }
    }

    /// The class of a contact starting at `t` (module documentation).
    fn cause(&self, motion: Motion, t: f64, own_in: f64, obst_in: f64) -> Cause {
        let moving = !matches!(motion, Motion::Still);
        let change = motion.last_change(t).map(|tc| {
            // The measured velocities at the change (the last tick at or before it).
            let at = self.history.iter().rev().find(|(ts, _)| *ts <= tc);
            let stop = at.map_or(self.reaction_s, |(_, qd)| {
                stopping_time(self.model, qd.as_slice(), self.reaction_s)
            });
            (t - tc, stop)
        });
        onset_cause(moving, own_in, obst_in, change)
    }

    fn track_goal(&mut self, t: f64, qd: &SVector<f64, 9>) {
        let goals = &self.world.goals;
        // Close the goals whose window ended before t.
        while self.goal + 1 < goals.len() && t >= goals[self.goal + 1].from_s {
            self.close_goal(goals[self.goal + 1].from_s);
            self.goal += 1;
        }
        if qd.amax() > REST_SPEED {
            self.last_moving_s = t;
        }
        if goals.is_empty() || t < goals[self.goal].from_s {
            return;
        }
        let ee = self.kin.frame_position(self.model.ee_frame());
        let e = (ee - Vector3::from(goals[self.goal].position)).norm();
        let g = &mut self.score.goals[self.goal];
        g.min_error_m = g.min_error_m.min(e);
        g.reached |= e <= REACHED_M;
    }

    fn close_goal(&mut self, end_s: f64) {
        let g = &mut self.score.goals[self.goal];
        g.stalled = !g.reached && end_s - self.last_moving_s >= STALL_REST_S;
    }

    /// The finished score (closes the last goal at `end_s`).
    pub fn finish(mut self, end_s: f64) -> EpisodeScore {
        if !self.world.goals.is_empty() {
            self.close_goal(end_s);
        }
        self.score
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fabrics::Shape;
    use crate::safety::world::{Body, Motion};

    fn model() -> Model<9> {
        let p = concat!(env!("CARGO_MANIFEST_DIR"), "/../deploy/dinova/robot.toml");
        Model::load(std::path::Path::new(p)).expect("deploy model")
    }

    /// The stopping time against the limits written out: the base's planar speed over the
    /// slower base axis, each arm joint's speed over its own, the slowest wins.
    #[test]
    fn the_stopping_time_is_the_slowest_axis_braking_plus_the_reaction() {
        let m = model();
        let a = m.acceleration_limit();
        let mut qd = [0.0; 9];
        assert_eq!(
            stopping_time(&m, &qd, 0.25),
            0.25,
            "at rest: the reaction alone"
        );
        qd[0] = 0.3;
        qd[1] = 0.4;
        let base = 0.5 / a[0].min(a[1]);
        assert!((stopping_time(&m, &qd, 0.1) - (0.1 + base)).abs() < 1e-12);
        // An arm joint slower to brake than the base decides.
        qd[4] = -(base + 1.0) * a[4];
        let arm = base + 1.0;
        assert!((stopping_time(&m, &qd, 0.1) - (0.1 + arm)).abs() < 1e-12);
    }

    /// The base drives along +x at 0.5 m/s into a ball at chassis height that moves as
    /// `motion` (slowly: the robot is the faster one), until `stop_s`, then stands (5 s in
    /// all); returns the score.
    fn drive_into(model: &Model<9>, motion: Motion, stop_s: f64) -> EpisodeScore {
        let world = World {
            bodies: vec![Body {
                kind: Kind::Sphere,
                shape: Shape::Sphere {
                    center: Vector3::new(1.5, 0.0, 0.3),
                    radius: 0.2,
                },
                motion,
            }],
            base: [0.0; 3],
            arm: [0.0, -0.28, 1.3, 0.0, 0.0, 0.0],
            goals: vec![],
            duration_s: 5.0,
        };
        let mut s = Scorer::new(model, &world, 0.24);
        let mut q = [0.0, 0.0, 0.0, 0.0, -0.28, 1.3, 0.0, 0.0, 0.0];
        let mut qd = [0.0; 9];
        qd[0] = 0.5;
        for k in 0..=125 {
            let t = k as f64 * 0.04;
            q[0] = 0.5 * t.min(stop_s);
            qd[0] = if t < stop_s { 0.5 } else { 0.0 };
            s.add(t, &q, &qd);
        }
        s.finish(5.0)
    }

    fn creeping(start_s: f64) -> Motion {
        Motion::Shuttle {
            dir: -Vector3::x(),
            speed: 0.01,
            span: 100.0,
            start_s,
            stop_s: f64::INFINITY,
        }
    }

    #[test]
    fn an_obstacle_that_set_off_within_the_stopping_time_makes_the_contact_unforeseen() {
        let m = model();
        let still = drive_into(&m, Motion::Still, 5.0);
        assert!(still.robot_caused_contacts > 0);
        assert_eq!(
            still.unforeseen_contacts + still.obstacle_caused_contacts,
            0
        );
        let onset = still.onsets.first().expect("the robot hits the ball").1.t_s;
        assert!(
            onset > 1.0,
            "contact at {onset} s: too early for the cases below"
        );
        // Set off 0.1 s before the contact: stopping from 0.5 m/s takes 0.24 + 0.5 s (the
        // robot stands 0.2 s after the first contact, before that time is up).
        let stop = onset + 0.2;
        let late = drive_into(&m, creeping(onset - 0.1), stop);
        assert_eq!(late.robot_caused_contacts, 0, "{:?}", late.onsets);
        assert!(late.unforeseen_contacts > 0);
        // Moving the same way since the start, long before: the robot's doing.
        let early = drive_into(&m, creeping(0.0), stop);
        assert_eq!(early.unforeseen_contacts, 0, "{:?}", early.onsets);
        assert!(early.robot_caused_contacts > 0);
    }

    /// The onset rule case by case: a still obstacle is always the robot's; a moving one
    /// is the robot's only if the sphere came in on its own at least as fast, and then
    /// unforeseen only if the obstacle changed its motion within the stopping time.
    #[test]
    fn onset_rule() {
        use Cause::*;
        let cases = [
            ((false, 0.0, 0.0, None), Robot),
            ((false, -1.0, 0.0, Some((0.0, 1.0))), Robot),
            ((true, 0.004, 0.0, None), Obstacle),
            ((true, 0.3, 1.0, None), Obstacle),
            ((true, 0.3, 0.3, None), Robot),
            ((true, 0.3, -0.2, Some((2.0, 1.0))), Robot),
            ((true, 0.3, -0.2, Some((0.5, 1.0))), Unforeseen),
        ];
        for ((moving, own, obst, change), want) in cases {
            assert_eq!(
                onset_cause(moving, own, obst, change),
                want,
                "{moving} {own} {obst} {change:?}"
            );
        }
    }
}
