//! The ROS 2 node: DDS participant, topics, services, parameters, diagnostics, and the
//! wiring between them and the physics thread.
//!
//! Threads: the physics thread ([`super::physics`]); a publisher thread that takes messages from
//! the bounded output channel and writes them to DDS (a slow subscriber can only fill that
//! channel, which the physics thread answers by dropping and counting); and a single-threaded
//! tokio runtime for the ros2-client spinner (discovery, parameter services), the subscriptions,
//! the services, diagnostics and signal handling. RustDDS runs its own event-loop thread.

use std::net::{IpAddr, Ipv4Addr};
use std::pin::pin;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{Context as _, anyhow};
use futures::StreamExt;
use ros2_client::qos::{Durability, History, WhenFull};
use ros2_client::rosout::{NodeLoggingHandle, RosoutRaw};
use ros2_client::{
    Context, MessageTypeName, Name, NodeName, NodeOptions, ParameterValue, QosProfile,
    ServiceMapping, ServiceTypeName,
};
use rustdds::DomainParticipantBuilder;

use crate::services::{SetBoolRequest, SetBoolResponse, TriggerRequest, TriggerResponse};
use gearbox_twin_core::messages::builtin_interfaces::Time;
use gearbox_twin_core::messages::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus, KeyValue};
use gearbox_twin_core::messages::gearbox_twin_msgs::{
    ConditionFeatures, Energies, FaultState, LoadSharing, MeshForceBatch, VibrationBatch,
};
use gearbox_twin_core::messages::rosgraph_msgs::Clock;
use gearbox_twin_core::messages::sensor_msgs::JointState;
use gearbox_twin_core::messages::std_msgs::{Float64, Header};
use gearbox_twin_core::model::Model;
use gearbox_twin_core::recording::ground_truth::FeatureWindow;
use gearbox_twin_core::simulation::Simulation;

use super::args::{LogLevel, NameResolver, RosArgs};
use super::params::{NodeConfig, TimeMode, parameters_from_file_text, yaml_to_parameter};
use super::physics::{Command, Output, PhysicsThread, Release, Stats, Targets};
use crate::budget::{self, BudgetWindow, SolverWork, diagnose};
use gearbox_twin_core::solver::EventStats;

/// Default node name.
pub const NODE_NAME: &str = "gearbox_twin";

/// Log lines to stderr (rcutils format) and to `/rosout`.
pub struct Logger {
    level: LogLevel,
    stdout: bool,
    name: String,
    rosout: Mutex<Option<NodeLoggingHandle>>,
}

impl Logger {
    fn new(level: LogLevel, stdout: bool, name: String) -> Logger {
        Logger {
            level,
            stdout,
            name,
            rosout: Mutex::new(None),
        }
    }

    /// Log at `level`.
    pub fn log(&self, level: LogLevel, msg: &str) {
        if level < self.level {
            return;
        }
        if self.stdout {
            let now = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .unwrap_or_default();
            eprintln!(
                "[{}] [{}.{:09}] [{}]: {}",
                level.name(),
                now.as_secs(),
                now.subsec_nanos(),
                self.name,
                msg
            );
        }
        if let Some(h) = self.rosout.lock().expect("logger lock").as_ref() {
            let l = match level {
                LogLevel::Debug => ros2_client::ros2::LogLevel::Debug,
                LogLevel::Info => ros2_client::ros2::LogLevel::Info,
                LogLevel::Warn => ros2_client::ros2::LogLevel::Warn,
                LogLevel::Error => ros2_client::ros2::LogLevel::Error,
                LogLevel::Fatal => ros2_client::ros2::LogLevel::Fatal,
            };
            h.rosout_raw(
                ros2_client::builtin_interfaces::Time::now(),
                l,
                &self.name,
                msg,
                file!(),
                "gearbox_twin_node",
                line!(),
            );
        }
    }
    pub fn info(&self, msg: &str) {
        self.log(LogLevel::Info, msg)
    }
    pub fn warn(&self, msg: &str) {
        self.log(LogLevel::Warn, msg)
    }
}

/// What the parameter callbacks report to the async side (they run inside the spinner).
enum ParamEvent {
    Applied(String),
    Refused(String, String),
    /// The trial of an applied engine change: the WARN text when it is slower than real
    /// time, `None` when it keeps pace.
    Budget(Option<String>),
}

/// Counters of the input side, for diagnostics.
#[derive(Default)]
struct InputState {
    rejected: u64,
    last_rejection: String,
    flood_events: u64,
    received: [u64; 2],
    window_start: Option<Instant>,
    window_count: [u64; 2],
    last_warn: [Option<Instant>; 2],
    suppressed: [u64; 2],
    flooding: [bool; 2],
    target: [f64; 2],
}

/// Counters of the configuration side, for diagnostics.
#[derive(Default)]
struct ConfigState {
    startup_warnings: Vec<String>,
    refused: u64,
    last_refusal: String,
    applied: u64,
    /// The WARN of the last engine change whose trial was slower than real time (cleared by
    /// the next change that keeps pace).
    over_budget: Option<String>,
}

const KIND_NAMES: [&str; 2] = ["input_speed", "load_torque"];

