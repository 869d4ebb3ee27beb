//! The messages between the gripper driver's RT side and the ROS 2 thread, and the
//! non-RT end of its queues.

use crate::spsc::{Rx, Tx};
use crate::time::Time;

/// Capacity of the request queue (RT → non-RT).
pub const REQUEST_QUEUE: usize = 8;
/// Capacity of the event queue (non-RT → RT).
pub const EVENT_QUEUE: usize = 64;

/// What the RT side asks the ROS 2 thread to do.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GripperRequest {
    /// Send a `GripperCommand` goal (it preempts the previous one at the server).
    Goal {
        /// This driver's goal number.
        id: u32,
        /// `command.position`, rad of the finger joint.
        position_rad: f64,
        /// `command.max_effort`.
        max_effort: f64,
    },
    /// Cancel goal `id` (the controller then holds the fingers where they are).
    Cancel {
        /// goal number
        id: u32,
    },
}

/// How a goal ended (`action_msgs/GoalStatus`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GoalOutcome {
    /// SUCCEEDED (reached, or stalled with `allow_stalling`).
    Succeeded,
    /// ABORTED (or any status that is not a terminal success or cancel).
    Aborted,
    /// CANCELED (preempted by a newer goal, or on request).
    Canceled,
}

/// What the ROS 2 thread hands the RT side.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GripperEvent {
    /// The finger joint's position from `/joint_states`, stamped on receipt (loop clock).
    Position {
        /// receipt time
        stamp: Time,
        /// rad
        position_rad: f64,
    },
    /// The server accepted goal `id`.
    Accepted {
        /// goal number
        id: u32,
    },
    /// The server rejected goal `id`.
    Rejected {
        /// goal number
        id: u32,
    },
    /// Goal `id` could not be sent (DDS write error).
    SendFailed {
        /// goal number
        id: u32,
    },
    /// Feedback on goal `id`.
    Feedback {
        /// goal number
        id: u32,
        /// rad
        position_rad: f64,
        /// stalled
        stalled: bool,
        /// reached_goal
        reached_goal: bool,
    },
    /// Goal `id` ended.
    Result {
        /// goal number
        id: u32,
        /// its terminal status
        outcome: GoalOutcome,
        /// rad
        position_rad: f64,
        /// stalled
        stalled: bool,
        /// reached_goal
        reached_goal: bool,
    },
}

/// The non-RT end of the gripper driver's queues.
#[derive(Debug)]
pub struct GripperLink {
    pub(super) events: Tx<GripperEvent>,
    pub(super) requests: Rx<GripperRequest>,
    /// Events the RT side had no room for.
    pub events_dropped: u64,
}

impl GripperLink {
    /// Hand an event to the RT side (dropped and counted if its queue is full).
    pub fn push_event(&mut self, e: GripperEvent) -> bool {
        let ok = self.events.enqueue(e).is_ok();
        if !ok {
            self.events_dropped += 1;
        }
        ok
    }
    /// The next request to carry out.
    pub fn pop_request(&mut self) -> Option<GripperRequest> {
        self.requests.dequeue()
    }
}
