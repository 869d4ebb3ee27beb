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

/// `builtin_interfaces/Time` and `Duration`.
pub mod builtin {
    use super::*;

    /// `builtin_interfaces/Time`: seconds and nanoseconds since the Unix epoch (ROS time).
    #[derive(
        Debug, Clone, Copy, Default, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize,
    )]
    pub struct Time {
        /// Seconds.
        pub sec: i32,
        /// Nanoseconds, < 1e9.
        pub nanosec: u32,
    }

    impl Time {
        /// From nanoseconds since the epoch (saturating at the i32 second range).
        pub fn from_nanos(ns: i64) -> Self {
            let sec = ns.div_euclid(1_000_000_000);
            let nanosec = ns.rem_euclid(1_000_000_000) as u32;
            Self {
                sec: sec.clamp(i32::MIN as i64, i32::MAX as i64) as i32,
                nanosec,
            }
        }
        /// Nanoseconds since the epoch.
        pub fn to_nanos(self) -> i64 {
            self.sec as i64 * 1_000_000_000 + self.nanosec as i64
        }
        /// Whether `nanosec` is in range.
        pub fn is_valid(self) -> bool {
            self.nanosec < 1_000_000_000
        }
        /// The system clock now (ROS time without simulation).
        pub fn now() -> Self {
            Self::from_nanos(system_now_ns())
        }
    }

    /// `builtin_interfaces/Duration`.
    #[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
    pub struct Duration {
        /// Seconds.
        pub sec: i32,
        /// Nanoseconds, < 1e9.
        pub nanosec: u32,
    }

    impl Duration {
        /// From seconds.
        pub fn from_secs_f64(s: f64) -> Self {
            let t = Time::from_nanos((s * 1e9) as i64);
            Self {
                sec: t.sec,
                nanosec: t.nanosec,
            }
        }
    }

    /// The system clock (CLOCK_REALTIME) in nanoseconds since the epoch.
    pub fn system_now_ns() -> i64 {
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos() as i64)
            .unwrap_or(0)
    }
}

/// `std_msgs`.
pub mod std_msgs {
    pub use super::safety::StdBool as Bool;
    use super::*;

    /// `std_msgs/Header`.
    #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
    pub struct Header {
        /// Stamp (ROS time).
        pub stamp: builtin::Time,
        /// Frame.
        pub frame_id: String,
    }
    ros_type!(Header, "std_msgs", "Header");

    impl Header {
        /// A header in `frame` stamped `stamp`.
        pub fn new(stamp: builtin::Time, frame: &str) -> Self {
            Self {
                stamp,
                frame_id: frame.into(),
            }
        }
    }

    /// `std_msgs/MultiArrayDimension`.
    #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
    pub struct MultiArrayDimension {
        /// Label.
        pub label: String,
        /// Size of this dimension.
        pub size: u32,
        /// Stride.
        pub stride: u32,
    }

    /// `std_msgs/MultiArrayLayout`.
    #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
    pub struct MultiArrayLayout {
        /// Dimensions (empty: a flat array).
        pub dim: Vec<MultiArrayDimension>,
        /// Padding before the data.
        pub data_offset: u32,
    }

    /// `std_msgs/Float64MultiArray` (a forward_command_controller's `~/commands`).
    #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
    pub struct Float64MultiArray {
        /// Layout.
        pub layout: MultiArrayLayout,
        /// Data.
        pub data: Vec<f64>,
    }
    ros_type!(Float64MultiArray, "std_msgs", "Float64MultiArray");

    /// `std_msgs/ColorRGBA`.
    #[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
    pub struct ColorRGBA {
        /// Red.
        pub r: f32,
        /// Green.
        pub g: f32,
        /// Blue.
        pub b: f32,
        /// Alpha.
        pub a: f32,
    }
}

/// `geometry_msgs`.
pub mod geometry_msgs {
    use super::*;

    /// `geometry_msgs/Point`.
    #[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
    pub struct Point {
        /// x.
        pub x: f64,
        /// y.
        pub y: f64,
        /// z.
        pub z: f64,
    }

    /// `geometry_msgs/Vector3`.
    #[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
    pub struct Vector3 {
        /// x.
        pub x: f64,
        /// y.
        pub y: f64,
        /// z.
        pub z: f64,
    }

    /// `geometry_msgs/Quaternion` (x, y, z, w order on the wire).
    #[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
    pub struct Quaternion {
        /// x.
        pub x: f64,
        /// y.
        pub y: f64,
        /// z.
        pub z: f64,
        /// w.
        pub w: f64,
    }

