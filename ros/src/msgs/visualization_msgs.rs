//! `visualization_msgs`.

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
