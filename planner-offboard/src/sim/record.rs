//! MCAP recordings of a run with ROS 2 message schemas (`ros2msg` schema encoding, `cdr`
//! message encoding), replayable in Foxglove:
//!
//! * `/<ns>/joint_states` — `sensor_msgs/msg/JointState` (25 Hz, the controller's state)
//! * `/<ns>/ee_pose` — `geometry_msgs/msg/PoseStamped` (tool frame, world)
//! * `/<ns>/ee_subgoal` — `geometry_msgs/msg/PoseStamped` (the subgoal the controller has)
//! * `/scene/markers` — `visualization_msgs/msg/MarkerArray` (Humble layout): tables, people,
//!   objects with their candidate approach, robot footprints, in frame `world`.
//!
//! The CDR writer is a minimal little-endian XCDR1 encoder for exactly these types.

use super::run::RunResult;
use super::scenario::{PersonShape, Scene};
use rgf_controller::model::Model;
use std::collections::BTreeMap;
use std::io::BufWriter;
use std::path::Path;

const SEP: &str =
    "================================================================================\n";

const HEADER: &str = "builtin_interfaces/Time stamp\nstring frame_id\n";
const TIME: &str = "int32 sec\nuint32 nanosec\n";
const DURATION: &str = "int32 sec\nuint32 nanosec\n";
const POSE: &str = "Point position\nQuaternion orientation\n";
const POINT: &str = "float64 x\nfloat64 y\nfloat64 z\n";
const QUAT: &str = "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n";
const VEC3: &str = "float64 x\nfloat64 y\nfloat64 z\n";
const COLOR: &str = "float32 r\nfloat32 g\nfloat32 b\nfloat32 a\n";

fn dep(name: &str, body: &str) -> String {
    format!("{SEP}MSG: {name}\n{body}")
}

fn joint_state_schema() -> String {
    format!(
        "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n{}{}",
        dep("std_msgs/Header", HEADER),
        dep("builtin_interfaces/Time", TIME)
    )
}

fn pose_stamped_schema() -> String {
    format!(
        "std_msgs/Header header\ngeometry_msgs/Pose pose\n{}{}{}{}{}",
        dep("std_msgs/Header", HEADER),
        dep("builtin_interfaces/Time", TIME),
        dep("geometry_msgs/Pose", POSE),
        dep("geometry_msgs/Point", POINT),
        dep("geometry_msgs/Quaternion", QUAT)
    )
}

fn marker_array_schema() -> String {
    let marker =
        "int32 ARROW=0\nint32 CUBE=1\nint32 SPHERE=2\nint32 CYLINDER=3\nint32 LINE_STRIP=4\n\
int32 ADD=0\nint32 DELETE=2\nint32 DELETEALL=3\n\
std_msgs/Header header\nstring ns\nint32 id\nint32 type\nint32 action\ngeometry_msgs/Pose pose\n\
geometry_msgs/Vector3 scale\nstd_msgs/ColorRGBA color\nbuiltin_interfaces/Duration lifetime\n\
bool frame_locked\ngeometry_msgs/Point[] points\nstd_msgs/ColorRGBA[] colors\nstring text\n\
string mesh_resource\nbool mesh_use_embedded_materials\n";
    format!(
        "visualization_msgs/Marker[] markers\n{}{}{}{}{}{}{}{}{}",
        dep("visualization_msgs/Marker", marker),
        dep("std_msgs/Header", HEADER),
        dep("builtin_interfaces/Time", TIME),
        dep("geometry_msgs/Pose", POSE),
        dep("geometry_msgs/Point", POINT),
        dep("geometry_msgs/Quaternion", QUAT),
        dep("geometry_msgs/Vector3", VEC3),
        dep("std_msgs/ColorRGBA", COLOR),
        dep("builtin_interfaces/Duration", DURATION)
    )
}

/// A little-endian CDR (XCDR1) encoder.
struct Cdr(Vec<u8>);

