//! The gripper's task-facing topics on the controller's bridge thread: `gripper_command`
//! (`rgf_msgs/GripperCommand`, reliable) in, checked here as the loop checks it and handed
//! over as [`Input::Gripper`]; `gripper_state` (`rgf_msgs/GripperState`, best effort) out,
//! from each tick's telemetry. The driver itself (ros2_kortex's `GripperCommand` action)
//! is [`rgf_ros::gripper`], served by the same thread through [`rgf_ros::hw`].

use super::convert::{stamp_to_loop, Counters, Reject, TimeMap};
use crate::rt::gripper::{check_gripper_request, GripperRequest};
use crate::rt::input::{Input, InputLimits, Rejection};
use crate::rt::Telemetry;
use heapless::spsc::Producer;
use rgf_hal::GripperCommand;
use rgf_ros::msgs::builtin;
use rgf_ros::msgs::rgf::{GripperCommand as CommandMsg, GripperState as StateMsg};
use rgf_ros::msgs::std_msgs::Header;
use rgf_ros::node::{qos, RosNode};
use rgf_ros::topics;

/// A `rgf_msgs/GripperCommand` as a loop [`GripperRequest`], with the loop's checks done
/// here first.
pub fn request(
    m: &CommandMsg,
    map: &TimeMap,
    last_seq: Option<u64>,
    lim: &InputLimits,
) -> Result<GripperRequest, Reject> {
    if !m.position.is_finite() || !m.max_effort.is_finite() {
        return Err(Rejection::NonFinite.into());
    }
    let r = GripperRequest {
        seq: m.seq,
        stamp: stamp_to_loop(m.header.stamp, map)?,
        command: GripperCommand {
            position: m.position,
            max_effort: m.max_effort,
        },
    };
    check_gripper_request(&r, map.loop_now, last_seq, lim)?;
    Ok(r)
}

/// The `rgf_msgs/GripperState` of one tick's telemetry.
pub fn state_msg(t: &Telemetry, stamp: builtin::Time) -> StateMsg {
    lane_state_msg(&t.gripper, t.gripper_seq, stamp)
}

/// The `rgf_msgs/GripperState` of the loop's gripper lane: its state (`None`: the driver
/// failed) and the last request it accepted.
pub fn lane_state_msg(
    state: &Option<rgf_hal::GripperState>,
    last_seq: Option<u64>,
    stamp: builtin::Time,
) -> StateMsg {
    let g = state.unwrap_or_default();
    StateMsg {
        header: Header::new(stamp, ""),
        position: g.position,
        target: g.target,
        moving: g.moving,
        held: g.held,
        fault: state.is_none(),
        last_seq: last_seq.unwrap_or(0),
    }
}

/// The two topics.
pub struct GripperTopics {
    commands: ros2_client::Subscription<CommandMsg>,
    states: ros2_client::Publisher<StateMsg>,
    last_seq: Option<u64>,
    /// States published.
    pub published: u64,
}

impl std::fmt::Debug for GripperTopics {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GripperTopics")
            .field("last_seq", &self.last_seq)
            .field("published", &self.published)
            .finish()
    }
}

impl GripperTopics {
    /// Subscribes and advertises on `node`.
    pub fn new(node: &mut RosNode) -> Result<Self, String> {
        Ok(Self {
            commands: node.subscription(topics::GRIPPER_COMMAND, qos::reliable(10))?,
            states: node.publisher(topics::GRIPPER_STATE, qos::sensor(1))?,
            last_seq: None,
            published: 0,
        })
    }

    /// Every command received since the last call, checked and handed to the loop;
    /// rejections and a full queue are counted in `c`.
    pub fn take(
        &mut self,
        tx: &mut Producer<'_, Input>,
        map: &TimeMap,
        lim: &InputLimits,
        c: &mut Counters,
    ) {
        while let Ok(Some((m, _))) = self.commands.take() {
            c.gripper_commands_received += 1;
            match request(&m, map, self.last_seq, lim) {
                Ok(r) => {
                    if tx.enqueue(Input::Gripper(r)).is_ok() {
                        self.last_seq = Some(r.seq);
                        c.gripper_commands_accepted += 1;
                    } else {
                        c.queue_full += 1;
                    }
                }
                Err(r) => c.count(r),
            }
        }
    }

    /// Publishes one tick's state; `false` on a publish error.
    pub fn publish(&mut self, t: &Telemetry, stamp: builtin::Time) -> bool {
        let ok = self.states.publish(state_msg(t, stamp)).is_ok();
        self.published += u64::from(ok);
        ok
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rgf_hal::Time;

    #[test]
    fn converts_and_refuses_as_the_loop_does() {
        let lim = InputLimits {
            workspace_min: [-10.0; 3],
            workspace_max: [10.0; 3],
            max_age_s: 0.5,
        };
        let now_ns = 100_000_000_000i64;
        let map = TimeMap::new(now_ns, Time::from_secs_f64(50.0));
        let msg = |seq: u64, age_s: f64, position: f64| CommandMsg {
            header: Header::new(builtin::Time::from_nanos(now_ns - (age_s * 1e9) as i64), ""),
            seq,
            position,
            max_effort: 0.5,
        };
        let r = request(&msg(3, 0.1, 1.0), &map, Some(2), &lim).unwrap();
        assert_eq!(r.seq, 3);
        assert!((r.stamp.secs_since(Time::ZERO) - 49.9).abs() < 1e-6);
        assert_eq!(r.command.position, 1.0);
        for (m, why) in [
            (msg(3, 0.1, f64::NAN), Reject::Input(Rejection::NonFinite)),
            (msg(3, 0.1, 1.5), Reject::Input(Rejection::OutOfRange)),
            (msg(2, 0.1, 1.0), Reject::Input(Rejection::OutOfOrder)),
            (msg(3, 2.0, 1.0), Reject::Input(Rejection::Stale)),
            (msg(3, -5.0, 1.0), Reject::Future),
        ] {
            assert_eq!(request(&m, &map, Some(2), &lim), Err(why));
        }
    }
}
