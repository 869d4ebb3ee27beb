//! The per-tick logic of the real-time loop, separate from timing and I/O so it can be
//! tested tick by tick: inputs are validated and applied, watchdogs decide the mode, the
//! fabric computes the command, and every fault ends in a controlled stop.

use super::config::{InputConfig, LoopConfig};
use super::governor::{Governor, GovernorConfig};
use super::gripper::GripperLane;
use super::input::{check_obstacles, check_subgoal, Input, InputLimits, Subgoal};
use super::limits::CommandLimits;
use super::operator::{HaltCause, OperatorGate};
use super::sources::ObstacleSources;
use super::stats::LoopStats;
use crate::fabrics::{
    self, Command, Fabric, FabricData, Goal, Obstacles, State, StepError, Touchable,
};
use crate::kinematics::{self, Data};
use crate::model::Model;
use nalgebra::SVector;
use rgf_hal::{ErrorKind, Gripper, GripperState, RobotState, Time, ROBOT_DOF};

type V9 = SVector<f64, ROBOT_DOF>;

/// What the loop is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Tracking a fresh subgoal.
    Running,
    /// No fresh subgoal: the fabric without attractor damps the robot to rest, still
    /// avoiding obstacles.
    Holding,
    /// Decelerating to zero at the acceleration limits.
    Stopping,
    /// At rest, commanding zero.
    Stopped,
    /// Halted by an operator input (e-stop, heartbeat lost, arm fault, pause): ramping to
    /// zero at the acceleration limits, then zero, until resumed.
    Halted,
}

/// Why the loop stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopReason {
    /// The requested duration elapsed.
    Duration,
    /// A stop was requested (signal, `Input::Stop`).
    Requested,
    /// The HAL failed to read or write.
    Hal(ErrorKind),
    /// The gripper driver failed (a latched gripper fault, [`super::gripper`]).
    Gripper(ErrorKind),
    /// The robot state was older than `loop.state_timeout_s`.
    StaleState,
    /// The robot state held NaN or ±∞.
    BadState,
}

impl core::fmt::Display for StopReason {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            StopReason::Duration => write!(f, "duration"),
            StopReason::Requested => write!(f, "requested"),
            StopReason::Hal(k) => write!(f, "hal: {k}"),
            StopReason::Gripper(k) => write!(f, "gripper: {k}"),
            StopReason::StaleState => write!(f, "stale robot state"),
            StopReason::BadState => write!(f, "non-finite robot state"),
        }
    }
}

/// The controller: model, fabric, workspace and watchdog state. Built once (may
/// allocate); every method called per tick is allocation-free.
#[derive(Debug)]
pub struct Controller {
    /// The robot model.
    pub model: Model<ROBOT_DOF>,
    /// The fabric.
    pub fabric: Fabric,
    /// The fabric workspace. With `substeps` > 1 its kinematics are those of the last
    /// substep (a state predicted up to one period ahead); clearance and active leaves are
    /// restored to the first, measured, step. Use [`Controller::ee_position`] for the tool.
    pub data: FabricData<ROBOT_DOF>,
    cfg: LoopConfig,
    input_limits: InputLimits,
    subgoal: Option<(Subgoal, Time)>,
    last_seq: Option<u64>,
    /// Every source's latest snapshot, aged and merged into `obstacles` each tick.
    sources: ObstacleSources,
    /// The merged set the fabric and governor see this tick.
    obstacles: Obstacles,
    /// The merged obstacles the hand may touch: those the subgoal's touch exempts
    /// (`fabrics/touch.rs`), while that subgoal is fresh. Once it expires the hand avoids
    /// them again; a hand still at one then meets a static obstacle it is inside, which
    /// the governor answers by braking (the robot holds where it is).
    touch: Touchable,
    obstacles_required: bool,
    limits: CommandLimits,
    mode: Mode,
    stop_reason: Option<StopReason>,
    cmd: V9,
    last_q: V9,
    /// Statistics.
    pub stats: LoopStats,
    /// Last fabric error, if any.
    pub last_step_error: Option<StepError>,
    /// Factor the braking governor applied to the last command (1 = not limited).
    pub last_speed_scale: f64,
    /// Factor the command limits applied to the last command (1 = inside every limit).
    pub last_limit_scale: f64,
    /// Kinematics at the measured state, for the obstacle merge (the fabric's stays
    /// untouched).
    merge_kin: Data<ROBOT_DOF>,
    /// The braking governor (its own kinematics workspace; the fabric's stays untouched).
    pub governor: Governor,
    /// Tool-frame origin at the last measured state (world, m).
    ee_measured: nalgebra::Vector3<f64>,
    /// Paused by the operator (after a fault): subgoals are ignored, the robot holds.
    paused: bool,
    /// The operator's safety inputs (e-stop, heartbeat, arm fault, pause/resume).
    pub operator: OperatorGate,
    /// The gripper's requests and state ([`super::gripper`]).
    pub gripper: GripperLane,
}

