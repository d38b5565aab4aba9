//! The node's DDS endpoints: its topics with their QoS, the publishers, the subscriptions and
//! the service servers, created in a fixed order.

use std::time::Duration;

use anyhow::anyhow;
use ros2_client::qos::{Durability, History, WhenFull};
use ros2_client::{
    MessageTypeName, Name, Node, Publisher, QosProfile, Server, ServiceMapping, ServiceTypeName,
    Subscription,
};
use rustdds::Topic;

use super::param_services::ParameterServers;

use gearbox_twin_core::messages::diagnostic_msgs::DiagnosticArray;
use gearbox_twin_core::messages::gearbox_twin_msgs::{
    BearingForceBatch, ConditionFeatures, Energies, FaultState, LoadSharing, MeshForceBatch,
    VibrationBatch,
};
use gearbox_twin_core::messages::rosgraph_msgs::Clock;
use gearbox_twin_core::messages::sensor_msgs::JointState;
use gearbox_twin_core::messages::std_msgs::Float64;

use crate::args::NameResolver;
use crate::params::TimeMode;
use crate::services::{SetBoolRequest, SetBoolResponse, TriggerRequest, TriggerResponse};

/// Reliable, volatile, keep-last `depth`: the QoS of the data topics, the inputs and the
/// services.
pub(super) fn qos_reliable(depth: usize) -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(WhenFull::Wait(Duration::from_millis(50)))
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth })
}

/// The ros2-client name of a resolved (absolute) name.
pub(super) fn abs_name(resolved: &str) -> anyhow::Result<Name> {
    let (ns, base) = NameResolver::split(resolved);
    Name::new(&ns, &base).map_err(|e| anyhow!("invalid name {resolved}: {e}"))
}

/// The error of creating `what`.
fn create_error(what: &str) -> impl Fn(ros2_client::CreateError) -> anyhow::Error {
    let what = what.to_string();
    move |e: ros2_client::CreateError| anyhow!("{what}: {e:?}")
}

/// The publishers the publisher thread writes the physics thread's data to.
pub(super) struct DataPublishers {
    pub(super) vibration: Publisher<VibrationBatch>,
    pub(super) mesh_forces: Publisher<MeshForceBatch>,
    pub(super) bearing_forces: Publisher<BearingForceBatch>,
    pub(super) load_sharing: Publisher<LoadSharing>,
    pub(super) energies: Publisher<Energies>,
    pub(super) joint_states: Publisher<JointState>,
    /// Latched (transient local): a late joiner gets the current fault state.
    pub(super) fault_state: Publisher<FaultState>,
    /// `/clock` (time_mode fast only).
    pub(super) clock: Option<Publisher<Clock>>,
}

/// The publishers of the publisher and features threads.
pub(super) struct OutputEndpoints {
    /// To the publisher thread.
    pub(super) data: DataPublishers,
    /// To the features thread.
    pub(super) features: Publisher<ConditionFeatures>,
}

/// What the async tasks of the runtime serve: the subscriptions, the service servers and
/// the diagnostics publisher.
pub(super) struct RuntimeEndpoints {
    pub(super) input_speed: Subscription<Float64>,
    pub(super) load_torque: Subscription<Float64>,
    /// `/clock` (time_mode external only).
    pub(super) clock: Option<Subscription<Clock>>,
    /// `~/reset`.
    pub(super) reset: Server<TriggerRequest, TriggerResponse>,
    /// `~/pause`.
    pub(super) pause: Server<SetBoolRequest, SetBoolResponse>,
    /// `/diagnostics`.
    pub(super) diagnostics: Publisher<DiagnosticArray>,
    /// The six rcl_interfaces parameter services.
    pub(super) parameters: ParameterServers,
}

/// All endpoints of the node, by who uses them.
pub(super) struct Endpoints {
    pub(super) output: OutputEndpoints,
    pub(super) runtime: RuntimeEndpoints,
}

