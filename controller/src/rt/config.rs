//! `controller.toml`: the loop, watchdogs, input limits, ROS 2 naming and the fabric
//! parameters. Robot geometry and joint limits are not here: they come from the robot
//! config it names (one source of truth).

use crate::config::{parse_toml, parse_toml_all, read_text, ConfigError, ConfigErrors, FileErrors};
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
    /// What happens around faults: the fault marker, starting paused, exit deadlines.
    #[serde(default)]
    pub supervision: SupervisionConfig,
}

/// `[supervision]`: never a zombie, and never a silent resume after a fault
/// ([`crate::supervisor`], [`crate::fault_marker`]).
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct SupervisionConfig {
    /// Start paused (hold, subgoals ignored until an operator resumes) when the fault
    /// marker exists, i.e. the last run ended on a fault. Needs `fault_marker`.
    pub start_paused_after_fault: bool,
    /// The fault marker file, relative to this file (none: faults are not recorded).
    pub fault_marker: Option<PathBuf>,
    /// A panic anywhere → the process ends at the latest this long after it (s, (0, 1]).
    pub panic_exit_s: f64,
    /// SIGTERM → if the controlled stop has not ended after this long, the process exits
    /// with a fault (s, [0.1, 30]; keep it below the unit's `TimeoutStopSec`).
    pub stop_grace_s: f64,
}

impl Default for SupervisionConfig {
    fn default() -> Self {
        Self {
            start_paused_after_fault: false,
            fault_marker: None,
            panic_exit_s: 0.9,
            stop_grace_s: 3.0,
        }
    }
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
    /// Oldest input accepted (s); an obstacle source older than this is dropped, checked
    /// every tick.
    pub max_age_s: f64,
    /// Whether the robot needs fresh perception to pursue a subgoal: without it the loop
    /// holds (fabric without attractor, still avoiding what is fresh). Default true.
    #[serde(default = "yes")]
    pub obstacles_required: bool,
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
    /// Path of the fault marker (`[supervision] fault_marker`), if any.
    pub fault_marker_path: Option<PathBuf>,
}

impl ControllerConfig {
    /// Parses and checks TOML text; `file` names it in errors. Every error: the parse
    /// errors ([`parse_toml_all`]) and every out-of-range field.
    pub fn from_toml_str(text: &str, file: &str) -> Result<Self, ConfigErrors> {
        let mut all = ConfigErrors::new();
        let Some(c) = parse_toml_all::<Self>(text, file, &mut all) else {
            return Err(all);
        };
        c.check(&mut all.file(file));
        all.into_result(c)
    }

    /// Parses TOML text without the range checks ([`ControllerConfig::check`]).
    pub fn parse(text: &str, file: &str) -> Result<Self, ConfigError> {
        parse_toml(text, file)
    }

    /// Reads and checks a file, resolving the paths it names.
    pub fn load(path: &Path) -> Result<LoadedConfig, ConfigErrors> {
        let text = read_text(path)?;
        let config = Self::from_toml_str(&text, &path.display().to_string())?;
        Ok(LoadedConfig::resolve(config, path))
    }

    /// Reads a file and adds every problem of it to `errors`: `Ok` with the parsed config
    /// (whatever its range errors), or `Err` when it does not parse, with the `robot` and
    /// `hal` paths when they could still be read from the TOML (so the files they name can
    /// be checked too).
    pub fn load_all(
        path: &Path,
        errors: &mut ConfigErrors,
    ) -> Result<LoadedConfig, Option<(PathBuf, PathBuf)>> {
        let file = path.display().to_string();
        let text = match read_text(path) {
            Ok(t) => t,
            Err(e) => {
                errors.push(e);
                return Err(None);
            }
        };
        match parse_toml_all::<Self>(&text, &file, errors) {
            Some(c) => {
                c.check(&mut errors.file(&file));
                Ok(LoadedConfig::resolve(c, path))
            }
            None => {
                let dir = path.parent().unwrap_or(Path::new("."));
                Err(text.parse::<toml::Table>().ok().and_then(|t| {
                    let robot = t.get("robot")?.as_str()?;
                    let hal = t.get("hal")?.as_str()?;
                    Some((dir.join(robot), dir.join(hal)))
                }))
            }
        }
    }

