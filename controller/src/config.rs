//! The robot configuration file (`robot.toml`): what a URDF cannot say.
//!
//! One source of truth: position and velocity limits come from the URDF's `<limit>` tags,
//! acceleration limits, collision spheres, self-collision pairs, the DoF order and the
//! end-effector frame come from here. Units: metres, radians, seconds; sphere centres are
//! in the named link's frame.

use serde::Deserialize;
use std::path::{Path, PathBuf};

/// The configuration error of every crate (`rgf_hal::config`: its lowest), and the helpers
/// every config file's loader and checks share.
pub use rgf_hal::config::{
    parse_toml, parse_toml_all, read_text, show_number, ConfigError, ConfigErrors, FileErrors,
};

/// `robot.toml` as written on disk.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RobotConfig {
    /// The kinematic model: URDF, root, end effector and DoF order.
    pub model: ModelSection,
    /// Limits URDF cannot express.
    pub limits: LimitsSection,
    /// Collision spheres, in link frames.
    #[serde(default, rename = "sphere")]
    pub spheres: Vec<SphereConfig>,
    /// Self-collision link pairs.
    #[serde(default)]
    pub self_collision: SelfCollisionSection,
}

/// `[model]`.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ModelSection {
    /// URDF path, relative to the config file.
    pub urdf: PathBuf,
    /// The root link (the world frame).
    pub root: String,
    /// The end-effector frame the attractor drives.
    pub end_effector: String,
    /// The movable joints in DoF order; every q, q̇ and command uses this order.
    pub joints: Vec<String>,
    /// Extra frames to compute (besides the end effector and sphere links).
    #[serde(default)]
    pub extra_frames: Vec<String>,
}

/// `[limits]`.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LimitsSection {
    /// Acceleration limit per joint in `model.joints` order (m/s² or rad/s²).
    pub acceleration: Vec<f64>,
}

/// One `[[sphere]]`.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SphereConfig {
    /// The link the sphere is fixed to.
    pub link: String,
    /// Centre in the link frame (m).
    pub center: [f64; 3],
    /// Radius (m).
    pub radius: f64,
}

/// `[self_collision]`.
#[derive(Debug, Clone, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SelfCollisionSection {
    /// Link pairs; every sphere of the first is checked against every sphere of the second.
    #[serde(default)]
    pub pairs: Vec<[String; 2]>,
}

impl RobotConfig {
    /// Parses a config from TOML text; `file` names the source in errors.
    pub fn from_toml_str(text: &str, file: &str) -> Result<Self, ConfigError> {
        parse_toml(text, file)
    }

    /// Reads and parses a config file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = read_text(path)?;
        Self::from_toml_str(&text, &path.display().to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deploy_config_parses() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/dinova/robot.toml");
        let cfg = RobotConfig::load(&path).unwrap();
        assert_eq!(cfg.model.joints.len(), 9);
        assert_eq!(cfg.spheres.len(), 31);
        assert_eq!(cfg.self_collision.pairs.len(), 14);
        assert_eq!(cfg.limits.acceleration.len(), 9);
    }

    #[test]
    fn unknown_field_is_named() {
        let text = "[model]\nurdf='a'\nroot='w'\nend_effector='t'\njoints=[]\nbogus=1\n[limits]\nacceleration=[]\n";
        let err = RobotConfig::from_toml_str(text, "x.toml")
            .unwrap_err()
            .to_string();
        assert!(err.contains("x.toml") && err.contains("bogus"), "{err}");
    }
}
