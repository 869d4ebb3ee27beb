//! `planner.toml`: the planner node's configuration (cycle, NLP, solver, safety, ROS 2
//! naming). One loader for every reader: the ROS 2 node and `rgf-sim` (which takes its
//! `[safety]`).

use crate::controller_kin::ControllerKin;
use crate::problem::{AxisName, CollisionLink};
use crate::receding::PlannerConfig;
use crate::recovery::RecoveryConfig;
use crate::separation::SafetyConfig;
use crate::sqp::SqpSettings;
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
        }
    }
}

impl NodeConfig {
    /// Parses `text`, read from `path` (for its errors and for `robot`, which is resolved
    /// against the file's folder); no range checks ([`NodeConfig::errors`] has them).
    pub fn parse(text: &str, path: &Path) -> Result<Self, String> {
        let mut c: Self = toml::from_str(text).map_err(|e| format!("{}: {e}", path.display()))?;
        c.robot = path.parent().unwrap_or(Path::new("")).join(&c.robot);
        Ok(c)
    }

    /// The robot model `robot` names (loaded from disk: the deploy files this config points
    /// at, never a model built into the binary).
    pub fn model(&self) -> Result<ControllerKin, String> {
        ControllerKin::load(&self.robot)
            .map_err(|e| format!("robot = {}: {e}", self.robot.display()))
    }

    /// Reads and checks a file (every problem, one per line, each `file: field ...`).
    pub fn load(path: &Path) -> Result<Self, String> {
        Self::load_all(path).map_err(|e| e.join("\n"))
    }

    /// Reads and checks a file; every problem, each `file: field ...`.
    pub fn load_all(path: &Path) -> Result<Self, Vec<String>> {
        let file = path.display();
        let text = std::fs::read_to_string(path).map_err(|e| vec![format!("{file}: {e}")])?;
        let c = Self::parse(&text, path).map_err(|e| vec![e])?;
        let errors: Vec<String> = c
            .errors()
            .into_iter()
            .map(|e| format!("{file}: {e}"))
            .collect();
        if errors.is_empty() {
            Ok(c)
        } else {
            Err(errors)
        }
    }

    /// The first problem, if any.
    #[cfg(test)]
    pub(crate) fn validate(&self) -> Result<(), String> {
        match self.errors().into_iter().next() {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }

    /// Every problem, each naming its field; the ranges are documented beside each key in
    /// `deploy/dinova/planner.toml`.
    pub fn errors(&self) -> Vec<String> {
        let mut e = Vec::new();
        let mut range = |v: f64, lo: f64, lo_open: bool, hi: f64, name: &str, unit: &str| {
            rgf_controller::config::check_range(&mut e, v, (lo, lo_open, hi), name, unit)
        };
        let c = &self.cycle;
        range(c.rate_hz, 0.1, false, 100.0, "cycle.rate_hz", "Hz");
        range(
            c.subgoal_validity_s,
            0.0,
            true,
            10.0,
            "cycle.subgoal_validity_s",
            "s",
        );
        range(
            c.state_timeout_s,
            0.0,
            true,
            10.0,
            "cycle.state_timeout_s",
            "s",
        );
        range(
            c.candidate_timeout_s,
            0.0,
            false,
            3600.0,
            "cycle.candidate_timeout_s",
            "s",
        );
        range(
            c.obstacle_timeout_s,
            0.0,
            true,
            10.0,
            "cycle.obstacle_timeout_s",
            "s",
        );
        let n = &self.nlp;
        let pi = std::f64::consts::PI;
        range(n.angle[0], -pi, false, pi, "nlp.angle[0]", "rad");
        range(n.angle[1], -pi, false, pi, "nlp.angle[1]", "rad");
        range(
            n.align_tolerance,
            0.0,
            false,
            pi,
            "nlp.align_tolerance",
            "rad",
        );
        range(
            n.position_tolerance,
            0.0,
            false,
            1.0,
            "nlp.position_tolerance",
            "m",
        );
        range(
            n.clearance_tolerance,
            0.0,
            false,
            1.0,
            "nlp.clearance_tolerance",
            "m",
        );
        for (i, l) in n.collision_links.iter().enumerate() {
            range(
                l.radius,
                0.0,
                true,
                2.0,
                &format!("nlp.collision_links[{i}].radius"),
                "m",
            );
        }
        if n.angle[0] > n.angle[1] {
            e.push(format!(
                "nlp.angle = [{}, {}]: the minimum must not exceed the maximum",
                n.angle[0], n.angle[1]
            ));
        }
        if !(1..=64).contains(&self.solver.threads) {
            e.push(format!(
                "solver.threads = {} must be in 1..=64",
                self.solver.threads
            ));
        }
        if !(3..=50).contains(&n.waypoints) {
            e.push(format!("nlp.waypoints = {} must be in 3..=50", n.waypoints));
        }
        if !(1..=16).contains(&n.max_obstacles) {
            e.push(format!(
                "nlp.max_obstacles = {} must be in 1..=16 (the NLP's limit)",
                n.max_obstacles
            ));
        }
        if n.collision_links.is_empty() {
            e.push("nlp.collision_links: at least one link must be kept clear".into());
        }
        let s = &self.solver;
        if !(1..=10_000).contains(&s.time_budget_ms) {
            e.push(format!(
                "solver.time_budget_ms = {} must be in 1..=10000 ms",
                s.time_budget_ms
            ));
        }
        if !(1..=10_000).contains(&s.max_iter) {
            e.push(format!(
                "solver.max_iter = {} must be in 1..=10000",
                s.max_iter
            ));
        }
        if let Err(m) = self.safety.validate() {
            e.push(m);
        }
        if let Some(r) = &self.recovery {
            r.errors(&mut e);
        }
        let token = |t: &str| {
            !t.is_empty()
                && t.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
                && !t.starts_with(|c: char| c.is_ascii_digit())
        };
        if !token(&self.ros.namespace) {
            e.push(format!(
                "ros.namespace = {:?} must be a ROS 2 name token (letters, digits, _)",
                self.ros.namespace
            ));
        }
        for (i, p) in self.ros.peers.iter().enumerate() {
            if !token(p) {
                e.push(format!("ros.peers[{i}] = {p:?} must be a ROS 2 name token"));
            }
        }
        if self.ros.domain_id > 232 {
            e.push(format!(
                "ros.domain_id = {} must be in 0..=232",
                self.ros.domain_id
            ));
        }
        e
    }

    /// What the robot model must have for this config: the end-effector frame and every
    /// collision link (field names as in `planner.toml`).
    pub fn model_errors(
        &self,
        model: &rgf_controller::model::Model<9>,
        model_file: &str,
    ) -> Vec<String> {
        let mut e = Vec::new();
        if model.frame_index(&self.nlp.ee_frame).is_none() {
            e.push(format!(
                "nlp.ee_frame = {:?} is not a frame of the robot model {model_file}",
                self.nlp.ee_frame
            ));
        }
        for (i, l) in self.nlp.collision_links.iter().enumerate() {
            if model.frame_index(&l.link).is_none() {
                e.push(format!(
                    "nlp.collision_links[{i}].link = {:?} is not a frame of the robot model {model_file}",
                    l.link
                ));
            }
        }
        e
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
        let e = c.validate().unwrap_err();
        assert!(e.contains("safety.moving_obstacle_horizon_s"), "{e}");
        let unknown = text.replace("moving_obstacle_horizon_s", "horizon_s");
        assert!(toml::from_str::<NodeConfig>(&unknown).is_err());
    }
}
