//! The planner node's RViz markers: the planned tool path, the collision links at each
//! waypoint, the candidate and subgoal poses, the spheres the NLP was given.

use nalgebra::Vector3;
use rgf_planner::controller_kin::ControllerKin;
use rgf_planner::kin::{Config, Jac3, Kinematics};
use rgf_planner::problem::Obstacle;
use rgf_ros::msgs::builtin;
use rgf_ros::msgs::geometry_msgs::{Point, Pose, Quaternion, Vector3 as V3Msg};
use rgf_ros::msgs::std_msgs::{ColorRGBA, Header};
use rgf_ros::msgs::visualization_msgs::{Marker, MarkerArray};

fn color(r: f32, g: f32, b: f32, a: f32) -> ColorRGBA {
    ColorRGBA { r, g, b, a }
}

fn pt(v: &Vector3<f64>) -> Point {
    Point {
        x: v.x,
        y: v.y,
        z: v.z,
    }
}

#[allow(clippy::too_many_arguments)]
pub(super) fn markers(
    kin: &mut ControllerKin,
    ee: usize,
    links: &[(usize, f64)],
    waypoints: &[Config],
    cand: &Pose,
    goal: &Pose,
    obs: &[Obstacle],
    stamp: builtin::Time,
) -> MarkerArray {
    let header = Header::new(stamp, "world");
    let base = Marker {
        header: header.clone(),
        ns: "rgf".into(),
        action: Marker::ADD,
        pose: Pose::default(),
        ..Default::default()
    };
    let (mut p, mut j) = (Vector3::zeros(), Jac3::zeros());
    let mut path = Vec::new();
    for w in waypoints {
        kin.update(w);
        kin.point(ee, &mut p, &mut j);
        path.push(pt(&p));
    }
    let mut spheres = Vec::new();
    let mut radii = Vec::new();
    if let Some(q0) = waypoints.first() {
        kin.update(q0);
        for (f, r) in links {
            kin.point(*f, &mut p, &mut j);
            spheres.push(pt(&p));
            radii.push(*r);
        }
    }
    let mut m = vec![
        Marker {
            ns: "candidate".into(),
            id: 0,
            type_: Marker::ARROW,
            pose: *cand,
            scale: V3Msg {
                x: 0.15,
                y: 0.02,
                z: 0.02,
            },
            color: color(1.0, 0.6, 0.0, 1.0),
            ..base.clone()
        },
        Marker {
            ns: "grasp".into(),
            id: 0,
            type_: Marker::ARROW,
            pose: *goal,
            scale: V3Msg {
                x: 0.15,
                y: 0.02,
                z: 0.02,
            },
            color: color(0.0, 0.8, 0.2, 1.0),
            ..base.clone()
        },
        Marker {
            ns: "waypoints".into(),
            id: 0,
            type_: Marker::LINE_STRIP,
            scale: V3Msg {
                x: 0.01,
                y: 0.0,
                z: 0.0,
            },
            color: color(0.2, 0.4, 1.0, 1.0),
            points: path.clone(),
            ..base.clone()
        },
        Marker {
            ns: "waypoints".into(),
            id: 1,
            type_: Marker::SPHERE_LIST,
            scale: V3Msg {
                x: 0.04,
                y: 0.04,
                z: 0.04,
            },
            color: color(0.2, 0.4, 1.0, 1.0),
            points: path,
            ..base.clone()
        },
    ];
    for (i, (c, r)) in spheres.iter().zip(&radii).enumerate() {
        m.push(Marker {
            ns: "collision_spheres".into(),
            id: i as i32,
            type_: Marker::SPHERE,
            pose: Pose {
                position: *c,
                orientation: Quaternion::default(),
            },
            scale: V3Msg {
                x: 2.0 * r,
                y: 2.0 * r,
                z: 2.0 * r,
            },
            color: color(0.5, 0.5, 0.5, 0.3),
            ..base.clone()
        });
    }
    for (i, o) in obs.iter().enumerate() {
        m.push(Marker {
            ns: "obstacles".into(),
            id: i as i32,
            type_: Marker::SPHERE,
            pose: Pose {
                position: o.center.into(),
                orientation: Quaternion::default(),
            },
            scale: V3Msg {
                x: 2.0 * o.radius,
                y: 2.0 * o.radius,
                z: 2.0 * o.radius,
            },
            color: color(1.0, 0.0, 0.0, 0.4),
            ..base.clone()
        });
    }
    // Clear markers of earlier cycles first (obstacle count changes).
    let mut all = vec![Marker {
        action: Marker::DELETEALL,
        ..base
    }];
    all.extend(m);
    MarkerArray { markers: all }
}
