//! RGF grasp planner: the grasp NLP of `rgf-grasp-problem/1` solved by an SQP on Clarabel,
//! and the receding-horizon driver that turns it into end-effector subgoals at 10 Hz.
//!
//! Layering (as Clarabel's): problem data ([`problem`], [`nlp`]) → settings
//! ([`sqp::SqpSettings`]) → solver ([`sqp::Solver`], QPs in [`qp`]) → solution with status
//! ([`sqp::Solution`]). [`receding::RecedingPlanner`] is the API the ROS 2 node and the
//! simulator call. The benchmark over a problem folder (`rgf-planner-bench`) and the
//! independent kinematics it and the tests check answers with (`ChainModel`) are in
//! rgf-testkit.

// Numeric kernels index several arrays in lockstep (blocks, joints, rows); range loops are clearer there.
#![allow(clippy::needless_range_loop)]

pub use rgf_hal::alloc_count;
pub mod config;
pub mod controller_kin;
pub mod cycle;
pub mod fuzzing;
pub mod guess;
pub mod intake;
pub mod kin;
pub mod nlp;
pub mod problem;
pub mod qp;
pub mod receding;
pub mod recovery;
pub mod separation;
pub mod sim;
pub mod sqp;
pub mod start_check;
pub mod stdout;
pub mod task;

pub use problem::{Problem, SolutionLine, Status};
pub use receding::{Plan, RecedingPlanner};
pub use sqp::{Solution, Solver, SqpSettings, WarmStart};

/// The solution line of `sol` for its problem.
pub fn solution_line(sol: &Solution) -> SolutionLine {
    SolutionLine {
        format: problem::SOLUTION_FORMAT.into(),
        status: sol.status,
        q: sol.q.clone(),
        objective: sol.objective,
        max_violation: sol.max_violation,
        solve_time_us: sol.solve_time.as_micros() as u64,
        iterations: sol.iterations,
        start_collision: None,
    }
}
