//! `control_msgs/action/GripperCommand` and its `control_msgs/GripperCommand`, field for
//! field in `.action` / `.msg` order.

use ros2_client::Message;
use serde::{Deserialize, Serialize};

/// `control_msgs/GripperCommand`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct GripperCommand {
    /// Finger joint position (rad for the Gen3 Lite).
    pub position: f64,
    /// Largest effort.
    pub max_effort: f64,
}
impl Message for GripperCommand {}

/// The action's goal.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct GripperCommandGoal {
    /// The command.
    pub command: GripperCommand,
}
impl Message for GripperCommandGoal {}

/// The action's result (and, with the same fields, its feedback).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct GripperCommandResult {
    /// Position at the end, rad.
    pub position: f64,
    /// Effort at the end.
    pub effort: f64,
    /// The fingers stopped short of the goal.
    pub stalled: bool,
    /// The fingers reached the goal within tolerance.
    pub reached_goal: bool,
}
impl Message for GripperCommandResult {}

/// The action's feedback.
pub type GripperCommandFeedback = GripperCommandResult;

/// The action type.
pub const ACTION: (&str, &str) = ("control_msgs", "GripperCommand");
