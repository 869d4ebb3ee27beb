//! Building a controller from the deploy config, shared by the binary, the tests and the
//! simulator: load and cross-check every file, then hand out the pieces.

use crate::fabrics::Fabric;
use crate::model::Model;
use crate::rt::config::{ControllerConfig, LoadedConfig};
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
    /// Loads `controller.toml` and the robot and HAL configs it names; every error names
    /// its file and field.
    pub fn load(path: &Path) -> Result<Self, Vec<String>> {
        let loaded = ControllerConfig::load(path).map_err(|e| vec![e.to_string()])?;
        let mut errors = Vec::new();
        let model = match Model::<9>::load(&loaded.robot_path) {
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
        let hal = match HalConfig::from_file(&loaded.hal_path, arm_acceleration) {
            Ok(h) => Some(h),
            Err(e) => {
                errors.push(format!("{}: {e}", loaded.hal_path.display()));
                None
            }
        };
        if let (Some(m), Some(h)) = (&model, &hal) {
            errors.extend(cross_check(m, h, &loaded.hal_path.display().to_string()));
        }
        match (model, hal) {
            (Some(model), Some(hal)) if errors.is_empty() => Ok(Self { loaded, model, hal }),
            _ => Err(errors),
        }
    }

    /// A controller built from this setup, its commands kept inside the drivers' limits
    /// (the strictest of the URDF and `hal.toml`, each in the frame its driver checks).
    pub fn controller(&self) -> Controller {
        let c = &self.loaded.config;
        Controller::new(
            self.model.clone(),
            Fabric::new(c.fabrics).expect("validated at load"),
            c.rt,
            c.input,
        )
        .with_command_limits(self.command_limits())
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
             hal: base driver {:?} (CAN interface {}, Pumas {:?}), arm command mode {:?}\n\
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

/// The HAL's own limits must not be looser than the robot model's (the model is the
/// source of truth; the HAL may only be stricter).
fn cross_check(m: &Model<9>, h: &HalConfig, file: &str) -> Vec<String> {
    let mut e = Vec::new();
    for i in 0..6 {
        let dof = 3 + i;
        let name = &m.joint_names()[dof];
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
