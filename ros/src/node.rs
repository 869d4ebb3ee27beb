//! A ROS 2 node on ros2-client: context on the right domain, the node under a namespace,
//! its spinner on a thread, and topic helpers with the QoS profiles used by RGF.

use super::msgs::RosType;
use ros2_client::dds::rustdds::Topic;
use ros2_client::qos::{Durability, History, Reliability, WhenFull};
pub use ros2_client::service::{Client, Server};
use ros2_client::{
    Context, ContextOptions, MessageTypeName, Name, Node, NodeName, NodeOptions, QosProfile,
};
pub use ros2_client::{Publisher, ServiceMapping, Subscription};
use std::time::Duration;

/// `ROS_DOMAIN_ID` from the environment (ros2-client does not read it), else `default`.
pub fn domain_id(default: u16) -> Result<u16, String> {
    match std::env::var("ROS_DOMAIN_ID") {
        Ok(s) if !s.trim().is_empty() => match s.trim().parse::<u16>() {
            Ok(d) if d <= 232 => Ok(d),
            _ => Err(format!(
                "ROS_DOMAIN_ID = {s:?} must be an integer in 0..=232"
            )),
        },
        _ => Ok(default),
    }
}

/// `RGF_DDS_NETWORKS`: comma-separated local IP addresses DDS may advertise and use (the
/// robot's wired interface; `127.0.0.1` in the loopback tests). Unset: all interfaces.
pub fn only_networks() -> Result<Option<Vec<std::net::IpAddr>>, String> {
    match std::env::var("RGF_DDS_NETWORKS") {
        Ok(s) if !s.trim().is_empty() => s
            .split(',')
            .map(|a| {
                a.trim()
                    .parse::<std::net::IpAddr>()
                    .map_err(|e| format!("RGF_DDS_NETWORKS: {a:?}: {e}"))
            })
            .collect::<Result<Vec<_>, _>>()
            .map(Some),
        _ => Ok(None),
    }
}

/// QoS profiles.
pub mod qos {
    use super::*;

    /// Reliable, keep-last `depth`, volatile (subgoals, obstacles, diagnostics).
    pub fn reliable(depth: usize) -> QosProfile {
        QosProfile::publisher_default()
            .reliability(Reliability::Reliable {
                when_full: WhenFull::Wait(Duration::from_millis(5)),
            })
            .history(History::KeepLast { depth })
            .durability(Durability::Volatile)
    }

    /// Reliable, keep-last `depth`, transient-local: a late joiner gets the last value
    /// (markers, planned trajectory, end-effector subgoal pose).
    pub fn latched(depth: usize) -> QosProfile {
        reliable(depth).durability(Durability::TransientLocal)
    }

    /// Best effort, keep-last `depth`, volatile: high-rate state (joint states, spheres).
    pub fn sensor(depth: usize) -> QosProfile {
        QosProfile::subscription_default()
            .reliability(Reliability::BestEffort)
            .history(History::KeepLast { depth })
            .durability(Durability::Volatile)
    }
}

/// A node and its namespace.
pub struct RosNode {
    /// The ros2-client node.
    pub node: Node,
    /// The namespace, with a leading slash.
    pub namespace: String,
    /// The DDS domain.
    pub domain_id: u16,
}

impl std::fmt::Debug for RosNode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RosNode")
            .field("namespace", &self.namespace)
            .field("domain_id", &self.domain_id)
            .finish()
    }
}

impl RosNode {
    /// Creates the context on `domain_id`, the node `/<namespace>/<name>` and its spinner.
    pub fn new(namespace: &str, name: &str, domain_id: u16) -> Result<Self, String> {
        let ctx = match only_networks()? {
            None => Context::with_options(ContextOptions::new().domain_id(domain_id)),
            Some(addrs) => {
                use ros2_client::dds::rustdds::DomainParticipantBuilder;
                let dp = DomainParticipantBuilder::new(domain_id)
                    .with_only_networks(addrs)
                    .build()
                    .map_err(|e| format!("DDS participant on domain {domain_id}: {e:?}"))?;
                Context::from_domain_participant(dp)
            }
        }
        .map_err(|e| format!("ROS 2 context on domain {domain_id}: {e:?}"))?;
        let ns = format!("/{}", namespace.trim_matches('/'));
        let mut node = ctx
            .new_node(
                NodeName::new(&ns, name).map_err(|e| format!("node name {ns}/{name}: {e:?}"))?,
                NodeOptions::new().enable_rosout(false),
            )
            .map_err(|e| format!("ROS 2 node {ns}/{name}: {e:?}"))?;
        let spinner = node
            .spinner()
            .map_err(|e| format!("ROS 2 spinner: {e:?}"))?;
        let who = format!("{ns}/{name}");
        std::thread::Builder::new()
            .name("ros-spin".into())
            .spawn(move || {
                // It serves parameters and graph events; it ends only on a DDS failure,
                // which this thread has no one else to tell.
                if let Err(e) = futures::executor::block_on(spinner.spin()) {
                    eprintln!("ROS 2 spinner of {who} stopped: {e:?}");
                }
            })
            .map_err(|e| format!("spinner thread: {e}"))?;
        Ok(Self {
            node,
            namespace: ns,
            domain_id,
        })
    }