    impl Default for Quaternion {
        fn default() -> Self {
            Self {
                x: 0.0,
                y: 0.0,
                z: 0.0,
                w: 1.0,
            }
        }
    }

    /// `geometry_msgs/Pose`.
    #[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
    pub struct Pose {
        /// Position.
        pub position: Point,
        /// Orientation.
        pub orientation: Quaternion,
    }

    /// `geometry_msgs/PoseStamped`.
    #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
    pub struct PoseStamped {
        /// Header.
        pub header: std_msgs::Header,
        /// Pose.
        pub pose: Pose,
    }
    ros_type!(PoseStamped, "geometry_msgs", "PoseStamped");

    /// `geometry_msgs/Twist`.
    #[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
    pub struct Twist {
        /// Linear velocity, m/s.
        pub linear: Vector3,
        /// Angular velocity, rad/s.
        pub angular: Vector3,
    }
    ros_type!(Twist, "geometry_msgs", "Twist");

    /// A `float64[36]` covariance (row-major 6×6). A fixed-size array: its 36 values are on
    /// the wire without a length (serde's derive stops at 32 elements, hence by hand).
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub struct Covariance(pub [f64; 36]);

    impl Default for Covariance {
        fn default() -> Self {
            Self([0.0; 36])
        }
    }

    impl Serialize for Covariance {
        fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
            use serde::ser::SerializeTuple;
            let mut t = s.serialize_tuple(36)?;
            for v in &self.0 {
                t.serialize_element(v)?;
            }
            t.end()
        }
    }

    impl<'de> Deserialize<'de> for Covariance {
        fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
            struct V;
            impl<'de> serde::de::Visitor<'de> for V {
                type Value = Covariance;
                fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                    f.write_str("36 float64 values")
                }
                fn visit_seq<A: serde::de::SeqAccess<'de>>(
                    self,
                    mut a: A,
                ) -> Result<Covariance, A::Error> {
                    let mut c = [0.0; 36];
                    for (i, v) in c.iter_mut().enumerate() {
                        *v = a
                            .next_element()?
                            .ok_or_else(|| serde::de::Error::invalid_length(i, &self))?;
                    }
                    Ok(Covariance(c))
                }
            }
            d.deserialize_tuple(36, V)
        }
    }

    /// `geometry_msgs/PoseWithCovariance`.
    #[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
    pub struct PoseWithCovariance {
        /// Pose.
        pub pose: Pose,
        /// Covariance of (x, y, z, rot x, rot y, rot z).
        pub covariance: Covariance,
    }

    /// `geometry_msgs/TwistWithCovariance`.
    #[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
    pub struct TwistWithCovariance {
        /// Twist.
        pub twist: Twist,
        /// Covariance.
        pub covariance: Covariance,
    }

    impl From<[f64; 3]> for Point {
        fn from([x, y, z]: [f64; 3]) -> Self {
            Self { x, y, z }
        }
    }
    impl From<Point> for [f64; 3] {
        fn from(p: Point) -> Self {
            [p.x, p.y, p.z]
        }
    }
    impl From<[f64; 3]> for Vector3 {
        fn from([x, y, z]: [f64; 3]) -> Self {
            Self { x, y, z }
        }
    }
    impl From<Vector3> for [f64; 3] {
        fn from(p: Vector3) -> Self {
            [p.x, p.y, p.z]
        }
    }
}

/// `nav_msgs`.
pub mod nav_msgs {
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
}

/// `sensor_msgs`.
pub mod sensor_msgs {
    use super::*;

    /// `sensor_msgs/JointState`.
    #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
    pub struct JointState {
        /// Header.
        pub header: std_msgs::Header,
        /// Joint names.
        pub name: Vec<String>,
        /// Positions (rad or m).
        pub position: Vec<f64>,
        /// Velocities.
        pub velocity: Vec<f64>,
        /// Efforts.
        pub effort: Vec<f64>,
    }
    ros_type!(JointState, "sensor_msgs", "JointState");

    /// `sensor_msgs/CompressedImage` (inside Jazzy's Marker).
    #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
    pub struct CompressedImage {
        /// Header.
        pub header: std_msgs::Header,
        /// jpeg, png, ...
        pub format: String,
        /// Bytes.
        pub data: Vec<u8>,
    }
}

/// `trajectory_msgs`.
pub mod trajectory_msgs {
    use super::*;

