//! ROS 2 message types as serde structs, field for field in `.msg` order (the CDR wire order).
//!
//! Standard messages (`builtin_interfaces`, `std_msgs`, `geometry_msgs`, `nav_msgs`,
//! `sensor_msgs`, `trajectory_msgs`, `visualization_msgs`, `diagnostic_msgs`) and this project's
//! `rgf_msgs` (`deploy/ros/rgf_msgs/msg/*.msg`, buildable with colcon). Each type names its
//! ROS 2 package and type through [`RosType`], from which the DDS type name
//! `pkg::msg::dds_::Name_` follows.
//!
//! Distro differences: `visualization_msgs/Marker` gained `texture_resource`, `texture`,
//! `uv_coordinates` and `mesh_file` after Humble; they are on the wire only with the
//! `jazzy` feature.

use ros2_client::Message;
use serde::{Deserialize, Serialize};

/// A message type with its ROS 2 package and name.
pub trait RosType: Message + Send + 'static {
    /// ROS 2 package, e.g. `sensor_msgs`.
    const PACKAGE: &'static str;
    /// Type name, e.g. `JointState`.
    const NAME: &'static str;
    /// The DDS type name, `pkg::msg::dds_::Name_`.
    fn dds_type_name() -> String {
        format!("{}::msg::dds_::{}_", Self::PACKAGE, Self::NAME)
    }
}

macro_rules! ros_type {
    ($t:ty, $pkg:literal, $name:literal) => {
        impl Message for $t {}
        impl RosType for $t {
            const PACKAGE: &'static str = $pkg;
            const NAME: &'static str = $name;
        }
    };
}

mod safety;
pub use safety::{example_interfaces, std_srvs};

/// One module per ROS 2 package.
pub mod builtin;
pub mod control_msgs;
pub mod diagnostic_msgs;
pub mod geometry_msgs;
pub mod nav_msgs;
pub mod rgf;
pub mod sensor_msgs;
pub mod std_msgs;
pub mod trajectory_msgs;
pub mod visualization_msgs;

/// The bytes DDS carries for `m` (and an MCAP `cdr` channel holds): the encapsulation
/// header of little-endian plain CDR (`00 01 00 00`) and the body, as ros2-client's own
/// encoder (RustDDS's `cdr_encoding`) writes it; alignment counts from the body's start.
pub fn to_cdr<T: Serialize>(m: &T) -> Result<Vec<u8>, String> {
    use ros2_client::dds::rustdds::cdr_encoding;
    let body = cdr_encoding::to_vec::<T, byteorder::LittleEndian>(m).map_err(|e| e.to_string())?;
    let mut out = Vec::with_capacity(4 + body.len());
    out.extend_from_slice(&[0x00, 0x01, 0x00, 0x00]);
    out.extend_from_slice(&body);
    Ok(out)
}

/// A little-endian CDR body (no encapsulation header) decoded as ros2-client decodes it;
/// `None` when it does not decode.
pub fn from_cdr_le<T: serde::de::DeserializeOwned>(body: &[u8]) -> Option<T> {
    use ros2_client::dds::rustdds::cdr_encoding;
    cdr_encoding::from_bytes::<T, byteorder::LittleEndian>(body)
        .ok()
        .map(|(m, _)| m)
}

pub mod definitions;

#[cfg(test)]
mod tests {
    use super::*;

    /// Every `rgf_msgs` .msg file lists the fields of its Rust type in the same order.
    #[test]
    fn msg_files_match_rust_field_order() {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../deploy/ros/rgf_msgs/msg/");
        let fields = |name: &str| -> Vec<String> {
            std::fs::read_to_string(format!("{dir}{name}.msg"))
                .unwrap()
                .lines()
                .map(|l| l.split('#').next().unwrap().trim().to_string())
                .filter(|l| !l.is_empty() && !l.contains('='))
                .map(|l| l.split_whitespace().nth(1).unwrap().to_string())
                .collect()
        };
        let json_keys = |v: serde_json::Value| -> Vec<String> {
            // serde_json keeps insertion order only with preserve_order; compare sets and
            // check order through the CDR-like field list below instead.
            let mut k: Vec<String> = v.as_object().unwrap().keys().cloned().collect();
            k.sort();
            k
        };
        let sorted = |mut v: Vec<String>| {
            v.sort();
            v
        };
        assert_eq!(
            sorted(fields("Subgoal")),
            json_keys(serde_json::to_value(rgf::Subgoal::default()).unwrap())
        );
        assert_eq!(
            sorted(fields("Obstacle")),
            json_keys(serde_json::to_value(rgf::Obstacle::default()).unwrap())
        );
        assert_eq!(
            sorted(fields("ObstacleArray")),
            json_keys(serde_json::to_value(rgf::ObstacleArray::default()).unwrap())
        );
        assert_eq!(
            sorted(fields("CollisionSpheres")),
            json_keys(serde_json::to_value(rgf::CollisionSpheres::default()).unwrap())
        );
        assert_eq!(
            sorted(fields("GripperCommand")),
            json_keys(serde_json::to_value(rgf::GripperCommand::default()).unwrap())
        );
        assert_eq!(
            sorted(fields("GripperState")),
            json_keys(serde_json::to_value(rgf::GripperState::default()).unwrap())
        );
        assert_eq!(
            sorted(fields("PickPlaceJob")),
            json_keys(serde_json::to_value(rgf::PickPlaceJob::default()).unwrap())
        );
        assert_eq!(
            sorted(fields("PickPlaceTask")),
            json_keys(serde_json::to_value(rgf::PickPlaceTask::default()).unwrap())
        );
        assert_eq!(
            sorted(fields("TaskState")),
            json_keys(serde_json::to_value(rgf::TaskState::default()).unwrap())
        );
        // Order: serialize to a field-order-preserving string and compare positions.
        for (name, text) in [
            (
                "Subgoal",
                serde_json::to_string(&rgf::Subgoal::default()).unwrap(),
            ),
            (
                "Obstacle",
                serde_json::to_string(&rgf::Obstacle::default()).unwrap(),
            ),
            (
                "CollisionSpheres",
                serde_json::to_string(&rgf::CollisionSpheres::default()).unwrap(),
            ),
            (
                "GripperCommand",
                serde_json::to_string(&rgf::GripperCommand::default()).unwrap(),
            ),
            (
                "GripperState",
                serde_json::to_string(&rgf::GripperState::default()).unwrap(),
            ),
            (
                "PickPlaceJob",
                serde_json::to_string(&rgf::PickPlaceJob::default()).unwrap(),
            ),
            (
                "PickPlaceTask",
                serde_json::to_string(&rgf::PickPlaceTask::default()).unwrap(),
            ),
            (
                "TaskState",
                serde_json::to_string(&rgf::TaskState::default()).unwrap(),
            ),
        ] {
            let pos: Vec<usize> = fields(name)
                .iter()
                .map(|f| text.find(&format!("\"{f}\":")).unwrap())
                .collect();
            assert!(pos.windows(2).all(|w| w[0] < w[1]), "{name}: {pos:?}");
        }
    }

