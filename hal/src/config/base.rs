//! `hal.toml` `[base]` and `[dingo]`: which driver moves the base, and the Dingo-O's wheels,
//! geometry, limits and timeouts (which apply to both base drivers).

use super::{at_most, pos, pos_at_most, valid_topic, FileErrors};
use serde::Deserialize;

/// One Puma-driven wheel.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WheelConfig {
    /// Puma CAN device number, 1..=63.
    pub device: u8,
    /// Mounting direction, +1 or −1 (folded into the gear ratio on the wire).
    pub direction: i8,
}

/// The Dingo-O base over CAN.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DingoConfig {
    /// SocketCAN interface name, 1..15 characters.
    pub interface: String,
    /// Front-left wheel.
    pub front_left: WheelConfig,
    /// Rear-left wheel.
    pub rear_left: WheelConfig,
    /// Rear-right wheel.
    pub rear_right: WheelConfig,
    /// Front-right wheel.
    pub front_right: WheelConfig,
    /// Motor revolutions per wheel revolution, (0, 1000].
    pub gear_ratio: f64,
    /// Encoder lines per motor revolution (CFG_ENC_LINES), > 0.
    pub encoder_lines: u16,
    /// Speed-loop gains `[P, I, D]` sent to the Pumas, each [0, 32768).
    pub speed_gains: [f64; 3],
    /// Wheel radius, m, (0, 1].
    pub wheel_radius_m: f64,
    /// Mecanum k = lx + ly, m, (0, 5].
    pub k_m: f64,
    /// Body-frame velocity limits `[vx m/s, vy m/s, wz rad/s]`, (0, 5] m/s and (0, 10] rad/s,
    /// and the largest wheel speed within the Pumas' 16.16 set-point. The base driver's own
    /// limit (it refuses commands beyond it), in its body frame: a different quantity from the
    /// URDF's world-frame `base_x`/`base_y`/`base_yaw` velocity limits, which the controller
    /// also keeps (the strictest of both, `rt/limits.rs`). Tied to them by the controller's
    /// check (`app::cross_check`): each axis at most the URDF's limit of the same axis, as for
    /// every `hal.toml` limit (the HAL may only be stricter than the model).
    pub max_velocity: [f64; 3],
    /// Body-frame acceleration limits `[m/s², m/s², rad/s²]` of the base driver's ramp: not
    /// in `hal.toml`. They are robot.toml's `[limits] acceleration` of base_x, base_y,
    /// base_yaw (the braking governor models the driver ramping its body-frame reference at
    /// exactly these), handed in when the config is loaded ([`super::ModelLimits`]).
    #[serde(skip)]
    pub max_acceleration: [f64; 3],
    /// Wheel speeds below this are sent as 0, rad/s, >= 0.
    pub deadband_rad_s: f64,
    /// No `write` for this long → the driver decelerates to zero by itself, s, (0, 2].
    pub command_timeout_s: f64,
    /// No speed status from a wheel for this long → timeout fault, s, (0, 2].
    pub status_timeout_s: f64,
    /// Longest time the Puma configuration sequence may take at activation, s, (0, 30].
    pub configure_timeout_s: f64,
    /// Period of the exchanges during activate/deactivate, s, (0, 0.1].
    pub transition_period_s: f64,
}

/// Which driver moves the base (`base.driver`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BaseDriver {
    /// `"can"`: the Dingo over SocketCAN ([`crate::dingo::DingoBase`]).
    Can,
    /// `"cmd_vel"`: Clearpath's ROS 2 stack over `cmd_vel` ([`crate::cmd_vel::CmdVelBase`]).
    CmdVel,
}

/// Which driver moves the base, and the ROS 2 topics of the `cmd_vel` driver.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BaseConfig {
    /// `"can"`: rgf-hal's own Puma driver on `dingo.interface` (Clearpath's base driver must
    /// not run); `"cmd_vel"`: Clearpath's ROS 2 stack drives the Pumas, the controller
    /// publishes `geometry_msgs/Twist` on `cmd_vel_topic` and reads `nav_msgs/Odometry` from
    /// `odom_topic`. Either way `[dingo]`'s limits and timeouts apply.
    pub driver: BaseDriver,
    /// `geometry_msgs/Twist` out (driver = "cmd_vel"), a ROS 2 topic name.
    pub cmd_vel_topic: String,
    /// `nav_msgs/Odometry` in (driver = "cmd_vel"), a ROS 2 topic name.
    pub odom_topic: String,
}

