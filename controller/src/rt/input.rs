//! Messages between the non-real-time side (ROS 2 bridge, command line) and the RT loop,
//! handed over through lock-free single-producer/single-consumer queues (`heapless::spsc`):
//! nothing on the RT side allocates or locks.
//!
//! Times are [`Time`] on the loop's monotonic clock; the bridge converts ROS stamps.

use super::sources::Source;
use crate::fabrics::{Obstacle, Touch, MAX_OBSTACLES};
use heapless::spsc::Queue;
use nalgebra::{Matrix3, Vector3};
use rgf_hal::Time;

/// An end-effector subgoal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Subgoal {
    /// Sequence number; must increase.
    pub seq: u64,
    /// When it was produced (loop clock).
    pub stamp: Time,
    /// After this it is stale and the loop holds.
    pub valid_until: Time,
    /// Tool-frame position in the world frame (m).
    pub position: [f64; 3],
    /// Tool-frame orientation as a unit quaternion `[x, y, z, w]` ([`crate::quat`]), if
    /// constrained.
    pub orientation: Option<[f64; 4]>,
    /// Where the hand may touch (the object it grasps or sets down), if anywhere
    /// ([`crate::fabrics::touch`]).
    pub touch: Option<Touch>,
}

impl Subgoal {
    /// A subgoal at `position` valid for `valid_for_s` seconds from `stamp`.
    pub fn at(seq: u64, stamp: Time, valid_for_s: f64, position: [f64; 3]) -> Self {
        Self {
            seq,
            stamp,
            valid_until: stamp + std::time::Duration::from_secs_f64(valid_for_s.max(0.0)),
            position,
            orientation: None,
            touch: None,
        }
    }

    /// The orientation as a rotation matrix, if any.
    pub fn rotation(&self) -> Option<Matrix3<f64>> {
        self.orientation.map(crate::quat::to_rotation)
    }
}

/// A snapshot of one source's obstacles (replaces that source's previous one; see
/// [`super::sources`]).
#[derive(Debug, Clone, PartialEq)]
pub struct ObstacleSet {
    /// Which source: perception or a peer robot.
    pub source: Source,
    /// When it was observed (loop clock).
    pub stamp: Time,
    /// The obstacles.
    pub obstacles: heapless::Vec<Obstacle, MAX_OBSTACLES>,
}

/// What the non-RT side sends to the loop. Variants stay unboxed on purpose: the queue
/// holds them inline, so nothing allocates.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
pub enum Input {
    /// A new subgoal.
    Subgoal(Subgoal),
    /// A new obstacle snapshot.
    Obstacles(ObstacleSet),
    /// A gripper position and effort ([`super::gripper`]).
    Gripper(super::gripper::GripperRequest),
    /// Stop: controlled deceleration, then leave the loop.
    Stop,
    /// An operator safety input, received (by the bridge) at `at` on the loop clock.
    Operator {
        /// When it was received.
        at: Time,
        /// What.
        command: super::operator::OperatorCommand,
    },
}

/// Why an input was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum Rejection {
    /// NaN or ±∞ somewhere.
    #[error("non-finite value")]
    NonFinite,
    /// Older than the configured maximum age, or already past its validity.
    #[error("stale")]
    Stale,
    /// Sequence number not above the last accepted one.
    #[error("out of order")]
    OutOfOrder,
    /// Position outside the configured workspace box.
    #[error("outside the workspace")]
    OutOfWorkspace,
    /// A quaternion far from unit length.
    #[error("orientation is not a unit quaternion")]
    BadOrientation,
    /// An obstacle with a negative size or non-unit plane normal.
    #[error("invalid obstacle")]
    BadObstacle,
    /// A gripper position or effort outside [0, 1].
    #[error("gripper value outside [0, 1]")]
    OutOfRange,
    /// A touch radius outside (0, `MAX_TOUCH_RADIUS_M`] or a non-finite touch point.
    #[error("touch radius outside (0, 0.15] m or touch point not finite")]
    BadTouch,
}

/// Limits an input must respect.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InputLimits {
    /// Workspace box, world frame (m).
    pub workspace_min: [f64; 3],
    /// Workspace box, world frame (m).
    pub workspace_max: [f64; 3],
    /// Oldest stamp accepted, relative to now (s).
    pub max_age_s: f64,
}

