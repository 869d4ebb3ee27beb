//! Fuzz bodies: what one fuzz input exercises, shared by the cargo-fuzz targets
//! (`controller/fuzz`) and the deterministic run in `cargo test` (`rgf-system-tests`'s
//! `fuzz` driver). Each returns normally or panics (a finding): a loader or decoder may
//! refuse any input with an error, never panic, and what it accepts must be consistent.

use crate::config::RobotConfig;
use crate::model::Model;
use crate::rt::config::ControllerConfig;
use rgf_hal::config::{HalConfig, ModelLimits};

/// The deploy-config loaders (controller.toml, robot.toml, hal.toml) on arbitrary text: a
/// config a loader accepts has no range errors (the one-error and every-error paths agree).
pub fn deploy_toml(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(c) = ControllerConfig::parse(text, "fuzz.toml") {
        let all = c.validate("fuzz.toml");
        assert_eq!(
            ControllerConfig::from_toml_str(text, "fuzz.toml").is_ok(),
            all.is_ok(),
            "controller.toml: the loading and checking paths disagree: {all:?}"
        );
    }
    let _ = RobotConfig::from_toml_str(text, "fuzz.toml");
    if let Ok(h) = HalConfig::from_toml_str(text, "fuzz.toml", &ModelLimits::unknown()) {
        assert!(
            h.validate("fuzz.toml").is_ok(),
            "hal.toml accepted with errors"
        );
    }
}

/// The robot model builder on arbitrary URDF text with a given robot.toml (the deployed
/// one, parsed once by the caller).
pub fn urdf_model(robot: &RobotConfig, data: &[u8]) {
    let Ok(urdf) = std::str::from_utf8(data) else {
        return;
    };
    let _ = Model::<9>::from_urdf_str(urdf, "fuzz.urdf", robot, "robot.toml");
}

#[cfg(feature = "ros2")]
pub use cdr::{ControllerInputs, CDR_KINDS};

#[cfg(feature = "ros2")]
mod cdr {
    use crate::ros::convert::{self, TimeMap};
    use crate::rt::input::{Input, InputLimits};
    use crate::rt::operator::OperatorCommand;
    use crate::rt::{Controller, Source};
    use rgf_hal::{RobotState, Time, ARM_DOF, ROBOT_DOF};
    use rgf_ros::hw::{self, YawUnwrap};
    use rgf_ros::msgs::std_srvs::{TriggerRequest, TriggerResponse};
    use rgf_ros::msgs::{builtin, example_interfaces, nav_msgs, rgf, sensor_msgs, std_msgs};
    use serde::de::DeserializeOwned;
    use std::time::Duration;

    /// The message types the controller reads, in the order of the selector byte.
    pub const CDR_KINDS: [&str; 10] = [
        "rgf_msgs/Subgoal",
        "rgf_msgs/ObstacleArray",
        "rgf_msgs/CollisionSpheres",
        "sensor_msgs/JointState",
        "nav_msgs/Odometry",
        "std_msgs/Bool",
        "example_interfaces/Bool",
        "std_msgs/Header",
        "std_srvs/Trigger_Request",
        "example_interfaces/Trigger_Response",
    ];

    /// ROS time the fuzz run pretends it is (s since the epoch).
    const ROS_NOW_S: i32 = 1_700_000_000;

    /// The controller's input path on fuzzed CDR: byte 0 selects the type (low bits, see
    /// [`CDR_KINDS`]) and whether to restamp the header to "now" (bit 7, so that the checks
    /// behind the freshness check are reached too); the rest is the CDR body
    /// (little-endian, as ros2-client hands it over after the encapsulation header). What
    /// decodes goes through the bridge's conversion; what that accepts goes into a live
    /// controller, which must tick on with a finite command inside its limits.
    #[derive(Debug)]
    pub struct ControllerInputs {
        ctrl: Controller,
        names: [String; ARM_DOF],
        limits: InputLimits,
        yaw: YawUnwrap,
        state: RobotState,
        now: Time,
        last_seq: Option<u64>,
    }

