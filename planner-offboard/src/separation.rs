//! Speed and separation for moving obstacles (people, carts): the planner keeps its
//! waypoints clear of the space a moving obstacle can reach before the robot could be out
//! of its way, not only of where it is now.
//!
//! This is the separation term of ISO/TS 15066 speed and separation monitoring: a person
//! moving at speed v_h covers v_h·T while the robot reacts and stops (T = T_r + T_s), so the
//! protective radius of an obstacle observed with radius r and velocity v is
//!
//! ```text
//! r_p = r + ‖v‖ · T        (m; T = `moving_obstacle_horizon_s`, s)
//! ```
//!
//! isotropic, because a walking person can turn. A standing obstacle keeps its radius; a
//! robot peer's spheres carry no velocity and keep theirs. With T of a few seconds the
//! planner finds no grasp while someone walks close by (the robot holds), and grasps once
//! they stand still.

use serde::Deserialize;

/// `[safety]` of `planner.toml` ([`crate::config::NodeConfig`]; the node and `rgf-sim`).
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SafetyConfig {
    /// T (s): moving obstacles are planned around at their protective radius r + ‖v‖·T;
    /// 0 plans around where they are now. At most 10.
    pub moving_obstacle_horizon_s: f64,
}

impl SafetyConfig {
    /// Every problem, added to `e`, each naming its field.
    pub fn check(&self, e: &mut rgf_controller::config::FileErrors<'_>) {
        e.range(
            self.moving_obstacle_horizon_s,
            (0.0, false, 10.0),
            "safety.moving_obstacle_horizon_s",
            "s",
        );
    }
}

/// The protective radius (m) of a sphere of `radius` (m) moving at `velocity` (m/s, world)
/// for `horizon_s` (s). `None` for a non-finite input, a negative radius or horizon: the
/// caller refuses the obstacle message rather than guessing.
pub fn protective_radius(radius: f64, velocity: [f64; 3], horizon_s: f64) -> Option<f64> {
    let finite = [radius, horizon_s]
        .iter()
        .chain(velocity.iter())
        .all(|v| v.is_finite());
    if !finite || radius < 0.0 || horizon_s < 0.0 {
        return None;
    }
    let [x, y, z] = velocity;
    Some(radius + (x * x + y * y + z * z).sqrt() * horizon_s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn standing_obstacle_keeps_its_radius() {
        assert_eq!(protective_radius(0.25, [0.0; 3], 2.5), Some(0.25));
    }

    #[test]
    fn walking_person_grows_by_the_distance_covered() {
        // 3-4-5: 0.5 m/s for 2 s is 1 m.
        let r = protective_radius(0.25, [0.3, -0.4, 0.0], 2.0).unwrap();
        assert!((r - 1.25).abs() < 1e-12, "{r}");
    }

    #[test]
    fn bad_values_are_refused() {
        assert_eq!(protective_radius(f64::NAN, [0.0; 3], 1.0), None);
        assert_eq!(protective_radius(0.2, [0.0, f64::INFINITY, 0.0], 1.0), None);
        assert_eq!(protective_radius(-0.1, [0.0; 3], 1.0), None);
        assert_eq!(protective_radius(0.2, [0.0; 3], -1.0), None);
    }

    proptest! {
        /// Against a second formula: the radius is the farthest point the sphere's surface
        /// reaches moving straight at v for T, seen from the centre now.
        #[test]
        fn equals_the_reach_of_a_straight_walk(
            r in 0.0..1.0f64, vx in -2.0..2.0f64, vy in -2.0..2.0f64, t in 0.0..5.0f64
        ) {
            let p = protective_radius(r, [vx, vy, 0.0], t).unwrap();
            let end = nalgebra::Vector2::new(vx, vy) * t;
            prop_assert!((p - (end.norm() + r)).abs() < 1e-9);
            prop_assert!(p >= r);
        }
    }
}