    /// `trajectory_msgs/JointTrajectoryPoint`.
    #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
    pub struct JointTrajectoryPoint {
        /// Positions.
        pub positions: Vec<f64>,
        /// Velocities.
        pub velocities: Vec<f64>,
        /// Accelerations.
        pub accelerations: Vec<f64>,
        /// Efforts.
        pub effort: Vec<f64>,
        /// Time from the trajectory's start.
        pub time_from_start: builtin::Duration,
    }

    /// `trajectory_msgs/JointTrajectory`.
    #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
    pub struct JointTrajectory {
        /// Header.
        pub header: std_msgs::Header,
        /// Joint names.
        pub joint_names: Vec<String>,
        /// Points.
        pub points: Vec<JointTrajectoryPoint>,
    }
    ros_type!(JointTrajectory, "trajectory_msgs", "JointTrajectory");
}

/// `visualization_msgs`.
pub mod visualization_msgs {
    use super::*;
    use geometry_msgs::{Point, Pose, Vector3};
    use std_msgs::ColorRGBA;

    /// `visualization_msgs/UVCoordinate` (Jazzy).
    #[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
    pub struct UVCoordinate {
        /// u.
        pub u: f32,
        /// v.
        pub v: f32,
    }

    /// `visualization_msgs/MeshFile` (Jazzy).
    #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
    pub struct MeshFile {
        /// File name.
        pub filename: String,
        /// Raw mesh.
        pub data: Vec<u8>,
    }

    /// `visualization_msgs/Marker` (Humble layout, plus the Jazzy fields with `jazzy`).
    #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
    pub struct Marker {
        /// Header.
        pub header: std_msgs::Header,
        /// Namespace.
        pub ns: String,
        /// Id within the namespace.
        pub id: i32,
        /// Marker type (`SPHERE`, `LINE_STRIP`, ...).
        #[serde(rename = "type")]
        pub type_: i32,
        /// `ADD`, `DELETE`, `DELETEALL`.
        pub action: i32,
        /// Pose.
        pub pose: Pose,
        /// Scale.
        pub scale: Vector3,
        /// Colour.
        pub color: ColorRGBA,
        /// Lifetime (0: forever).
        pub lifetime: builtin::Duration,
        /// Frame locked.
        pub frame_locked: bool,
        /// Points (lists, strips).
        pub points: Vec<Point>,
        /// Per-point colours.
        pub colors: Vec<ColorRGBA>,
        /// Texture (Jazzy).
        #[cfg(feature = "jazzy")]
        pub texture_resource: String,
        /// Texture (Jazzy).
        #[cfg(feature = "jazzy")]
        pub texture: sensor_msgs::CompressedImage,
        /// Texture coordinates (Jazzy).
        #[cfg(feature = "jazzy")]
        pub uv_coordinates: Vec<UVCoordinate>,
        /// Text.
        pub text: String,
        /// Mesh resource.
        pub mesh_resource: String,
        /// Embedded mesh (Jazzy).
        #[cfg(feature = "jazzy")]
        pub mesh_file: MeshFile,
        /// Use the mesh's materials.
        pub mesh_use_embedded_materials: bool,
    }

    impl Marker {
        /// `ARROW`.
        pub const ARROW: i32 = 0;
        /// `CUBE`.
        pub const CUBE: i32 = 1;
        /// `SPHERE`.
        pub const SPHERE: i32 = 2;
        /// `CYLINDER`.
        pub const CYLINDER: i32 = 3;
        /// `LINE_STRIP`.
        pub const LINE_STRIP: i32 = 4;
        /// `SPHERE_LIST`.
        pub const SPHERE_LIST: i32 = 7;
        /// `ADD`.
        pub const ADD: i32 = 0;
        /// `DELETEALL`.
        pub const DELETEALL: i32 = 3;
    }

    /// `visualization_msgs/MarkerArray`.
    #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
    pub struct MarkerArray {
        /// Markers.
        pub markers: Vec<Marker>,
    }
    ros_type!(MarkerArray, "visualization_msgs", "MarkerArray");
}

/// `diagnostic_msgs`.
pub mod diagnostic_msgs {
    use super::*;

    /// `diagnostic_msgs/KeyValue`.
    #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
    pub struct KeyValue {
        /// Key.
        pub key: String,
        /// Value.
        pub value: String,
    }

    /// `diagnostic_msgs/DiagnosticStatus`.
    #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
    pub struct DiagnosticStatus {
        /// `OK`, `WARN`, `ERROR`, `STALE` (a `byte` on the wire).
        pub level: u8,
        /// Component name.
        pub name: String,
        /// Human-readable state.
        pub message: String,
        /// Hardware id.
        pub hardware_id: String,
        /// Values.
        pub values: Vec<KeyValue>,
    }