impl Controller {
    /// A controller in `Holding` mode (no subgoal yet).
    pub fn new(
        model: Model<ROBOT_DOF>,
        fabric: Fabric,
        cfg: LoopConfig,
        input: InputConfig,
    ) -> Self {
        let data = FabricData::new(&model);
        let merge_kin = Data::new(&model);
        let limits = CommandLimits::of_model(&model);
        let governor = Governor::new(
            &model,
            GovernorConfig {
                period_s: 1.0 / cfg.rate_hz,
                lag_s: cfg.braking_lag_s,
                margin_m: 0.01,
            },
        );
        Self {
            model,
            fabric,
            data,
            cfg,
            input_limits: InputLimits {
                workspace_min: input.workspace_min,
                workspace_max: input.workspace_max,
                max_age_s: input.max_age_s,
            },
            subgoal: None,
            last_seq: None,
            sources: ObstacleSources::new(),
            obstacles: Obstacles::new(),
            touch: Touchable::NONE,
            obstacles_required: input.obstacles_required,
            limits,
            mode: Mode::Holding,
            stop_reason: None,
            cmd: V9::zeros(),
            last_q: V9::zeros(),
            stats: LoopStats::new(),
            last_step_error: None,
            last_speed_scale: 1.0,
            last_limit_scale: 1.0,
            merge_kin,
            governor,
            ee_measured: nalgebra::Vector3::zeros(),
            paused: false,
            operator: OperatorGate::new(None),
            gripper: GripperLane::default(),
        }
    }

    /// The same controller, requiring an operator heartbeat at least every
    /// `heartbeat_timeout_s` (`hal.toml` `[operator]`; `None` = not required).
    pub fn with_heartbeat(mut self, heartbeat_timeout_s: Option<f64>) -> Self {
        self.operator = OperatorGate::new(heartbeat_timeout_s);
        self
    }

    /// Why an operator input halted the controller, if it is halted.
    pub fn halted(&self) -> Option<HaltCause> {
        self.operator.halted()
    }

    /// The same controller, its commands kept inside `limits` (the drivers'; see
    /// [`CommandLimits::effective`]). Without this, the model's own limits apply.
    pub fn with_command_limits(mut self, limits: CommandLimits) -> Self {
        self.limits = limits;
        self
    }

    /// The limits every command is kept inside.
    pub fn command_limits(&self) -> &CommandLimits {
        &self.limits
    }

    /// Pauses (drops the subgoal and ignores new ones, counted in
    /// `stats.paused_subgoals`: the robot holds) or resumes.
    pub fn set_paused(&mut self, paused: bool) {
        self.paused = paused;
        if paused {
            self.subgoal = None;
        }
    }

    /// Whether paused ([`Controller::set_paused`]).
    pub fn is_paused(&self) -> bool {
        self.paused
    }

    /// The control period (s).
    pub fn period_s(&self) -> f64 {
        1.0 / self.cfg.rate_hz
    }

    /// The current mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// Why the loop is stopping or stopped.
    pub fn stop_reason(&self) -> Option<StopReason> {
        self.stop_reason
    }

    /// The last accepted subgoal.
    pub fn subgoal(&self) -> Option<&Subgoal> {
        self.subgoal.as_ref().map(|(s, _)| s)
    }

