//! `planner.toml`: the planner node's configuration (cycle, NLP, solver, safety, ROS 2
//! naming). One loader for every reader: the ROS 2 node and `rgf-sim` (which takes its
//! `[safety]`).

use crate::controller_kin::ControllerKin;
use crate::problem::{AxisName, CollisionLink};
use crate::receding::PlannerConfig;
use crate::recovery::RecoveryConfig;
use crate::separation::SafetyConfig;
use crate::sqp::SqpSettings;
use crate::task::TaskConfig;
use rgf_controller::config::{
    parse_toml, parse_toml_all, read_text, ConfigError, ConfigErrors, FileErrors,
};
use serde::Deserialize;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// `planner.toml`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NodeConfig {
    /// `robot`: the robot config (robot.toml, naming its URDF) the planner plans with,
    /// relative to this file as read; [`NodeConfig::load`] resolves it. The controller's
    /// `controller.toml` names the same file, so an edited model reaches both.
    pub robot: PathBuf,
    /// `[cycle]`.
    pub cycle: CycleConfig,
    /// `[nlp]`.
    pub nlp: NlpConfig,
    /// `[solver]`.
    pub solver: SolverConfig,
    /// `[ros]`.
    pub ros: RosConfig,
    /// `[topics]`.
    #[serde(default)]
    pub topics: Topics,
    /// `[safety]`.
    #[serde(default)]
    pub safety: SafetyConfig,
    /// `[recovery]`; absent: none (an infeasible cycle sends nothing).
    #[serde(default)]
    pub recovery: Option<RecoveryConfig>,
    /// `[task]`: the pick-and-place phases ([`crate::task`]); absent: grasp only.
    #[serde(default)]
    pub task: Option<TaskConfig>,
}

/// `[cycle]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CycleConfig {
    /// Planning rate (Hz).
    pub rate_hz: f64,
    /// Subgoal validity (s).
    pub subgoal_validity_s: f64,
    /// Joint states older than this: no plan (s).
    pub state_timeout_s: f64,
    /// Candidates older than this are dropped; 0 keeps them (s).
    pub candidate_timeout_s: f64,
    /// Obstacle sources (perception, each peer) older than this are dropped (s).
    pub obstacle_timeout_s: f64,
    /// Whether the controller tracks the orientation.
    pub orientation_constrained: bool,
    /// The hand may touch static spheres no larger than this, centred within it of where
    /// it grasps or sets down (m; `rgf_controller::fabrics::touch`).
    pub touch_radius_m: f64,
}

/// `[nlp]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NlpConfig {
    /// Waypoints.
    pub waypoints: usize,
    /// End-effector frame.
    pub ee_frame: String,
    /// Aligned axis.
    pub align_axis: AxisName,
    /// Approach axis.
    pub approach_axis: AxisName,
    /// Approach-angle interval.
    pub angle: [f64; 2],
    /// Alignment tolerance.
    pub align_tolerance: f64,
    /// Position tolerance.
    pub position_tolerance: f64,
    /// Clearance tolerance.
    pub clearance_tolerance: f64,
    /// Nearest obstacle spheres kept.
    pub max_obstacles: usize,
    /// Links kept clear.
    pub collision_links: Vec<CollisionLink>,
}

/// `[solver]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolverConfig {
    /// Budget of one solve (ms).
    pub time_budget_ms: u64,
    /// Iterations per start.
    pub max_iter: u32,
    /// Worker threads of the multi-start (≥ 1). The answer does not depend on it (the
    /// multi-start's order-based rule); one thread keeps a core free and is what the
    /// simulator runs.
    pub threads: usize,
}

/// `[ros]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RosConfig {
    /// Namespace.
    pub namespace: String,
    /// Domain when ROS_DOMAIN_ID is unset.
    pub domain_id: u16,
    /// Peers.
    #[serde(default)]
    pub peers: Vec<String>,
}

/// `[topics]` (relative to the namespace unless absolute).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Topics {
    /// In: robot state.
    pub joint_states: String,
    /// In: grasp candidate as a bare pose (the configured interval applies).
    pub grasp_candidate: String,
    /// In: grasp candidate with its own approach interval (`rgf_msgs/GraspCandidate`).
    pub grasp: String,
    /// In: obstacles.
    pub obstacles: String,
    /// Out: subgoal for the controller.
    pub subgoal: String,
    /// Out: subgoal pose.
    pub ee_subgoal: String,
    /// Out: waypoints.
    pub planned_trajectory: String,
    /// Out: markers.
    pub markers: String,
    /// Out: diagnostics.
    pub diagnostics: String,
    /// In: the objects to move (`rgf_msgs/PickPlaceTask`; needs `[task]`).
    pub task: String,
    /// Out: the task's phase and counts (`rgf_msgs/TaskState`).
    pub task_state: String,
    /// Out: the task's gripper commands (`rgf_msgs/GripperCommand`, to the controller).
    pub gripper_command: String,
    /// In: the hand as the controller's loop read it (`rgf_msgs/GripperState`).
    pub gripper_state: String,
}

