//! Receding-horizon driver: at 10 Hz, re-plan from the latest state, grasp candidate and
//! obstacles, warm-started from the previous cycle, and hand out an end-effector subgoal.
//!
//! ```no_run
//! use rgf_planner::receding::{GraspCandidate, PlannerConfig, RecedingPlanner, CurrentConfig};
//! let mut planner = RecedingPlanner::dinova(PlannerConfig::default()).unwrap();
//! let state = CurrentConfig { q: [0.0; 9] };
//! let candidate = GraspCandidate {
//!     position: [1.2, 0.3, 0.72],
//!     orientation: [0.0, 0.7, 0.0, 0.7],
//!     approach: None,
//! };
//! match planner.update(&state, &candidate, &[]) {
//!     Ok(sub) => println!("EE subgoal {:?} (q_T {:?})", sub.ee_position, sub.q_final),
//!     Err(e) => eprintln!("keep the previous subgoal: {e}"),
//! }
//! ```

use crate::controller_kin::ControllerKin;
use crate::kin::{Config, KinError, Kinematics};
use crate::nlp::{Constraint, NlpError};
use crate::problem::{
    AxisName, CollisionLink, Grasp, Obstacle, Problem, ProblemError, Status, PROBLEM_FORMAT,
};
use crate::sqp::{Solver, SqpSettings, WarmStart};
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use std::time::Duration;

/// The fixed part of every cycle's problem.
#[derive(Debug, Clone)]
pub struct PlannerConfig {
    /// Waypoints N ≥ 3.
    pub waypoints: usize,
    /// End-effector frame.
    pub ee_frame: String,
    /// Links kept clear of obstacles.
    pub collision_links: Vec<CollisionLink>,
    /// EE axis aligned with the candidate's.
    pub align_axis: AxisName,
    /// Approach axis.
    pub approach_axis: AxisName,
    /// Approach-angle interval (rad).
    pub angle: [f64; 2],
    /// Alignment tolerance (rad).
    pub align_tolerance: f64,
    /// Position tolerance (m).
    pub position_tolerance: f64,
    /// Clearance tolerance (m).
    pub clearance_tolerance: f64,
    /// Solver settings (the time budget should stay below the 100 ms cycle).
    pub settings: SqpSettings,
}

impl Default for PlannerConfig {
    fn default() -> Self {
        Self {
            waypoints: 5,
            ee_frame: "tool_frame".into(),
            collision_links: vec![
                CollisionLink {
                    link: "chassis_link".into(),
                    radius: 0.6,
                },
                CollisionLink {
                    link: "upper_wrist_link".into(),
                    radius: 0.2,
                },
            ],
            align_axis: AxisName::X,
            approach_axis: AxisName::Z,
            angle: [0.0, std::f64::consts::FRAC_PI_2],
            align_tolerance: 0.01,
            position_tolerance: 0.0,
            clearance_tolerance: 0.01,
            settings: SqpSettings::default(),
        }
    }
}

/// The robot's latest joint configuration (what the planner starts from).
#[derive(Debug, Clone, Copy)]
pub struct CurrentConfig {
    /// Joint positions, planner order.
    pub q: Config,
}

/// Grasp candidate p⁻ from perception.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraspCandidate {
    /// Grasp point (world, m).
    pub position: [f64; 3],
    /// Orientation, quaternion x, y, z, w.
    pub orientation: [f64; 4],
    /// The object's own approach interval and axes (`rgf_msgs/GraspCandidate`); `None`
    /// (a bare `PoseStamped`) takes the configured `[nlp]` ones.
    pub approach: Option<Approach>,
}

/// How an object may be grasped: the free axis the tool aligns with and the approach
/// axis, tilted about the free axis anywhere in `angle` (rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Approach {
    /// Approach-angle interval [min, max] (rad).
    pub angle: [f64; 2],
    /// The candidate's axis the tool's aligned axis matches (the free axis).
    pub align_axis: AxisName,
    /// The candidate's approach axis.
    pub approach_axis: AxisName,
}

/// What the controller receives.
#[derive(Debug, Clone)]
pub struct Plan {
    /// End-effector position FK(q_T) (world, m).
    pub ee_position: Vector3<f64>,
    /// End-effector orientation FK(q_T).
    pub ee_orientation: UnitQuaternion<f64>,
    /// End-effector rotation matrix FK(q_T).
    pub ee_rotation: Matrix3<f64>,
    /// Final waypoint q_T.
    pub q_final: Config,
    /// All waypoints q_0..q_T.
    pub waypoints: Vec<Config>,
    /// Cost.
    pub objective: f64,
    /// Max violation (≤ feasibility tolerance).
    pub max_violation: f64,
    /// Solve wall time.
    pub solve_time: Duration,
    /// Whether the answer came from the warm start (vs. the θ multi-start).
    pub warm_started: bool,
}