    /// The current obstacle set.
    pub fn obstacles(&self) -> &Obstacles {
        &self.obstacles
    }

    /// The last command (joint velocities).
    pub fn command(&self) -> &V9 {
        &self.cmd
    }

    /// The last measured joint positions.
    pub fn positions(&self) -> &V9 {
        &self.last_q
    }

    /// Validates and applies one input; rejected inputs are counted and dropped.
    pub fn handle(&mut self, now: Time, input: Input) {
        match input {
            Input::Subgoal(_) if self.paused => self.stats.paused_subgoals += 1,
            Input::Subgoal(_) if self.operator.halted().is_some() => {
                self.operator.halted_subgoals += 1
            }
            Input::Subgoal(s) => match check_subgoal(&s, now, self.last_seq, &self.input_limits) {
                Ok(()) => {
                    self.last_seq = Some(s.seq);
                    self.subgoal = Some((s, now));
                }
                Err(_) => self.stats.rejected_inputs += 1,
            },
            Input::Obstacles(o) => match check_obstacles(&o, now, &self.input_limits) {
                Ok(()) if self.sources.accept(o.source, o.stamp, &o.obstacles) => {}
                _ => self.stats.rejected_inputs += 1,
            },
            Input::Gripper(r) => {
                let open = !self.hand_frozen();
                self.gripper.accept(&r, now, &self.input_limits, open);
            }
            Input::Stop => self.begin_stop(StopReason::Requested),
            Input::Operator { at, command } => {
                let accel: [f64; ROBOT_DOF] = (*self.model.acceleration_limit()).into();
                let cmd: [f64; ROBOT_DOF] = self.cmd.into();
                if self.operator.apply(at, command, &cmd, &accel) {
                    // A resume also ends a pause after a fault (the operator has looked).
                    self.paused = false;
                }
                if self.operator.halted().is_some() {
                    self.subgoal = None;
                }
            }
        }
    }

    /// Whether `p` (world, m) lies inside one of the current box obstacles.
    fn inside_a_box(&self, p: &[f64; 3]) -> bool {
        let p = nalgebra::Vector3::from(*p);
        self.obstacles.iter().any(|o| {
            matches!(o.shape, fabrics::Shape::Box { .. }) && o.shape.distance(&p).core < 0.0
        })
    }

    /// Starts a controlled stop (the first reason is kept).
    pub fn begin_stop(&mut self, reason: StopReason) {
        if self.stop_reason.is_none() {
            self.stop_reason = Some(reason);
        }
        if self.mode != Mode::Stopped {
            self.mode = Mode::Stopping;
        }
    }

    /// The gripper's part of a tick ([`super::gripper`]): the newest accepted request to
    /// the driver, unless the robot is halted, paused or stopping (then it is dropped and a
    /// running motion stopped), and the driver's state. A driver error starts the
    /// controlled stop.
    pub fn gripper_pass<G: Gripper>(
        &mut self,
        g: &mut G,
        now: Time,
    ) -> Result<GripperState, ErrorKind> {
        let r = self.gripper.pass(g, now, self.hand_frozen());
        if let Err(k) = r {
            self.begin_stop(StopReason::Gripper(k));
        }
        r
    }

    /// Whether the hand must not move: halted by the operator, paused, or stopping.
    fn hand_frozen(&self) -> bool {
        self.paused
            || self.operator.halted().is_some()
            || matches!(self.mode, Mode::Stopping | Mode::Stopped)
    }

    /// Whether the robot is stopped for good.
    pub fn is_stopped(&self) -> bool {
        self.mode == Mode::Stopped
    }

    /// One period of braking: the drives' modelled reference ramped to rest
    /// ([`Governor::stop_step`]), or without a model of it the last command ramped down.
    fn brake(&mut self) {
        let dt = self.period_s();
        self.cmd = self
            .governor
            .stop_step(&self.last_q, &self.cmd)
            .unwrap_or_else(|| fabrics::decelerate(&self.model, &self.cmd, dt));
    }

