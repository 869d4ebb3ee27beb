//! MCAP recordings of a run with ROS 2 message schemas (`ros2msg` schema encoding, `cdr`
//! message encoding), replayable in Foxglove:
//!
//! * `/<ns>/joint_states` — `sensor_msgs/msg/JointState` (25 Hz, the controller's state)
//! * `/<ns>/ee_pose` — `geometry_msgs/msg/PoseStamped` (tool frame, world)
//! * `/<ns>/ee_subgoal` — `geometry_msgs/msg/PoseStamped` (the subgoal the controller has)
//! * `/scene/markers` — `visualization_msgs/msg/MarkerArray` (Humble layout): tables, people,
//!   objects with their candidate approach, robot footprints, in frame `world`.
//!
//! Messages are the ROS 2 node's own types (`rgf_ros::msgs`), encoded by
//! ros2-client's CDR encoder (`msgs::to_cdr`), with their `.msg` definitions as schemas
//! (`msgs::definitions`) — the bytes a live topic carries.

use super::result::RunResult;
use super::scenario::{PersonShape, Scene};
use rgf_controller::model::Model;
use rgf_ros::msgs::builtin::Time;
use rgf_ros::msgs::geometry_msgs::{Point, Pose, PoseStamped, Vector3};
use rgf_ros::msgs::sensor_msgs::JointState;
use rgf_ros::msgs::std_msgs::{ColorRGBA, Header};
use rgf_ros::msgs::visualization_msgs::{Marker, MarkerArray};
use rgf_ros::msgs::{definitions, to_cdr};
use std::collections::BTreeMap;
use std::io::BufWriter;
use std::path::Path;

fn header(t_ns: u64) -> Header {
    Header {
        stamp: Time::from_nanos(t_ns as i64),
        frame_id: "world".into(),
    }
}

fn pose(p: [f64; 3], q: [f64; 4]) -> Pose {
    Pose {
        position: p.into(),
        orientation: q.into(),
    }
}

/// A marker in frame `world` (ADD, no lifetime).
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

fn marker(t_ns: u64, m: &MarkerSpec) -> Marker {
    Marker {
        header: header(t_ns),
        ns: m.ns.into(),
        id: m.id,
        type_: m.kind,
        action: Marker::ADD,
        pose: pose(m.pos, m.quat),
        scale: Vector3 {
            x: m.scale[0],
            y: m.scale[1],
            z: m.scale[2],
        },
        color: ColorRGBA {
            r: m.color[0],
            g: m.color[1],
            b: m.color[2],
            a: m.color[3],
        },
        points: m
            .points
            .iter()
            .map(|p| Point {
                x: p[0],
                y: p[1],
                z: p[2],
            })
            .collect(),
        ..Default::default()
    }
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
        definitions::joint_state().as_bytes(),
    )?;
    let ps = w.add_schema(
        "geometry_msgs/msg/PoseStamped",
        "ros2msg",
        definitions::pose_stamped().as_bytes(),
    )?;
    let ma = w.add_schema(
        "visualization_msgs/msg/MarkerArray",
        "ros2msg",
        definitions::marker_array().as_bytes(),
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
            let js = JointState {
                header: header(t),
                name: names.clone(),
                position: s.q.to_vec(),
                velocity: s.qd.to_vec(),
                effort: vec![],
            };
            put(&mut w, chans[i].0, t, &to_cdr(&js)?)?;
            let ee = PoseStamped {
                header: header(t),
                pose: pose(s.ee, s.ee_quat),
            };
            put(&mut w, chans[i].1, t, &to_cdr(&ee)?)?;
            if let (Some(p), Some(q)) = (s.subgoal, s.subgoal_quat) {
                let sg = PoseStamped {
                    header: header(t),
                    pose: pose(p, q),
                };
                put(&mut w, chans[i].2, t, &to_cdr(&sg)?)?;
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
            let arr = MarkerArray {
                markers: ms.iter().map(|m| marker(t, m)).collect(),
            };
            put(&mut w, markers, t, &to_cdr(&arr)?)?;
        }
    }
    w.finish()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The layout the schema promises, by hand for one PoseStamped: encapsulation, stamp,
    /// frame string (length with NUL), padding to 8, then seven float64.
    #[test]
    fn pose_stamped_bytes_are_plain_cdr() {
        let m = PoseStamped {
            header: header(1_500_000_000),
            pose: pose([1.0, 2.0, 3.0], [0.0, 0.0, 0.0, 1.0]),
        };
        let b = to_cdr(&m).unwrap();
        assert_eq!(&b[..4], &[0, 1, 0, 0]);
        let body = &b[4..];
        assert_eq!(&body[0..8], &[1, 0, 0, 0, 0x00, 0x65, 0xcd, 0x1d]); // 1 s, 5e8 ns
        assert_eq!(&body[8..18], &[6, 0, 0, 0, b'w', b'o', b'r', b'l', b'd', 0]);
        assert_eq!(
            body.len(),
            24 + 7 * 8,
            "18 bytes, padded to 24, then the pose"
        );
        assert_eq!(&body[24..32], &1.0f64.to_le_bytes());
        assert_eq!(&body[24 + 6 * 8..], &1.0f64.to_le_bytes());
    }
}