impl Cdr {
    fn new() -> Self {
        Cdr(vec![0x00, 0x01, 0x00, 0x00])
    }
    fn align(&mut self, n: usize) {
        while !(self.0.len() - 4).is_multiple_of(n) {
            self.0.push(0);
        }
    }
    fn u32(&mut self, v: u32) {
        self.align(4);
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn i32(&mut self, v: i32) {
        self.align(4);
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f32(&mut self, v: f32) {
        self.align(4);
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.align(8);
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn bool(&mut self, v: bool) {
        self.0.push(v as u8);
    }
    fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.0.extend_from_slice(s.as_bytes());
        self.0.push(0);
    }
    fn header(&mut self, t_ns: u64, frame: &str) {
        self.i32((t_ns / 1_000_000_000) as i32);
        self.u32((t_ns % 1_000_000_000) as u32);
        self.string(frame);
    }
    fn f64s(&mut self, v: &[f64]) {
        self.u32(v.len() as u32);
        for x in v {
            self.f64(*x);
        }
    }
    fn pose(&mut self, p: [f64; 3], q: [f64; 4]) {
        for x in p {
            self.f64(x);
        }
        for x in q {
            self.f64(x);
        }
    }
}

struct MarkerSpec {
    ns: &'static str,
    id: i32,
    kind: i32,
    pos: [f64; 3],
    quat: [f64; 4],
    scale: [f64; 3],
    color: [f32; 4],
    points: Vec<[f64; 3]>,
}

fn marker(c: &mut Cdr, t_ns: u64, m: &MarkerSpec) {
    c.header(t_ns, "world");
    c.string(m.ns);
    c.i32(m.id);
    c.i32(m.kind);
    c.i32(0);
    c.pose(m.pos, m.quat);
    for x in m.scale {
        c.f64(x);
    }
    for x in m.color {
        c.f32(x);
    }
    c.i32(0);
    c.u32(0);
    c.bool(false);
    c.u32(m.points.len() as u32);
    for p in &m.points {
        for x in p {
            c.f64(*x);
        }
    }
    c.u32(0);
    c.string("");
    c.string("");
    c.bool(false);
}

fn yaw_quat(yaw: f64) -> [f64; 4] {
    [0.0, 0.0, (0.5 * yaw).sin(), (0.5 * yaw).cos()]
}

/// Writes `run` of `scene` to `path`.
pub fn write(path: &Path, model: &Model<9>, scene: &Scene, run: &RunResult) -> Result<(), String> {
    write_inner(path, model, scene, run).map_err(|e| e.to_string())
}

fn write_inner(
    path: &Path,
    model: &Model<9>,
    scene: &Scene,
    run: &RunResult,
) -> Result<(), Box<dyn std::error::Error>> {
    let file = BufWriter::new(std::fs::File::create(path)?);
    let mut w = mcap::Writer::new(file)?;
    let js = w.add_schema(
        "sensor_msgs/msg/JointState",
        "ros2msg",
        joint_state_schema().as_bytes(),
    )?;
    let ps = w.add_schema(
        "geometry_msgs/msg/PoseStamped",
        "ros2msg",
        pose_stamped_schema().as_bytes(),
    )?;
    let ma = w.add_schema(
        "visualization_msgs/msg/MarkerArray",
        "ros2msg",
        marker_array_schema().as_bytes(),
    )?;
    let meta = BTreeMap::new();
    let markers = w.add_channel(ma, "/scene/markers", "cdr", &meta)?;
    let mut chans = Vec::new();
    for r in &scene.robots {
        let ns = &r.namespace;
        chans.push((
            w.add_channel(js, &format!("/{ns}/joint_states"), "cdr", &meta)?,
            w.add_channel(ps, &format!("/{ns}/ee_pose"), "cdr", &meta)?,
            w.add_channel(ps, &format!("/{ns}/ee_subgoal"), "cdr", &meta)?,
        ));
    }
    let names: Vec<String> = model.joint_names().to_vec();
    let mut seq = 0u32;
    let mut put = |w: &mut mcap::Writer<BufWriter<std::fs::File>>,
                   ch: u16,
                   t: u64,
                   data: &[u8]|
     -> Result<(), mcap::McapError> {
        seq += 1;
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: ch,
                sequence: seq,
                log_time: t,
                publish_time: t,
            },
            data,
        )
    };
    let n = run.trace.first().map_or(0, |t| t.len());
    let t_base: u64 = 1_000_000_000; // 1 s after the epoch: valid ROS stamps
    for k in 0..n {
        let t = t_base + (run.trace[0][k].t * 1e9).round() as u64;
        for (i, tr) in run.trace.iter().enumerate() {
            let Some(s) = tr.get(k) else { continue };
            let mut c = Cdr::new();
            c.header(t, "world");
            c.u32(names.len() as u32);
            for nm in &names {
                c.string(nm);
            }
            c.f64s(&s.q);
            c.f64s(&s.qd);
            c.f64s(&[]);
            put(&mut w, chans[i].0, t, &c.0)?;
            let mut c = Cdr::new();
            c.header(t, "world");
            c.pose(s.ee, s.ee_quat);
            put(&mut w, chans[i].1, t, &c.0)?;
            if let (Some(p), Some(q)) = (s.subgoal, s.subgoal_quat) {
                let mut c = Cdr::new();
                c.header(t, "world");
                c.pose(p, q);
                put(&mut w, chans[i].2, t, &c.0)?;
            }
        }
        // Scene markers at 5 Hz.
        if k % 5 == 0 {
            let mut ms = Vec::new();
            for (j, tb) in scene.tables.iter().enumerate() {
                ms.push(MarkerSpec {
                    ns: "tables",
                    id: j as i32,
                    kind: 1,
                    pos: tb.center.into(),
                    quat: yaw_quat(tb.yaw),
                    scale: (tb.half_extents * 2.0).into(),
                    color: [0.8, 0.67, 0.49, 0.8],
                    points: vec![],
                });
            }
            for (j, p) in scene.people.iter().enumerate() {
                let xy = run.people_trace.get(k).map_or(p.path[0], |v| v[j]);
                ms.push(MarkerSpec {
                    ns: "people",
                    id: j as i32,
                    kind: if p.shape == PersonShape::Capsule {
                        3
                    } else {
                        2
                    },
                    pos: [xy[0], xy[1], 0.5 * p.height],
                    quat: [0.0, 0.0, 0.0, 1.0],
                    scale: [2.0 * p.radius, 2.0 * p.radius, p.height],
                    color: [0.3, 0.3, 0.3, 0.7],
                    points: vec![],
                });
            }
            for (j, o) in scene.objects.iter().enumerate() {
                ms.push(MarkerSpec {
                    ns: "objects",
                    id: j as i32,
                    kind: 2,
                    pos: o.position.into(),
                    quat: [0.0, 0.0, 0.0, 1.0],
                    scale: [0.05, 0.05, 0.05],
                    color: [0.1, 0.1, 0.1, 1.0],
                    points: vec![],
                });
                let z = o.rotation.column(2);
                let a = o.position - z * 0.2;
                ms.push(MarkerSpec {
                    ns: "candidates",
                    id: j as i32,
                    kind: 0,
                    pos: [0.0; 3],
                    quat: [0.0, 0.0, 0.0, 1.0],
                    scale: [0.02, 0.04, 0.05],
                    color: [0.5, 0.5, 0.5, 1.0],
                    points: vec![a.into(), o.position.into()],
                });
            }
            for (i, tr) in run.trace.iter().enumerate() {
                let Some(s) = tr.get(k) else { continue };
                ms.push(MarkerSpec {
                    ns: "chassis",
                    id: i as i32,
                    kind: 1,
                    pos: [s.q[0], s.q[1], 0.1],
                    quat: yaw_quat(s.q[2]),
                    scale: [0.86, 0.6, 0.2],
                    color: [0.2, 0.4, 0.8, 0.6],
                    points: vec![],
                });
            }
            let mut c = Cdr::new();
            c.u32(ms.len() as u32);
            for m in &ms {
                marker(&mut c, t, m);
            }
            put(&mut w, markers, t, &c.0)?;
        }
    }
    w.finish()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cdr_aligns_after_the_header() {
        let mut c = Cdr::new();
        c.bool(true);
        c.f64(1.0);
        assert_eq!(c.0.len(), 4 + 8 + 8);
        c.string("ab");
        assert_eq!(&c.0[20..27], &[3, 0, 0, 0, b'a', b'b', 0]);
    }
}