    #[test]
    fn dds_type_names_follow_ros2() {
        assert_eq!(
            rgf::Subgoal::dds_type_name(),
            "rgf_msgs::msg::dds_::Subgoal_"
        );
        assert_eq!(
            sensor_msgs::JointState::dds_type_name(),
            "sensor_msgs::msg::dds_::JointState_"
        );
    }

    /// Field order of the standard messages added for the arm and base drivers, against
    /// their ROS 2 IDL (`ros2 interface show`), and the covariance's fixed size on the wire.
    #[test]
    fn driver_messages_follow_the_idl() {
        let order = |text: &str, fields: &[&str]| {
            let pos: Vec<usize> = fields
                .iter()
                .map(|f| {
                    text.find(&format!("\"{f}\":"))
                        .unwrap_or_else(|| panic!("{f} in {text}"))
                })
                .collect();
            assert!(pos.windows(2).all(|w| w[0] < w[1]), "{fields:?}: {text}");
        };
        let odom = serde_json::to_string(&nav_msgs::Odometry::default()).unwrap();
        order(&odom, &["header", "child_frame_id", "pose", "twist"]);
        order(&odom, &["pose", "covariance", "twist", "linear", "angular"]);
        let f = serde_json::to_string(&std_msgs::Float64MultiArray::default()).unwrap();
        order(&f, &["layout", "dim", "data_offset", "data"]);
        let d = serde_json::to_string(&std_msgs::MultiArrayDimension::default()).unwrap();
        order(&d, &["label", "size", "stride"]);
        let p = serde_json::to_string(&trajectory_msgs::JointTrajectoryPoint::default()).unwrap();
        order(
            &p,
            &[
                "positions",
                "velocities",
                "accelerations",
                "effort",
                "time_from_start",
            ],
        );
        let t = serde_json::to_string(&trajectory_msgs::JointTrajectory::default()).unwrap();
        order(&t, &["header", "joint_names", "points"]);
        // float64[36]: 36 values, no length, and back.
        let mut c = geometry_msgs::Covariance::default();
        c.0[35] = 2.5;
        let v = serde_json::to_value(c).unwrap();
        assert_eq!(v.as_array().unwrap().len(), 36);
        let back: geometry_msgs::Covariance = serde_json::from_value(v).unwrap();
        assert_eq!(back, c);
        // CDR (what DDS sends): 36 × 8 bytes, no length prefix; Odometry round-trips.
        use ros2_client::dds::rustdds::cdr_encoding;
        type Le = byteorder::LittleEndian;
        assert_eq!(cdr_encoding::to_vec::<_, Le>(&c).unwrap().len(), 36 * 8);
        let mut o = nav_msgs::Odometry {
            child_frame_id: "base_link".into(),
            ..Default::default()
        };
        o.pose.pose.position.x = 1.5;
        o.pose.covariance = c;
        o.twist.twist.angular.z = -0.25;
        o.twist.covariance.0[0] = 7.0;
        let bytes = cdr_encoding::to_vec::<_, Le>(&o).unwrap();
        let (back, _) = cdr_encoding::from_bytes::<nav_msgs::Odometry, Le>(&bytes).unwrap();
        assert_eq!(back, o);
        assert_eq!(
            nav_msgs::Odometry::dds_type_name(),
            "nav_msgs::msg::dds_::Odometry_"
        );
    }

    #[test]
    fn time_round_trips() {
        let t = builtin::Time::from_nanos(1_700_000_000_123_456_789);
        assert_eq!((t.sec, t.nanosec), (1_700_000_000, 123_456_789));
        assert_eq!(t.to_nanos(), 1_700_000_000_123_456_789);
        let n = builtin::Time::from_nanos(-1);
        assert_eq!((n.sec, n.nanosec), (-1, 999_999_999));
    }
}