    fn decelerate(&mut self) -> [f64; ROBOT_DOF] {
        self.brake();
        if self.cmd.iter().all(|v| *v == 0.0) {
            self.mode = Mode::Stopped;
        }
        self.cmd.into()
    }

    /// One tick: the robot state (or the HAL's read error) in, the velocity command out.
    pub fn tick(&mut self, now: Time, state: Result<&RobotState, ErrorKind>) -> [f64; ROBOT_DOF] {
        match state {
            Err(kind) => self.begin_stop(StopReason::Hal(kind)),
            Ok(s) => {
                if !s.q.iter().chain(s.qd.iter()).all(|v| v.is_finite()) {
                    self.begin_stop(StopReason::BadState);
                } else if now.secs_since(s.stamp) > self.cfg.state_timeout_s {
                    self.begin_stop(StopReason::StaleState);
                } else {
                    self.last_q = V9::from(s.q);
                }
            }
        }
        match self.mode {
            Mode::Stopped => {
                self.cmd = V9::zeros();
                return self.cmd.into();
            }
            Mode::Stopping => return self.decelerate(),
            Mode::Running | Mode::Holding | Mode::Halted => {}
        }
        if let Some(cmd) = self.operator_halt(now) {
            return cmd;
        }
        let Ok(s) = state else {
            return self.decelerate();
        };
        self.merge_obstacles(now, s);
        let goal = self.goal(now);
        let result = self.roll(&goal, s);
        match result {
            Ok(c) => {
                // First inside every driver's limit, in its own frame, by one factor; then
                // the governor judges the command that will actually go out (its verdict
                // holds for the scale it checked, not for a smaller one applied after it).
                let limit = self.limits.scale(&c.velocity, s.q[2]);
                if limit < 1.0 {
                    self.stats.limited_ticks += 1;
                }
                self.last_limit_scale = limit;
                let limited = c.velocity * limit;
                let scale = if self.cfg.braking_governor {
                    self.governor.scale(
                        &self.model,
                        &self.obstacles,
                        self.touch,
                        &State {
                            q: V9::from(s.q),
                            qd: V9::from(s.qd),
                        },
                        &self.cmd,
                        &limited,
                    )
                } else {
                    // Ungoverned, the drives' reference is still tracked (for the stop).
                    self.governor
                        .sent(&V9::from(s.q), &V9::from(s.qd), &self.cmd);
                    1.0
                };
                self.last_speed_scale = scale;
                self.cmd = limited * scale;
                self.last_step_error = None;
                self.cmd.into()
            }
            Err(e) => {
                // A bad step never reaches the robot: ramp the last command down instead.
                self.stats.step_errors += 1;
                self.last_step_error = Some(e);
                self.brake();
                self.cmd.into()
            }
        }
    }

    /// The last subgoal while it is fresh: before its `valid_until` and no older than
    /// `loop.subgoal_timeout_s`.
    fn fresh_subgoal(&self, now: Time) -> Option<(Subgoal, Time)> {
        self.subgoal.filter(|(sg, received)| {
            now < sg.valid_until && now.secs_since(*received) <= self.cfg.subgoal_timeout_s
        })
    }

    /// The fabric's goal this tick: the subgoal's pose while it is fresh and may be
    /// pursued (perception fresh when required, not inside a box); otherwise none (hold).
    fn goal(&mut self, now: Time) -> Goal {
        let mut fresh = self.fresh_subgoal(now);
        // Without fresh perception the robot does not know what is in its way: hold (the
        // fabric still avoids what is fresh, e.g. the peers).
        if fresh.is_some() && self.obstacles_required && !self.sources.perception_fresh() {
            self.stats.perception_stale_ticks += 1;
            fresh = None;
        }
        // A tool goal inside a box (a table top, a shelf) can only be reached through it,
        // and the fabric's barriers are not proof against an attractor pulling that way:
        // hold instead, and count it.
        if self.cfg.hold_goal_inside_box
            && fresh.is_some_and(|(sg, _)| self.inside_a_box(&sg.position))
        {
            self.stats.goal_inside_obstacle_ticks += 1;
            fresh = None;
        }
        let mut goal = match fresh {
            Some((sg, _)) => {
                self.mode = Mode::Running;
                let rot = sg.rotation();
                Goal::pose(
                    &self.model,
                    &self.fabric.params,
                    sg.position.into(),
                    rot.as_ref(),
                )
            }
            None => {
                self.mode = Mode::Holding;
                Goal::none()
            }
        };
        goal.touch = self.touch;
        goal
    }

