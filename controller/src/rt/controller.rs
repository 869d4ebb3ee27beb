//! The per-tick logic of the real-time loop, separate from timing and I/O so it can be
//! tested tick by tick: inputs are validated and applied, watchdogs decide the mode, the
//! fabric computes the command, and every fault ends in a controlled stop.

use super::config::{InputConfig, LoopConfig};
use super::governor::{Governor, GovernorConfig};
use super::input::{check_obstacles, check_subgoal, Input, InputLimits, Subgoal};
use super::stats::LoopStats;
use crate::fabrics::{self, Fabric, FabricData, Goal, Obstacles, State, StepError};
use crate::model::Model;
use nalgebra::SVector;
use rgf_hal::{ErrorKind, RobotState, Time, ROBOT_DOF};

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
    limits: InputLimits,
    subgoal: Option<(Subgoal, Time)>,
    last_seq: Option<u64>,
    obstacles: Obstacles,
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
    /// The braking governor (its own kinematics workspace; the fabric's stays untouched).
    pub governor: Governor,
    /// Tool-frame origin at the last measured state (world, m).
    ee_measured: nalgebra::Vector3<f64>,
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
            limits: InputLimits {
                workspace_min: input.workspace_min,
                workspace_max: input.workspace_max,
                max_age_s: input.max_age_s,
            },
            subgoal: None,
            last_seq: None,
            obstacles: Obstacles::new(),
            mode: Mode::Holding,
            stop_reason: None,
            cmd: V9::zeros(),
            last_q: V9::zeros(),
            stats: LoopStats::new(),
            last_step_error: None,
            last_speed_scale: 1.0,
            governor,
            ee_measured: nalgebra::Vector3::zeros(),
        }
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
            Input::Subgoal(s) => match check_subgoal(&s, now, self.last_seq, &self.limits) {
                Ok(()) => {
                    self.last_seq = Some(s.seq);
                    self.subgoal = Some((s, now));
                }
                Err(_) => self.stats.rejected_inputs += 1,
            },
            Input::Obstacles(o) => match check_obstacles(&o, now, &self.limits) {
                Ok(()) => self.obstacles = o.obstacles,
                Err(_) => self.stats.rejected_inputs += 1,
            },
            Input::Stop => self.begin_stop(StopReason::Requested),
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

    /// Whether the robot is stopped for good.
    pub fn is_stopped(&self) -> bool {
        self.mode == Mode::Stopped
    }

    fn decelerate(&mut self) -> [f64; ROBOT_DOF] {
        self.cmd = fabrics::decelerate(&self.model, &self.cmd, self.period_s());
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
            Mode::Running | Mode::Holding => {}
        }
        let Ok(s) = state else {
            return self.decelerate();
        };
        let mut fresh = self.subgoal.filter(|(sg, received)| {
            now < sg.valid_until && now.secs_since(*received) <= self.cfg.subgoal_timeout_s
        });
        // A tool goal inside a box (a table top, a shelf) can only be reached through it,
        // and the fabric's barriers are not proof against an attractor pulling that way:
        // hold instead, and count it.
        if self.cfg.hold_goal_inside_box
            && fresh.is_some_and(|(sg, _)| self.inside_a_box(&sg.position))
        {
            self.stats.goal_inside_obstacle_ticks += 1;
            fresh = None;
        }
        let goal = match fresh {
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
        let mut st = State {
            q: V9::from(s.q),
            qd: V9::from(s.qd),
        };
        let dt = self.period_s();
        // Roll the fabric over the period in `substeps` steps from the measured state; the
        // last step's velocity is the command (the data of the first step is kept for
        // telemetry: clearance and active leaves at the measured state).
        let n = self.cfg.substeps.max(1);
        let h = dt / f64::from(n);
        let mut result =
            self.fabric
                .step(&self.model, &mut self.data, &st, &goal, &self.obstacles, h);
        self.ee_measured = *self.data.kin.frame_position(self.model.ee_frame());
        if n > 1 {
            let (min_clearance, min_leaf) = (self.data.min_clearance, self.data.min_leaf);
            let (active, active_self) = (self.data.active_leaves, self.data.active_self_pairs);
            for _ in 1..n {
                let Ok(c) = result else { break };
                st.q += c.velocity * h;
                st.qd = c.velocity;
                result =
                    self.fabric
                        .step(&self.model, &mut self.data, &st, &goal, &self.obstacles, h);
            }
            self.data.min_clearance = min_clearance;
            self.data.min_leaf = min_leaf;
            self.data.active_leaves = active;
            self.data.active_self_pairs = active_self;
        }
        match result {
            Ok(c) => {
                let scale = if self.cfg.braking_governor {
                    self.governor.scale(
                        &self.model,
                        &self.obstacles,
                        &V9::from(s.q),
                        &V9::from(s.qd),
                        &self.cmd,
                        &c.velocity,
                    )
                } else {
                    1.0
                };
                self.last_speed_scale = scale;
                self.cmd = c.velocity * scale;
                self.last_step_error = None;
                self.cmd.into()
            }
            Err(e) => {
                // A bad step never reaches the robot: ramp the last command down instead.
                self.stats.step_errors += 1;
                self.last_step_error = Some(e);
                self.governor.reset();
                self.cmd = fabrics::decelerate(&self.model, &self.cmd, dt);
                self.cmd.into()
            }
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
