//! `.msg` definitions in the `ros2msg` schema encoding (the type's fields, then each
//! dependency after a line of `=` and `MSG: pkg/Name`), for MCAP recordings that Foxglove
//! decodes. They list exactly the fields of the structs above, in the same order (with
//! `jazzy`, Marker's Jazzy fields too); the tests decode our CDR with them.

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