    /// Rolls the fabric over the period in `substeps` steps from the measured state `s`;
    /// the last step's command is the result (the report of the first step is kept for
    /// telemetry: clearance and active leaves at the measured state).
    fn roll(&mut self, goal: &Goal, s: &RobotState) -> Result<Command<ROBOT_DOF>, StepError> {
        let mut st = State {
            q: V9::from(s.q),
            qd: V9::from(s.qd),
        };
        let dt = self.period_s();
        let n = self.cfg.substeps.max(1);
        let h = dt / f64::from(n);
        let mut result =
            self.fabric
                .step(&self.model, &mut self.data, &st, goal, &self.obstacles, h);
        self.ee_measured = *self.data.kin.frame_position(self.model.ee_frame());
        let report = self.data.report;
        for _ in 1..n {
            let Ok(c) = result else { break };
            st.q += c.velocity * h;
            st.qd = c.velocity;
            result = self
                .fabric
                .step(&self.model, &mut self.data, &st, goal, &self.obstacles, h);
        }
        self.data.report = report;
        result
    }

    /// An operator halt: the ramp to zero at the acceleration limits (as the loop's
    /// stop), then zero; `None` when not halted.
    fn operator_halt(&mut self, now: Time) -> Option<[f64; ROBOT_DOF]> {
        let accel: [f64; ROBOT_DOF] = (*self.model.acceleration_limit()).into();
        let cmd: [f64; ROBOT_DOF] = self.cmd.into();
        self.operator.check(now, &cmd, &accel);
        self.operator.halted()?;
        self.mode = Mode::Halted;
        self.subgoal = None;
        self.governor.reset();
        self.cmd = fabrics::decelerate(&self.model, &self.cmd, self.period_s());
        let out: [f64; ROBOT_DOF] = self.cmd.into();
        self.operator.after_command(now, &out);
        Some(out)
    }

    /// Ages the obstacle sources and merges the fresh ones into the fabric's set, nearest
    /// to the robot's collision spheres at the measured state first (see
    /// [`super::sources`]).
    fn merge_obstacles(&mut self, now: Time, s: &RobotState) {
        self.stats.stale_sources +=
            u64::from(self.sources.expire(now, self.input_limits.max_age_s));
        let (model, kin) = (&self.model, &mut self.merge_kin);
        kinematics::forward(model, kin, &V9::from(s.q), &V9::from(s.qd));
        let kin = &*kin;
        let spheres = || {
            model.spheres().iter().map(move |sp| {
                let f = kin.frame(sp.frame);
                (f.position + f.rotation * sp.center, sp.radius)
            })
        };
        let dropped = self.sources.merge(&mut self.obstacles, spheres);
        self.touch = match self.fresh_subgoal(now).and_then(|(sg, _)| sg.touch) {
            Some(t) => t
                .touchable(&self.obstacles)
                .intersection(self.sources.perceived()),
            None => Touchable::NONE,
        };
        if dropped > 0 {
            self.stats.obstacles_dropped += u64::from(dropped);
            self.stats.obstacles_dropped_max = self.stats.obstacles_dropped_max.max(dropped);
        }
    }

    /// Tool-frame origin (world, m) at the state measured by the last tick that ran the
    /// fabric (not the substeps' prediction); zeros before the first.
    pub fn ee_position(&self) -> nalgebra::Vector3<f64> {
        self.ee_measured
    }

    /// Distance from the tool frame at the last measured state to the last subgoal (m).
    pub fn ee_error(&self) -> Option<f64> {
        let sg = self.subgoal()?;
        Some((self.ee_measured - nalgebra::Vector3::from(sg.position)).norm())
    }
}