    impl ControllerInputs {
        /// Over `ctrl` (the deployed one), at rest at `q`.
        pub fn new(
            ctrl: Controller,
            names: [String; ARM_DOF],
            limits: InputLimits,
            q: [f64; ROBOT_DOF],
        ) -> Self {
            let now = Time::from_secs_f64(100.0);
            Self {
                ctrl,
                names,
                limits,
                yaw: YawUnwrap::default(),
                state: RobotState {
                    q,
                    qd: [0.0; ROBOT_DOF],
                    stamp: now,
                },
                now,
                last_seq: None,
            }
        }

        fn map(&self) -> TimeMap {
            TimeMap::new(i64::from(ROS_NOW_S) * 1_000_000_000, self.now)
        }

        fn tick(&mut self) {
            self.now += Duration::from_secs_f64(self.ctrl.period_s());
            self.state.stamp = self.now;
            let cmd = self.ctrl.tick(self.now, Ok(&self.state));
            assert!(
                cmd.iter().all(|v| v.is_finite()),
                "non-finite command {cmd:?}"
            );
            let v = nalgebra::SVector::<f64, ROBOT_DOF>::from(cmd);
            let l = self.ctrl.command_limits().scale(&v, self.state.q[2]);
            assert!(
                l >= 1.0 - 1e-9,
                "command outside the limits (scale {l}): {cmd:?}"
            );
        }

        fn handle(&mut self, i: Input) {
            self.ctrl.handle(self.now, i);
            self.tick();
        }

        /// One input.
        pub fn run(&mut self, data: &[u8]) {
            let Some((&sel, body)) = data.split_first() else {
                return;
            };
            let restamp = sel & 0x80 != 0;
            let now = builtin::Time {
                sec: ROS_NOW_S,
                nanosec: 0,
            };
            let stamp = |h: &mut std_msgs::Header| {
                if restamp {
                    h.stamp = now;
                }
            };
            let lim = self.limits;
            let kind = usize::from(sel & 0x7f) % CDR_KINDS.len();
            match kind {
                0 => {
                    let Some(mut m) = decode::<rgf::Subgoal>(body) else {
                        return;
                    };
                    stamp(&mut m.header);
                    if restamp {
                        m.valid_until = builtin::Time {
                            sec: ROS_NOW_S + 1,
                            nanosec: 0,
                        };
                    }
                    if let Ok(s) = convert::subgoal(&m, &self.map(), self.last_seq, &lim) {
                        self.last_seq = Some(s.seq);
                        self.handle(Input::Subgoal(s));
                    }
                }
                1 => {
                    let Some(mut m) = decode::<rgf::ObstacleArray>(body) else {
                        return;
                    };
                    stamp(&mut m.header);
                    let map = self.map();
                    let set = convert::obstacles(&m, &map, &lim)
                        .and_then(|o| convert::snapshot(Source::Perception, &o, &map, &lim));
                    if let Ok(set) = set {
                        self.handle(Input::Obstacles(set));
                    }
                }
                2 => {
                    let Some(mut m) = decode::<rgf::CollisionSpheres>(body) else {
                        return;
                    };
                    stamp(&mut m.header);
                    let map = self.map();
                    let set = convert::peer_spheres(&m, &map, &lim)
                        .and_then(|o| convert::snapshot(Source::Peer(0), &o, &map, &lim));
                    if let Ok(set) = set {
                        self.handle(Input::Obstacles(set));
                    }
                }
                3 => {
                    if let Some(m) = decode::<sensor_msgs::JointState>(body) {
                        if let Ok((q, qd)) = hw::joint_state(&m, &self.names) {
                            assert!(q.iter().chain(&qd).all(|v| v.is_finite()));
                        }
                    }
                }
                4 => {
                    if let Some(m) = decode::<nav_msgs::Odometry>(body) {
                        if let Some((p, t)) = hw::odometry(&m, &mut self.yaw) {
                            assert!(p.iter().chain(&[t.vx, t.vy, t.wz]).all(|v| v.is_finite()));
                        }
                    }
                }
                5 | 6 => {
                    let data = if kind == 5 {
                        decode::<std_msgs::Bool>(body).map(|b| b.data)
                    } else {
                        decode::<example_interfaces::Bool>(body).map(|b| b.data)
                    };
                    if let Some(on) = data {
                        let at = self.now;
                        self.handle(Input::Operator {
                            at,
                            command: OperatorCommand::Estop(on),
                        });
                        // Release and resume, so that the next inputs meet a live loop.
                        for command in [OperatorCommand::Estop(false), OperatorCommand::Resume] {
                            self.handle(Input::Operator { at, command });
                        }
                        assert_eq!(self.ctrl.halted(), None, "resume after release failed");
                    }
                }
                7 => {
                    let _ = decode::<std_msgs::Header>(body);
                }
                8 => {
                    let _ = decode::<TriggerRequest>(body);
                }
                _ => {
                    let _ = decode::<TriggerResponse>(body);
                }
            }
        }
    }