impl Default for Topics {
    fn default() -> Self {
        use rgf_ros::topics as t;
        Self {
            joint_states: t::JOINT_STATES.into(),
            grasp_candidate: t::GRASP_CANDIDATE.into(),
            grasp: t::GRASP.into(),
            obstacles: t::OBSTACLES.into(),
            subgoal: t::SUBGOAL.into(),
            ee_subgoal: t::EE_SUBGOAL.into(),
            planned_trajectory: t::PLANNED_TRAJECTORY.into(),
            markers: t::MARKERS.into(),
            diagnostics: t::DIAGNOSTICS.into(),
            task: t::TASK.into(),
            task_state: t::TASK_STATE.into(),
            gripper_command: t::GRIPPER_COMMAND.into(),
            gripper_state: t::GRIPPER_STATE.into(),
        }
    }
}

impl NodeConfig {
    /// Parses `text`, read from `path` (for its errors and for `robot`, which is resolved
    /// against the file's folder); no range checks ([`NodeConfig::check`] has them).
    pub fn parse(text: &str, path: &Path) -> Result<Self, ConfigError> {
        let mut c: Self = parse_toml(text, &path.display().to_string())?;
        c.robot = path.parent().unwrap_or(Path::new("")).join(&c.robot);
        Ok(c)
    }

    /// The robot model `robot` names (loaded from disk: the deploy files this config points
    /// at, never a model built into the binary).
    pub fn model(&self) -> Result<ControllerKin, String> {
        ControllerKin::load(&self.robot)
            .map_err(|e| format!("robot = {}: {e}", self.robot.display()))
    }

    /// Reads and checks a file: every problem, each naming the file and its field.
    pub fn load(path: &Path) -> Result<Self, ConfigErrors> {
        let mut errors = ConfigErrors::new();
        let c = Self::load_all(path, &mut errors);
        match c {
            Some(c) => errors.into_result(c),
            None => Err(errors),
        }
    }

    /// Reads a file and adds every problem of it to `errors`; the parsed config, whatever
    /// its range errors (so what it names can still be checked), unless it does not parse.
    pub fn load_all(path: &Path, errors: &mut ConfigErrors) -> Option<Self> {
        let file = path.display().to_string();
        let text = read_text(path).map_err(|e| errors.push(e)).ok()?;
        let mut c = parse_toml_all::<Self>(&text, &file, errors)?;
        c.robot = path.parent().unwrap_or(Path::new("")).join(&c.robot);
        c.check(&mut errors.file(file));
        Some(c)
    }

    /// Every problem, each naming `file` and its field.
    pub fn validate(&self, file: &str) -> Result<(), ConfigErrors> {
        rgf_hal::config::validated(file, |e| self.check(e))
    }

    /// Every problem, added to `e`, each naming its field; the ranges are documented beside
    /// each key in `deploy/dinova/planner.toml`.
    pub fn check(&self, e: &mut FileErrors<'_>) {
        let c = &self.cycle;
        e.range(c.rate_hz, (0.1, false, 100.0), "cycle.rate_hz", "Hz");
        e.range(
            c.subgoal_validity_s,
            (0.0, true, 10.0),
            "cycle.subgoal_validity_s",
            "s",
        );
        e.range(
            c.state_timeout_s,
            (0.0, true, 10.0),
            "cycle.state_timeout_s",
            "s",
        );
        e.range(
            c.candidate_timeout_s,
            (0.0, false, 3600.0),
            "cycle.candidate_timeout_s",
            "s",
        );
        e.range(
            c.obstacle_timeout_s,
            (0.0, true, 10.0),
            "cycle.obstacle_timeout_s",
            "s",
        );
        e.range(
            c.touch_radius_m,
            (0.0, true, rgf_controller::fabrics::MAX_TOUCH_RADIUS_M),
            "cycle.touch_radius_m",
            "m",
        );
        let n = &self.nlp;
        let pi = std::f64::consts::PI;
        // The NLP's interval: the unsigned angle from the approach axis (problem.rs).
        e.range(n.angle[0], (0.0, false, pi), "nlp.angle[0]", "rad");
        e.range(n.angle[1], (0.0, false, pi), "nlp.angle[1]", "rad");
        e.range(
            n.align_tolerance,
            (0.0, false, pi),
            "nlp.align_tolerance",
            "rad",
        );
        e.range(
            n.position_tolerance,
            (0.0, false, 1.0),
            "nlp.position_tolerance",
            "m",
        );
        e.range(
            n.clearance_tolerance,
            (0.0, false, 1.0),
            "nlp.clearance_tolerance",
            "m",
        );
        for (i, l) in n.collision_links.iter().enumerate() {
            e.range(
                l.radius,
                (0.0, true, 2.0),
                &format!("nlp.collision_links[{i}].radius"),
                "m",
            );
        }
        e.check(
            n.angle[0].is_nan() || n.angle[1].is_nan() || n.angle[0] <= n.angle[1],
            "nlp.angle",
            format!(
                "[{}, {}]: the minimum must not exceed the maximum",
                n.angle[0], n.angle[1]
            ),
        );
        e.check(
            (1..=64).contains(&self.solver.threads),
            "solver.threads",
            format!("{} must be in 1..=64", self.solver.threads),
        );
        e.check(
            (3..=50).contains(&n.waypoints),
            "nlp.waypoints",
            format!("{} must be in 3..=50", n.waypoints),
        );
        e.check(
            (1..=16).contains(&n.max_obstacles),
            "nlp.max_obstacles",
            format!("{} must be in 1..=16 (the NLP's limit)", n.max_obstacles),
        );
        e.check(
            !n.collision_links.is_empty(),
            "nlp.collision_links",
            "at least one link must be kept clear",
        );
        let s = &self.solver;
        e.check(
            (1..=10_000).contains(&s.time_budget_ms),
            "solver.time_budget_ms",
            format!("{} must be in 1..=10000 ms", s.time_budget_ms),
        );
        e.check(
            (1..=10_000).contains(&s.max_iter),
            "solver.max_iter",
            format!("{} must be in 1..=10000", s.max_iter),
        );
        self.safety.check(e);
        if let Some(r) = &self.recovery {
            r.check(e);
        }
        if let Some(t) = &self.task {
            t.check(e);
        }
        let token = |t: &str| {
            !t.is_empty()
                && t.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
                && !t.starts_with(|c: char| c.is_ascii_digit())
        };
        e.check(
            token(&self.ros.namespace),
            "ros.namespace",
            format!(
                "{:?} must be a ROS 2 name token (letters, digits, _)",
                self.ros.namespace
            ),
        );
        for (i, p) in self.ros.peers.iter().enumerate() {
            e.check(
                token(p),
                format!("ros.peers[{i}]"),
                format!("{p:?} must be a ROS 2 name token"),
            );
        }
        e.check(
            self.ros.domain_id <= 232,
            "ros.domain_id",
            format!("{} must be in 0..=232", self.ros.domain_id),
        );
    }