/// Checks a subgoal against the limits and the last accepted sequence number.
pub fn check_subgoal(
    s: &Subgoal,
    now: Time,
    last_seq: Option<u64>,
    lim: &InputLimits,
) -> Result<(), Rejection> {
    if !s.position.iter().all(|v| v.is_finite()) {
        return Err(Rejection::NonFinite);
    }
    if let Some(q) = s.orientation {
        if !q.iter().all(|v| v.is_finite()) {
            return Err(Rejection::NonFinite);
        }
        let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
        if (n - 1.0).abs() > 1e-3 {
            return Err(Rejection::BadOrientation);
        }
    }
    if s.touch.is_some_and(|t| !t.is_valid()) {
        return Err(Rejection::BadTouch);
    }
    if let Some(l) = last_seq {
        if s.seq <= l {
            return Err(Rejection::OutOfOrder);
        }
    }
    if now.secs_since(s.stamp) > lim.max_age_s || s.valid_until <= now {
        return Err(Rejection::Stale);
    }
    let v = Vector3::from(s.position);
    for i in 0..3 {
        if v[i] < lim.workspace_min[i] || v[i] > lim.workspace_max[i] {
            return Err(Rejection::OutOfWorkspace);
        }
    }
    Ok(())
}

/// Checks an obstacle snapshot.
pub fn check_obstacles(o: &ObstacleSet, now: Time, lim: &InputLimits) -> Result<(), Rejection> {
    if now.secs_since(o.stamp) > lim.max_age_s {
        return Err(Rejection::Stale);
    }
    if o.obstacles.iter().any(|x| !x.is_valid()) {
        return Err(Rejection::BadObstacle);
    }
    Ok(())
}

/// Capacity of the input queue (one slot is kept free by the SPSC design).
pub const INPUT_QUEUE: usize = 32;
/// The input queue.
pub type InputQueue = Queue<Input, INPUT_QUEUE>;

#[cfg(test)]
mod tests {
    use super::*;

    fn lim() -> InputLimits {
        InputLimits {
            workspace_min: [-10.0, -10.0, 0.0],
            workspace_max: [10.0, 10.0, 1.6],
            max_age_s: 0.5,
        }
    }

    #[test]
    fn rejects_each_kind_of_bad_subgoal() {
        let now = Time::from_secs_f64(10.0);
        let good = Subgoal::at(5, now, 1.0, [1.0, 0.0, 0.5]);
        assert_eq!(check_subgoal(&good, now, Some(4), &lim()), Ok(()));
        let mut s = good;
        s.position[1] = f64::NAN;
        assert_eq!(
            check_subgoal(&s, now, None, &lim()),
            Err(Rejection::NonFinite)
        );
        assert_eq!(
            check_subgoal(&good, now, Some(5), &lim()),
            Err(Rejection::OutOfOrder)
        );
        let old = Subgoal::at(6, Time::from_secs_f64(8.0), 5.0, [1.0, 0.0, 0.5]);
        assert_eq!(
            check_subgoal(&old, now, None, &lim()),
            Err(Rejection::Stale)
        );
        let expired = Subgoal::at(6, Time::from_secs_f64(9.8), 0.1, [1.0, 0.0, 0.5]);
        assert_eq!(
            check_subgoal(&expired, now, None, &lim()),
            Err(Rejection::Stale)
        );
        let far = Subgoal::at(6, now, 1.0, [1.0, 0.0, 2.5]);
        assert_eq!(
            check_subgoal(&far, now, None, &lim()),
            Err(Rejection::OutOfWorkspace)
        );
        let mut q = good;
        q.orientation = Some([1.0, 0.0, 0.0, 1.0]);
        assert_eq!(
            check_subgoal(&q, now, None, &lim()),
            Err(Rejection::BadOrientation)
        );
        q.orientation = Some([0.0, 0.0, 1.0, 0.0]);
        assert_eq!(check_subgoal(&q, now, None, &lim()), Ok(()));
        let mut t = good;
        t.touch = Some(Touch {
            point: [1.0, 0.0, 0.5],
            radius: 0.05,
        });
        assert_eq!(check_subgoal(&t, now, None, &lim()), Ok(()));
        t.touch = Some(Touch {
            point: [1.0, 0.0, 0.5],
            radius: 0.5,
        });
        assert_eq!(
            check_subgoal(&t, now, None, &lim()),
            Err(Rejection::BadTouch)
        );
        let r = q.rotation().unwrap();
        assert!((r[(0, 0)] + 1.0).abs() < 1e-12 && (r[(2, 2)] - 1.0).abs() < 1e-12);
    }
}