impl BaseConfig {
    /// Every out-of-range field of `[base]`, added to `e`.
    pub(super) fn check(&self, e: &mut FileErrors<'_>) {
        for (field, name) in [
            ("base.cmd_vel_topic", &self.cmd_vel_topic),
            ("base.odom_topic", &self.odom_topic),
        ] {
            e.check(valid_topic(name), field, "a ROS 2 topic name");
        }
    }
}

impl DingoConfig {
    /// Every out-of-range field of `[dingo]`, added to `e` (one bad value, one message).
    pub(super) fn check(&self, e: &mut FileErrors<'_>) {
        let d = self;
        e.check(
            !d.interface.is_empty() && d.interface.len() < 16,
            "dingo.interface",
            "1..15 characters",
        );
        let wheels = [
            ("dingo.front_left", d.front_left),
            ("dingo.rear_left", d.rear_left),
            ("dingo.rear_right", d.rear_right),
            ("dingo.front_right", d.front_right),
        ];
        for (i, (name, w)) in wheels.iter().enumerate() {
            e.check(
                (1..=63).contains(&w.device),
                format!("{name}.device"),
                "must be 1..=63",
            );
            e.check(
                w.direction == 1 || w.direction == -1,
                format!("{name}.direction"),
                "must be +1 or -1",
            );
            for (other, o) in &wheels[..i] {
                e.check(
                    o.device != w.device,
                    format!("{name}.device"),
                    format!("device number {} used twice (also {other})", w.device),
                );
            }
        }
        pos_at_most(e, d.gear_ratio, 1000.0, "dingo.gear_ratio", "");
        e.check(d.encoder_lines > 0, "dingo.encoder_lines", "must be > 0");
        e.check(
            d.speed_gains
                .iter()
                .all(|g| g.is_finite() && *g >= 0.0 && *g < 32768.0),
            "dingo.speed_gains",
            "0 <= gain < 32768",
        );
        pos_at_most(e, d.wheel_radius_m, 1.0, "dingo.wheel_radius_m", "m");
        pos_at_most(e, d.k_m, 5.0, "dingo.k_m", "m");
        e.check(
            d.max_velocity.iter().all(|v| pos(*v)),
            "dingo.max_velocity",
            "all > 0",
        );
        at_most(
            e,
            &d.max_velocity[..2],
            5.0,
            "dingo.max_velocity",
            "m/s (vx, vy)",
        );
        at_most(
            e,
            &d.max_velocity[2..],
            10.0,
            "dingo.max_velocity",
            "rad/s (wz)",
        );
        e.check(
            d.deadband_rad_s.is_finite() && d.deadband_rad_s >= 0.0,
            "dingo.deadband_rad_s",
            ">= 0",
        );
        for (v, field, hi) in [
            (d.command_timeout_s, "dingo.command_timeout_s", 2.0),
            (d.status_timeout_s, "dingo.status_timeout_s", 2.0),
            (d.configure_timeout_s, "dingo.configure_timeout_s", 30.0),
            (d.transition_period_s, "dingo.transition_period_s", 0.1),
        ] {
            pos_at_most(e, v, hi, field, "s");
        }
        // The largest wheel speed must fit the 16.16 RPM set-point (checked only when its
        // inputs are valid: one bad value, one message).
        if pos(d.wheel_radius_m)
            && pos(d.k_m)
            && pos(d.gear_ratio)
            && d.max_velocity.iter().all(|v| pos(*v))
        {
            let m = crate::mecanum::Mecanum {
                r: d.wheel_radius_m,
                k: d.k_m,
            };
            let w = (d.max_velocity[0] + d.max_velocity[1] + d.k_m * d.max_velocity[2]) / m.r;
            let rpm = crate::puma::codec::wheel_rad_s_to_rpm(w, d.gear_ratio);
            e.check(
                rpm < 32767.0,
                "dingo.max_velocity",
                format!("needs {rpm:.0} motor RPM, beyond the 16.16 range"),
            );
        }
    }
}