    /// What the robot model must have for this config, added to `e`: the end-effector frame
    /// and every collision link (field names as in `planner.toml`).
    pub fn check_model(
        &self,
        model: &rgf_controller::model::Model<9>,
        model_file: &str,
        e: &mut FileErrors<'_>,
    ) {
        e.check(
            model.frame_index(&self.nlp.ee_frame).is_some(),
            "nlp.ee_frame",
            format!(
                "{:?} is not a frame of the robot model {model_file}",
                self.nlp.ee_frame
            ),
        );
        for (i, l) in self.nlp.collision_links.iter().enumerate() {
            e.check(
                model.frame_index(&l.link).is_some(),
                format!("nlp.collision_links[{i}].link"),
                format!(
                    "{:?} is not a frame of the robot model {model_file}",
                    l.link
                ),
            );
        }
    }

    /// The receding-horizon planner's config.
    pub fn planner(&self) -> PlannerConfig {
        let n = &self.nlp;
        let settings = SqpSettings {
            time_budget: Duration::from_millis(self.solver.time_budget_ms),
            max_iter: self.solver.max_iter,
            threads: self.solver.threads,
            ..SqpSettings::default()
        };
        PlannerConfig {
            waypoints: n.waypoints,
            ee_frame: n.ee_frame.clone(),
            collision_links: n.collision_links.clone(),
            align_axis: n.align_axis,
            approach_axis: n.approach_axis,
            angle: n.angle,
            align_tolerance: n.align_tolerance,
            position_tolerance: n.position_tolerance,
            clearance_tolerance: n.clearance_tolerance,
            settings,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deploy_config_loads() {
        let p = concat!(env!("CARGO_MANIFEST_DIR"), "/../deploy/dinova/planner.toml");
        let c = NodeConfig::load(Path::new(p)).unwrap();
        assert_eq!(c.cycle.rate_hz, 10.0);
        assert_eq!(c.planner().waypoints, 5);
        assert_eq!(c.topics.subgoal, "subgoal");
        assert!(c.safety.moving_obstacle_horizon_s > 0.0);
    }

    #[test]
    fn bad_safety_horizon_names_its_field() {
        let p = concat!(env!("CARGO_MANIFEST_DIR"), "/../deploy/dinova/planner.toml");
        let text = std::fs::read_to_string(p).unwrap();
        let bad = text.replace(
            "moving_obstacle_horizon_s = 2.5",
            "moving_obstacle_horizon_s = -1.0",
        );
        assert_ne!(bad, text);
        let c: NodeConfig = toml::from_str(&bad).unwrap();
        let e = c.validate("planner.toml").unwrap_err().to_string();
        assert_eq!(
            e,
            "planner.toml: safety.moving_obstacle_horizon_s: -1 must be in [0, 10] s"
        );
        let unknown = text.replace("moving_obstacle_horizon_s", "horizon_s");
        assert!(toml::from_str::<NodeConfig>(&unknown).is_err());
    }
}