fn handle_input(
    kind: usize,
    value: f64,
    limit: f64,
    max_rate: f64,
    st: &Mutex<InputState>,
    targets: &Targets,
    log: &Logger,
) {
    let now = Instant::now();
    let mut s = st.lock().expect("input lock");
    s.received[kind] += 1;
    // Flood detection over 1 s windows.
    let start = *s.window_start.get_or_insert(now);
    if now.duration_since(start) >= Duration::from_secs(1) {
        for (k, topic) in KIND_NAMES.iter().enumerate() {
            let rate = s.window_count[k] as f64 / now.duration_since(start).as_secs_f64();
            let flooding = rate > max_rate;
            if flooding && !s.flooding[k] {
                s.flood_events += 1;
                log.warn(&format!(
                    "input flood on {}: {rate:.0} messages/s (limit inputs.max_rate_hz = {max_rate}); \
                     only the latest value per physics chunk takes effect",
                    topic
                ));
            }
            s.flooding[k] = flooding;
            s.window_count[k] = 0;
        }
        s.window_start = Some(now);
    }
    s.window_count[kind] += 1;

    let unit = if kind == 0 { "rad/s" } else { "N·m" };
    let problem = if !value.is_finite() {
        Some(format!("{} = {value} is not finite", KIND_NAMES[kind]))
    } else if value < 0.0 {
        Some(format!("{} = {value} {unit} is negative", KIND_NAMES[kind]))
    } else if value > limit {
        let param = if kind == 0 {
            "gearbox.operating.max_input_speed_rad_s"
        } else {
            "gearbox.operating.max_load_torque_n_m"
        };
        Some(format!(
            "{} = {value} {unit} exceeds {param} = {limit}",
            KIND_NAMES[kind]
        ))
    } else {
        None
    };
    match problem {
        None => {
            s.target[kind] = value;
            if kind == 0 {
                targets.set_speed(value);
            } else {
                targets.set_torque(value);
            }
        }
        Some(p) => {
            s.rejected += 1;
            s.last_rejection = p.clone();
            // At most one warning per second and topic; the rest are counted.
            let due =
                s.last_warn[kind].is_none_or(|t| now.duration_since(t) >= Duration::from_secs(1));
            if due {
                let suppressed = std::mem::take(&mut s.suppressed[kind]);
                s.last_warn[kind] = Some(now);
                let extra = if suppressed > 0 {
                    format!(" ({suppressed} more rejected since the last warning)")
                } else {
                    String::new()
                };
                log.warn(&format!(
                    "rejected {p}; keeping the last good value {}{extra}",
                    s.target[kind]
                ));
            } else {
                s.suppressed[kind] += 1;
            }
        }
    }
}

fn kv(key: &str, value: impl ToString) -> KeyValue {
    KeyValue {
        key: key.to_string(),
        value: value.to_string(),
    }
}

fn qos_reliable(depth: usize) -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(WhenFull::Wait(Duration::from_millis(50)))
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth })
}

fn abs_name(resolved: &str) -> anyhow::Result<Name> {
    let (ns, base) = NameResolver::split(resolved);
    Name::new(&ns, &base).map_err(|e| anyhow!("invalid name {resolved}: {e}"))
}

/// Load the configuration: embedded default, then the parameter files, then `-p` overrides.
/// Problems are collected (and the offending entries skipped), never fatal.
fn load_config(args: &RosArgs, resolver: &NameResolver) -> (NodeConfig, Vec<String>) {
    let mut cfg = NodeConfig::embedded_default();
    let mut warnings = Vec::new();
    let fq = resolver.fully_qualified_node_name();
    let apply = |cfg: &mut NodeConfig,
                 warnings: &mut Vec<String>,
                 origin: &str,
                 name: &str,
                 v: &gearbox_twin_core::config::path::Value| {
        if name == "use_sim_time" {
            return;
        }
        match yaml_to_parameter(v) {
            None => warnings.push(format!("{origin}: {name}: unsupported value {v:?}")),
            Some(p) => {
                if let Err(e) = cfg.apply(name, &p, false) {
                    warnings.push(format!("{origin}: {e}"));
                }
            }
        }
    };
    for file in &args.params_files {
        match std::fs::read_to_string(file) {
            Err(e) => warnings.push(format!("cannot read parameter file {file}: {e}")),
            Ok(text) => match parameters_from_file_text(&text, &fq, &resolver.node_name) {
                Err(e) => warnings.push(format!("parameter file {file} ignored: {e}")),
                Ok(params) => {
                    for (name, v) in params {
                        apply(&mut cfg, &mut warnings, file, &name, &v);
                    }
                }
            },
        }
    }
    for (name, text) in &args.params {
        match serde_saphyr::from_str::<gearbox_twin_core::config::path::Value>(text) {
            Ok(v) => apply(&mut cfg, &mut warnings, "-p", name, &v),
            Err(e) => warnings.push(format!("-p {name}:={text}: not valid YAML: {e}")),
        }
    }
    // Entries are validated one by one; check the whole once more.
    if let Err(e) = Model::from_config(&cfg.gearbox) {
        warnings.push(format!(
            "configuration as a whole refused ({e}); using the embedded default"
        ));
        cfg.gearbox = gearbox_twin_core::config::GearboxConfig::embedded_default();
    }
    (cfg, warnings)
}

