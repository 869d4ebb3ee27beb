//! The per-tick logic of the real-time loop, separate from timing and I/O so it can be
//! tested tick by tick: inputs are validated and applied, watchdogs decide the mode, the
//! fabric computes the command, and every fault ends in a controlled stop.

use super::config::{InputConfig, LoopConfig};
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
    /// The fabric workspace (kinematics of the last step inside).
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
        let fresh = self.subgoal.filter(|(sg, received)| {
            now < sg.valid_until && now.secs_since(*received) <= self.cfg.subgoal_timeout_s
        });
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
        let st = State {
            q: V9::from(s.q),
            qd: V9::from(s.qd),
        };
        let dt = self.period_s();
        match self
            .fabric
            .step(&self.model, &mut self.data, &st, &goal, &self.obstacles, dt)
        {
            Ok(c) => {
                self.cmd = c.velocity;
                self.last_step_error = None;
                self.cmd.into()
            }
            Err(e) => {
                // A bad step never reaches the robot: ramp the last command down instead.
                self.stats.step_errors += 1;
                self.last_step_error = Some(e);
                self.cmd = fabrics::decelerate(&self.model, &self.cmd, dt);
                self.cmd.into()
            }
        }
    }

    /// Distance from the tool frame (after the last step) to the last subgoal (m).
    pub fn ee_error(&self) -> Option<f64> {
        let sg = self.subgoal()?;
        let p = self.data.kin.frame_position(self.model.ee_frame());
        Some((p - nalgebra::Vector3::from(sg.position)).norm())
    }
}
