//! The operator's safety inputs on the bridge thread (`hal.toml` `[operator]`): the e-stop
//! (`std_msgs/Bool`), the operator heartbeat, ros2_kortex's fault state
//! (`example_interfaces/Bool`), and our `std_srvs/srv/Trigger` services pause, resume and
//! reset_fault (forwarded to ros2_kortex's `reset_fault`). Each becomes an
//! [`Input::Operator`] stamped with the loop clock when it was taken from DDS; inputs the
//! loop's queue could not take are kept, in order, and offered again on the next spin, so
//! a full queue delays an e-stop by a few milliseconds but never loses it.

use crate::rt::input::Input;
use crate::rt::operator::OperatorCommand;
use heapless::spsc::Producer;
use rgf_hal::config::OperatorConfig;
use rgf_hal::Time;
use rgf_ros::msgs::example_interfaces;
use rgf_ros::msgs::std_msgs::{Bool, Header};
use rgf_ros::msgs::std_srvs::{self, TriggerRequest, TriggerResponse};
use rgf_ros::node::{qos, Client, RosNode, Server, ServiceMapping, Subscription};
use serde::Serialize;
use std::collections::VecDeque;
use std::time::{Duration, Instant};

/// How long our reset_fault waits for ros2_kortex's answer.
const ARM_RESET_TIMEOUT: Duration = Duration::from_secs(3);
/// Heartbeats handed to the loop at most this often (the loop only needs their age).
const HEARTBEAT_FORWARD: Duration = Duration::from_millis(20);

/// What the operator inputs did.
#[derive(Debug, Clone, Default, Serialize)]
pub struct OperatorCounters {
    /// E-stop messages received.
    pub estop_messages: u64,
    /// Times the e-stop went to asserted.
    pub estop_asserted: u64,
    /// Heartbeats received.
    pub heartbeats: u64,
    /// Arm fault-state messages received.
    pub arm_fault_messages: u64,
    /// Times the arm went into fault.
    pub arm_faults: u64,
    /// Pause calls.
    pub pauses: u64,
    /// Resume calls accepted.
    pub resumes: u64,
    /// Resume calls refused (an input still asserted).
    pub resumes_refused: u64,
    /// reset_fault calls.
    pub resets: u64,
    /// reset_fault calls that failed (ros2_kortex said no, did not answer, or is not
    /// configured).
    pub resets_failed: u64,
    /// Times the loop's queue was full and an input was kept for the next spin.
    pub queue_retries: u64,
    /// Failed service responses or requests.
    pub service_errors: u64,
    /// The e-stop as last received.
    pub estop: bool,
    /// The arm's fault state as last received.
    pub arm_fault: bool,
}

/// The bridge's operator side.
pub struct OperatorLink {
    cfg: OperatorConfig,
    estop_sub: Subscription<Bool>,
    heartbeat_sub: Subscription<Header>,
    fault_sub: Option<Subscription<example_interfaces::Bool>>,
    pause_srv: Server<TriggerRequest, TriggerResponse>,
    resume_srv: Server<TriggerRequest, TriggerResponse>,
    reset_srv: Server<TriggerRequest, TriggerResponse>,
    arm_reset: Option<Client<TriggerRequest, TriggerResponse>>,
    /// Our caller and ros2_kortex's request, while a reset is forwarded.
    reset_pending: Option<(ros2_client::service::RmwRequestId, Instant)>,
    pending: VecDeque<Input>,
    last_heartbeat: Option<Instant>,
    last_forwarded: Option<Instant>,
    started: Instant,
    /// Counters.
    pub counters: OperatorCounters,
}

impl std::fmt::Debug for OperatorLink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OperatorLink")
            .field("cfg", &self.cfg)
            .field("pending", &self.pending.len())
            .field("counters", &self.counters)
            .finish()
    }
}

fn mapping(m: rgf_hal::config::ServiceMapping) -> ServiceMapping {
    match m {
        rgf_hal::config::ServiceMapping::Cyclone => ServiceMapping::Cyclone,
        rgf_hal::config::ServiceMapping::Enhanced => ServiceMapping::Enhanced,
    }
}

