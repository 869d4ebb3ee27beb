//! The command limits the drivers enforce, and the uniform scaling that keeps every command
//! inside them.
//!
//! Conventions: the command is the 9-DoF joint velocity `[ẋ, ẏ, ψ̇, q̇₁..q̇₆]`, base part in
//! the world frame (as [`rgf_hal::Robot::write`] takes it). Each driver checks its own
//! frame: the Dingo (and the `cmd_vel` base) the body twist `world_to_body([ẋ, ẏ, ψ̇], ψ)`
//! per axis, the Kinova driver each arm joint. A command a driver refuses stops the loop
//! (`hal: out of range`), so the controller never sends one.
//!
//! The effective limit of each axis is the strictest of its sources: the URDF's `<limit
//! velocity>` (the model, world-frame base axes and arm joints) and `hal.toml`
//! (`[dingo] max_velocity` in the body frame, `[kinova] max_velocity` per joint); check-config
//! already refuses a `hal.toml` looser than the model, so the strictest is the HAL's where it
//! has one.
//!
//! The command is scaled as a whole, `v ← s·v` with the largest `s ∈ [0, 1]` under which every
//! axis is inside its limit: the fabric's geometry is homogeneous in speed, so its path is
//! kept (clamping axes one by one would bend it).

use crate::model::Model;
use nalgebra::SVector;
use rgf_hal::{world_to_body, ARM_DOF, ROBOT_DOF};

/// The velocity limits of one robot, in the frame each driver checks them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandLimits {
    /// World-frame base axes ẋ, ẏ, ψ̇ (m/s, m/s, rad/s): the model's.
    pub base_world: [f64; 3],
    /// Body-frame base twist vx, vy, wz (m/s, m/s, rad/s): the base driver's.
    pub base_body: [f64; 3],
    /// Arm joints joint_1..joint_6 (rad/s): the strictest of the model and the arm driver.
    pub arm: [f64; ARM_DOF],
}

impl CommandLimits {
    /// The model's own limits (no driver known: the body frame is left unconstrained).
    pub fn of_model(model: &Model<ROBOT_DOF>) -> Self {
        let v = model.velocity_limit();
        let mut arm = [0.0; ARM_DOF];
        arm.copy_from_slice(&v.as_slice()[3..]);
        Self {
            base_world: [v[0], v[1], v[2]],
            base_body: [f64::INFINITY; 3],
            arm,
        }
    }

    /// The strictest of the model and the drivers' limits (`base_body`: `[dingo]
    /// max_velocity`, which both base drivers enforce; `arm`: `[kinova] max_velocity`).
    pub fn effective(model: &Model<ROBOT_DOF>, base_body: [f64; 3], arm: [f64; ARM_DOF]) -> Self {
        let mut l = Self::of_model(model);
        l.base_body = base_body;
        for (a, h) in l.arm.iter_mut().zip(arm) {
            *a = a.min(h);
        }
        l
    }

    /// The largest `s ∈ [0, 1]` with `s·cmd` inside every limit at base yaw `yaw` (rad).
    /// A non-finite command gets 0 (the caller's stop path handles it).
    pub fn scale(&self, cmd: &SVector<f64, ROBOT_DOF>, yaw: f64) -> f64 {
        if !cmd.iter().all(|v| v.is_finite()) || !yaw.is_finite() {
            return 0.0;
        }
        let body = world_to_body([cmd[0], cmd[1], cmd[2]], yaw);
        let pairs = [
            (cmd[0], self.base_world[0]),
            (cmd[1], self.base_world[1]),
            (cmd[2], self.base_world[2]),
            (body.vx, self.base_body[0]),
            (body.vy, self.base_body[1]),
            (body.wz, self.base_body[2]),
        ];
        let arm = cmd.as_slice()[3..].iter().zip(self.arm.iter());
        let mut s: f64 = 1.0;
        for (v, lim) in pairs.iter().copied().chain(arm.map(|(v, l)| (*v, *l))) {
            let a = v.abs();
            if a > lim {
                s = s.min(lim / a);
            }
        }
        s.clamp(0.0, 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits() -> CommandLimits {
        CommandLimits {
            base_world: [1.3, 1.3, 4.0],
            base_body: [1.3, 1.3, 4.0],
            arm: [0.5; ARM_DOF],
        }
    }

    /// Independent check: every axis of the scaled command, in the frame its driver
    /// checks, is within its limit, and at least one is at it (the scale is the largest).
    fn check(l: &CommandLimits, cmd: SVector<f64, ROBOT_DOF>, yaw: f64) {
        let s = l.scale(&cmd, yaw);
        let v = cmd * s;
        let (sn, cs) = yaw.sin_cos();
        let body = [cs * v[0] + sn * v[1], -sn * v[0] + cs * v[1], v[2]];
        let mut ratios = vec![];
        for k in 0..3 {
            ratios.push(v[k].abs() / l.base_world[k]);
            ratios.push(body[k].abs() / l.base_body[k]);
        }
        for j in 0..ARM_DOF {
            ratios.push(v[3 + j].abs() / l.arm[j]);
        }
        let worst = ratios.iter().cloned().fold(0.0, f64::max);
        assert!(worst <= 1.0 + 1e-12, "scaled command over a limit: {worst}");
        if s < 1.0 {
            assert!((worst - 1.0).abs() < 1e-9, "not the largest scale: {worst}");
        }
        // Direction kept: the scaled command is parallel to the original.
        assert!((v - cmd * s).norm() < 1e-15);
    }

    #[test]
    fn diagonal_base_command_is_scaled_in_the_body_frame() {
        // The case of the issue: at 45° yaw a world-frame (1.3, 0) is inside the world
        // limits but is (0.92, -0.92) in the body frame: fine. World (1.3, 1.3) at yaw 0
        // is fine too, but at 45° it is 1.84 m/s along body x: scaled to 1.3.
        let l = limits();
        let mut cmd = SVector::<f64, ROBOT_DOF>::zeros();
        cmd[0] = 1.3;
        cmd[1] = 1.3;
        assert_eq!(l.scale(&cmd, 0.0), 1.0);
        let s = l.scale(&cmd, std::f64::consts::FRAC_PI_4);
        assert!((s - 1.3 / (1.3 * 2f64.sqrt())).abs() < 1e-12, "{s}");
        check(&l, cmd, std::f64::consts::FRAC_PI_4);
    }

    #[test]
    fn arm_joint_over_its_driver_limit_scales_everything() {
        let l = limits();
        let mut cmd = SVector::<f64, ROBOT_DOF>::zeros();
        cmd[0] = 0.4;
        cmd[6] = 1.0; // joint_4 at twice the arm driver's 0.5 rad/s
        cmd[8] = -0.3;
        let s = l.scale(&cmd, 0.3);
        assert!((s - 0.5).abs() < 1e-12);
        check(&l, cmd, 0.3);
    }

    #[test]
    fn random_commands_stay_inside_every_limit() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let l = limits();
        for _ in 0..5000 {
            let cmd = SVector::<f64, ROBOT_DOF>::from_fn(|_, _| rng.random_range(-4.0..4.0));
            check(&l, cmd, rng.random_range(-7.0..7.0));
        }
    }

    #[test]
    fn non_finite_gets_zero() {
        let l = limits();
        let mut cmd = SVector::<f64, ROBOT_DOF>::zeros();
        cmd[4] = f64::NAN;
        assert_eq!(l.scale(&cmd, 0.0), 0.0);
    }
}