/// Build the DDS participant honouring ROS_DOMAIN_ID and ROS_AUTOMATIC_DISCOVERY_RANGE
/// (ros2-client's `Context::new` ignores both).
fn participant(log: &Logger) -> anyhow::Result<rustdds::DomainParticipant> {
    let domain_id = match std::env::var("ROS_DOMAIN_ID") {
        Ok(s) if !s.trim().is_empty() => match s.trim().parse::<u16>() {
            Ok(d) if d <= 232 => d,
            _ => {
                log.warn(&format!(
                    "ROS_DOMAIN_ID = '{s}' is not a domain id 0..=232; using 0"
                ));
                0
            }
        },
        _ => 0,
    };
    let range = std::env::var("ROS_AUTOMATIC_DISCOVERY_RANGE").unwrap_or_default();
    let localhost_only = std::env::var("ROS_LOCALHOST_ONLY").is_ok_and(|v| v.trim() == "1");
    let mut b = DomainParticipantBuilder::new(domain_id);
    match range.trim() {
        "LOCALHOST" => {
            b = b.with_only_networks([IpAddr::V4(Ipv4Addr::LOCALHOST)]);
        }
        "OFF" => {
            log.warn(
                "ROS_AUTOMATIC_DISCOVERY_RANGE=OFF is not supported by RustDDS; using LOCALHOST",
            );
            b = b.with_only_networks([IpAddr::V4(Ipv4Addr::LOCALHOST)]);
        }
        "" | "SUBNET" | "SYSTEM_DEFAULT" => {
            if localhost_only {
                b = b.with_only_networks([IpAddr::V4(Ipv4Addr::LOCALHOST)]);
            }
        }
        other => log.warn(&format!(
            "ROS_AUTOMATIC_DISCOVERY_RANGE = '{other}' not understood; using SUBNET"
        )),
    }
    if std::env::var("ROS_STATIC_PEERS").is_ok_and(|v| !v.trim().is_empty()) {
        log.warn("ROS_STATIC_PEERS is not supported by this node and is ignored");
    }
    log.info(&format!(
        "DDS domain {domain_id}, discovery range {}",
        if range.is_empty() {
            "SUBNET (default)"
        } else {
            range.as_str()
        }
    ));
    b.build()
        .map_err(|e| anyhow!("cannot create the DDS participant: {e:?}"))
}

const USAGE: &str = "\
gearbox_twin_node: ROS 2 node of the gearbox_twin virtual vibration sensor

usage: gearbox_twin_node [--help] [--ros-args [-r from:=to] [-r __ns:=/ns] [-r __node:=name]
                         [-p name:=value] [--params-file FILE] [--log-level LEVEL] [--]]

Environment: ROS_DOMAIN_ID, ROS_AUTOMATIC_DISCOVERY_RANGE (LOCALHOST keeps DDS on loopback).
Parameters: see config/gearbox_twin_node.yaml.";

