//! The controller application. This module: building a controller from the deploy config,
//! shared by the binary, the tests and the simulator (load and cross-check every file, then
//! hand out the pieces). Its submodules own a run of the `rgf-controller` process, so the
//! binary is its command line only.

pub mod cli;
pub mod commands;
mod drive;
pub mod run;

use crate::fabrics::Fabric;
use crate::model::Model;
use crate::rt::config::{ControllerConfig, LoadedConfig, LoopConfig};
use crate::rt::input::InputLimits;
use crate::rt::{CommandLimits, Controller};
use rgf_hal::config::HalConfig;
use std::path::Path;

/// Everything a controller process needs, validated.
#[derive(Debug)]
pub struct Setup {
    /// The loaded controller config.
    pub loaded: LoadedConfig,
    /// The robot model.
    pub model: Model<9>,
    /// The HAL config.
    pub hal: HalConfig,
}

impl Setup {
    /// Loads `controller.toml` and the robot and HAL configs it names; every error in
    /// every file, each naming its file and field. An error in `controller.toml` does not
    /// hide those of the files it names (when their paths can still be read from it).
    pub fn load(path: &Path) -> Result<Self, Vec<String>> {
        let mut errors = Vec::new();
        let (loaded, robot_path, hal_path) = match ControllerConfig::load_all(path) {
            Ok((l, e)) => {
                errors.extend(e);
                let (r, h) = (l.robot_path.clone(), l.hal_path.clone());
                (Some(l), r, h)
            }
            Err((e, Some((r, h)))) => {
                errors.push(e);
                (None, r, h)
            }
            Err((e, None)) => return Err(vec![e]),
        };
        let model = match Model::<9>::load(&robot_path) {
            Ok(m) => Some(m),
            Err(e) => {
                errors.push(e.to_string());
                None
            }
        };
        // The arm driver's acceleration limits are the model's (robot.toml is their only
        // source); without a model, placeholder limits still let hal.toml be checked.
        let arm_acceleration = model
            .as_ref()
            .map(arm_acceleration)
            .unwrap_or([1.0; rgf_hal::ARM_DOF]);
        let hal_file = hal_path.display().to_string();
        let hal = match HalConfig::load_all(&hal_path, arm_acceleration) {
            Ok(h) => Some(h),
            Err(es) => {
                errors.extend(es.iter().map(|e| format!("{hal_file}: {e}")));
                None
            }
        };
        if let (Some(m), Some(h)) = (&model, &hal) {
            errors.extend(cross_check(m, h, &hal_file));
        }
        if let (Some(l), Some(h)) = (&loaded, &hal) {
            errors.extend(rate_fits_driver_timeouts(l, h, &path.display().to_string()));
        }
        match (loaded, model, hal) {
            (Some(loaded), Some(model), Some(hal)) if errors.is_empty() => {
                Ok(Self { loaded, model, hal })
            }
            _ => Err(errors),
        }
    }

    /// A controller built from this setup, its commands kept inside the drivers' limits
    /// (the strictest of the URDF and `hal.toml`, each in the frame its driver checks).
    pub fn controller(&self) -> Controller {
        self.controller_with(self.loaded.config.rt)
    }

    /// [`Setup::controller`] with the loop's switches and parameters `rt` in place of
    /// `[loop]`'s (the safety benchmark turns the box-goal hold or the governor off); the
    /// model, fabric, inputs and command limits are the deployed ones.
    pub fn controller_with(&self, rt: LoopConfig) -> Controller {
        let c = &self.loaded.config;
        Controller::new(
            self.model.clone(),
            Fabric::new(c.fabrics).expect("validated at load"),
            rt,
            c.input,
        )
        .with_command_limits(self.command_limits())
        .with_heartbeat(self.hal.operator.heartbeat_timeout())
    }

    /// The effective command limits: `[dingo] max_velocity` (both base drivers check it,
    /// in the body frame) and `[kinova] max_velocity`, each with the model's.
    pub fn command_limits(&self) -> CommandLimits {
        CommandLimits::effective(
            &self.model,
            self.hal.dingo.max_velocity,
            self.hal.kinova.max_velocity,
        )
    }

    /// The limits the bridge checks inputs against (`[input]`).
    pub fn input_limits(&self) -> InputLimits {
        let i = &self.loaded.config.input;
        InputLimits {
            workspace_min: i.workspace_min,
            workspace_max: i.workspace_max,
            max_age_s: i.max_age_s,
        }
    }

