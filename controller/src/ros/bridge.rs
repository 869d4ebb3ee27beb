//! The controller's ROS 2 bridge: a non-RT thread between DDS and the RT loop.
//!
//! In: subgoals and obstacles (and the peers' collision spheres) are validated, converted
//! from ROS time to loop time, counted when rejected, and pushed into the loop's SPSC
//! input queue. Out: the loop's telemetry (popped from its SPSC queue) is published as
//! joint states, the tool pose, this robot's collision spheres and diagnostics. The RT
//! thread never touches DDS.

use super::convert::{self, proxies_msg, Counters, TimeMap, WORLD_FRAME};
use super::operator::{OperatorCounters, OperatorLink};
use crate::kinematics::{self, Data};
use crate::model::Model;
use crate::proxies::{proxy_spheres, Proxy};
use crate::rt::input::{Input, InputLimits, ObstacleSet, Subgoal};
use crate::rt::sources::{Source, MAX_PEERS};
use crate::rt::stats::Histogram;
use crate::rt::{Mode, Telemetry};
use heapless::spsc::{Consumer, Producer};
use mio::{Events, Interest, Poll, Token};
use nalgebra::SVector;
use rgf_hal::{Time, ROBOT_DOF};
use rgf_ros::hw::{Hardware, HwBridge, HwCounters};
use rgf_ros::msgs::builtin::{self, system_now_ns};
use rgf_ros::msgs::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus, KeyValue};
use rgf_ros::msgs::geometry_msgs::{Point, Pose, PoseStamped, Quaternion};
use rgf_ros::msgs::rgf::{CollisionSpheres, ObstacleArray, Subgoal as SubgoalMsg};
use rgf_ros::msgs::sensor_msgs::JointState;
use rgf_ros::msgs::std_msgs::Header;
use rgf_ros::node::{qos, RosNode};
use rgf_ros::topics;
use serde::Serialize;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::SyncSender;
use std::time::{Duration, Instant};

/// What the bridge needs to know.
#[derive(Debug, Clone)]
pub struct BridgeConfig {
    /// This robot's namespace (no slashes).
    pub namespace: String,
    /// DDS domain.
    pub domain_id: u16,
    /// Other robots whose collision spheres are obstacles here.
    pub peers: Vec<String>,
    /// The loop's input limits (checked here first).
    pub limits: InputLimits,
    /// A fixed subgoal re-sent at 10 Hz instead of subscribing to the subgoal topic.
    pub fixed_subgoal: Option<[f64; 3]>,
    /// Validity of the fixed subgoal (s).
    pub fixed_validity_s: f64,
    /// Diagnostics period (s); also sent at once on every mode change.
    pub diagnostics_period_s: f64,
    /// The operator's safety inputs (`hal.toml` `[operator]`).
    pub operator: rgf_hal::config::OperatorConfig,
}

/// Subgoal latency (publish stamp → bridge receipt), µs.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Latency {
    /// Samples.
    pub count: u64,
    /// Median.
    pub p50_us: f64,
    /// 99th percentile.
    pub p99_us: f64,
    /// Maximum.
    pub max_us: f64,
}

impl Latency {
    fn of(h: &Histogram) -> Self {
        Self {
            count: h.count(),
            p50_us: h.quantile(0.5),
            p99_us: h.quantile(0.99),
            max_us: h.max(),
        }
    }
}

/// What the bridge reports at the end.
#[derive(Debug, Clone, Default, Serialize)]
pub struct BridgeReport {
    /// Namespace.
    pub namespace: String,
    /// DDS domain.
    pub domain_id: u16,
    /// What came in and what was rejected.
    pub counters: Counters,
    /// Subgoal latency.
    pub subgoal_latency: Latency,
    /// Telemetry samples popped.
    pub telemetry_samples: u64,
    /// Joint-state messages published.
    pub joint_states_published: u64,
    /// Gripper-state messages published.
    pub gripper_states_published: u64,
    /// Publish errors.
    pub publish_errors: u64,
    /// Seconds from start until the first subgoal arrived.
    pub first_subgoal_s: Option<f64>,
    /// The drivers' topics (`--hal dingo-kinova`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hardware: Option<HwCounters>,
    /// The operator's inputs and services.
    pub operator: OperatorCounters,
}

