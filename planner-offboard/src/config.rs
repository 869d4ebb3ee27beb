//! `planner.toml`: the planner node's configuration (cycle, NLP, solver, safety, ROS 2
//! naming). One loader for every reader: the ROS 2 node and `rgf-sim` (which takes its
//! `[safety]`).

use crate::problem::{AxisName, CollisionLink};
use crate::receding::PlannerConfig;
use crate::separation::SafetyConfig;
use crate::sqp::SqpSettings;
use serde::Deserialize;
use std::path::Path;
use std::time::Duration;

/// `planner.toml`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NodeConfig {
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
        use rgf_controller::ros::topics as t;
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
    /// Reads and checks a file.
    pub fn load(path: &Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let c: Self = toml::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
        c.validate()
            .map_err(|e| format!("{}: {e}", path.display()))?;
        Ok(c)
    }

    pub(crate) fn validate(&self) -> Result<(), String> {
        let c = &self.cycle;
        if !(c.rate_hz.is_finite() && c.rate_hz > 0.0 && c.rate_hz <= 1000.0) {
            return Err(format!(
                "cycle.rate_hz = {} must be in (0, 1000]",
                c.rate_hz
            ));
        }
        for (v, n) in [
            (c.subgoal_validity_s, "cycle.subgoal_validity_s"),
            (c.state_timeout_s, "cycle.state_timeout_s"),
            (c.obstacle_timeout_s, "cycle.obstacle_timeout_s"),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("{n} = {v} must be finite and > 0"));
            }
        }
        if !(c.candidate_timeout_s.is_finite() && c.candidate_timeout_s >= 0.0) {
            return Err("cycle.candidate_timeout_s must be finite and >= 0".into());
        }
        if self.nlp.waypoints < 3 {
            return Err("nlp.waypoints must be >= 3".into());
        }
        self.safety.validate()?;
        if !(1..=64).contains(&self.solver.threads) {
            return Err(format!(
                "solver.threads = {} must be in 1..=64",
                self.solver.threads
            ));
        }
        if self.nlp.max_obstacles > 16 {
            return Err("nlp.max_obstacles must be <= 16 (the NLP's limit)".into());
        }
        if self.ros.domain_id > 232 {
            return Err("ros.domain_id must be in 0..=232".into());
        }
        Ok(())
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