    impl DiagnosticStatus {
        /// OK.
        pub const OK: u8 = 0;
        /// WARN.
        pub const WARN: u8 = 1;
        /// ERROR.
        pub const ERROR: u8 = 2;
        /// STALE.
        pub const STALE: u8 = 3;

        /// The value under `key`, if any.
        pub fn value(&self, key: &str) -> Option<&str> {
            self.values
                .iter()
                .find(|kv| kv.key == key)
                .map(|kv| kv.value.as_str())
        }
    }

    /// `diagnostic_msgs/DiagnosticArray`.
    #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
    pub struct DiagnosticArray {
        /// Header.
        pub header: std_msgs::Header,
        /// Statuses.
        pub status: Vec<DiagnosticStatus>,
    }
    ros_type!(DiagnosticArray, "diagnostic_msgs", "DiagnosticArray");
}

/// `rgf_msgs` (`deploy/ros/rgf_msgs/msg/`).
pub mod rgf {
    use super::*;
    use geometry_msgs::{Point, Pose, Vector3};

    /// `rgf_msgs/Subgoal`.
    #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
    pub struct Subgoal {
        /// stamp: when planned; frame_id: world.
        pub header: std_msgs::Header,
        /// Strictly increasing.
        pub seq: u64,
        /// Tracked until then.
        pub valid_until: builtin::Time,
        /// Tool-frame pose.
        pub pose: Pose,
        /// Whether the orientation is tracked too.
        pub orientation_constrained: bool,
        /// Names of `q_final`.
        pub joint_names: Vec<String>,
        /// q_T.
        pub q_final: Vec<f64>,
    }
    ros_type!(Subgoal, "rgf_msgs", "Subgoal");

    /// `rgf_msgs/Obstacle`.
    #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
    pub struct Obstacle {
        /// `SPHERE`, `BOX`, `CAPSULE`, `PLANE`.
        #[serde(rename = "type")]
        pub type_: u8,
        /// Centre / orientation / capsule end a.
        pub pose: Pose,
        /// Box half extents.
        pub half_extents: Vector3,
        /// Sphere, capsule radius.
        pub radius: f64,
        /// Capsule end b.
        pub point_b: Point,
        /// Plane normal.
        pub normal: Vector3,
        /// Plane offset.
        pub offset: f64,
        /// Velocity.
        pub velocity: Vector3,
        /// Acceleration.
        pub acceleration: Vector3,
    }

    impl Obstacle {
        /// Sphere.
        pub const SPHERE: u8 = 0;
        /// Box.
        pub const BOX: u8 = 1;
        /// Capsule.
        pub const CAPSULE: u8 = 2;
        /// Plane.
        pub const PLANE: u8 = 3;
    }

    /// `rgf_msgs/ObstacleArray`.
    #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
    pub struct ObstacleArray {
        /// stamp: observation time.
        pub header: std_msgs::Header,
        /// Obstacles.
        pub obstacles: Vec<Obstacle>,
    }
    ros_type!(ObstacleArray, "rgf_msgs", "ObstacleArray");

    /// `rgf_msgs/CollisionSpheres`.
    #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
    pub struct CollisionSpheres {
        /// stamp: measurement time.
        pub header: std_msgs::Header,
        /// Namespace of the robot.
        pub robot: String,
        /// Centres.
        pub centers: Vec<Point>,
        /// Radii.
        pub radii: Vec<f64>,
        /// Centre velocities.
        pub velocities: Vec<Vector3>,
    }
    ros_type!(CollisionSpheres, "rgf_msgs", "CollisionSpheres");

    /// `rgf_msgs/GraspCandidate`: one object's grasp pose and how it may be approached.
    #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
    pub struct GraspCandidate {
        /// stamp: observation time; frame_id: world.
        pub header: std_msgs::Header,
        /// Object id (may be empty).
        pub object: String,
        /// The grasp frame p⁻ (world).
        pub pose: Pose,
        /// `AXIS_*`: the candidate's axis the tool aligns with (the grasp may turn about it).
        pub free_axis: u8,
        /// `AXIS_*`: the candidate's axis the tool approaches along.
        pub approach_axis: u8,
        /// Approach-angle interval about the free axis, min (rad).
        pub angle_min: f64,
        /// … max (rad).
        pub angle_max: f64,
    }

