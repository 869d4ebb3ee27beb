//! Touch: the obstacles the hand may touch because the goal is at them — the object being
//! grasped, the one just set down. Everything else avoids them as any obstacle.
//!
//! Conventions:
//! - The *hand* is the collision spheres rigid with the tool: on a frame that the same
//!   joints move as move the end-effector frame ([`Model::is_hand_sphere`]). The arm's
//!   other links, the base and the peers keep every obstacle.
//! - A [`Touch`] (from the subgoal: a world point and a radius) names the obstacles it
//!   exempts by one rule, [`Touch::exempts`]: a **static sphere no larger than the radius,
//!   centred within it**. Boxes, capsules and anything moving are never exempt, and the
//!   controller applies it to perception's obstacles only (never a peer robot's spheres:
//!   `rt/sources.rs` [`ObstacleSources::perceived`]). So a wrong or hostile touch can at
//!   most let the hand reach small things perceived lying still within the radius of its
//!   point. Limits: the point is not tied to the subgoal's pose (the task names an object
//!   the hand is leaving while its goal is elsewhere); `rgf_msgs/Obstacle` has no class,
//!   so a still person perceived as spheres that small would be exempt too; an exempt
//!   sphere may reach up to twice the radius from the point.
//! - The exempt obstacles of one merged set are a [`Touchable`] bit set over its indices;
//!   the fabric's obstacle leaves and the braking governor skip exactly the (hand sphere,
//!   touchable obstacle) pairs.
//!
//! [`ObstacleSources::perceived`]: crate::rt::sources::ObstacleSources::perceived

use super::obstacle::{Obstacle, Shape};
use super::MAX_OBSTACLES;
use crate::model::Model;
use nalgebra::Vector3;

/// Largest touch radius a subgoal may carry (m): a hand-sized object.
pub const MAX_TOUCH_RADIUS_M: f64 = 0.15;

const _: () = assert!(MAX_OBSTACLES <= u32::BITS as usize);

/// Where the hand may touch: static spheres no larger than `radius`, centred within
/// `radius` of `point` (world frame, m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Touch {
    /// World point (m): the grasp point, or where the object is set down.
    pub point: [f64; 3],
    /// Radius (m), in (0, [`MAX_TOUCH_RADIUS_M`]].
    pub radius: f64,
}

impl Touch {
    /// Whether the point is finite and the radius in (0, [`MAX_TOUCH_RADIUS_M`]].
    pub fn is_valid(&self) -> bool {
        self.point.iter().all(|v| v.is_finite())
            && self.radius > 0.0
            && self.radius <= MAX_TOUCH_RADIUS_M
    }

    /// Whether `o` is one the hand may touch: a static sphere no larger than the radius,
    /// centred within it.
    pub fn exempts(&self, o: &Obstacle) -> bool {
        let Shape::Sphere { center, radius } = o.shape else {
            return false;
        };
        o.velocity == Vector3::zeros()
            && radius <= self.radius
            && (center - Vector3::from(self.point)).norm() <= self.radius
    }

    /// The obstacles of `set` this touch exempts.
    pub fn touchable(&self, set: &[Obstacle]) -> Touchable {
        let mut t = Touchable::NONE;
        for (k, o) in set.iter().enumerate() {
            if self.exempts(o) {
                t.insert(k);
            }
        }
        t
    }
}

/// A set of obstacle indices (into one merged set) the hand may touch.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Touchable(u32);

impl Touchable {
    /// None: the hand avoids everything.
    pub const NONE: Self = Self(0);

    /// Whether obstacle `k` is in the set.
    #[inline]
    pub fn contains(self, k: usize) -> bool {
        k < MAX_OBSTACLES && self.0 & (1 << k) != 0
    }

    /// Adds obstacle `k` (nothing beyond the capacity).
    #[inline]
    pub fn insert(&mut self, k: usize) {
        if k < MAX_OBSTACLES {
            self.0 |= 1 << k;
        }
    }

    /// The obstacles in both sets.
    #[inline]
    pub fn intersection(self, other: Self) -> Self {
        Self(self.0 & other.0)
    }

    /// How many obstacles are in the set.
    pub fn len(self) -> u32 {
        self.0.count_ones()
    }

    /// Whether the set is empty.
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// Whether robot sphere `sphere` may touch obstacle `k`: a hand sphere and a touchable
    /// obstacle.
    #[inline]
    pub fn skips<const N: usize>(self, model: &Model<N>, sphere: usize, k: usize) -> bool {
        self.contains(k) && model.is_hand_sphere(sphere)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sphere(c: [f64; 3], r: f64) -> Obstacle {
        Obstacle::fixed(Shape::Sphere {
            center: Vector3::from(c),
            radius: r,
        })
    }

    #[test]
    fn exempts_only_small_static_spheres_at_the_point() {
        let t = Touch {
            point: [1.0, 0.0, 0.5],
            radius: 0.05,
        };
        assert!(t.is_valid());
        let at = sphere([1.0, 0.0, 0.5], 0.03);
        let near = sphere([1.04, 0.0, 0.5], 0.03);
        let beside = sphere([1.06, 0.0, 0.5], 0.03);
        let big = sphere([1.0, 0.0, 0.5], 0.06);
        let mut moving = at;
        moving.velocity = Vector3::new(0.0, 0.1, 0.0);
        let table = Obstacle::fixed(Shape::Box {
            center: Vector3::new(1.0, 0.0, 0.5),
            rotation: nalgebra::Matrix3::identity(),
            half_extents: Vector3::new(0.01, 0.01, 0.01),
        });
        let set = [at, near, beside, big, moving, table];
        let expect = [true, true, false, false, false, false];
        for (o, e) in set.iter().zip(expect) {
            assert_eq!(t.exempts(o), e, "{o:?}");
        }
        let m = t.touchable(&set);
        assert_eq!(m.len(), 2);
        assert!(m.contains(0) && m.contains(1) && !m.contains(2));
        assert!(!m.contains(MAX_OBSTACLES + 3));
        let mut only_first = Touchable::NONE;
        only_first.insert(0);
        only_first.insert(MAX_OBSTACLES + 3);
        assert_eq!(m.intersection(only_first).len(), 1);
        assert!(m.intersection(only_first).contains(0));
    }

    #[test]
    fn refuses_bad_touches() {
        for (point, radius) in [
            ([f64::NAN, 0.0, 0.0], 0.05),
            ([0.0; 3], 0.0),
            ([0.0; 3], -0.1),
            ([0.0; 3], MAX_TOUCH_RADIUS_M + 1e-9),
            ([0.0; 3], f64::INFINITY),
        ] {
            assert!(!Touch { point, radius }.is_valid(), "{point:?} {radius}");
        }
    }
}
