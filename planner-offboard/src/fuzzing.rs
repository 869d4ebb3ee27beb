//! Fuzz bodies of the planner, shared by the cargo-fuzz targets (`planner-offboard/fuzz`)
//! and the deterministic run in `cargo test` (`rgf-system-tests`'s `fuzz` driver).

use crate::config::NodeConfig;
use crate::controller_kin::ControllerKin;
use crate::cycle::{candidate_from_msg, candidate_from_pose, PlannerCycle};
use crate::problem::parse_problems;
use crate::sim::Scenario;
use crate::start_check::start_collision;
use nalgebra::Vector3;
use rgf_ros::msgs::from_cdr_le as from_le;
use rgf_ros::msgs::geometry_msgs::PoseStamped;
use rgf_ros::msgs::rgf::{CollisionSpheres, GraspCandidate, ObstacleArray};

/// The `rgf-grasp-problem/1` parser and the start-collision check on arbitrary JSON: every
/// problem the parser accepts is checked without a panic.
pub fn problem_json(kin: &mut ControllerKin, data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok((problems, _)) = parse_problems(text) {
        for p in &problems {
            let _ = start_collision(p, kin);
        }
    }
}

/// The planner.toml and scenario loaders on arbitrary text: a scenario the loader accepts
/// has no errors.
pub fn planner_scenario_toml(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(c) = toml::from_str::<NodeConfig>(text) {
        let _ = c.validate("fuzz.toml");
    }
    if let Ok(s) = Scenario::from_toml_str(text, "fuzz.toml") {
        assert!(
            s.validate("fuzz.toml").is_ok(),
            "scenario accepted with errors"
        );
    }
}

/// The message types the planner node reads (besides `sensor_msgs/JointState`, which the
/// controller's body covers), in the order of the selector byte.
pub const CDR_KINDS: [&str; 4] = [
    "geometry_msgs/PoseStamped",
    "rgf_msgs/GraspCandidate",
    "rgf_msgs/ObstacleArray",
    "rgf_msgs/CollisionSpheres",
];

/// The planner node's input path on fuzzed CDR: byte 0 selects the type ([`CDR_KINDS`]),
/// the rest is the little-endian CDR body; what decodes goes through the node's own
/// conversion into a live [`PlannerCycle`].
pub fn planner_inputs(cycle: &mut PlannerCycle, data: &[u8]) {
    let Some((&sel, body)) = data.split_first() else {
        return;
    };
    match usize::from(sel) % CDR_KINDS.len() {
        0 => {
            if let Some(m) = from_le::<PoseStamped>(body) {
                let _ = candidate_from_pose(&m);
            }
        }
        1 => {
            if let Some(m) = from_le::<GraspCandidate>(body) {
                let _ = candidate_from_msg(&m);
            }
        }
        2 => {
            if let Some(m) = from_le::<ObstacleArray>(body) {
                let _ = cycle.take_obstacles(1.0, &m, Vector3::new(0.0, 0.0, 0.3));
            }
        }
        _ => {
            if let Some(m) = from_le::<CollisionSpheres>(body) {
                let _ = cycle.take_peer(0, 1.0, &m);
            }
        }
    }
}

/// A valid input of each kind (CDR of a plausible message), seeds of the corpus.
pub fn planner_seeds() -> Vec<Vec<u8>> {
    use rgf_ros::msgs::builtin::Time;
    use rgf_ros::msgs::geometry_msgs::{Point, Pose, Quaternion};
    use rgf_ros::msgs::rgf::Obstacle;
    use rgf_ros::msgs::std_msgs::Header;
    use rgf_ros::msgs::to_cdr;
    let h = Header::new(Time::default(), "world");
    let pose = Pose {
        position: Point {
            x: 1.0,
            y: 0.4,
            z: 0.6,
        },
        orientation: Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        },
    };
    // to_cdr writes the 4-byte encapsulation header first; the bodies start after it.
    let enc = |k: u8, v: Result<Vec<u8>, String>| {
        let mut out = vec![k];
        out.extend_from_slice(&v.expect("seed encodes")[4..]);
        out
    };
    vec![
        enc(
            0,
            to_cdr(&PoseStamped {
                header: h.clone(),
                pose,
            }),
        ),
        enc(
            1,
            to_cdr(&GraspCandidate {
                header: h.clone(),
                object: "cup".into(),
                pose,
                free_axis: GraspCandidate::AXIS_Z,
                approach_axis: GraspCandidate::AXIS_X,
                angle_min: 0.0,
                angle_max: 1.0,
            }),
        ),
        enc(
            2,
            to_cdr(&ObstacleArray {
                header: h.clone(),
                obstacles: vec![Obstacle {
                    type_: Obstacle::BOX,
                    pose,
                    half_extents: rgf_ros::msgs::geometry_msgs::Vector3 {
                        x: 0.4,
                        y: 0.3,
                        z: 0.2,
                    },
                    ..Default::default()
                }],
            }),
        ),
        enc(
            3,
            to_cdr(&CollisionSpheres {
                header: h,
                robot: "robot2".into(),
                centers: vec![pose.position],
                radii: vec![0.3],
                velocities: vec![],
            }),
        ),
    ]
}