fn kv(key: &str, value: impl ToString) -> KeyValue {
    KeyValue {
        key: key.into(),
        value: value.to_string(),
    }
}

fn mode_name(m: Mode) -> &'static str {
    match m {
        Mode::Running => "running",
        Mode::Holding => "holding",
        Mode::Stopping => "stopping",
        Mode::Stopped => "stopped",
        Mode::Halted => "halted",
    }
}

/// Runs the bridge until `done` is set. Reports `Ok` (ready) or the setup error through
/// `ready` before its loop starts; `loop_now` reads the RT loop's clock. `hw`: the drivers
/// it serves besides (none with the mock HAL); what they queued before `done` was set is
/// still published.
#[allow(clippy::too_many_arguments)]
pub fn run(
    cfg: &BridgeConfig,
    model: &Model<ROBOT_DOF>,
    hw: Hardware,
    tx: &mut Producer<'_, Input>,
    tel: &mut Consumer<'_, Telemetry>,
    loop_now: &dyn Fn() -> Time,
    done: &AtomicBool,
    ready: SyncSender<Result<(), String>>,
) -> BridgeReport {
    // The starter waits on `ready`; if it has gone, nobody would read what this thread
    // does, so it does not start.
    let mut b = match Bridge::new(cfg, model, hw) {
        Ok(b) => {
            if ready.send(Ok(())).is_err() {
                return BridgeReport::default();
            }
            b
        }
        Err(e) => {
            if let Err(std::sync::mpsc::SendError(Err(e))) = ready.send(Err(e)) {
                tracing::error!("ROS 2 bridge: {e} (and its starter has gone)");
            }
            return BridgeReport::default();
        }
    };
    b.run(tx, tel, loop_now, done);
    b.report()
}

struct Bridge<'m> {
    cfg: BridgeConfig,
    model: &'m Model<ROBOT_DOF>,
    data: Data<ROBOT_DOF>,
    node: RosNode,
    subgoal_sub: Option<ros2_client::Subscription<SubgoalMsg>>,
    obstacles_sub: ros2_client::Subscription<ObstacleArray>,
    peer_subs: Vec<ros2_client::Subscription<CollisionSpheres>>,
    joint_pub: ros2_client::Publisher<JointState>,
    ee_pub: ros2_client::Publisher<PoseStamped>,
    spheres_pub: ros2_client::Publisher<CollisionSpheres>,
    diag_pub: ros2_client::Publisher<DiagnosticArray>,
    hw: HwBridge,
    gripper: super::gripper::GripperTopics,
    operator: OperatorLink,
    counters: Counters,
    latency: Histogram,
    last_seq: Option<u64>,
    /// The coarse sphere set published for the peers.
    proxies: Vec<Proxy>,
    fixed_seq: u64,
    last_fixed: Option<Instant>,
    last: Option<Telemetry>,
    last_mode: Option<Mode>,
    last_diag: Option<Instant>,
    telemetry_samples: u64,
    joint_states_published: u64,
    publish_errors: u64,
    started: Instant,
    first_subgoal_s: Option<f64>,
}

const SUBGOAL_TOKEN: Token = Token(0);
const OBSTACLES_TOKEN: Token = Token(1);
const PEER_TOKEN0: usize = 2;