fn reply(ok: bool, message: impl Into<String>) -> TriggerResponse {
    TriggerResponse {
        success: ok,
        message: message.into(),
    }
}

impl OperatorLink {
    /// Subscribes and offers the services on `node`.
    pub fn new(node: &mut RosNode, cfg: &OperatorConfig) -> Result<Self, String> {
        let m = mapping(cfg.service_mapping);
        let estop_qos = match cfg.estop_qos {
            rgf_hal::config::EstopQos::Latched => qos::latched(1),
            rgf_hal::config::EstopQos::BestEffort => qos::sensor(1),
        };
        let trigger = |node: &mut RosNode, name: &str| {
            node.server::<TriggerRequest, TriggerResponse>(
                name,
                std_srvs::PACKAGE,
                std_srvs::TRIGGER,
                m,
            )
        };
        Ok(Self {
            estop_sub: node.subscription(&cfg.estop_topic, estop_qos)?,
            heartbeat_sub: node.subscription(&cfg.heartbeat_topic, qos::sensor(1))?,
            fault_sub: match cfg.arm_fault_topic.as_str() {
                "" => None,
                t => Some(node.subscription(t, qos::sensor(1))?),
            },
            pause_srv: trigger(node, &cfg.pause_service)?,
            resume_srv: trigger(node, &cfg.resume_service)?,
            reset_srv: trigger(node, &cfg.reset_service)?,
            arm_reset: match cfg.arm_reset_service.as_str() {
                "" => None,
                s => Some(node.client(s, example_interfaces::PACKAGE, std_srvs::TRIGGER, m)?),
            },
            cfg: cfg.clone(),
            reset_pending: None,
            pending: VecDeque::with_capacity(16),
            last_heartbeat: None,
            last_forwarded: None,
            started: Instant::now(),
            counters: OperatorCounters::default(),
        })
    }

    /// Takes what arrived, answers the services, and offers the loop what is pending.
    pub fn spin(&mut self, tx: &mut Producer<'_, Input>, loop_now: &dyn Fn() -> Time) {
        self.take_topics(loop_now);
        self.serve(loop_now);
        self.poll_arm_reset();
        while let Some(i) = self.pending.pop_front() {
            if let Err(i) = tx.enqueue(i) {
                self.pending.push_front(i);
                self.counters.queue_retries += 1;
                break;
            }
        }
    }

    fn push(&mut self, at: Time, command: OperatorCommand) {
        self.pending.push_back(Input::Operator { at, command });
    }

    fn take_topics(&mut self, loop_now: &dyn Fn() -> Time) {
        // Only changes go to the loop: ros2_kortex publishes its fault state at 1 kHz.
        while let Ok(Some((m, _))) = self.estop_sub.take() {
            self.counters.estop_messages += 1;
            if m.data != self.counters.estop || self.counters.estop_messages == 1 {
                self.counters.estop = m.data;
                self.counters.estop_asserted += u64::from(m.data);
                self.push(loop_now(), OperatorCommand::Estop(m.data));
            }
        }
        let mut fault_msgs = Vec::new();
        if let Some(sub) = &self.fault_sub {
            while let Ok(Some((m, _))) = sub.take() {
                fault_msgs.push(m.data);
            }
        }
        for data in fault_msgs {
            self.counters.arm_fault_messages += 1;
            if data != self.counters.arm_fault || self.counters.arm_fault_messages == 1 {
                self.counters.arm_fault = data;
                self.counters.arm_faults += u64::from(data);
                self.push(loop_now(), OperatorCommand::ArmFault(data));
            }
        }
        while let Ok(Some(_)) = self.heartbeat_sub.take() {
            self.counters.heartbeats += 1;
            self.last_heartbeat = Some(Instant::now());
            if self
                .last_forwarded
                .is_none_or(|t| t.elapsed() >= HEARTBEAT_FORWARD)
            {
                self.last_forwarded = Some(Instant::now());
                self.push(loop_now(), OperatorCommand::Heartbeat);
            }
        }
    }