    /// The ROS 2 name of a topic or action (relative to the namespace unless absolute).
    pub fn name(&self, topic: &str) -> Result<Name, String> {
        let r = if let Some(abs) = topic.strip_prefix('/') {
            match abs.rsplit_once('/') {
                Some((ns, base)) => Name::new(&format!("/{ns}"), base),
                None => Name::new("/", abs),
            }
        } else {
            match topic.rsplit_once('/') {
                Some((ns, base)) => Name::new(&format!("{}/{ns}", self.namespace), base),
                None => Name::new(&self.namespace, topic),
            }
        };
        r.map_err(|e| format!("topic name {topic}: {e:?}"))
    }

    /// The fully qualified topic name (`/<ns>/<topic>` for relative names).
    pub fn qualified(&self, topic: &str) -> String {
        if topic.starts_with('/') {
            topic.into()
        } else {
            format!("{}/{}", self.namespace, topic)
        }
    }

    /// The DDS topic of `T` named `topic` (relative to the namespace unless absolute).
    fn topic<T: RosType>(&mut self, topic: &str, qos: &QosProfile) -> Result<Topic, String> {
        let name = self.name(topic)?;
        self.node
            .create_topic(&name, MessageTypeName::new(T::PACKAGE, T::NAME), qos)
            .map_err(|e| format!("topic {topic}: {e:?}"))
    }

    /// A publisher of `T` on `topic` (relative to the namespace unless it starts with `/`).
    pub fn publisher<T: RosType>(
        &mut self,
        topic: &str,
        qos: QosProfile,
    ) -> Result<Publisher<T>, String> {
        let t = self.topic::<T>(topic, &qos)?;
        self.node
            .create_publisher::<T>(&t, Some(qos))
            .map_err(|e| format!("publisher {topic}: {e:?}"))
    }

    /// A subscription to `T` on `topic`.
    pub fn subscription<T: RosType>(
        &mut self,
        topic: &str,
        qos: QosProfile,
    ) -> Result<Subscription<T>, String> {
        let t = self.topic::<T>(topic, &qos)?;
        self.node
            .create_subscription::<T>(&t, Some(qos))
            .map_err(|e| format!("subscription {topic}: {e:?}"))
    }

    /// A service server `name` of type `package/srv/type_name` (relative to the namespace
    /// unless it starts with `/`), reliable.
    pub fn server<Req, Resp>(
        &mut self,
        name: &str,
        package: &str,
        type_name: &str,
        mapping: ServiceMapping,
    ) -> Result<Server<Req, Resp>, String>
    where
        Req: ros2_client::Message + Clone + 'static,
        Resp: ros2_client::Message + 'static,
    {
        let n = self.name(name)?;
        let t = ros2_client::ServiceTypeName::new(package, type_name);
        self.node
            .create_server::<Req, Resp>(mapping, &n, &t, qos::reliable(10), qos::reliable(10))
            .map_err(|e| format!("service {name}: {e:?}"))
    }

    /// A client of the service `name` (see [`RosNode::server`]).
    pub fn client<Req, Resp>(
        &mut self,
        name: &str,
        package: &str,
        type_name: &str,
        mapping: ServiceMapping,
    ) -> Result<Client<Req, Resp>, String>
    where
        Req: ros2_client::Message + Clone + 'static,
        Resp: ros2_client::Message + 'static,
    {
        let n = self.name(name)?;
        let t = ros2_client::ServiceTypeName::new(package, type_name);
        self.node
            .create_client::<Req, Resp>(mapping, &n, &t, qos::reliable(10), qos::reliable(10))
            .map_err(|e| format!("service client {name}: {e:?}"))
    }
}