    impl GraspCandidate {
        /// The candidate frame's x axis.
        pub const AXIS_X: u8 = 0;
        /// y axis.
        pub const AXIS_Y: u8 = 1;
        /// z axis.
        pub const AXIS_Z: u8 = 2;
    }
    ros_type!(GraspCandidate, "rgf_msgs", "GraspCandidate");
}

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

/// `.msg` definitions in the `ros2msg` schema encoding (the type's fields, then each
/// dependency after a line of `=` and `MSG: pkg/Name`), for MCAP recordings that Foxglove
/// decodes. They list exactly the fields of the structs above, in the same order (with
/// `jazzy`, Marker's Jazzy fields too); the tests decode our CDR with them.
pub mod definitions {
    const SEP: &str =
        "================================================================================\n";
    const HEADER: &str = "builtin_interfaces/Time stamp\nstring frame_id\n";
    const TIME: &str = "int32 sec\nuint32 nanosec\n";
    const POSE: &str = "Point position\nQuaternion orientation\n";
    const XYZ: &str = "float64 x\nfloat64 y\nfloat64 z\n";
    const QUAT: &str = "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n";
    const COLOR: &str = "float32 r\nfloat32 g\nfloat32 b\nfloat32 a\n";

    fn dep(name: &str, body: &str) -> String {
        format!("{SEP}MSG: {name}\n{body}")
    }

    /// `sensor_msgs/msg/JointState`.
    pub fn joint_state() -> String {
        format!(
            "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n{}{}",
            dep("std_msgs/Header", HEADER),
            dep("builtin_interfaces/Time", TIME)
        )
    }

    /// `geometry_msgs/msg/PoseStamped`.
    pub fn pose_stamped() -> String {
        format!(
            "std_msgs/Header header\ngeometry_msgs/Pose pose\n{}{}{}{}{}",
            dep("std_msgs/Header", HEADER),
            dep("builtin_interfaces/Time", TIME),
            dep("geometry_msgs/Pose", POSE),
            dep("geometry_msgs/Point", XYZ),
            dep("geometry_msgs/Quaternion", QUAT)
        )
    }

    /// `visualization_msgs/msg/MarkerArray` (Humble's Marker, or Jazzy's with `jazzy`).
    pub fn marker_array() -> String {
        let jazzy = cfg!(feature = "jazzy");
        let mut marker = String::from(
            "int32 ARROW=0\nint32 CUBE=1\nint32 SPHERE=2\nint32 CYLINDER=3\nint32 LINE_STRIP=4\n\
             int32 ADD=0\nint32 DELETE=2\nint32 DELETEALL=3\n\
             std_msgs/Header header\nstring ns\nint32 id\nint32 type\nint32 action\n\
             geometry_msgs/Pose pose\ngeometry_msgs/Vector3 scale\nstd_msgs/ColorRGBA color\n\
             builtin_interfaces/Duration lifetime\nbool frame_locked\ngeometry_msgs/Point[] points\n\
             std_msgs/ColorRGBA[] colors\n",
        );
        if jazzy {
            marker.push_str(
                "string texture_resource\nsensor_msgs/CompressedImage texture\n\
                 visualization_msgs/UVCoordinate[] uv_coordinates\n",
            );
        }
        marker.push_str("string text\nstring mesh_resource\n");
        if jazzy {
            marker.push_str("visualization_msgs/MeshFile mesh_file\n");
        }
        marker.push_str("bool mesh_use_embedded_materials\n");
        let mut out = format!(
            "visualization_msgs/Marker[] markers\n{}{}{}{}{}{}{}{}{}",
            dep("visualization_msgs/Marker", &marker),
            dep("std_msgs/Header", HEADER),
            dep("builtin_interfaces/Time", TIME),
            dep("geometry_msgs/Pose", POSE),
            dep("geometry_msgs/Point", XYZ),
            dep("geometry_msgs/Quaternion", QUAT),
            dep("geometry_msgs/Vector3", XYZ),
            dep("std_msgs/ColorRGBA", COLOR),
            dep("builtin_interfaces/Duration", TIME)
        );
        if jazzy {
            out.push_str(&dep(
                "sensor_msgs/CompressedImage",
                "std_msgs/Header header\nstring format\nuint8[] data\n",
            ));
            out.push_str(&dep(
                "visualization_msgs/UVCoordinate",
                "float32 u\nfloat32 v\n",
            ));
            out.push_str(&dep(
                "visualization_msgs/MeshFile",
                "string filename\nuint8[] data\n",
            ));
        }
        out
    }
}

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
