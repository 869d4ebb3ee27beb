//! Mecanum kinematics and planar odometry (`puma-can.md` §2.4).
//!
//! Wheel order everywhere in this crate: front-left, rear-left, rear-right, front-right
//! (the ROS controllers' wheel0..wheel3). Wheel speeds are joint rad/s with the URDF sign
//! convention (positive rolls toward +x on both sides); the CAN direction sign is applied
//! separately, folded into the signed gear ratio.

use crate::traits::BodyTwist;

/// Index of the front-left wheel.
pub const FL: usize = 0;
/// Index of the rear-left wheel.
pub const RL: usize = 1;
/// Index of the rear-right wheel.
pub const RR: usize = 2;
/// Index of the front-right wheel.
pub const FR: usize = 3;

/// Mecanum geometry: wheel radius `r` and `k = lx + ly` (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mecanum {
    /// Wheel radius, m.
    pub r: f64,
    /// Half wheelbase plus half track, m.
    pub k: f64,
}

impl Mecanum {
    /// Body twist → wheel rad/s `[FL, RL, RR, FR]`.
    pub fn inverse(&self, t: BodyTwist) -> [f64; 4] {
        let kw = self.k * t.wz;
        [
            (t.vx - t.vy - kw) / self.r,
            (t.vx + t.vy - kw) / self.r,
            (t.vx - t.vy + kw) / self.r,
            (t.vx + t.vy + kw) / self.r,
        ]
    }

    /// Wheel rad/s `[FL, RL, RR, FR]` → body twist (least squares if inconsistent).
    /// Also maps wheel angle increments to body displacement increments.
    pub fn forward(&self, w: [f64; 4]) -> BodyTwist {
        let q = self.r / 4.0;
        BodyTwist {
            vx: q * (w[FL] + w[RL] + w[RR] + w[FR]),
            vy: q * (-w[FL] + w[RL] - w[RR] + w[FR]),
            wz: q / self.k * (-w[FL] - w[RL] + w[RR] + w[FR]),
        }
    }
}

/// Planar odometry pose, integrated with the exact SE(2) exponential of each increment.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Odometry {
    /// `[x, y, yaw]` in the odometry frame (yaw continuous, not wrapped).
    pub pose: [f64; 3],
}

impl Odometry {
    /// Apply a body-frame displacement `(dx, dy, dyaw)` travelled with constant twist.
    pub fn integrate(&mut self, d: BodyTwist) {
        let (dx, dy, dth) = (d.vx, d.vy, d.wz);
        // Body-frame chord of the arc: V(dθ)·[dx, dy].
        let (a, b) = if dth.abs() < 1e-9 {
            (1.0 - dth * dth / 6.0, dth / 2.0)
        } else {
            (dth.sin() / dth, (1.0 - dth.cos()) / dth)
        };
        let cx = a * dx - b * dy;
        let cy = b * dx + a * dy;
        let (s, c) = self.pose[2].sin_cos();
        self.pose[0] += c * cx - s * cy;
        self.pose[1] += s * cx + c * cy;
        self.pose[2] += dth;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DINGO: Mecanum = Mecanum { r: 0.05, k: 0.4954 };

    #[test]
    fn spec_example_pure_forward() {
        // §2.4: vx = 0.5 m/s → every wheel 10 rad/s.
        let w = DINGO.inverse(BodyTwist {
            vx: 0.5,
            vy: 0.0,
            wz: 0.0,
        });
        for x in w {
            assert!((x - 10.0).abs() < 1e-12);
        }
    }

    #[test]
    fn inverse_matches_table_and_forward_inverts() {
        // Independent: the spec table row by row.
        let t = BodyTwist {
            vx: 0.3,
            vy: -0.2,
            wz: 0.7,
        };
        let (r, k) = (DINGO.r, DINGO.k);
        let expect = [
            (t.vx - t.vy - k * t.wz) / r,
            (t.vx + t.vy - k * t.wz) / r,
            (t.vx - t.vy + k * t.wz) / r,
            (t.vx + t.vy + k * t.wz) / r,
        ];
        assert_eq!(DINGO.inverse(t), expect);
        for i in 0..100 {
            let f = i as f64;
            let t = BodyTwist {
                vx: (f * 0.37).sin(),
                vy: (f * 0.11).cos(),
                wz: (f * 0.73).sin() * 3.0,
            };
            let b = DINGO.forward(DINGO.inverse(t));
            assert!(
                (b.vx - t.vx).abs() < 1e-12
                    && (b.vy - t.vy).abs() < 1e-12
                    && (b.wz - t.wz).abs() < 1e-12
            );
        }
        // Pure rotation: left wheels backwards, right wheels forwards.
        let w = DINGO.inverse(BodyTwist {
            vx: 0.0,
            vy: 0.0,
            wz: 1.0,
        });
        assert!(w[FL] < 0.0 && w[RL] < 0.0 && w[RR] > 0.0 && w[FR] > 0.0);
    }

    #[test]
    fn odometry_matches_fine_numeric_integration() {
        let twist = BodyTwist {
            vx: 0.4,
            vy: 0.1,
            wz: 0.9,
        };
        let dt = 0.04;
        let mut coarse = Odometry {
            pose: [1.0, -2.0, 0.3],
        };
        let mut fine = [1.0f64, -2.0, 0.3];
        for _ in 0..100 {
            coarse.integrate(BodyTwist {
                vx: twist.vx * dt,
                vy: twist.vy * dt,
                wz: twist.wz * dt,
            });
            let h = dt / 1000.0;
            for _ in 0..1000 {
                // Independent: explicit midpoint Euler in the world frame.
                let ym = fine[2] + 0.5 * h * twist.wz;
                fine[0] += h * (ym.cos() * twist.vx - ym.sin() * twist.vy);
                fine[1] += h * (ym.sin() * twist.vx + ym.cos() * twist.vy);
                fine[2] += h * twist.wz;
            }
        }
        for i in 0..3 {
            assert!(
                (coarse.pose[i] - fine[i]).abs() < 1e-6,
                "{i}: {:?} vs {fine:?}",
                coarse.pose
            );
        }
        // A full circle returns to the start.
        let mut o = Odometry::default();
        for _ in 0..360 {
            o.integrate(BodyTwist {
                vx: 0.01,
                vy: 0.0,
                wz: core::f64::consts::TAU / 360.0,
            });
        }
        assert!(o.pose[0].abs() < 1e-9 && o.pose[1].abs() < 1e-9);
    }
}