    fn decode<T: DeserializeOwned>(body: &[u8]) -> Option<T> {
        rgf_ros::msgs::from_cdr_le(body)
    }

    /// A valid input of each kind (CDR of a plausible message, restamp bit set), seeds of
    /// the corpus.
    pub fn seeds() -> Vec<Vec<u8>> {
        use rgf_ros::msgs::geometry_msgs::{Point, Pose, Quaternion, Vector3};
        let h = std_msgs::Header::new(builtin::Time::default(), "world");
        let pose = Pose {
            position: Point {
                x: 1.0,
                y: 0.4,
                z: 0.6,
            },
            orientation: Quaternion {
                x: 0.0,
                y: 0.0,
                z: 0.0,
                w: 1.0,
            },
        };
        let enc = |k: u8, b: Vec<u8>| {
            let mut v = vec![0x80 | k];
            v.extend(b);
            v
        };
        let cdr = |m: &dyn erased::Enc| m.enc();
        vec![
            enc(
                0,
                cdr(&rgf::Subgoal {
                    header: h.clone(),
                    seq: 1,
                    valid_until: builtin::Time::default(),
                    pose,
                    orientation_constrained: false,
                    joint_names: vec![],
                    q_final: vec![],
                    touch_point: pose.position,
                    touch_radius: 0.05,
                }),
            ),
            enc(
                1,
                cdr(&rgf::ObstacleArray {
                    header: h.clone(),
                    obstacles: vec![rgf::Obstacle {
                        type_: rgf::Obstacle::SPHERE,
                        pose,
                        radius: 0.2,
                        ..Default::default()
                    }],
                }),
            ),
            enc(
                2,
                cdr(&rgf::CollisionSpheres {
                    header: h.clone(),
                    robot: "robot2".into(),
                    centers: vec![pose.position],
                    radii: vec![0.3],
                    velocities: vec![Vector3 {
                        x: 0.1,
                        y: 0.0,
                        z: 0.0,
                    }],
                }),
            ),
            enc(
                3,
                cdr(&sensor_msgs::JointState {
                    header: h.clone(),
                    name: (1..=6).map(|i| format!("joint_{i}")).collect(),
                    position: vec![0.1; 6],
                    velocity: vec![0.0; 6],
                    effort: vec![],
                }),
            ),
            enc(4, cdr(&nav_msgs::Odometry::default())),
            enc(5, cdr(&std_msgs::Bool { data: true })),
            enc(6, cdr(&example_interfaces::Bool { data: true })),
            enc(7, cdr(&h)),
            enc(8, cdr(&TriggerRequest::default())),
            enc(
                9,
                cdr(&TriggerResponse {
                    success: true,
                    message: "ok".into(),
                }),
            ),
        ]
    }

    mod erased {
        /// CDR of any serializable message (object-safe).
        pub trait Enc {
            fn enc(&self) -> Vec<u8>;
        }
        impl<T: serde::Serialize> Enc for T {
            fn enc(&self) -> Vec<u8> {
                // The body: the CDR bytes without their 4-byte encapsulation header.
                rgf_ros::msgs::to_cdr(self).expect("seed encodes")[4..].to_vec()
            }
        }
    }
}

#[cfg(feature = "ros2")]
pub use cdr::seeds as cdr_seeds;