/// Run the node until SIGINT/SIGTERM. `args` excludes the program name.
pub fn run(args: Vec<String>) -> anyhow::Result<()> {
    let ros_args = RosArgs::parse(args).map_err(|e| anyhow!("{e}\n\n{USAGE}"))?;
    if ros_args
        .user_args
        .iter()
        .any(|a| a == "--help" || a == "-h")
    {
        println!("{USAGE}");
        return Ok(());
    }
    if let Some(a) = ros_args.user_args.first() {
        return Err(anyhow!("unknown argument '{a}'\n\n{USAGE}"));
    }
    let resolver = NameResolver::new(&ros_args, NODE_NAME).map_err(|e| anyhow!("{e}"))?;
    let fq_name = resolver.fully_qualified_node_name();
    let logger_name = fq_name.trim_start_matches('/').replace('/', ".");
    let log = Arc::new(Logger::new(
        ros_args.log_level.unwrap_or(LogLevel::Info),
        !ros_args.disable_stdout,
        logger_name,
    ));
    for n in &ros_args.notes {
        log.info(n);
    }

    let (cfg, startup_warnings) = load_config(&ros_args, &resolver);
    let model = Model::from_config(&cfg.gearbox).context("building the gearbox model")?;
    let settings = cfg.settings.clone();
    let mode = settings.time_mode;

    let dp = participant(&log)?;
    let context =
        Context::from_domain_participant(dp).map_err(|e| anyhow!("ROS context: {e:?}"))?;

    // Parameters: declared from the configuration; validated and applied by callbacks that
    // run inside the spinner task.
    let shared_cfg = Arc::new(Mutex::new(cfg.clone()));
    let stats = Arc::new(Mutex::new(Stats::default()));
    let running = Arc::new(AtomicBool::new(false));
    let (cmd_tx, cmd_rx) = mpsc::channel::<Command>();
    let (param_tx, mut param_rx) = tokio::sync::mpsc::unbounded_channel::<ParamEvent>();

    let mut options = NodeOptions::new().enable_rosout(!ros_args.disable_rosout);
    for (name, value) in cfg.parameters() {
        options = options.declare_parameter(&name, value);
    }
    {
        let shared_cfg = shared_cfg.clone();
        let running = running.clone();
        let param_tx = param_tx.clone();
        options =
            options.parameter_validator(Box::new(move |name: &str, value: &ParameterValue| {
                if !running.load(Ordering::SeqCst) {
                    return Ok(()); // declared values were validated while loading
                }
                let mut trial = shared_cfg.lock().expect("config lock").clone();
                let r = trial.apply(name, value, true);
                if let Err(e) = &r {
                    let _ = param_tx.send(ParamEvent::Refused(name.to_string(), e.clone()));
                }
                r
            }));
    }
    {
        let shared_cfg = shared_cfg.clone();
        let running = running.clone();
        let cmd_tx = cmd_tx.clone();
        let param_tx = param_tx.clone();
        let stats = stats.clone();
        options =
            options.parameter_set_action(Box::new(move |name: &str, value: &ParameterValue| {
                if !running.load(Ordering::SeqCst) {
                    return Ok(());
                }
                let mut c = shared_cfg.lock().expect("config lock");
                c.apply(name, value, true)?;
                let cmd = if name.starts_with(super::params::GEARBOX_PREFIX) {
                    Command::Reconfigure(Box::new(c.gearbox.clone()))
                } else {
                    Command::Settings(Box::new(c.settings.clone()))
                };
                // the real-time budget: what the new engine configuration costs at the
                // operating point in force (docs/ros_node.md "Real-time budget")
                let trial = (mode == TimeMode::Realtime
                    && name.starts_with(super::params::GEARBOX_PREFIX))
                .then(|| {
                    let inputs = stats.lock().expect("stats lock").inputs_in_force;
                    budget::trial_cost(&c.gearbox, inputs, budget::TRIAL_SIM_S)
                })
                .and_then(Result::ok);
                let _ = cmd_tx.send(cmd);
                let _ = param_tx.send(ParamEvent::Applied(format!("{name} = {value:?}")));
                if let Some(cost) = trial {
                    let text = super::params::parameter_to_yaml(value)
                        .unwrap_or_else(|_| format!("{value:?}"));
                    let w = budget::change_warning(&format!("{name} = {text}"), &cost);
                    let _ = param_tx.send(ParamEvent::Budget(w));
                }
                Ok(())
            }));
    }
    let node_name = NodeName::new(&resolver.namespace, &resolver.node_name)
        .map_err(|e| anyhow!("node name: {e}"))?;
    let mut node = context
        .new_node(node_name, options)
        .map_err(|e| anyhow!("cannot create node: {e}"))?;
    *log.rosout.lock().expect("logger lock") = Some(node.logging_handle());
    // Logged once rosout exists (they also stay in the diagnostics' configuration status).
    for w in &startup_warnings {
        log.warn(&format!("configuration: {w}"));
    }

    // Topics.
    let pub_qos = qos_reliable(10);
    let mk_topic = |node: &ros2_client::Node, rel: &str, pkg: &str, ty: &str, qos: &QosProfile| {
        let resolved = resolver.resolve(rel);
        let name = abs_name(&resolved)?;
        node.create_topic(&name, MessageTypeName::new(pkg, ty), qos)
            .map_err(|e| anyhow!("topic {resolved}: {e:?}"))
    };
    let t_vib = mk_topic(
        &node,
        "vibration",
        "gearbox_twin_msgs",
        "VibrationBatch",
        &pub_qos,
    )?;
    let t_mesh = mk_topic(
        &node,
        "mesh_forces",
        "gearbox_twin_msgs",
        "MeshForceBatch",
        &pub_qos,
    )?;
    let t_ls = mk_topic(
        &node,
        "load_sharing",
        "gearbox_twin_msgs",
        "LoadSharing",
        &pub_qos,
    )?;
    let t_en = mk_topic(&node, "energies", "gearbox_twin_msgs", "Energies", &pub_qos)?;
    let t_js = mk_topic(&node, "joint_states", "sensor_msgs", "JointState", &pub_qos)?;
    // ground truth is latched: a late joiner gets the current fault state
    let latched_qos = QosProfile::publisher_default()
        .reliability_reliable(WhenFull::Block)
        .durability(Durability::TransientLocal)
        .history(History::KeepLast { depth: 1 });
    let t_fs = mk_topic(
        &node,
        "fault_state",
        "gearbox_twin_msgs",
        "FaultState",
        &latched_qos,
    )?;
    let t_feat = mk_topic(
        &node,
        "features",
        "gearbox_twin_msgs",
        "ConditionFeatures",
        &pub_qos,
    )?;
    let t_diag = mk_topic(
        &node,
        "/diagnostics",
        "diagnostic_msgs",
        "DiagnosticArray",
        &pub_qos,
    )?;
    let sub_qos = qos_reliable(10);
    let t_speed = mk_topic(&node, "input_speed", "std_msgs", "Float64", &sub_qos)?;
    let t_torque = mk_topic(&node, "load_torque", "std_msgs", "Float64", &sub_qos)?;
    let clock_pub_qos = QosProfile::publisher_default()
        .reliability_reliable(WhenFull::Fail)
        .history(History::KeepLast { depth: 1 });
    let clock_sub_qos = QosProfile::subscription_default().history(History::KeepLast { depth: 1 });

    let map_err = |what: &str| {
        let what = what.to_string();
        move |e: ros2_client::CreateError| anyhow!("{what}: {e:?}")
    };
    let p_vib = node
        .create_publisher::<VibrationBatch>(&t_vib, None)
        .map_err(map_err("vibration"))?;
    let p_mesh = node
        .create_publisher::<MeshForceBatch>(&t_mesh, None)
        .map_err(map_err("mesh_forces"))?;
    let p_ls = node
        .create_publisher::<LoadSharing>(&t_ls, None)
        .map_err(map_err("load_sharing"))?;
    let p_en = node
        .create_publisher::<Energies>(&t_en, None)
        .map_err(map_err("energies"))?;
    let p_js = node
        .create_publisher::<JointState>(&t_js, None)
        .map_err(map_err("joint_states"))?;
    let p_fs = node
        .create_publisher::<FaultState>(&t_fs, Some(latched_qos.clone()))
        .map_err(map_err("fault_state"))?;
    let p_feat = node
        .create_publisher::<ConditionFeatures>(&t_feat, None)
        .map_err(map_err("features"))?;
    let p_diag = node
        .create_publisher::<DiagnosticArray>(&t_diag, None)
        .map_err(map_err("diagnostics"))?;
    let s_speed = node
        .create_subscription::<Float64>(&t_speed, Some(sub_qos.clone()))
        .map_err(map_err("input_speed"))?;
    let s_torque = node
        .create_subscription::<Float64>(&t_torque, Some(sub_qos.clone()))
        .map_err(map_err("load_torque"))?;
    let (p_clock, s_clock) = match mode {
        TimeMode::Fast => {
            let t = mk_topic(&node, "/clock", "rosgraph_msgs", "Clock", &clock_pub_qos)?;
            (
                Some(
                    node.create_publisher::<Clock>(&t, Some(clock_pub_qos.clone()))
                        .map_err(map_err("/clock"))?,
                ),
                None,
            )
        }
        TimeMode::External => {
            let t = mk_topic(&node, "/clock", "rosgraph_msgs", "Clock", &clock_sub_qos)?;
            (
                None,
                Some(
                    node.create_subscription::<Clock>(&t, Some(clock_sub_qos.clone()))
                        .map_err(map_err("/clock"))?,
                ),
            )
        }
        TimeMode::Realtime => (None, None),
    };
    let srv_qos = qos_reliable(10);
    let reset_name = abs_name(&resolver.resolve("~/reset"))?;
    let pause_name = abs_name(&resolver.resolve("~/pause"))?;
    let srv_reset = node
        .create_server::<TriggerRequest, TriggerResponse>(
            ServiceMapping::Enhanced,
            &reset_name,
            &ServiceTypeName::new("std_srvs", "Trigger"),
            srv_qos.clone(),
            srv_qos.clone(),
        )
        .map_err(map_err("reset service"))?;
    let srv_pause = node
        .create_server::<SetBoolRequest, SetBoolResponse>(
            ServiceMapping::Enhanced,
            &pause_name,
            &ServiceTypeName::new("std_srvs", "SetBool"),
            srv_qos.clone(),
            srv_qos,
        )
        .map_err(map_err("pause service"))?;
    let spinner = node.spinner().map_err(|e| anyhow!("spinner: {e:?}"))?;

    // Physics.
    // Start at the configured operating point (the engine's own initial state).
    let op = cfg.gearbox.operating.clone();
    let initial_speed = op.input_speed_rpm * std::f64::consts::PI / 30.0;
    let targets = Arc::new(Targets::new(initial_speed, op.load_torque_n_m));
    let finished = Arc::new(AtomicBool::new(false));
    let (out_tx, out_rx) = mpsc::sync_channel::<Release>(64);
    let sim = Simulation::new(model.clone());
    let physics = PhysicsThread {
        sim,
        model: Arc::new(model.clone()),
        settings: settings.clone(),
        targets: targets.clone(),
        commands: cmd_rx,
        outputs: out_tx,
        stats: stats.clone(),
        finished: finished.clone(),
    }
    .spawn()
    .context("starting the physics thread")?;

    // Condition features: indicators over a 1 s window cost milliseconds per channel, so they
    // are computed on their own thread at a lower priority (nice +10), where they never delay
    // the physics thread or the timely release of the data batches.
    let (feat_tx, feat_rx) = mpsc::sync_channel::<Box<FeatureWindow>>(4);
    let features = {
        let log = log.clone();
        let stats = stats.clone();
        std::thread::Builder::new()
            .name("gearbox_feat".into())
            .spawn(move || {
                lower_own_priority(10, &log);
                for w in feat_rx {
                    match w.message() {
                        Some(m) => {
                            if let Err(e) = p_feat.publish(m) {
                                stats.lock().expect("stats lock").dropped_batches += 1;
                                log.warn(&format!("features publish failed: {e:?}"));
                            }
                        }
                        None => stats.lock().expect("stats lock").nonfinite_batches += 1,
                    }
                }
            })
            .context("starting the features thread")?
    };

    // Publisher thread.
    let publisher = {
        let log = log.clone();
        let stats = stats.clone();
        std::thread::Builder::new()
            .name("gearbox_publish".into())
            .spawn(move || {
                let mut failures = 0u64;
                let mut last_warn: Option<Instant> = None;
                for Release { at, output } in out_rx {
                    if let Some(at) = at {
                        // data computed ahead (realtime.lead_s) waits until it has happened
                        let now = Instant::now();
                        if at > now {
                            std::thread::sleep(at - now);
                        } else {
                            let late = (now - at).as_secs_f64();
                            let mut st = stats.lock().expect("stats lock");
                            st.max_release_delay_s = st.max_release_delay_s.max(late);
                        }
                    }
                    let r = match output {
                        Output::Vibration(m) => p_vib.publish(m).map_err(|e| format!("{e:?}")),
                        Output::MeshForces(m) => p_mesh.publish(m).map_err(|e| format!("{e:?}")),
                        Output::LoadSharing(m) => p_ls.publish(m).map_err(|e| format!("{e:?}")),
                        Output::Energies(m) => p_en.publish(m).map_err(|e| format!("{e:?}")),
                        Output::FaultState(m) => p_fs.publish(m).map_err(|e| format!("{e:?}")),
                        Output::Features(w) => feat_tx
                            .try_send(w)
                            .map_err(|_| "features thread busy or gone".to_string()),
                        Output::JointState(m) => p_js.publish(m).map_err(|e| format!("{e:?}")),
                        Output::Clock(m) => match &p_clock {
                            Some(p) => p.publish(m).map(|_| ()).or(Ok(())),
                            None => Ok(()),
                        },
                        Output::Warning(w) => {
                            log.warn(&w);
                            Ok(())
                        }
                        Output::Info(w) => {
                            log.info(&w);
                            Ok(())
                        }
                    };
                    if let Err(e) = r {
                        failures += 1;
                        stats.lock().expect("stats lock").dropped_batches += 1;
                        if last_warn.is_none_or(|t| t.elapsed() > Duration::from_secs(5)) {
                            last_warn = Some(Instant::now());
                            log.warn(&format!("publish failed ({failures} so far): {e}"));
                        }
                    }
                }
            })
            .context("starting the publisher thread")?
    };

    if settings.lock_memory {
        lock_memory(&log);
    }
    if settings.sched_fifo_priority > 1 {
        // The physics thread sets its own priority; the threads that carry its output (the
        // publisher, RustDDS's event loop and discovery, this runtime) go one below it, so that
        // under CPU contention they are not starved by it (which would drop batches).
        fifo_other_threads(settings.sched_fifo_priority - 1, &log);
    }
    running.store(true, Ordering::SeqCst);
    log.info(&format!(
        "{fq_name} up: time_mode {}, {} Hz, {} vibration channels, {} meshes, {} planets",
        mode.name(),
        model_rate(&model),
        gearbox_twin_core::sensors::VibrationChannels::of(&model)
            .names
            .len(),
        model.mesh_names().len(),
        model.planet_names().len()
    ));

    let input_state = Mutex::new(InputState {
        target: [initial_speed, op.load_torque_n_m],
        ..InputState::default()
    });
    let config_state = Mutex::new(ConfigState {
        startup_warnings: startup_warnings.clone(),
        ..ConfigState::default()
    });

    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("tokio runtime")?;
    let exit_reason = rt.block_on(async {
        let limits = || {
            let c = shared_cfg.lock().expect("config lock");
            let op = &c.gearbox.operating;
            (op.max_input_speed_rad_s, op.max_load_torque_n_m, c.settings.max_input_rate_hz)
        };
        let speed_loop = async {
            let mut s = pin!(s_speed.async_stream());
            while let Some(r) = s.next().await {
                match r {
                    Ok((m, _)) => {
                        let (ls, _, rate) = limits();
                        handle_input(0, m.data, ls, rate, &input_state, &targets, &log)
                    }
                    Err(e) => log.warn(&format!("input_speed read error: {e:?}")),
                }
            }
        };
        let torque_loop = async {
            let mut s = pin!(s_torque.async_stream());
            while let Some(r) = s.next().await {
                match r {
                    Ok((m, _)) => {
                        let (_, lt, rate) = limits();
                        handle_input(1, m.data, lt, rate, &input_state, &targets, &log)
                    }
                    Err(e) => log.warn(&format!("load_torque read error: {e:?}")),
                }
            }
        };
        let clock_loop = async {
            match &s_clock {
                Some(sub) => {
                    let mut s = pin!(sub.async_stream());
                    while let Some(r) = s.next().await {
                        if let Ok((c, _)) = r {
                            let _ = cmd_tx.send(Command::Clock(c.clock.to_nanos()));
                        }
                    }
                }
                None => std::future::pending::<()>().await,
            }
        };
        let reset_loop = async {
            let mut s = pin!(srv_reset.receive_request_stream());
            while let Some(r) = s.next().await {
                if let Ok((id, _req)) = r {
                    let ok = cmd_tx.send(Command::Reset).is_ok();
                    log.info("reset requested: the simulation restarts from its initial state");
                    let resp = TriggerResponse {
                        success: ok,
                        message: if ok { "simulation reset".into() } else { "physics thread not running".into() },
                    };
                    if let Err(e) = srv_reset.async_send_response(id, resp).await {
                        log.warn(&format!("reset response failed: {e:?}"));
                    }
                }
            }
        };
        let pause_loop = async {
            let mut s = pin!(srv_pause.receive_request_stream());
            while let Some(r) = s.next().await {
                if let Ok((id, req)) = r {
                    let ok = cmd_tx.send(Command::Pause(req.data)).is_ok();
                    let what = if req.data { "paused" } else { "resumed" };
                    log.info(&format!("simulation {what}"));
                    let resp = SetBoolResponse { success: ok, message: what.into() };
                    if let Err(e) = srv_pause.async_send_response(id, resp).await {
                        log.warn(&format!("pause response failed: {e:?}"));
                    }
                }
            }
        };
        let param_loop = async {
            while let Some(ev) = param_rx.recv().await {
                let mut cs = config_state.lock().expect("config state lock");
                match ev {
                    ParamEvent::Applied(what) => {
                        cs.applied += 1;
                        log.info(&format!("parameter set: {what}"));
                    }
                    ParamEvent::Budget(warning) => {
                        if let Some(w) = &warning {
                            log.warn(w);
                        }
                        cs.over_budget = warning;
                    }
                    ParamEvent::Refused(name, reason) => {
                        cs.refused += 1;
                        cs.last_refusal = format!("{name}: {reason}");
                        log.warn(&format!("parameter set refused: {reason}"));
                    }
                }
            }
        };
        let diag_loop = async {
            let mut tick = tokio::time::interval(Duration::from_secs(1));
            tick.tick().await;
            let mut last: Option<(Instant, u64, f64, EventStats)> = None;
            loop {
                tick.tick().await;
                let now = Instant::now();
                let st = {
                    let mut g = stats.lock().expect("stats lock");
                    let copy = g.clone();
                    g.restart_maxima();
                    copy
                };
                let (rtf, load, budget) = match &last {
                    Some((t, samples, compute, events)) if st.sample_rate_hz > 0.0 => {
                        let dt = now.duration_since(*t).as_secs_f64();
                        let n = st.samples_total - samples;
                        let sim_s = n as f64 / st.sample_rate_hz;
                        let rtf = sim_s / dt;
                        let load = (st.compute_s - compute) / dt;
                        let window = BudgetWindow {
                            real_time_factor: rtf,
                            compute_s_per_sim_s: if sim_s > 0.0 {
                                (st.compute_s - compute) / sim_s
                            } else {
                                f64::NAN
                            },
                            work: SolverWork::between(events, &st.event_stats, n, st.rhs_per_step),
                            max_runqueue_wait_s: st.max_runqueue_wait_s,
                            chunk_s: st.chunk_s,
                        };
                        (rtf, load, Some(window))
                    }
                    _ => (f64::NAN, f64::NAN, None),
                };
                last = Some((now, st.samples_total, st.compute_s, st.event_stats));
                let msg = diagnostics(
                    &fq_name,
                    mode,
                    &st,
                    Rates { rtf, load, budget },
                    &input_state,
                    &config_state,
                );
                if let Err(e) = p_diag.publish(msg) {
                    log.warn(&format!("diagnostics publish failed: {e:?}"));
                }
            }
        };
        let physics_watch = async {
            loop {
                tokio::time::sleep(Duration::from_millis(200)).await;
                if finished.load(Ordering::SeqCst) {
                    break;
                }
            }
        };
        let signals = async {
            let mut term = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())
                .expect("SIGTERM handler");
            tokio::select! {
                _ = tokio::signal::ctrl_c() => "SIGINT",
                _ = term.recv() => "SIGTERM",
            }
        };
        tokio::select! {
            r = spinner.spin() => { if let Err(e) = r { log.warn(&format!("spinner ended: {e:?}")); } "spinner ended" }
            _ = speed_loop => "input_speed stream ended",
            _ = torque_loop => "load_torque stream ended",
            _ = clock_loop => "clock stream ended",
            _ = reset_loop => "reset service ended",
            _ = pause_loop => "pause service ended",
            _ = param_loop => "parameter channel closed",
            _ = diag_loop => "diagnostics ended",
            _ = physics_watch => "physics thread ended",
            s = signals => s,
        }
    });
    log.info(&format!("shutting down ({exit_reason})"));
    running.store(false, Ordering::SeqCst);
    let _ = cmd_tx.send(Command::Shutdown);
    physics
        .join()
        .map_err(|_| anyhow!("physics thread panicked"))?;
    publisher
        .join()
        .map_err(|_| anyhow!("publisher thread panicked"))?;
    features
        .join()
        .map_err(|_| anyhow!("features thread panicked"))?;
    *log.rosout.lock().expect("logger lock") = None;
    node.stop_spinner();
    drop(node);
    drop(context);
    Ok(())
}

