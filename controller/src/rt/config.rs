//! `controller.toml`: the loop, watchdogs, input limits, ROS 2 naming and the fabric
//! parameters. Robot geometry and joint limits are not here: they come from the robot
//! config it names (one source of truth).

use crate::config::{read_text, ConfigError};
use crate::fabrics::FabricParams;
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// `controller.toml` as written on disk.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ControllerConfig {
    /// The robot model config (URDF + spheres + limits), relative to this file.
    pub robot: PathBuf,
    /// The HAL config (buses, device ids, mock settings), relative to this file.
    pub hal: PathBuf,
    /// The real-time loop.
    #[serde(rename = "loop")]
    pub rt: LoopConfig,
    /// Input limits.
    pub input: InputConfig,
    /// ROS 2 naming.
    #[serde(default)]
    pub ros: RosConfig,
    /// Fabric parameters; missing keys take our tuned defaults.
    #[serde(default)]
    pub fabrics: FabricParams,
}

/// `[loop]`.
#[derive(Debug, Clone, Copy, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LoopConfig {
    /// Control rate (Hz).
    pub rate_hz: f64,
    /// Fabric integration substeps per tick (1..=64): the fabric is rolled forward over
    /// the control period in this many steps from the measured state and the final
    /// velocity is commanded, so stiff barrier terms are integrated at period/substeps.
    #[serde(default = "one_substep")]
    pub substeps: u32,
    /// Braking governor ([`super::governor`]): the command is scaled down uniformly (the
    /// fabric's path is kept) so that the robot can always stop 1 cm clear of every
    /// obstacle with each DoF ramping at its robot.toml acceleration limit. Off: the
    /// fabric's command goes out as it is.
    #[serde(default)]
    pub braking_governor: bool,
    /// How long the measured motion trails the drivers' ramped reference velocity (s):
    /// the governor's braking paths start with this much more travel at the reference.
    #[serde(default = "default_lag")]
    pub braking_lag_s: f64,
    /// Hold (do not pursue) a subgoal whose position lies inside a box obstacle.
    #[serde(default = "yes")]
    pub hold_goal_inside_box: bool,
    /// No fresh subgoal for this long → hold (s).
    pub subgoal_timeout_s: f64,
    /// Robot state older than this → controlled stop (s).
    pub state_timeout_s: f64,
    /// Try SCHED_FIFO.
    pub realtime: bool,
    /// SCHED_FIFO priority (1..99).
    pub priority: i32,
    /// Try mlockall.
    pub lock_memory: bool,
}

fn one_substep() -> u32 {
    1
}

fn default_lag() -> f64 {
    0.2
}

fn yes() -> bool {
    true
}

/// `[input]`.
#[derive(Debug, Clone, Copy, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct InputConfig {
    /// Workspace box minimum corner, world frame (m).
    pub workspace_min: [f64; 3],
    /// Workspace box maximum corner, world frame (m).
    pub workspace_max: [f64; 3],
    /// Oldest input accepted (s).
    pub max_age_s: f64,
}

/// `[ros]`.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct RosConfig {
    /// Namespace of this robot's topics (`/<namespace>/...`).
    pub namespace: String,
    /// ROS_DOMAIN_ID when the environment does not set one.
    pub domain_id: u16,
}

impl Default for RosConfig {
    fn default() -> Self {
        Self {
            namespace: "robot1".into(),
            domain_id: 0,
        }
    }
}

/// A loaded controller config with its paths resolved.
#[derive(Debug, Clone)]
pub struct LoadedConfig {
    /// The parsed file.
    pub config: ControllerConfig,
    /// Absolute or cwd-relative path of the robot config.
    pub robot_path: PathBuf,
    /// Path of the HAL config.
    pub hal_path: PathBuf,
}

impl ControllerConfig {
    /// Parses TOML text; `file` names it in errors.
    pub fn from_toml_str(text: &str, file: &str) -> Result<Self, ConfigError> {
        let c: Self = toml::from_str(text).map_err(|e| ConfigError::Parse {
            file: file.into(),
            message: e.to_string().trim_end().to_owned(),
        })?;
        c.validate().map_err(|message| ConfigError::Parse {
            file: file.into(),
            message,
        })?;
        Ok(c)
    }

    /// Reads and validates a file, resolving the paths it names.
    pub fn load(path: &Path) -> Result<LoadedConfig, ConfigError> {
        let text = read_text(path)?;
        let config = Self::from_toml_str(&text, &path.display().to_string())?;
        let dir = path.parent().unwrap_or(Path::new("."));
        Ok(LoadedConfig {
            robot_path: dir.join(&config.robot),
            hal_path: dir.join(&config.hal),
            config,
        })
    }

    /// Checks every number; the message names the field.
    pub fn validate(&self) -> Result<(), String> {
        let l = &self.rt;
        if !(l.rate_hz.is_finite() && l.rate_hz > 0.0 && l.rate_hz <= 10_000.0) {
            return Err(format!(
                "loop.rate_hz = {} must be in (0, 10000]",
                l.rate_hz
            ));
        }
        if !(l.braking_lag_s.is_finite() && (0.0..=1.0).contains(&l.braking_lag_s)) {
            return Err(format!(
                "loop.braking_lag_s = {} must be in [0, 1]",
                l.braking_lag_s
            ));
        }
        if !(1..=64).contains(&l.substeps) {
            return Err(format!("loop.substeps = {} must be in 1..=64", l.substeps));
        }
        for (v, n) in [
            (l.subgoal_timeout_s, "loop.subgoal_timeout_s"),
            (l.state_timeout_s, "loop.state_timeout_s"),
            (self.input.max_age_s, "input.max_age_s"),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("{n} = {v} must be finite and > 0"));
            }
        }
        if !(1..=99).contains(&l.priority) {
            return Err(format!("loop.priority = {} must be in 1..=99", l.priority));
        }
        let i = &self.input;
        for k in 0..3 {
            if !(i.workspace_min[k].is_finite()
                && i.workspace_max[k].is_finite()
                && i.workspace_min[k] < i.workspace_max[k])
            {
                return Err(format!(
                    "input.workspace_min[{k}] must be finite and below input.workspace_max[{k}]"
                ));
            }
        }
        if self.ros.namespace.is_empty()
            || !self
                .ros
                .namespace
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_')
            || self.ros.namespace.starts_with(|c: char| c.is_ascii_digit())
        {
            return Err(format!(
                "ros.namespace = {:?} must be a ROS 2 name token (letters, digits, _; not starting with a digit)",
                self.ros.namespace
            ));
        }
        if self.ros.domain_id > 232 {
            return Err(format!(
                "ros.domain_id = {} must be in 0..=232",
                self.ros.domain_id
            ));
        }
        self.fabrics.validate()
    }
}