impl<'m> Bridge<'m> {
    fn new(cfg: &BridgeConfig, model: &'m Model<ROBOT_DOF>, hw: Hardware) -> Result<Self, String> {
        if cfg.peers.len() > MAX_PEERS {
            return Err(format!(
                "{} peers given; the loop takes obstacles from at most {MAX_PEERS}",
                cfg.peers.len()
            ));
        }
        let mut node = RosNode::new(&cfg.namespace, "rgf_controller", cfg.domain_id)?;
        let hw = HwBridge::new(&mut node, hw)?;
        let gripper = super::gripper::GripperTopics::new(&mut node)?;
        let operator = OperatorLink::new(&mut node, &cfg.operator)?;
        let subgoal_sub = match cfg.fixed_subgoal {
            None => Some(node.subscription::<SubgoalMsg>(topics::SUBGOAL, qos::reliable(10))?),
            Some(_) => None,
        };
        let obstacles_sub =
            node.subscription::<ObstacleArray>(topics::OBSTACLES, qos::sensor(1))?;
        let peer_subs = cfg
            .peers
            .iter()
            .map(|p| {
                node.subscription::<CollisionSpheres>(
                    &format!("/{}/{}", p.trim_matches('/'), topics::COLLISION_SPHERES),
                    qos::sensor(1),
                )
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self {
            cfg: cfg.clone(),
            model,
            data: Data::new(model),
            joint_pub: node.publisher(topics::JOINT_STATES, qos::sensor(1))?,
            ee_pub: node.publisher(topics::EE_POSE, qos::sensor(1))?,
            spheres_pub: node.publisher(topics::COLLISION_SPHERES, qos::sensor(1))?,
            diag_pub: node.publisher(topics::DIAGNOSTICS, qos::reliable(10))?,
            hw,
            gripper,
            operator,
            node,
            subgoal_sub,
            obstacles_sub,
            peer_subs,
            counters: Counters::default(),
            latency: Histogram::new(200_000),
            last_seq: None,
            proxies: proxy_spheres(model),
            fixed_seq: 0,
            last_fixed: None,
            last: None,
            last_mode: None,
            last_diag: None,
            telemetry_samples: 0,
            joint_states_published: 0,
            publish_errors: 0,
            started: Instant::now(),
            first_subgoal_s: None,
        })
    }

    fn report(&self) -> BridgeReport {
        BridgeReport {
            namespace: self.cfg.namespace.clone(),
            domain_id: self.cfg.domain_id,
            counters: self.counters.clone(),
            subgoal_latency: Latency::of(&self.latency),
            telemetry_samples: self.telemetry_samples,
            joint_states_published: self.joint_states_published,
            gripper_states_published: self.gripper.published,
            publish_errors: self.publish_errors,
            first_subgoal_s: self.first_subgoal_s,
            hardware: (!self.hw.is_empty()).then(|| self.hw.counters()),
            operator: self.operator.counters.clone(),
        }
    }

    fn run(
        &mut self,
        tx: &mut Producer<'_, Input>,
        tel: &mut Consumer<'_, Telemetry>,
        loop_now: &dyn Fn() -> Time,
        done: &AtomicBool,
    ) {
        let mut poll = Poll::new().expect("mio poll");
        let mut events = Events::with_capacity(16);
        if let Some(s) = self.subgoal_sub.as_mut() {
            let _ = poll
                .registry()
                .register(s, SUBGOAL_TOKEN, Interest::READABLE);
        }
        let _ =
            poll.registry()
                .register(&mut self.obstacles_sub, OBSTACLES_TOKEN, Interest::READABLE);
        for (i, s) in self.peer_subs.iter_mut().enumerate() {
            let _ = poll
                .registry()
                .register(s, Token(PEER_TOKEN0 + i), Interest::READABLE);
        }
        while !done.load(Ordering::Acquire) {
            let _ = poll.poll(&mut events, Some(Duration::from_millis(4)));
            self.hw.spin(&self.node, loop_now);
            self.operator.spin(tx, loop_now);
            self.take_inputs(tx, loop_now);
            self.send_fixed(tx, loop_now);
            self.publish_telemetry(tel, loop_now, false);
        }
        // The drivers' last commands (the stop at deactivation) go out too; DDS sends from
        // its own thread, so give it a moment before the node is dropped.
        self.hw.spin(&self.node, loop_now);
        if !self.hw.is_empty() {
            std::thread::sleep(Duration::from_millis(100));
        }
        self.publish_telemetry(tel, loop_now, true);
    }

    fn take_inputs(&mut self, tx: &mut Producer<'_, Input>, loop_now: &dyn Fn() -> Time) {
        let lim = self.cfg.limits;
        if let Some(sub) = &self.subgoal_sub {
            while let Ok(Some((m, _info))) = sub.take() {
                let map = TimeMap::new(system_now_ns(), loop_now());
                self.counters.subgoals_received += 1;
                match convert::subgoal(&m, &map, self.last_seq, &lim) {
                    Ok(s) => {
                        self.latency
                            .record(map.age_s(m.header.stamp).max(0.0) * 1e6);
                        if tx.enqueue(Input::Subgoal(s)).is_ok() {
                            self.last_seq = Some(s.seq);
                            self.counters.subgoals_accepted += 1;
                            self.first_subgoal_s
                                .get_or_insert(self.started.elapsed().as_secs_f64());
                        } else {
                            self.counters.queue_full += 1;
                        }
                    }
                    Err(r) => self.counters.count(r),
                }
            }
        }
        let map = TimeMap::new(system_now_ns(), loop_now());
        self.gripper.take(tx, &map, &lim, &mut self.counters);
        while let Ok(Some((m, _))) = self.obstacles_sub.take() {
            let map = TimeMap::new(system_now_ns(), loop_now());
            self.counters.obstacles_received += 1;
            let set = convert::obstacles(&m, &map, &lim)
                .and_then(|o| convert::snapshot(Source::Perception, &o, &map, &lim));
            match set {
                Ok(set) => {
                    self.counters.obstacles_accepted += 1;
                    self.send_obstacles(tx, set);
                }
                Err(r) => self.counters.count(r),
            }
        }
        for i in 0..self.peer_subs.len() {
            while let Ok(Some((m, _))) = self.peer_subs[i].take() {
                let map = TimeMap::new(system_now_ns(), loop_now());
                self.counters.peer_spheres_received += 1;
                // The peer list is checked against MAX_PEERS at start: `i` fits a u8.
                let set = convert::peer_spheres(&m, &map, &lim)
                    .and_then(|o| convert::snapshot(Source::Peer(i as u8), &o, &map, &lim));
                match set {
                    Ok(set) => {
                        self.counters.peer_spheres_accepted += 1;
                        self.send_obstacles(tx, set);
                    }
                    Err(r) => self.counters.count(r),
                }
            }
        }
    }

    fn send_obstacles(&mut self, tx: &mut Producer<'_, Input>, set: ObstacleSet) {
        if tx.enqueue(Input::Obstacles(set)).is_ok() {
            self.counters.obstacle_sets_sent += 1;
        } else {
            self.counters.queue_full += 1;
        }
    }

    fn send_fixed(&mut self, tx: &mut Producer<'_, Input>, loop_now: &dyn Fn() -> Time) {
        let Some(p) = self.cfg.fixed_subgoal else {
            return;
        };
        if self
            .last_fixed
            .is_none_or(|t| t.elapsed() >= Duration::from_millis(100))
        {
            self.fixed_seq += 1;
            let s = Subgoal::at(self.fixed_seq, loop_now(), self.cfg.fixed_validity_s, p);
            if tx.enqueue(Input::Subgoal(s)).is_err() {
                self.counters.queue_full += 1;
            }
            self.last_fixed = Some(Instant::now());
        }
    }

    fn publish_telemetry(
        &mut self,
        tel: &mut Consumer<'_, Telemetry>,
        loop_now: &dyn Fn() -> Time,
        last_call: bool,
    ) {
        let map = TimeMap::new(system_now_ns(), loop_now());
        let mut newest = None;
        while let Some(t) = tel.dequeue() {
            self.telemetry_samples += 1;
            let stamp = map.to_ros(t.now);
            let js = JointState {
                header: Header::new(stamp, ""),
                name: self.model.joint_names().to_vec(),
                position: t.q.to_vec(),
                velocity: t.qd.to_vec(),
                effort: vec![],
            };
            match self.joint_pub.publish(js) {
                Ok(()) => self.joint_states_published += 1,
                Err(_) => self.publish_errors += 1,
            }
            if !self.gripper.publish(&t, stamp) {
                self.publish_errors += 1;
            }
            self.last = Some(t);
            newest = Some(t);
            if self.last_mode != Some(t.mode) {
                self.publish_diagnostics(stamp);
            }
        }
        // Spheres and tool pose for the newest sample only.
        if let Some(t) = newest {
            self.publish_geometry(&t, map.to_ros(t.now));
        }
        let due = self
            .last_diag
            .is_none_or(|d| d.elapsed().as_secs_f64() >= self.cfg.diagnostics_period_s);
        if due || last_call {
            self.publish_diagnostics(builtin::Time::now());
        }
    }

    fn publish_geometry(&mut self, t: &Telemetry, stamp: builtin::Time) {
        let q = SVector::<f64, ROBOT_DOF>::from(t.q);
        let qd = SVector::<f64, ROBOT_DOF>::from(t.qd);
        if !q.iter().chain(qd.iter()).all(|v| v.is_finite()) {
            return;
        }
        kinematics::forward(self.model, &mut self.data, &q, &qd);
        kinematics::spheres(self.model, &mut self.data);
        let ee = self.model.ee_frame();
        let p = *self.data.frame_position(ee);
        let [x, y, z, w] = crate::quat::from_rotation(self.data.frame_rotation(ee));
        let pose = PoseStamped {
            header: Header::new(stamp, WORLD_FRAME),
            pose: Pose {
                position: Point {
                    x: p.x,
                    y: p.y,
                    z: p.z,
                },
                orientation: Quaternion { x, y, z, w },
            },
        };
        if self.ee_pub.publish(pose).is_err() {
            self.publish_errors += 1;
        }
        let msg = proxies_msg(
            &self.proxies,
            &self.data,
            &self.cfg.namespace,
            Header::new(stamp, WORLD_FRAME),
        );
        if self.spheres_pub.publish(msg).is_err() {
            self.publish_errors += 1;
        }
    }

    fn publish_diagnostics(&mut self, stamp: builtin::Time) {
        let Some(t) = self.last else {
            return;
        };
        self.last_mode = Some(t.mode);
        self.last_diag = Some(Instant::now());
        let halted;
        let (level, message) = match t.mode {
            Mode::Running => (DiagnosticStatus::OK, "running: tracking a fresh subgoal"),
            Mode::Holding => (DiagnosticStatus::WARN, "holding: no fresh subgoal"),
            Mode::Stopping => (DiagnosticStatus::ERROR, "stopping"),
            Mode::Stopped => (DiagnosticStatus::ERROR, "stopped"),
            Mode::Halted => {
                halted = format!(
                    "halted: {} ({}); ramped to zero, call {} to move again",
                    t.halt.map(|c| c.to_string()).unwrap_or_default(),
                    t.halt.map(|c| c.input()).unwrap_or_default(),
                    self.cfg.operator.resume_service
                );
                (DiagnosticStatus::ERROR, halted.as_str())
            }
        };
        let lat = Latency::of(&self.latency);
        let mut values = vec![
            kv("mode", mode_name(t.mode)),
            kv("ee_x", t.ee[0]),
            kv("ee_y", t.ee[1]),
            kv("ee_z", t.ee[2]),
            kv("min_clearance_m", t.min_clearance),
            kv(
                "last_seq",
                self.last_seq.map(|s| s.to_string()).unwrap_or_default(),
            ),
            kv("telemetry_samples", self.telemetry_samples),
            kv("subgoal_latency_p50_us", lat.p50_us),
            kv("subgoal_latency_p99_us", lat.p99_us),
            kv("subgoal_latency_max_us", lat.max_us),
            kv("rejected_total", self.counters.rejected()),
            kv(
                "halt_cause",
                t.halt.map(|c| c.to_string()).unwrap_or_default(),
            ),
        ];
        if let Ok(serde_json::Value::Object(m)) = serde_json::to_value(&self.operator.counters) {
            values.extend(m.into_iter().map(|(k, v)| kv(&format!("operator.{k}"), v)));
        }
        if let Ok(serde_json::Value::Object(m)) = serde_json::to_value(&self.counters) {
            values.extend(m.into_iter().map(|(k, v)| kv(&k, v)));
        }
        let msg = DiagnosticArray {
            header: Header::new(stamp, ""),
            status: vec![DiagnosticStatus {
                level,
                name: format!("{}/rgf_controller: loop", self.cfg.namespace),
                message: message.into(),
                hardware_id: self.cfg.namespace.clone(),
                values,
            }],
        };
        if self.diag_pub.publish(msg).is_err() {
            self.publish_errors += 1;
        }
    }
}
