//! The real-time loop: [`controller::Controller`] (per-tick logic, watchdogs, safe stop),
//! [`governor`] (the braking governor), [`run::run_loop`] (absolute deadlines, read → step → write), [`clock`] (CLOCK_MONOTONIC,
//! SCHED_FIFO, mlockall), [`input`] (lock-free hand-over from the non-RT side), [`gripper`] (the hand's
//! requests and state),
//! [`config`] (`controller.toml`) and [`stats`].

pub mod clock;
pub mod config;
pub mod controller;
pub mod governor;
pub mod gripper;
pub mod input;
pub mod limits;
pub mod operator;
pub mod run;
pub mod sources;
pub mod stats;

pub use controller::{Controller, Mode, StopReason};
pub use gripper::{GripperLane, GripperRequest, GripperStats};
pub use input::{Input, ObstacleSet, Subgoal};
pub use limits::CommandLimits;
pub use operator::{HaltCause, HaltRecord, OperatorCommand, OperatorGate};
pub use run::{
    loop_body, run_loop, BodyOutcome, LoopReport, OperatorReport, RunOptions, Telemetry,
};
pub use sources::{ObstacleSources, Source, MAX_PEERS};
