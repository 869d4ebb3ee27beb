//! `[operator]` of `hal.toml`: the operator's safety inputs and where they come from (the
//! real stacks' defaults). Each stop they cause is the loop's ramp to zero at the
//! acceleration limits; the robot moves again only after `resume`.
//!
//! Which e-stop applies with which base driver:
//! - `base.driver = "cmd_vel"`: Clearpath's stack runs. Its MCU handles the e-stop button
//!   (the motors lose power) and its `twist_mux` holds `platform/emergency_stop` as a lock
//!   at priority 255, so our `cmd_vel` is blocked; the controller subscribes to the same
//!   topic so that the arm stops too and the loop ramps down instead of fighting the lock.
//! - `base.driver = "can"`: Clearpath's base stack must not run (it would own the bus), so
//!   nothing of it watches the e-stop: this loop is the only one that acts on
//!   `estop_topic`, which the operator's e-stop node (or a bridge from the MCU) must
//!   publish. Turn the heartbeat on so that a dead e-stop publisher stops the robot too.

use super::{valid_topic, FileErrors};
use serde::Deserialize;

/// `[operator]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OperatorConfig {
    /// `std_msgs/Bool`, `true` = e-stop asserted (Clearpath: `platform/emergency_stop`).
    pub estop_topic: String,
    /// The e-stop subscription's QoS: `"latched"` (reliable, transient-local: the last
    /// value on joining, Clearpath's latched convention) or `"best_effort"` (volatile,
    /// best effort: matches any publisher, no last value on joining).
    pub estop_qos: EstopQos,
    /// Any `std_msgs/Header` message here is a heartbeat of the operator station.
    pub heartbeat_topic: String,
    /// No heartbeat for this long (s) → stop. 0 = off; else (0, 10].
    pub heartbeat_timeout_s: f64,
    /// ros2_kortex's fault state: `example_interfaces/Bool` published by its
    /// `fault_controller` (`~/internal_fault`); `""` = not watched.
    pub arm_fault_topic: String,
    /// ros2_kortex's fault reset (`example_interfaces/srv/Trigger`, the `fault_controller`'s
    /// `~/reset_fault`), called by our `reset_service`; `""` = none.
    pub arm_reset_service: String,
    /// Our `std_srvs/srv/Trigger` services: stop (ramp to zero) and hold.
    pub pause_service: String,
    /// Move again after any operator stop (refused while an input is still asserted).
    pub resume_service: String,
    /// Reset the arm's fault (forwarded to `arm_reset_service`).
    pub reset_service: String,
    /// The RPC-over-DDS mapping of the services: `"enhanced"` (rmw_fastrtps) or
    /// `"cyclone"` (rmw_cyclonedds).
    pub service_mapping: ServiceMapping,
}

/// The e-stop subscription's QoS (`operator.estop_qos`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EstopQos {
    /// `"latched"`: reliable, transient-local (the last value on joining).
    Latched,
    /// `"best_effort"`: volatile, best effort (matches any publisher).
    BestEffort,
}

/// The RPC-over-DDS mapping of the services (`operator.service_mapping`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ServiceMapping {
    /// `"enhanced"`: rmw_fastrtps' request/reply mapping.
    Enhanced,
    /// `"cyclone"`: rmw_cyclonedds' mapping.
    Cyclone,
}

impl OperatorConfig {
    /// Every out-of-range field, appended to `e`.
    pub fn check(&self, e: &mut FileErrors<'_>) {
        let topics = [
            ("operator.estop_topic", &self.estop_topic, false),
            ("operator.heartbeat_topic", &self.heartbeat_topic, false),
            ("operator.arm_fault_topic", &self.arm_fault_topic, true),
            ("operator.arm_reset_service", &self.arm_reset_service, true),
            ("operator.pause_service", &self.pause_service, false),
            ("operator.resume_service", &self.resume_service, false),
            ("operator.reset_service", &self.reset_service, false),
        ];
        for (field, name, may_be_empty) in topics {
            e.check(
                valid_topic(name) || (may_be_empty && name.is_empty()),
                field,
                if may_be_empty {
                    "a ROS 2 name, or \"\" for none"
                } else {
                    "a ROS 2 name"
                },
            );
        }
        let t = self.heartbeat_timeout_s;
        e.check(
            t == 0.0 || (t.is_finite() && t > 0.0 && t <= 10.0),
            "operator.heartbeat_timeout_s",
            "0 (off) or in (0, 10] s",
        );
    }

    /// The heartbeat timeout, if on (s).
    pub fn heartbeat_timeout(&self) -> Option<f64> {
        (self.heartbeat_timeout_s > 0.0).then_some(self.heartbeat_timeout_s)
    }
}
