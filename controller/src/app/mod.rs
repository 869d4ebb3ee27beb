//! The controller application. This module: building a controller from the deploy config,
//! shared by the binary, the tests and the simulator (load and cross-check every file, then
//! hand out the pieces). Its submodules own a run of the `rgf-controller` process, so the
//! binary is its command line only.

pub mod cli;
pub mod commands;
mod drive;
pub mod run;

use crate::config::{ConfigError, ConfigErrors, FileErrors, RobotConfig};
use crate::fabrics::Fabric;
use crate::model::Model;
use crate::rt::config::{ControllerConfig, LoadedConfig, LoopConfig};
use crate::rt::input::InputLimits;
use crate::rt::{CommandLimits, Controller};
use rgf_hal::config::{HalConfig, ModelLimits};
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
    pub fn load(path: &Path) -> Result<Self, ConfigErrors> {
        let mut errors = ConfigErrors::new();
        let (loaded, robot_path, hal_path) = match ControllerConfig::load_all(path, &mut errors) {
            Ok(l) => {
                let (r, h) = (l.robot_path.clone(), l.hal_path.clone());
                (Some(l), r, h)
            }
            Err(Some((r, h))) => (None, r, h),
            Err(None) => return Err(errors),
        };
        let model = match Model::<9>::load(&robot_path) {
            Ok(m) => Some(m),
            Err(e) => {
                for e in e.into_config_errors() {
                    errors.push(e);
                }
                None
            }
        };
        // The drivers' acceleration and arm position limits are the model's (robot.toml and
        // the URDF are their only source); without a model, placeholders still let hal.toml
        // be checked.
        let limits = model.as_ref().map_or(ModelLimits::unknown(), model_limits);
        let hal_file = hal_path.display().to_string();
        let hal = match HalConfig::load(&hal_path, &limits) {
            Ok(h) => Some(h),
            Err(es) => {
                errors.append(es);
                None
            }
        };
        if let Some(m) = &model {
            let files = ModelFiles::of(&robot_path);
            model_fits_drivers(m, &files, &mut errors);
            if let Some(h) = &hal {
                cross_check(m, h, &files, &mut errors.file(&hal_file));
            }
        }
        if let (Some(l), Some(h)) = (&loaded, &hal) {
            rate_fits_driver_timeouts(l, h, &mut errors.file(path.display().to_string()));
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

/// What the drivers take from the model: the base's and the arm's acceleration limits
/// (robot.toml, DoF 0..3 and 3..9) and the arm joints' position limits (the URDF's).
pub fn model_limits(m: &Model<9>) -> ModelLimits {
    let a = m.acceleration_limit();
    ModelLimits {
        base_acceleration: core::array::from_fn(|i| a[i]),
        arm_acceleration: core::array::from_fn(|i| a[3 + i]),
        arm_position_min: core::array::from_fn(|i| m.lower()[3 + i]),
        arm_position_max: core::array::from_fn(|i| m.upper()[3 + i]),
    }
}

/// The robot model's two files, for errors about values that come from them.
struct ModelFiles {
    /// robot.toml.
    robot: String,
    /// The URDF it names.
    urdf: String,
}

impl ModelFiles {
    fn of(robot: &Path) -> Self {
        let urdf = RobotConfig::load(robot)
            .map(|c| robot.parent().unwrap_or(Path::new(".")).join(c.model.urdf))
            .map(|p| p.display().to_string())
            .unwrap_or_else(|_| "the URDF".into());
        Self {
            robot: robot.display().to_string(),
            urdf,
        }
    }
}

/// The model's arm joint names (DoF 3..9), as the HAL's ROS 2 driver knows them without
/// `kinova.joint_prefix`.
pub fn arm_joint_names(m: &Model<9>) -> [String; rgf_hal::ARM_DOF] {
    core::array::from_fn(|i| m.joint_names()[3 + i].clone())
}

/// One control period must be shorter than the drivers' command timeouts, or they stop
/// the robot between two ticks (`e`: controller.toml's errors).
fn rate_fits_driver_timeouts(l: &LoadedConfig, h: &HalConfig, e: &mut FileErrors<'_>) {
    let period = 1.0 / l.config.rt.rate_hz;
    for (t, name) in [
        (h.dingo.command_timeout_s, "dingo.command_timeout_s"),
        (h.kinova.command_timeout_s, "kinova.command_timeout_s"),
    ] {
        e.check(
            !(period.is_finite() && period >= t),
            "loop.rate_hz",
            format!(
                "{} gives a period of {period} s, not shorter than hal.toml's {name} = {t} s (the driver would stop between ticks)",
                l.config.rt.rate_hz
            ),
        );
    }
}

/// The drivers' own velocity limits in `hal.toml` must not be looser than the robot
/// model's, axis by axis (the model is the source of truth; the HAL may only be stricter):
/// `kinova.max_velocity` per joint, and `dingo.max_velocity`, the base driver's body-frame
/// limits, against the URDF's base_x, base_y, base_yaw (the frames agree at yaw 0). `e`:
/// hal.toml's errors.
fn cross_check(m: &Model<9>, h: &HalConfig, files: &ModelFiles, e: &mut FileErrors<'_>) {
    let v = m.velocity_limit();
    let urdf = &files.urdf;
    for (k, (hal, unit)) in h
        .dingo
        .max_velocity
        .iter()
        .zip(["m/s", "m/s", "rad/s"])
        .enumerate()
    {
        let name = &m.joint_names()[k];
        e.check(
            *hal <= v[k] + 1e-9,
            format!("dingo.max_velocity[{k}]"),
            format!(
                "{hal} {unit} exceeds the URDF velocity limit {} {unit} of {name} ({urdf}): the base \
                 driver's body-frame limit may only be stricter than the model's",
                v[k]
            ),
        );
    }
    for i in 0..6 {
        let dof = 3 + i;
        let name = &m.joint_names()[dof];
        e.check(
            h.kinova.max_velocity[i] <= v[dof] + 1e-9,
            format!("kinova.max_velocity[{i}]"),
            format!(
                "{} exceeds the URDF velocity limit {} of {name} ({urdf})",
                h.kinova.max_velocity[i], v[dof]
            ),
        );
    }
}

/// What the drivers need of the values they take from the model (errors in the model's
/// files): the arm joints' position limits finite (the arm driver's own limits; a
/// continuous joint has none) and within ±10 rad, the base's acceleration limits (the base
/// driver's ramp) at most 20 m/s², rad/s².
fn model_fits_drivers(m: &Model<9>, files: &ModelFiles, errors: &mut ConfigErrors) {
    for i in 0..6 {
        let dof = 3 + i;
        let name = &m.joint_names()[dof];
        let (lo, hi) = (m.lower()[dof], m.upper()[dof]);
        let field = format!("joint \"{name}\" <limit>");
        let reason = if !(lo.is_finite() && hi.is_finite()) {
            "the joint is continuous, but the arm driver takes its position limits from the URDF \
             and needs finite ones (give the joint <limit lower upper>, type revolute)"
                .to_owned()
        } else if lo.abs() > 10.0 || hi.abs() > 10.0 {
            format!("[{lo}, {hi}] rad: the arm driver's position limits must be within ±10 rad")
        } else {
            continue;
        };
        errors.push(ConfigError::Invalid {
            file: files.urdf.clone(),
            field,
            reason,
        });
    }
    let a = m.acceleration_limit();
    let mut e = errors.file(&files.robot);
    for k in 0..3 {
        e.check(
            a[k] <= 20.0,
            format!("limits.acceleration[{k}]"),
            format!(
                "{} is the base driver's ramp rate ({}): at most 20 m/s², rad/s²",
                a[k],
                m.joint_names()[k]
            ),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn model_limits_are_the_deployed_models() {
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/dinova/robot.toml");
        let m = Model::<9>::load(&p).unwrap();
        // The HAL's fixture for its own tests is the deployed model's values.
        assert_eq!(model_limits(&m), ModelLimits::dinova());
        let s = Setup::load(&p.with_file_name("controller.toml")).unwrap();
        assert_eq!(
            s.hal.kinova.position_min.as_slice(),
            &m.lower().as_slice()[3..]
        );
        assert_eq!(
            s.hal.kinova.position_max.as_slice(),
            &m.upper().as_slice()[3..]
        );
        assert_eq!(
            s.hal.dingo.max_acceleration.as_slice(),
            &m.acceleration_limit().as_slice()[..3]
        );
    }
}