/// The node's topics (the clock's aside, which depends on the time mode).
struct Topics {
    vibration: Topic,
    mesh_forces: Topic,
    bearing_forces: Topic,
    load_sharing: Topic,
    energies: Topic,
    joint_states: Topic,
    fault_state: Topic,
    features: Topic,
    diagnostics: Topic,
    input_speed: Topic,
    load_torque: Topic,
    /// The QoS of `fault_state`.
    latched_qos: QosProfile,
    /// The QoS of the input subscriptions.
    sub_qos: QosProfile,
}

/// Creates the topic `rel` (resolved against the node's names) of type `pkg/ty`.
fn topic(
    node: &Node,
    resolver: &NameResolver,
    rel: &str,
    (pkg, ty): (&str, &str),
    qos: &QosProfile,
) -> anyhow::Result<Topic> {
    let resolved = resolver.resolve(rel);
    let name = abs_name(&resolved)?;
    node.create_topic(&name, MessageTypeName::new(pkg, ty), qos)
        .map_err(|e| anyhow!("topic {resolved}: {e:?}"))
}

impl Topics {
    fn create(node: &Node, resolver: &NameResolver) -> anyhow::Result<Topics> {
        const MSGS: &str = "gearbox_twin_msgs";
        let pub_qos = qos_reliable(10);
        let t = |rel: &str, ty: (&str, &str), qos: &QosProfile| topic(node, resolver, rel, ty, qos);
        let vibration = t("vibration", (MSGS, "VibrationBatch"), &pub_qos)?;
        let mesh_forces = t("mesh_forces", (MSGS, "MeshForceBatch"), &pub_qos)?;
        let bearing_forces = t("bearing_forces", (MSGS, "BearingForceBatch"), &pub_qos)?;
        let load_sharing = t("load_sharing", (MSGS, "LoadSharing"), &pub_qos)?;
        let energies = t("energies", (MSGS, "Energies"), &pub_qos)?;
        let joint_states = t("joint_states", ("sensor_msgs", "JointState"), &pub_qos)?;
        // ground truth is latched: a late joiner gets the current fault state
        let latched_qos = QosProfile::publisher_default()
            .reliability_reliable(WhenFull::Block)
            .durability(Durability::TransientLocal)
            .history(History::KeepLast { depth: 1 });
        let fault_state = t("fault_state", (MSGS, "FaultState"), &latched_qos)?;
        let features = t("features", (MSGS, "ConditionFeatures"), &pub_qos)?;
        let diagnostics = t(
            "/diagnostics",
            ("diagnostic_msgs", "DiagnosticArray"),
            &pub_qos,
        )?;
        let sub_qos = qos_reliable(10);
        let input_speed = t("input_speed", ("std_msgs", "Float64"), &sub_qos)?;
        let load_torque = t("load_torque", ("std_msgs", "Float64"), &sub_qos)?;
        Ok(Topics {
            vibration,
            mesh_forces,
            bearing_forces,
            load_sharing,
            energies,
            joint_states,
            fault_state,
            features,
            diagnostics,
            input_speed,
            load_torque,
            latched_qos,
            sub_qos,
        })
    }
}