/// Lock the pages mapped now (the executable's code, the model, the threads' stacks) in RAM.
/// Without it the kernel may page out code the physics thread runs only now and then (this
/// VM's DAMON reclaim does), and the next run stalls on reading it back. MCL_CURRENT only:
/// later allocations are not locked, so a small `ulimit -l` can never make them fail.
fn lock_memory(log: &Logger) {
    // SAFETY: plain syscall without pointers.
    if unsafe { libc::mlockall(libc::MCL_CURRENT) } == 0 {
        log.info("memory locked (mlockall MCL_CURRENT)");
    } else {
        log.warn(&format!(
            "cannot lock memory ({}; needs CAP_IPC_LOCK or a larger `ulimit -l`): pages may be \
             paged out and stall the physics thread; set realtime.lock_memory: false to silence",
            std::io::Error::last_os_error()
        ));
    }
}

/// Raise the calling thread's nice value by `by` (a lower priority; needs no privilege).
fn lower_own_priority(by: i32, log: &Logger) {
    // SAFETY: plain syscalls on the calling thread (gettid; setpriority on that thread id).
    let rc = unsafe {
        let tid = libc::gettid();
        let now = libc::getpriority(libc::PRIO_PROCESS, tid as libc::id_t);
        libc::setpriority(libc::PRIO_PROCESS, tid as libc::id_t, (now + by).min(19))
    };
    if rc != 0 {
        log.warn(&format!(
            "cannot lower the features thread's priority ({}); it runs at normal priority",
            std::io::Error::last_os_error()
        ));
    }
}

