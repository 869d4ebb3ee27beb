//! `nav_msgs`.

use super::*;
use geometry_msgs::{PoseWithCovariance, TwistWithCovariance};

/// `nav_msgs/Odometry`: the pose in `header.frame_id` (odom), the twist in
/// `child_frame_id` (the base).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Odometry {
    /// Header (frame: odom).
    pub header: std_msgs::Header,
    /// The body frame of the twist.
    pub child_frame_id: String,
    /// Pose in the odom frame.
    pub pose: PoseWithCovariance,
    /// Twist in the body frame.
    pub twist: TwistWithCovariance,
}
ros_type!(Odometry, "nav_msgs", "Odometry");
