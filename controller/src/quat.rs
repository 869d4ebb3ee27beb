//! Quaternions. One order in the whole project: **`[x, y, z, w]`**, the order of
//! `geometry_msgs/Quaternion` on the wire and of the planner's problem files (nalgebra's
//! `Quaternion::new` takes `w` first; these helpers are the only place that reorders).
//! A quaternion here is a rotation from its frame to the world frame.

use nalgebra::{Matrix3, Quaternion, Rotation3, UnitQuaternion};

/// `[x, y, z, w]` as a unit quaternion (normalised: a quaternion a little off unit length,
/// as a message carries it, gives the nearest rotation).
pub fn unit(q: [f64; 4]) -> UnitQuaternion<f64> {
    let [x, y, z, w] = q;
    UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z))
}

/// `[x, y, z, w]` as a rotation matrix.
pub fn to_rotation(q: [f64; 4]) -> Matrix3<f64> {
    *unit(q).to_rotation_matrix().matrix()
}

/// A rotation matrix as `[x, y, z, w]` (the matrix is taken to be a rotation, unchecked).
pub fn from_rotation(r: &Matrix3<f64>) -> [f64; 4] {
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r));
    [q.i, q.j, q.k, q.w]
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Half a turn about y: x → −x, z → −z (independent: the axis-angle formula).
    #[test]
    fn the_order_is_x_y_z_w() {
        let r = to_rotation([0.0, 1.0, 0.0, 0.0]);
        let expect = Matrix3::new(-1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, -1.0);
        assert!((r - expect).abs().max() < 1e-15, "{r}");
        // The identity has w = 1, last.
        assert!(
            (to_rotation([0.0, 0.0, 0.0, 1.0]) - Matrix3::identity())
                .abs()
                .max()
                < 1e-15
        );
    }

    proptest! {
        /// A rotation about a random axis by a random angle against Rodrigues' formula, and
        /// back to the same quaternion (up to sign).
        #[test]
        fn round_trip_against_rodrigues(
            ax in prop::array::uniform3(-1.0f64..1.0), angle in -3.1f64..3.1
        ) {
            let n = (ax[0] * ax[0] + ax[1] * ax[1] + ax[2] * ax[2]).sqrt();
            prop_assume!(n > 0.1);
            let k = [ax[0] / n, ax[1] / n, ax[2] / n];
            let (s, c) = (angle / 2.0).sin_cos();
            let q = [k[0] * s, k[1] * s, k[2] * s, c];
            let kx = Matrix3::new(0.0, -k[2], k[1], k[2], 0.0, -k[0], -k[1], k[0], 0.0);
            let rodrigues = Matrix3::identity() + kx * angle.sin() + kx * kx * (1.0 - angle.cos());
            let r = to_rotation(q);
            prop_assert!((r - rodrigues).abs().max() < 1e-12);
            let back = from_rotation(&r);
            let same = back.iter().zip(q).all(|(a, b)| (a - b).abs() < 1e-9);
            let flipped = back.iter().zip(q).all(|(a, b)| (a + b).abs() < 1e-9);
            prop_assert!(same || flipped, "{back:?} vs {q:?}");
        }
    }
}