    /// A one-paragraph human summary.
    pub fn summary(&self) -> String {
        let c = &self.loaded.config;
        let m = &self.model;
        format!(
            "robot: {} DoF ({}), {} frames, {} collision spheres, {} self-collision sphere pairs, end effector {}\n\
             limits: position {:?}..{:?}; velocity {:?}; acceleration {:?}\n\
             loop: {} Hz, subgoal timeout {} s, state timeout {} s, SCHED_FIFO {} (priority {}), mlockall {}\n\
             hal: base driver {:?} (CAN interface {}, Pumas {:?}), arm command mode {:?}, gripper {:?} (action {}, joint {})\n\
             driver topics (--hal dingo-kinova): joint states {}, trajectory {}, velocity {}, cmd_vel {}, odometry {}\n\
             ros: namespace /{}, domain {}\n\
             fabric: forcing {:?}, distance {:?}, attractor gain {}",
            m.joint_names().len(),
            m.joint_names().join(", "),
            m.frames().len(),
            m.spheres().len(),
            m.self_pairs().len(),
            m.frames()[m.ee_frame()].name,
            m.lower().as_slice(),
            m.upper().as_slice(),
            m.velocity_limit().as_slice(),
            m.acceleration_limit().as_slice(),
            c.rt.rate_hz,
            c.rt.subgoal_timeout_s,
            c.rt.state_timeout_s,
            c.rt.realtime,
            c.rt.priority,
            c.rt.lock_memory,
            self.hal.base.driver,
            self.hal.dingo.interface,
            [
                self.hal.dingo.front_left.device,
                self.hal.dingo.front_right.device,
                self.hal.dingo.rear_left.device,
                self.hal.dingo.rear_right.device
            ],
            self.hal.kinova.command_mode,
            self.hal.gripper.driver,
            self.hal.gripper.action,
            self.hal.gripper.joint,
            self.hal.kinova.joint_state_topic,
            self.hal.kinova.trajectory_topic,
            self.hal.kinova.velocity_topic,
            self.hal.base.cmd_vel_topic,
            self.hal.base.odom_topic,
            c.ros.namespace,
            c.ros.domain_id,
            c.fabrics.forcing,
            c.fabrics.distance,
            c.fabrics.attractor.gain,
        )
    }
}

/// The arm joints' acceleration limits of the model (DoF 3..9, joint_1..joint_6), rad/s².
pub fn arm_acceleration(m: &Model<9>) -> [f64; rgf_hal::ARM_DOF] {
    core::array::from_fn(|i| m.acceleration_limit()[3 + i])
}

/// The model's arm joint names (DoF 3..9), as the HAL's ROS 2 driver knows them without
/// `kinova.joint_prefix`.
pub fn arm_joint_names(m: &Model<9>) -> [String; rgf_hal::ARM_DOF] {
    core::array::from_fn(|i| m.joint_names()[3 + i].clone())
}

/// One control period must be shorter than the drivers' command timeouts, or they stop
/// the robot between two ticks.
fn rate_fits_driver_timeouts(l: &LoadedConfig, h: &HalConfig, file: &str) -> Vec<String> {
    let period = 1.0 / l.config.rt.rate_hz;
    let mut e = Vec::new();
    for (t, name) in [
        (h.dingo.command_timeout_s, "dingo.command_timeout_s"),
        (h.kinova.command_timeout_s, "kinova.command_timeout_s"),
    ] {
        if period.is_finite() && period >= t {
            e.push(format!(
                "{file}: loop.rate_hz = {} gives a period of {period} s, not shorter than hal.toml's {name} = {t} s (the driver would stop between ticks)",
                l.config.rt.rate_hz
            ));
        }
    }
    e
}

/// The HAL's own limits must not be looser than the robot model's (the model is the
/// source of truth; the HAL may only be stricter).
fn cross_check(m: &Model<9>, h: &HalConfig, file: &str) -> Vec<String> {
    let mut e = Vec::new();
    for i in 0..6 {
        let dof = 3 + i;
        let name = &m.joint_names()[dof];
        if !(m.lower()[dof].is_finite() && m.upper()[dof].is_finite()) {
            e.push(format!(
                "{file}: kinova.position_min/max[{i}] are finite but the URDF joint {name} is continuous: \
                 the fabric would plan past the driver's limits (give the URDF joint <limit>s, type revolute)"
            ));
        }
        if h.kinova.max_velocity[i] > m.velocity_limit()[dof] + 1e-9 {
            e.push(format!(
                "{file}: kinova.max_velocity[{i}] = {} exceeds the URDF velocity limit {} of {name}",
                h.kinova.max_velocity[i],
                m.velocity_limit()[dof]
            ));
        }
        if h.kinova.position_min[i] < m.lower()[dof] - 1e-9
            || h.kinova.position_max[i] > m.upper()[dof] + 1e-9
        {
            e.push(format!(
                "{file}: kinova.position_min/max[{i}] are wider than the URDF limits of {name}"
            ));
        }
    }
    e
}
