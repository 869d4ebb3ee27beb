//! The simulated robot's true state: ground truth for whoever scores a run (the safety
//! benchmark), never an input of the loop.
//!
//! The loop sees what the drivers report: odometry from quantized encoder counts that
//! arrive a bus latency late, wheel speeds with `speed_noise_rpm`, joint states with
//! `position_noise_rad` and `velocity_noise_rad_s`. A score computed from that would count
//! a robot at rest as moving (its speed noise is a few mm/s at the arm's far spheres) and
//! place it a fraction of a millimetre off. Here the base pose is odometry integrated, at
//! every read, from the simulated motors' exact revolutions, the base velocity their exact
//! speeds through the same mecanum kinematics, and the arm the simulator's own joint state.

use super::MockRobot;
use crate::mecanum::Odometry;
use crate::puma::codec;
use crate::traits::{body_to_world, ARM_DOF, ROBOT_DOF};

/// The tracker [`MockRobot`] keeps.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Truth {
    odom: Odometry,
    /// Motor revolutions at the last update (`None` before the first).
    revolutions: Option<[f64; 4]>,
}

/// One true state: positions and velocities in the robot's DoF order (base x, y, yaw in
/// the odometry frame, world-frame velocities; then the arm joints).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TrueState {
    /// Positions (m, rad).
    pub q: [f64; ROBOT_DOF],
    /// Velocities (m/s, rad/s).
    pub qd: [f64; ROBOT_DOF],
}

impl MockRobot {
    /// Puts the base at `pose` (`[x, y, yaw]`): the driver's odometry and the true pose.
    pub fn place_base(&mut self, pose: [f64; 3]) {
        self.robot.base.set_pose(pose);
        self.truth.odom.pose = pose;
    }

    /// The true state as of the last read (the arm stepped and the motors advanced to that
    /// read's time; the velocities are the simulated motors' and joints' own).
    pub fn truth(&self) -> TrueState {
        let params = self.robot.base.params();
        let mut wheel_rad_s = [0.0; 4];
        if let Some(bus) = self.robot.base.transport() {
            for (w, speed) in wheel_rad_s.iter_mut().enumerate() {
                if let Some(d) = bus.bank.device(params.devices[w]) {
                    *speed = codec::rev_to_wheel_rad(d.rpm() / 60.0, params.gear[w]);
                }
            }
        }
        let twist = params.kin.forward(wheel_rad_s);
        let pose = self.truth.odom.pose;
        let vw = body_to_world(twist, pose[2]);
        let mut s = TrueState::default();
        s.q[..3].copy_from_slice(&pose);
        s.qd[..3].copy_from_slice(&vw);
        let (q, v): ([f64; ARM_DOF], [f64; ARM_DOF]) =
            (self.arm_sim.positions(), self.arm_sim.velocities());
        s.q[3..].copy_from_slice(&q);
        s.qd[3..].copy_from_slice(&v);
        s
    }

    /// Advances the true pose to the motors' present revolutions (called by every read).
    pub(super) fn track_truth(&mut self) {
        let base = &self.robot.base;
        let params = base.params();
        let Some(bus) = base.transport() else {
            return;
        };
        let truth = &mut self.truth;
        let mut rev = [0.0; 4];
        for (w, r) in rev.iter_mut().enumerate() {
            if let Some(d) = bus.bank.device(params.devices[w]) {
                *r = d.revolutions();
            }
        }
        if let Some(before) = truth.revolutions {
            let dtheta: [f64; 4] = core::array::from_fn(|w| {
                codec::rev_to_wheel_rad(rev[w] - before[w], params.gear[w])
            });
            truth.odom.integrate(params.kin.forward(dtheta));
        }
        truth.revolutions = Some(rev);
    }
}

#[cfg(test)]
mod tests {
    use crate::config::{HalConfig, ModelLimits};
    use crate::mock::MockRobot;
    use crate::{Clock, Lifecycle, Robot, SimClock};
    use std::time::Duration;

    fn robot(noisy: bool) -> MockRobot {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../deploy/dinova/hal.toml");
        let mut cfg = HalConfig::load(path, &ModelLimits::dinova()).unwrap();
        if !noisy {
            cfg.mock.base.speed_noise_rpm = 0.0;
            cfg.mock.arm.position_noise_rad = 0.0;
            cfg.mock.arm.velocity_noise_rad_s = 0.0;
        }
        MockRobot::from_config(&cfg)
    }

    /// Drives a curve with the base and moves the arm for 4 s, then commands rest for 2 s;
    /// returns the true and the reported state at the end, and the largest gap between
    /// true and reported velocities over the last second (the robot at rest).
    fn drive(noisy: bool) -> (crate::mock::TrueState, crate::RobotState, f64) {
        let mut r = robot(noisy);
        let mut clock = SimClock::default();
        r.configure(&mut clock).unwrap();
        r.activate(&mut clock).unwrap();
        r.place_base([1.0, -0.5, 0.3]);
        let go = [0.3, 0.1, 0.4, 0.2, -0.1, 0.0, 0.0, 0.0, 0.0];
        let (mut gap, mut last) = (0.0f64, crate::RobotState::default());
        for k in 0..150 {
            clock.advance(Duration::from_millis(40));
            last = r.read(clock.now()).unwrap();
            let t = r.truth();
            if k == 99 {
                // Under way: the true velocity is the command's (the drives have reached it).
                let planar = t.qd[0].hypot(t.qd[1]);
                assert!((planar - 0.3f64.hypot(0.1)).abs() < 0.01, "{:?}", t.qd);
                assert!((t.qd[3] - 0.2).abs() < 0.01, "{:?}", t.qd);
            }
            if k >= 125 {
                for j in 0..9 {
                    gap = gap.max((t.qd[j] - last.qd[j]).abs());
                }
            }
            r.write(clock.now(), if k < 100 { &go } else { &[0.0; 9] })
                .unwrap();
        }
        (r.truth(), last, gap)
    }

    /// At rest, the true state is the drivers' report without its noise: the same poses
    /// (to the encoders' quantization), and velocities that differ from the reported ones
    /// by the configured noise only when there is noise.
    #[test]
    fn truth_is_the_report_without_its_noise() {
        for noisy in [false, true] {
            let (t, m, gap) = drive(noisy);
            // It moved: 4 s of the command, along a curve.
            assert!(t.q[2] > 0.3 + 1.5, "yaw {}", t.q[2]);
            for j in 0..9 {
                assert!(
                    (t.q[j] - m.q[j]).abs() < 1e-3,
                    "q[{j}]: true {} reported {}",
                    t.q[j],
                    m.q[j]
                );
                assert!(t.qd[j].abs() < 1e-3, "qd[{j}] at rest: {}", t.qd[j]);
            }
            if noisy {
                assert!(
                    gap > 1e-3,
                    "the noise shows in the reported velocities ({gap})"
                );
            } else {
                assert!(gap < 1e-6, "no noise, no gap ({gap})");
            }
        }
    }
}
