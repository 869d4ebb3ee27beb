//! The robot configuration file (`robot.toml`): what a URDF cannot say.
//!
//! One source of truth: position and velocity limits come from the URDF's `<limit>` tags,
//! acceleration limits, collision spheres, self-collision pairs, the DoF order and the
//! end-effector frame come from here. Units: metres, radians, seconds; sphere centres are
//! in the named link's frame.

use serde::Deserialize;
use std::path::{Path, PathBuf};

/// Errors while reading a configuration file. Each names the file.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{file}: cannot read: {source}")]
    Io {
        /// The file.
        file: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// The TOML did not parse or did not match the schema (unknown or missing field, wrong type).
    #[error("{file}: {message}")]
    Parse {
        /// The file.
        file: String,
        /// The parser's message, which names the field and line.
        message: String,
    },
}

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
        toml::from_str(text).map_err(|e| ConfigError::Parse {
            file: file.to_owned(),
            message: e.to_string().trim_end().to_owned(),
        })
    }

    /// Reads and parses a config file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = read_text(path)?;
        Self::from_toml_str(&text, &path.display().to_string())
    }
}

/// A number for an error message: plain when ordinary, in exponent form when huge or tiny
/// Pushes "`name` = v must be in [lo, hi] unit" onto `errors` unless `v` is finite and in
/// the range; `(lo, lo_open, hi)`: the lower bound is excluded when `lo_open`. One wording
/// for every config file's range errors.
pub fn check_range(
    errors: &mut Vec<String>,
    v: f64,
    (lo, lo_open, hi): (f64, bool, f64),
    name: &str,
    unit: &str,
) {
    let above = if lo_open { v > lo } else { v >= lo };
    if !(v.is_finite() && above && v <= hi) {
        let l = if lo_open { "(" } else { "[" };
        errors.push(format!(
            "{name} = {} must be in {l}{lo}, {hi}] {unit}",
            show_number(v)
        ));
    }
}

/// (`1e300`, not three hundred digits).
pub fn show_number(v: f64) -> String {
    let a = v.abs();
    if a != 0.0 && a.is_finite() && !(1e-4..1e6).contains(&a) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// Reads a whole text file with an error that names it.
pub fn read_text(path: &Path) -> Result<String, ConfigError> {
    std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
        file: path.display().to_string(),
        source,
    })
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
