//! Whether a problem's start is already in collision. The NLP holds q_0 fixed and keeps the
//! links clear from waypoint 1 on, so from a start inside an obstacle it "solves" by jumping
//! out between waypoints 0 and 1 — a plan no robot can follow. `rgf-planner solve` reports
//! such a start as `start_in_collision`, naming the link and the obstacle, instead.

use crate::kin::{Jac3, Kinematics};
use crate::nlp::NlpError;
use crate::problem::Problem;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// The deepest overlap of a collision link's sphere with an obstacle at q_0.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StartCollision {
    /// The link (`collision_links[].link`).
    pub link: String,
    /// Index into `obstacles`.
    pub obstacle: usize,
    /// Signed clearance ‖p − c‖ − r_link − r_obstacle (m, < 0).
    pub clearance_m: f64,
}

/// The deepest overlap at `q_start`, if any link sphere overlaps an obstacle.
pub fn start_collision<K: Kinematics>(
    p: &Problem,
    kin: &mut K,
) -> Result<Option<StartCollision>, NlpError> {
    kin.update(&p.q_start);
    let mut worst: Option<StartCollision> = None;
    let mut pos = Vector3::zeros();
    let mut jac = Jac3::zeros();
    for l in &p.collision_links {
        let f = kin
            .frame_index(&l.link)
            .ok_or_else(|| NlpError::UnknownFrame("collision_links.link", l.link.clone()))?;
        kin.point(f, &mut pos, &mut jac);
        for (i, o) in p.obstacles.iter().enumerate() {
            let d = (pos - Vector3::from(o.center)).norm() - l.radius - o.radius;
            if d < 0.0 && worst.as_ref().is_none_or(|w| d < w.clearance_m) {
                worst = Some(StartCollision {
                    link: l.link.clone(),
                    obstacle: i,
                    clearance_m: d,
                });
            }
        }
    }
    Ok(worst)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller_kin::ControllerKin;
    use crate::problem::{parse_problems, Obstacle};

    fn problem() -> Problem {
        let text = include_str!("../../testdata/planner-set/dev/single_000.json");
        parse_problems(text).unwrap().0.remove(0)
    }

    #[test]
    fn a_sphere_on_the_chassis_is_a_start_collision() {
        let mut kin = ControllerKin::dinova().unwrap();
        let mut p = problem();
        assert_eq!(start_collision(&p, &mut kin).unwrap(), None);
        p.obstacles.push(Obstacle {
            center: [p.q_start[0], p.q_start[1], 0.3],
            radius: 0.2,
        });
        let c = start_collision(&p, &mut kin).unwrap().unwrap();
        assert_eq!(c.link, "chassis_link");
        assert_eq!(c.obstacle, p.obstacles.len() - 1);
        assert!(c.clearance_m < -0.2, "{c:?}");
    }
}