    /// Every problem, each naming `file` and its field.
    pub fn validate(&self, file: &str) -> Result<(), ConfigErrors> {
        rgf_hal::config::validated(file, |e| self.check(e))
    }

    /// Every problem, added to `e`, each naming its field. The ranges are documented beside
    /// each key in `deploy/dinova/controller.toml`.
    pub fn check(&self, e: &mut FileErrors<'_>) {
        let l = &self.rt;
        e.range(l.rate_hz, (1.0, false, 1000.0), "loop.rate_hz", "Hz");
        e.range(
            l.braking_lag_s,
            (0.0, false, 1.0),
            "loop.braking_lag_s",
            "s",
        );
        e.range(
            l.subgoal_timeout_s,
            (0.0, true, 10.0),
            "loop.subgoal_timeout_s",
            "s",
        );
        e.range(
            l.state_timeout_s,
            (0.0, true, 1.0),
            "loop.state_timeout_s",
            "s",
        );
        e.range(
            self.input.max_age_s,
            (0.0, true, 10.0),
            "input.max_age_s",
            "s",
        );
        let s = &self.supervision;
        e.range(
            s.panic_exit_s,
            (0.0, true, 1.0),
            "supervision.panic_exit_s",
            "s",
        );
        e.range(
            s.stop_grace_s,
            (0.1, false, 30.0),
            "supervision.stop_grace_s",
            "s",
        );
        let periods = l.braking_lag_s * l.rate_hz;
        let most = crate::rt::governor::HISTORY as f64;
        e.check(
            periods.is_nan() || periods <= most,
            "loop.braking_lag_s",
            format!(
                "{} s is {periods:.0} control periods at {} Hz; the governor models a lag of at \
                 most {most:.0} periods ({:.3} s at this rate)",
                l.braking_lag_s,
                l.rate_hz,
                most / l.rate_hz
            ),
        );
        e.check(
            (1..=64).contains(&l.substeps),
            "loop.substeps",
            format!("{} must be in 1..=64", l.substeps),
        );
        e.check(
            (1..=99).contains(&l.priority),
            "loop.priority",
            format!("{} must be in 1..=99", l.priority),
        );
        e.check(
            !(s.start_paused_after_fault && s.fault_marker.is_none()),
            "supervision.start_paused_after_fault",
            "true needs supervision.fault_marker",
        );
        e.check(
            !s.fault_marker
                .as_ref()
                .is_some_and(|p| p.as_os_str().is_empty()),
            "supervision.fault_marker",
            "must not be empty",
        );
        let i = &self.input;
        for k in 0..3 {
            e.check(
                i.workspace_min[k].is_finite()
                    && i.workspace_max[k].is_finite()
                    && i.workspace_min[k].abs() <= 1000.0
                    && i.workspace_max[k].abs() <= 1000.0
                    && i.workspace_min[k] < i.workspace_max[k],
                format!("input.workspace_min[{k}]"),
                format!(
                    "{} must be below input.workspace_max[{k}] = {}, both within ±1000 m",
                    i.workspace_min[k], i.workspace_max[k]
                ),
            );
        }
        let ns = &self.ros.namespace;
        e.check(
            !ns.is_empty()
                && ns.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
                && !ns.starts_with(|c: char| c.is_ascii_digit()),
            "ros.namespace",
            format!(
                "{ns:?} must be a ROS 2 name token (letters, digits, _; not starting with a digit)"
            ),
        );
        e.check(
            self.ros.domain_id <= 232,
            "ros.domain_id",
            format!("{} must be in 0..=232", self.ros.domain_id),
        );
        self.fabrics.check(e);
    }
}

impl LoadedConfig {
    /// Resolves the paths `config` names, relative to its file `path`.
    pub fn resolve(config: ControllerConfig, path: &Path) -> Self {
        let dir = path.parent().unwrap_or(Path::new("."));
        Self {
            robot_path: dir.join(&config.robot),
            hal_path: dir.join(&config.hal),
            fault_marker_path: config
                .supervision
                .fault_marker
                .as_ref()
                .map(|m| dir.join(m)),
            config,
        }
    }
}
