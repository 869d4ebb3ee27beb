//! The operator inputs' types: `std_msgs/Bool` (Clearpath's e-stop),
//! `example_interfaces/Bool` (ros2_kortex's fault state), and the `Trigger` services of
//! `std_srvs` (ours) and `example_interfaces` (ros2_kortex's `reset_fault`).

use super::*;

/// `std_msgs/Bool`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct StdBool {
    /// The value.
    pub data: bool,
}
ros_type!(StdBool, "std_msgs", "Bool");

/// `example_interfaces`.
pub mod example_interfaces {
    use super::*;

    /// `example_interfaces/Bool` (the wire layout of `std_msgs/Bool`, another type name).
    #[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
    pub struct Bool {
        /// The value.
        pub data: bool,
    }
    ros_type!(Bool, "example_interfaces", "Bool");

    /// The package of `example_interfaces/srv/Trigger` (same layout as `std_srvs`').
    pub const PACKAGE: &str = "example_interfaces";
}

/// `std_srvs/srv/Trigger` (also the layout of `example_interfaces/srv/Trigger`).
pub mod std_srvs {
    use super::*;

    /// The package.
    pub const PACKAGE: &str = "std_srvs";
    /// The service type name.
    pub const TRIGGER: &str = "Trigger";

    /// `Trigger_Request`: no fields (an empty ROS 2 type carries one placeholder byte).
    #[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
    pub struct TriggerRequest {
        /// Placeholder (`structure_needs_at_least_one_member`).
        pub structure_needs_at_least_one_member: u8,
    }
    impl ros2_client::Message for TriggerRequest {}

    /// `Trigger_Response`.
    #[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
    pub struct TriggerResponse {
        /// Whether it was done.
        pub success: bool,
        /// Why not, or what was done.
        pub message: String,
    }
    impl ros2_client::Message for TriggerResponse {}
}