impl Endpoints {
    /// Creates the topics, publishers, subscriptions and servers of the node; `/clock` is
    /// published in time_mode fast and subscribed in external.
    pub(super) fn create(
        node: &mut Node,
        resolver: &NameResolver,
        mode: TimeMode,
    ) -> anyhow::Result<Endpoints> {
        let t = Topics::create(node, resolver)?;
        let e = create_error;
        let data = DataPublishers {
            vibration: node
                .create_publisher(&t.vibration, None)
                .map_err(e("vibration"))?,
            mesh_forces: node
                .create_publisher(&t.mesh_forces, None)
                .map_err(e("mesh_forces"))?,
            bearing_forces: node
                .create_publisher(&t.bearing_forces, None)
                .map_err(e("bearing_forces"))?,
            load_sharing: node
                .create_publisher(&t.load_sharing, None)
                .map_err(e("load_sharing"))?,
            energies: node
                .create_publisher(&t.energies, None)
                .map_err(e("energies"))?,
            joint_states: node
                .create_publisher(&t.joint_states, None)
                .map_err(e("joint_states"))?,
            fault_state: node
                .create_publisher(&t.fault_state, Some(t.latched_qos.clone()))
                .map_err(e("fault_state"))?,
            clock: None,
        };
        let features = node
            .create_publisher(&t.features, None)
            .map_err(e("features"))?;
        let diagnostics = node
            .create_publisher(&t.diagnostics, None)
            .map_err(e("diagnostics"))?;
        let input_speed = node
            .create_subscription(&t.input_speed, Some(t.sub_qos.clone()))
            .map_err(e("input_speed"))?;
        let load_torque = node
            .create_subscription(&t.load_torque, Some(t.sub_qos.clone()))
            .map_err(e("load_torque"))?;
        let (clock_pub, clock_sub) = clock_endpoints(node, resolver, mode)?;
        let (reset, pause) = servers(node, resolver)?;
        let parameters = ParameterServers::create(node, resolver)?;
        Ok(Endpoints {
            output: OutputEndpoints {
                data: DataPublishers {
                    clock: clock_pub,
                    ..data
                },
                features,
            },
            runtime: RuntimeEndpoints {
                input_speed,
                load_torque,
                clock: clock_sub,
                reset,
                pause,
                diagnostics,
                parameters,
            },
        })
    }
}

/// The `/clock` publisher (time_mode fast) or subscription (external).
type ClockEndpoints = (Option<Publisher<Clock>>, Option<Subscription<Clock>>);

/// `/clock`: a publisher in time_mode fast, a subscription in external, neither in realtime.
fn clock_endpoints(
    node: &mut Node,
    resolver: &NameResolver,
    mode: TimeMode,
) -> anyhow::Result<ClockEndpoints> {
    let clock_pub_qos = QosProfile::publisher_default()
        .reliability_reliable(WhenFull::Fail)
        .history(History::KeepLast { depth: 1 });
    let clock_sub_qos = QosProfile::subscription_default().history(History::KeepLast { depth: 1 });
    let clock_type = ("rosgraph_msgs", "Clock");
    Ok(match mode {
        TimeMode::Fast => {
            let t = topic(node, resolver, "/clock", clock_type, &clock_pub_qos)?;
            (
                Some(
                    node.create_publisher::<Clock>(&t, Some(clock_pub_qos.clone()))
                        .map_err(create_error("/clock"))?,
                ),
                None,
            )
        }
        TimeMode::External => {
            let t = topic(node, resolver, "/clock", clock_type, &clock_sub_qos)?;
            (
                None,
                Some(
                    node.create_subscription::<Clock>(&t, Some(clock_sub_qos.clone()))
                        .map_err(create_error("/clock"))?,
                ),
            )
        }
        TimeMode::Realtime => (None, None),
    })
}

/// The servers of `~/reset` and `~/pause`.
type Servers = (
    Server<TriggerRequest, TriggerResponse>,
    Server<SetBoolRequest, SetBoolResponse>,
);

/// The servers of `~/reset` and `~/pause`.
fn servers(node: &mut Node, resolver: &NameResolver) -> anyhow::Result<Servers> {
    let srv_qos = qos_reliable(10);
    let reset_name = abs_name(&resolver.resolve("~/reset"))?;
    let pause_name = abs_name(&resolver.resolve("~/pause"))?;
    let reset = node
        .create_server::<TriggerRequest, TriggerResponse>(
            ServiceMapping::Enhanced,
            &reset_name,
            &ServiceTypeName::new("std_srvs", "Trigger"),
            srv_qos.clone(),
            srv_qos.clone(),
        )
        .map_err(create_error("reset service"))?;
    let pause = node
        .create_server::<SetBoolRequest, SetBoolResponse>(
            ServiceMapping::Enhanced,
            &pause_name,
            &ServiceTypeName::new("std_srvs", "SetBool"),
            srv_qos.clone(),
            srv_qos,
        )
        .map_err(create_error("pause service"))?;
    Ok((reset, pause))
}