    /// Why a resume would be refused now (the loop checks again).
    fn resume_refusal(&self) -> Option<String> {
        if self.counters.estop {
            return Some(format!("e-stop asserted ({})", self.cfg.estop_topic));
        }
        if self.counters.arm_fault {
            return Some(format!(
                "the arm is in fault ({}): call {} first",
                self.cfg.arm_fault_topic, self.cfg.reset_service
            ));
        }
        if let Some(t) = self.cfg.heartbeat_timeout() {
            let age = self
                .last_heartbeat
                .unwrap_or(self.started)
                .elapsed()
                .as_secs_f64();
            if age > t || self.last_heartbeat.is_none() {
                return Some(format!(
                    "no operator heartbeat on {} for {age:.1} s",
                    self.cfg.heartbeat_topic
                ));
            }
        }
        None
    }

    fn serve(&mut self, loop_now: &dyn Fn() -> Time) {
        let mut answers = Vec::new();
        while let Ok(Some((id, _))) = self.pause_srv.receive_request() {
            self.counters.pauses += 1;
            self.push(loop_now(), OperatorCommand::Pause);
            answers.push((0, id, reply(true, "paused: ramping to zero")));
        }
        while let Ok(Some((id, _))) = self.resume_srv.receive_request() {
            match self.resume_refusal() {
                Some(why) => {
                    self.counters.resumes_refused += 1;
                    answers.push((1, id, reply(false, format!("not resumed: {why}"))));
                }
                None => {
                    self.counters.resumes += 1;
                    self.push(loop_now(), OperatorCommand::Resume);
                    // Also what SIGUSR1 does: the fault marker goes, a start-paused ends.
                    crate::supervisor::request_resume();
                    answers.push((1, id, reply(true, "resumed")));
                }
            }
        }
        while let Ok(Some((id, _))) = self.reset_srv.receive_request() {
            self.counters.resets += 1;
            let forwarded = match (&self.arm_reset, &self.reset_pending) {
                (None, _) => Err(format!(
                    "no arm reset service configured ({} is \"\")",
                    "operator.arm_reset_service"
                )),
                (Some(_), Some(_)) => Err("a reset is already in progress".to_string()),
                (Some(c), None) => c
                    .send_request(TriggerRequest::default())
                    .map(|_| ())
                    .map_err(|e| format!("calling {}: {e:?}", self.cfg.arm_reset_service)),
            };
            match forwarded {
                Ok(()) => self.reset_pending = Some((id, Instant::now())),
                Err(why) => {
                    self.counters.resets_failed += 1;
                    answers.push((2, id, reply(false, why)));
                }
            }
        }
        for (which, id, r) in answers {
            self.respond(which, id, r);
        }
    }

    fn respond(&mut self, which: u8, id: ros2_client::service::RmwRequestId, r: TriggerResponse) {
        let srv = match which {
            0 => &self.pause_srv,
            1 => &self.resume_srv,
            _ => &self.reset_srv,
        };
        if srv.send_response(id, r).is_err() {
            self.counters.service_errors += 1;
        }
    }

    fn poll_arm_reset(&mut self) {
        let Some((caller, since)) = self.reset_pending else {
            return;
        };
        let answer = match &self.arm_reset {
            Some(c) => match c.receive_response() {
                Ok(Some((_, r))) => Some(r),
                Ok(None) => None,
                Err(e) => Some(reply(false, format!("ros2_kortex's answer: {e:?}"))),
            },
            None => Some(reply(false, "no arm reset service")),
        };
        let answer = answer.or_else(|| {
            (since.elapsed() > ARM_RESET_TIMEOUT).then(|| {
                reply(
                    false,
                    format!(
                        "{} did not answer within {} s",
                        self.cfg.arm_reset_service,
                        ARM_RESET_TIMEOUT.as_secs()
                    ),
                )
            })
        });
        if let Some(r) = answer {
            self.reset_pending = None;
            if !r.success {
                self.counters.resets_failed += 1;
            }
            let r = reply(
                r.success,
                format!(
                    "{}: {}{}",
                    self.cfg.arm_reset_service,
                    if r.success { "fault reset" } else { "failed" },
                    if r.message.is_empty() {
                        String::new()
                    } else {
                        format!(" ({})", r.message)
                    }
                ),
            );
            self.respond(2, caller, r);
        }
    }
}