/// Put every thread of this process except the physics thread under SCHED_FIFO `priority`.
fn fifo_other_threads(priority: i64, log: &Logger) {
    let Ok(tasks) = std::fs::read_dir("/proc/self/task") else {
        log.warn("cannot list /proc/self/task: output threads keep normal scheduling");
        return;
    };
    let mut done = Vec::new();
    for t in tasks.flatten() {
        let Some(tid) = t
            .file_name()
            .to_str()
            .and_then(|s| s.parse::<libc::pid_t>().ok())
        else {
            continue;
        };
        let comm = std::fs::read_to_string(t.path().join("comm")).unwrap_or_default();
        let comm = comm.trim();
        if comm == "gearbox_physics" || comm == "gearbox_feat" {
            // the physics has its own priority; the features stay in the background
            continue;
        }
        let param = libc::sched_param {
            sched_priority: priority as libc::c_int,
        };
        // SAFETY: syscall on a thread id of this process with a valid sched_param.
        if unsafe { libc::sched_setscheduler(tid, libc::SCHED_FIFO, &param) } == 0 {
            done.push(comm.to_string());
        }
    }
    log.info(&format!(
        "SCHED_FIFO priority {priority} for threads {done:?}"
    ));
}

fn model_rate(model: &Model) -> f64 {
    Simulation::new(model.clone()).sample_rate_hz()
}