/// Why a cycle produced no subgoal (the caller keeps the previous one).
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    /// Bad inputs (e.g. more than 16 obstacles, non-finite numbers).
    #[error("problem: {0}")]
    Problem(#[from] ProblemError),
    /// Problem and model do not match.
    #[error("model: {0}")]
    Nlp(#[from] NlpError),
    /// The solver did not find a feasible, converged answer.
    #[error("not solved ({status:?}): most violated {worst} by {violation:.3e}")]
    NotSolved {
        /// Solver status.
        status: Status,
        /// Most violated constraint at the best iterate.
        worst: Constraint,
        /// Its violation.
        violation: f64,
    },
}

/// The receding-horizon planner.
#[derive(Debug)]
pub struct RecedingPlanner<K: Kinematics = ControllerKin> {
    solver: Solver<K>,
    cfg: PlannerConfig,
    warm: Option<WarmStart>,
}

impl RecedingPlanner<ControllerKin> {
    /// A planner on the embedded deploy/dinova model.
    pub fn dinova(cfg: PlannerConfig) -> Result<Self, KinError> {
        Ok(Self::new(ControllerKin::dinova()?, cfg))
    }
}

impl<K: Kinematics + Clone + Send> RecedingPlanner<K> {
    /// A planner on a kinematic model.
    pub fn new(kin: K, cfg: PlannerConfig) -> Self {
        Self {
            solver: Solver::new(kin, cfg.settings.clone()),
            cfg,
            warm: None,
        }
    }

    /// Forget the previous solution (next cycle starts cold).
    pub fn reset(&mut self) {
        self.warm = None;
    }

    /// The problem this cycle solves.
    pub fn problem(
        &self,
        state: &CurrentConfig,
        candidate: &GraspCandidate,
        obstacles: &[Obstacle],
    ) -> Problem {
        let c = &self.cfg;
        let a = candidate.approach.unwrap_or(Approach {
            angle: c.angle,
            align_axis: c.align_axis,
            approach_axis: c.approach_axis,
        });
        Problem {
            format: PROBLEM_FORMAT.into(),
            waypoints: c.waypoints,
            q_start: state.q,
            ee_frame: c.ee_frame.clone(),
            grasp: Grasp {
                position: candidate.position,
                orientation: candidate.orientation,
                align_axis: a.align_axis,
                approach_axis: a.approach_axis,
                angle: a.angle,
                align_tolerance: c.align_tolerance,
                position_tolerance: c.position_tolerance,
            },
            collision_links: c.collision_links.clone(),
            obstacles: obstacles.to_vec(),
            clearance_tolerance: c.clearance_tolerance,
            meta: None,
        }
    }

    /// One planning cycle: q_0 = `state.q`, warm-started from the previous answer (its
    /// waypoints q_1..q_T with the new q_0), falling back to the θ multi-start.
    pub fn update(
        &mut self,
        state: &CurrentConfig,
        candidate: &GraspCandidate,
        obstacles: &[Obstacle],
    ) -> Result<Plan, PlanError> {
        let p = self.problem(state, candidate, obstacles);
        p.validate("")?;
        let sol = self.solver.solve(&p, self.warm.as_ref())?;
        if sol.status != Status::Solved {
            self.warm = None;
            return Err(PlanError::NotSolved {
                status: sol.status,
                worst: sol.worst,
                violation: sol.max_violation,
            });
        }
        self.warm = Some(sol.warm.clone());
        let q_final = *sol.q.last().expect("N >= 3");
        Ok(Plan {
            ee_position: sol.ee_position,
            ee_orientation: UnitQuaternion::from_rotation_matrix(
                &Rotation3::from_matrix_unchecked(sol.ee_rotation),
            ),
            ee_rotation: sol.ee_rotation,
            q_final,
            waypoints: sol.q,
            objective: sol.objective,
            max_violation: sol.max_violation,
            solve_time: sol.solve_time,
            warm_started: sol.theta.is_none(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn too_many_obstacles_is_an_error() {
        let mut planner = RecedingPlanner::dinova(PlannerConfig::default()).unwrap();
        let obs = vec![
            Obstacle {
                center: [5.0, 5.0, 0.3],
                radius: 0.1
            };
            17
        ];
        let cand = GraspCandidate {
            position: [1.2, 0.3, 0.72],
            orientation: [0.0, 0.7, 0.0, 0.7],
            approach: None,
        };
        let e = planner
            .update(&CurrentConfig { q: [0.0; 9] }, &cand, &obs)
            .unwrap_err();
        assert!(e.to_string().contains("obstacles"), "{e}");
    }
}
