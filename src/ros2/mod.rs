//! ROS 2: a trained run drives a robot ([`drive`]), and the simulator is a robot ([`sim`]),
//! over DDS with `ros2-client` (pure Rust, RustDDS): no ROS installation is needed to build,
//! test or run either.
//!
//! The two speak ROS 2's wire names and types (`rt/scan`, `sensor_msgs::msg::dds_::LaserScan_`,
//! …; [`msg`]), so any ROS 2 node, `ros2 topic echo` and RViz see them. Topics follow the
//! TurtleBot and Nav2 conventions: `/scan` (sensor-data QoS), `/odom` and `/tf`
//! (`odom → base_link`), `/cmd_vel` (reliable), and the driver's own `/hrlnav/goals` (RViz
//! markers), `/hrlnav/arrived` (`p3`'s decision) and `/hrlnav/reset` (a new search). The
//! domain is `ROS_DOMAIN_ID` (default 0). docs/ros2.md is the user's guide.

pub mod drive;
pub mod msg;
pub mod odom;
pub mod scan;
pub mod sim;
pub mod watchdog;

use anyhow::{Context as _, Result};
use ros2_client::qos::{Durability, History, Reliability, WhenFull};
use ros2_client::{Context, ContextOptions, Name, Node, NodeName, NodeOptions, Publisher, QosProfile, Subscription};
use serde::Serialize;
use serde::de::DeserializeOwned;

use msg::RosType;

/// Topic names, remappable (`--scan /base/scan`); relative names resolve in the root namespace.
#[derive(Debug, Clone, clap::Args)]
pub struct Topics {
    /// `sensor_msgs/LaserScan` in (drive) or out (sim).
    #[arg(long, default_value = "/scan")]
    pub scan: String,
    /// `nav_msgs/Odometry`: pose in the odom frame, twist in the base frame.
    #[arg(long, default_value = "/odom")]
    pub odom: String,
    /// `geometry_msgs/Twist` out (drive) or in (sim).
    #[arg(long, default_value = "/cmd_vel")]
    pub cmd_vel: String,
    /// `tf2_msgs/TFMessage` (sim): the `odom → base_link` transform.
    #[arg(long, default_value = "/tf")]
    pub tf: String,
    /// `visualization_msgs/MarkerArray` (drive): L3's goals and L2's subgoals in the odom frame.
    #[arg(long, default_value = "/hrlnav/goals")]
    pub goals: String,
    /// `std_msgs/Bool` (drive): `p3`'s decision on the last scan, "the target is reached".
    #[arg(long, default_value = "/hrlnav/arrived")]
    pub arrived: String,
    /// `std_msgs/Empty`: a new episode (sim) or search (drive); the sim sends one per episode.
    #[arg(long, default_value = "/hrlnav/reset")]
    pub reset: String,
}

impl Default for Topics {
    fn default() -> Self {
        Self {
            scan: "/scan".into(),
            odom: "/odom".into(),
            cmd_vel: "/cmd_vel".into(),
            tf: "/tf".into(),
            goals: "/hrlnav/goals".into(),
            arrived: "/hrlnav/arrived".into(),
            reset: "/hrlnav/reset".into(),
        }
    }
}

/// ROS 2's sensor-data profile (`rmw_qos_profile_sensor_data`): best effort, keep last 5.
pub fn sensor_qos() -> QosProfile {
    QosProfile::subscription_default().reliability(Reliability::BestEffort).history(History::KeepLast { depth: 5 })
}

/// ROS 2's default profile: reliable, volatile, keep last `depth`.
pub fn reliable_qos(depth: usize) -> QosProfile {
    QosProfile::subscription_default()
        .reliability(Reliability::Reliable { when_full: WhenFull::DEFAULT })
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth })
}

/// The DDS domain `ROS_DOMAIN_ID` names (0 when unset or empty).
pub fn domain_id() -> Result<u16> {
    match std::env::var("ROS_DOMAIN_ID") {
        Ok(s) if !s.trim().is_empty() => {
            let id: u16 = s.trim().parse().with_context(|| format!("ROS_DOMAIN_ID={s} is not a domain id"))?;
            // RTPS's port mapping leaves 232 as the last domain with valid UDP ports.
            anyhow::ensure!(id <= 232, "ROS_DOMAIN_ID={id} is out of range 0..=232");
            Ok(id)
        }
        _ => Ok(0),
    }
}

/// A node `name` in the root namespace on the `ROS_DOMAIN_ID` domain; the context must
/// outlive it.
pub fn node(name: &str) -> Result<(Context, Node)> {
    let domain = domain_id()?;
    let context = Context::with_options(ContextOptions::new().domain_id(domain)).with_context(|| format!("cannot join DDS domain {domain}"))?;
    let node_name = NodeName::new("/", name).map_err(|e| anyhow::anyhow!("node name {name}: {e:?}"))?;
    let node = context.new_node(node_name, NodeOptions::new().enable_rosout(false)).map_err(|e| anyhow::anyhow!("cannot create node {name}: {e:?}"))?;
    Ok((context, node))
}

fn topic<M: RosType>(node: &mut Node, name: &str, qos: &QosProfile) -> Result<ros2_client::dds::rustdds::Topic> {
    let parsed = Name::parse(name).map_err(|e| anyhow::anyhow!("topic name {name}: {e:?}"))?;
    node.create_topic(&parsed, M::type_name(), qos).map_err(|e| anyhow::anyhow!("cannot create topic {name}: {e:?}"))
}

pub fn publisher<M: RosType + Serialize>(node: &mut Node, name: &str, qos: QosProfile) -> Result<Publisher<M>> {
    let t = topic::<M>(node, name, &qos)?;
    node.create_publisher(&t, Some(qos)).map_err(|e| anyhow::anyhow!("cannot publish {name}: {e:?}"))
}

pub fn subscription<M: RosType + DeserializeOwned + 'static>(node: &mut Node, name: &str, qos: QosProfile) -> Result<Subscription<M>> {
    let t = topic::<M>(node, name, &qos)?;
    node.create_subscription(&t, Some(qos)).map_err(|e| anyhow::anyhow!("cannot subscribe to {name}: {e:?}"))
}

/// Everything that has arrived on `sub`, oldest first; a sample that does not decode is
/// reported in place (a malformed message is a reason to stop, never to exit).
pub fn take_all<M: DeserializeOwned + 'static>(sub: &Subscription<M>) -> Vec<Result<M, String>> {
    let mut out = Vec::new();
    loop {
        match sub.take() {
            Ok(Some((m, _))) => out.push(Ok(m)),
            Ok(None) => return out,
            Err(e) => out.push(Err(format!("{e:?}"))),
        }
        // A reader that keeps failing must not hold the control loop.
        if out.len() > 64 {
            return out;
        }
    }
}