/// The rates of one diagnostics window.
struct Rates {
    /// Simulated seconds per wall second.
    rtf: f64,
    /// Compute seconds of the physics thread per wall second.
    load: f64,
    /// The budget measurements of the window (none before the second report).
    budget: Option<BudgetWindow>,
}

fn diagnostics(
    fq_name: &str,
    mode: TimeMode,
    st: &Stats,
    rates: Rates,
    inputs: &Mutex<InputState>,
    config: &Mutex<ConfigState>,
) -> DiagnosticArray {
    let Rates { rtf, load, budget } = rates;
    let cause = budget
        .as_ref()
        .filter(|_| mode == TimeMode::Realtime && !st.paused && !st.waiting_for_clock)
        .and_then(diagnose);
    let stamp = if mode == TimeMode::Realtime || st.stamp_ns == 0 {
        Time::from_nanos(
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_nanos() as i64)
                .unwrap_or(0),
        )
    } else {
        Time::from_nanos(st.stamp_ns)
    };
    let f = |x: f64| {
        if x.is_finite() {
            format!("{x:.4}")
        } else {
            "n/a".into()
        }
    };
    let hw = fq_name.to_string();
    // Timing.
    let (level, message) = if st.paused {
        (DiagnosticStatus::OK, "paused".to_string())
    } else if st.waiting_for_clock {
        (DiagnosticStatus::WARN, "waiting for /clock".to_string())
    } else if let Some(cause) = &cause {
        (
            DiagnosticStatus::WARN,
            format!("behind real time (RTF {rtf:.3}): {cause}"),
        )
    } else if st.slips > 0 {
        (
            DiagnosticStatus::WARN,
            format!("{} clock slips since start", st.slips),
        )
    } else {
        (DiagnosticStatus::OK, "keeping pace".to_string())
    };
    let timing = DiagnosticStatus {
        level,
        name: format!("{fq_name}: timing"),
        message,
        hardware_id: hw.clone(),
        values: vec![
            kv("time_mode", mode.name()),
            kv("real_time_factor", f(rtf)),
            kv("lag_s", f(st.lag_s)),
            kv("max_lag_s", f(st.max_lag_s)),
            kv("lead_s", f(st.lead_s)),
            kv("max_chunk_compute_s", f(st.max_chunk_compute_s)),
            kv("max_wake_late_s", f(st.max_wake_late_s)),
            kv("max_runqueue_wait_s", f(st.max_runqueue_wait_s)),
            kv("max_release_delay_s", f(st.max_release_delay_s)),
            kv("overruns", st.overruns),
            kv("slips", st.slips),
            kv("dropped_batches", st.dropped_batches),
            kv("physics_cpu_fraction", f(load)),
            kv(
                "compute_s_per_sim_s",
                f(budget.map_or(f64::NAN, |b| b.compute_s_per_sim_s)),
            ),
            kv(
                "rhs_per_sample",
                f(budget.map_or(f64::NAN, |b| b.work.rhs_per_sample)),
            ),
            kv(
                "event_step_fraction",
                f(budget.map_or(f64::NAN, |b| b.work.event_step_fraction)),
            ),
            kv("behind_cause", cause.as_deref().unwrap_or("")),
            kv("sim_time_s", f(st.sim_time_s)),
            kv("samples_total", st.samples_total),
            kv("sample_rate_hz", f(st.sample_rate_hz)),
            kv("paused", st.paused),
        ],
    };
    let solver = DiagnosticStatus {
        level: if st.solver_failures > 0 || st.nonfinite_batches > 0 {
            DiagnosticStatus::ERROR
        } else {
            DiagnosticStatus::OK
        },
        name: format!("{fq_name}: solver"),
        message: if st.solver_failures > 0 {
            format!(
                "{} solver failures; last: {}",
                st.solver_failures, st.last_solver_error
            )
        } else if st.nonfinite_batches > 0 {
            format!(
                "{} batches withheld for non-finite values",
                st.nonfinite_batches
            )
        } else {
            "healthy".into()
        },
        hardware_id: hw.clone(),
        values: vec![
            kv("solver_failures", st.solver_failures),
            kv("nonfinite_batches", st.nonfinite_batches),
            kv("last_error", &st.last_solver_error),
        ],
    };
    let is = inputs.lock().expect("input lock");
    let (in_speed, in_torque) = st
        .inputs_in_force
        .map(|i| (i.input_speed_rad_s, i.load_torque_n_m))
        .unwrap_or((f64::NAN, f64::NAN));
    let flooding = is.flooding.iter().any(|x| *x);
    let input = DiagnosticStatus {
        level: if is.rejected > 0 || flooding {
            DiagnosticStatus::WARN
        } else {
            DiagnosticStatus::OK
        },
        name: format!("{fq_name}: inputs"),
        message: if flooding {
            "input flood".into()
        } else if is.rejected > 0 {
            format!(
                "{} inputs rejected; last: {}",
                is.rejected, is.last_rejection
            )
        } else {
            "ok".into()
        },
        hardware_id: hw.clone(),
        values: vec![
            kv("input_speed_rad_s", f(in_speed)),
            kv("load_torque_n_m", f(in_torque)),
            kv("target_speed_rad_s", f(is.target[0])),
            kv("target_torque_n_m", f(is.target[1])),
            kv("received_input_speed", is.received[0]),
            kv("received_load_torque", is.received[1]),
            kv("rejected_inputs", is.rejected),
            kv("last_rejection", &is.last_rejection),
            kv("flood_events", is.flood_events),
        ],
    };
    drop(is);
    let cs = config.lock().expect("config state lock");
    let conf = DiagnosticStatus {
        level: if !cs.startup_warnings.is_empty() || cs.refused > 0 || cs.over_budget.is_some() {
            DiagnosticStatus::WARN
        } else {
            DiagnosticStatus::OK
        },
        name: format!("{fq_name}: configuration"),
        message: if let Some(w) = &cs.over_budget {
            w.clone()
        } else if let Some(w) = cs.startup_warnings.first() {
            format!(
                "{} configuration problems at start; first: {w}",
                cs.startup_warnings.len()
            )
        } else if cs.refused > 0 {
            format!(
                "{} parameter sets refused; last: {}",
                cs.refused, cs.last_refusal
            )
        } else {
            "ok".into()
        },
        hardware_id: hw,
        values: vec![
            kv("startup_warnings", cs.startup_warnings.len()),
            kv("parameters_applied", cs.applied),
            kv("parameters_refused", cs.refused),
            kv("last_refusal", &cs.last_refusal),
            kv("over_budget", cs.over_budget.as_deref().unwrap_or("")),
        ],
    };
    DiagnosticArray {
        header: Header {
            stamp,
            frame_id: String::new(),
        },
        status: vec![timing, solver, input, conf],
    }
}
