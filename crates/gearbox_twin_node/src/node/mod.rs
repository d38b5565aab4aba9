//! The ROS 2 node: DDS participant, topics, services, parameters, diagnostics, and the
//! wiring between them and the physics thread.
//!
//! Threads: the physics thread ([`super::physics`]); a publisher thread that takes messages from
//! the bounded output channel and writes them to DDS (a slow subscriber can only fill that
//! channel, which the physics thread answers by dropping and counting); and a single-threaded
//! tokio runtime for the ros2-client spinner (discovery, parameter services), the subscriptions,
//! the services, diagnostics and signal handling. RustDDS runs its own event-loop thread.
//!
//! [`run`] goes through the stages of the node's life; each lives in a submodule:
//! - `startup`: the configuration, the DDS participant, memory locking and thread priorities;
//! - `parameters`: the parameter callbacks and their events;
//! - `endpoints`: topics, publishers, subscriptions, service servers;
//! - `output`: the publisher and features threads (the output pump);
//! - `inputs`, `services`, `diagnostics`: the async tasks of the runtime;
//! - `logger`: [`Logger`].

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use anyhow::{Context as _, anyhow};
use ros2_client::{Context, NodeName, NodeOptions, Spinner};

use gearbox_twin_core::messages::rosgraph_msgs::Clock;
use gearbox_twin_core::model::Model;
use gearbox_twin_core::recording::ground_truth::FeatureWindow;
use gearbox_twin_core::simulation::Simulation;

use super::args::{NameResolver, RosArgs};
use super::params::{NodeConfig, TimeMode};
use super::physics::{Command, PhysicsThread, Release, Stats, Targets};

mod diagnostics;
mod endpoints;
mod inputs;
mod logger;
mod output;
mod param_services;
mod parameters;
mod services;
mod startup;
#[cfg(test)]
mod tests;

pub use logger::Logger;

use endpoints::{Endpoints, OutputEndpoints, RuntimeEndpoints};
use inputs::{InputLimits, InputState};
use parameters::{ConfigState, ParamEvent, ParamHandler};
use startup::{fifo_other_threads, load_config, lock_memory, participant};

/// Default node name.
pub const NODE_NAME: &str = "gearbox_twin";

const USAGE: &str = "\
gearbox_twin_node: ROS 2 node of the gearbox_twin virtual vibration sensor

usage: gearbox_twin_node [--help] [--ros-args [-r from:=to] [-r __ns:=/ns] [-r __node:=name]
                         [-p name:=value] [--params-file FILE] [--log-level LEVEL] [--]]

Environment: ROS_DOMAIN_ID, ROS_AUTOMATIC_DISCOVERY_RANGE (LOCALHOST keeps DDS on loopback).
Parameters: see config/gearbox_twin_node.yaml.";

/// Run the node until SIGINT/SIGTERM. `args` excludes the program name.
pub fn run(args: Vec<String>) -> anyhow::Result<()> {
    let Some(ros_args) = parse_args(args)? else {
        return Ok(());
    };
    let resolver = NameResolver::new(&ros_args, NODE_NAME).map_err(|e| anyhow!("{e}"))?;
    let fq_name = resolver.fully_qualified_node_name();
    let log = Arc::new(Logger::for_node(&ros_args, &fq_name));
    for n in &ros_args.notes {
        log.info(n);
    }

    let (cfg, startup_warnings) = load_config(&ros_args, &resolver);
    let model = Model::new(&cfg.gearbox).context("building the gearbox model")?;
    let mode = cfg.settings.time_mode;

    // DDS Security is decided before any DDS entity exists: under Enforce without usable
    // security files the node stops here
    let security = crate::security::decide(
        &crate::security::SecurityRequest::from_env(ros_args.enclave.as_deref()),
        cfg!(feature = "security"),
    )
    .map_err(|e| anyhow!(e))?;
    let dp = participant(&log, &security)?;
    let context =
        Context::from_domain_participant(dp).map_err(|e| anyhow!("ROS context: {e:?}"))?;

    // Parameters: declared from the configuration; validated and applied by callbacks that
    // run inside the spinner task.
    let shared = Shared::new(&cfg);
    let (cmd_tx, cmd_rx) = mpsc::channel::<Command>();
    let (param_tx, param_rx) = tokio::sync::mpsc::unbounded_channel::<ParamEvent>();
    let handler = ParamHandler {
        cfg: shared.cfg.clone(),
        running: shared.running.clone(),
        commands: cmd_tx.clone(),
        events: param_tx,
        stats: shared.stats.clone(),
        mode,
        validated: Arc::default(),
        generation: Arc::default(),
    };
    let node_parts = NodeParts {
        context: &context,
        resolver: &resolver,
        args: &ros_args,
        cfg: &cfg,
        log: &log,
        startup_warnings: &startup_warnings,
    };
    let (node, endpoints, spinner) = node_parts.create(handler)?;

    // Physics, then the threads that carry its output.
    let (out_tx, out_rx) = mpsc::sync_channel::<Release>(64);
    let physics = spawn_physics(&model, &cfg, &shared, cmd_rx, out_tx)?;
    let (publisher, features) =
        spawn_output_threads(endpoints.output, out_rx, &log, &shared.stats)?;
    let threads = Threads {
        physics,
        publisher,
        features,
    };

    start_real_time(&cfg, &log);
    shared.running.store(true, Ordering::SeqCst);
    log_up(&log, &fq_name, mode, &model);

    let input_state = Mutex::new(InputState {
        target: shared.initial_targets,
        ..InputState::default()
    });
    let config_state = Mutex::new(ConfigState {
        startup_warnings: startup_warnings.clone(),
        ..ConfigState::default()
    });
    let tasks = Tasks {
        log: &log,
        fq_name: &fq_name,
        mode,
        cfg: &shared.cfg,
        stats: &shared.stats,
        targets: &shared.targets,
        commands: &cmd_tx,
        input_state: &input_state,
        config_state: &config_state,
        finished: &shared.finished,
    };
    let exit_reason = tasks.run(spinner, endpoints.runtime, param_rx, &node)?;

    log.info(&format!("shutting down ({exit_reason})"));
    shared.running.store(false, Ordering::SeqCst);
    let _ = cmd_tx.send(Command::Shutdown);
    threads.join()?;
    *log.rosout.lock().expect("logger lock") = None;
    node.stop_spinner();
    drop(node);
    drop(context);
    Ok(())
}

/// What the node's threads, parameter callbacks and tasks share.
struct Shared {
    /// The configuration in force.
    cfg: Arc<Mutex<NodeConfig>>,
    /// The physics thread's counters.
    stats: Arc<Mutex<Stats>>,
    /// Set while the node is up (the parameter callbacks act only then).
    running: Arc<AtomicBool>,
    /// The input targets of the physics thread.
    targets: Arc<Targets>,
    /// The targets at start: the configured operating point (speed [rad/s], torque [N·m]).
    initial_targets: [f64; 2],
    /// Set when the physics thread has ended.
    finished: Arc<AtomicBool>,
}

impl Shared {
    fn new(cfg: &NodeConfig) -> Shared {
        // Start at the configured operating point (the engine's own initial state).
        let op = &cfg.gearbox.operating;
        let initial_speed = op.input_speed_rpm * std::f64::consts::PI / 30.0;
        Shared {
            cfg: Arc::new(Mutex::new(cfg.clone())),
            stats: Arc::new(Mutex::new(Stats::default())),
            running: Arc::new(AtomicBool::new(false)),
            targets: Arc::new(Targets::new(initial_speed, op.load_torque_n_m)),
            initial_targets: [initial_speed, op.load_torque_n_m],
            finished: Arc::new(AtomicBool::new(false)),
        }
    }
}

/// Starts the physics thread on `model` with the settings of `cfg`.
fn spawn_physics(
    model: &Model,
    cfg: &NodeConfig,
    shared: &Shared,
    commands: mpsc::Receiver<Command>,
    outputs: mpsc::SyncSender<Release>,
) -> anyhow::Result<JoinHandle<()>> {
    PhysicsThread {
        sim: Simulation::new(model.clone()),
        model: Arc::new(model.clone()),
        settings: cfg.settings.clone(),
        targets: shared.targets.clone(),
        commands,
        outputs,
        stats: shared.stats.clone(),
        finished: shared.finished.clone(),
    }
    .spawn()
    .context("starting the physics thread")
}

/// The node's own threads.
struct Threads {
    physics: JoinHandle<()>,
    publisher: JoinHandle<()>,
    features: JoinHandle<()>,
}

impl Threads {
    /// Waits for the threads to end (the physics thread first: its end closes the output
    /// channel, which ends the publisher thread, which ends the features thread).
    fn join(self) -> anyhow::Result<()> {
        self.physics
            .join()
            .map_err(|_| anyhow!("physics thread panicked"))?;
        self.publisher
            .join()
            .map_err(|_| anyhow!("publisher thread panicked"))?;
        self.features
            .join()
            .map_err(|_| anyhow!("features thread panicked"))?;
        Ok(())
    }
}

/// The `--ros-args`; `None` after `--help` (the usage is printed).
fn parse_args(args: Vec<String>) -> anyhow::Result<Option<RosArgs>> {
    let ros_args = RosArgs::parse(args).map_err(|e| anyhow!("{e}\n\n{USAGE}"))?;
    if ros_args
        .user_args
        .iter()
        .any(|a| a == "--help" || a == "-h")
    {
        println!("{USAGE}");
        return Ok(None);
    }
    if let Some(a) = ros_args.user_args.first() {
        return Err(anyhow!("unknown argument '{a}'\n\n{USAGE}"));
    }
    Ok(Some(ros_args))
}

/// What creating the ros2-client node takes.
struct NodeParts<'a> {
    context: &'a Context,
    resolver: &'a NameResolver,
    args: &'a RosArgs,
    /// The configuration loaded at start (the declared parameters).
    cfg: &'a NodeConfig,
    log: &'a Logger,
    /// Problems of the configuration at start, logged once `/rosout` exists.
    startup_warnings: &'a [String],
}

impl NodeParts<'_> {
    /// The node with its parameters (and `handler` for their sets), its endpoints, and its
    /// spinner; `/rosout` logging starts here.
    fn create(
        &self,
        handler: ParamHandler,
    ) -> anyhow::Result<(ros2_client::Node, Endpoints, Spinner)> {
        // the parameter services are the node's own (`param_services`): ros2-client's
        // describe nothing
        let mut options = NodeOptions::new()
            .enable_rosout(!self.args.disable_rosout)
            .start_parameter_services(false);
        for (name, value) in self.cfg.parameters() {
            options = options.declare_parameter(&name, value);
        }
        let options = handler.install(options);
        let node_name = NodeName::new(&self.resolver.namespace, &self.resolver.node_name)
            .map_err(|e| anyhow!("node name: {e}"))?;
        let mut node = self
            .context
            .new_node(node_name, options)
            .map_err(|e| anyhow!("cannot create node: {e}"))?;
        *self.log.rosout.lock().expect("logger lock") = Some(node.logging_handle());
        // Logged once rosout exists (they also stay in the diagnostics' configuration status).
        for w in self.startup_warnings {
            self.log.warn(&format!("configuration: {w}"));
        }
        let endpoints = Endpoints::create(&mut node, self.resolver, self.cfg.settings.time_mode)?;
        let spinner = node.spinner().map_err(|e| anyhow!("spinner: {e:?}"))?;
        Ok((node, endpoints, spinner))
    }
}

/// Starts the features thread and the publisher thread (in that order); the physics thread's
/// messages arrive on `outputs`.
fn spawn_output_threads(
    endpoints: OutputEndpoints,
    outputs: mpsc::Receiver<Release>,
    log: &Arc<Logger>,
    stats: &Arc<Mutex<Stats>>,
) -> anyhow::Result<(JoinHandle<()>, JoinHandle<()>)> {
    // Condition features: indicators over a 1 s window cost milliseconds per channel, so they
    // are computed on their own thread at a lower priority (nice +10), where they never delay
    // the physics thread or the timely release of the data batches.
    let (feat_tx, feat_rx) = mpsc::sync_channel::<Box<FeatureWindow>>(4);
    let features = output::spawn_features(endpoints.features, feat_rx, log.clone(), stats.clone())?;
    let publisher = output::Pump {
        publishers: endpoints.data,
        features: feat_tx,
        log: log.clone(),
        stats: stats.clone(),
    }
    .spawn(outputs)?;
    Ok((publisher, features))
}

/// The process-level real-time settings read at start: memory locking, and SCHED_FIFO for
/// the threads that carry the physics thread's output.
fn start_real_time(cfg: &NodeConfig, log: &Logger) {
    let settings = &cfg.settings;
    if settings.lock_memory {
        lock_memory(log);
    }
    if settings.sched_fifo_priority > 1 {
        // The physics thread sets its own priority; the threads that carry its output (the
        // publisher, RustDDS's event loop and discovery, this runtime) go one below it, so that
        // under CPU contention they are not starved by it (which would drop batches).
        fifo_other_threads(settings.sched_fifo_priority - 1, log);
    }
}

fn model_rate(model: &Model) -> f64 {
    Simulation::new(model.clone()).sample_rate_hz()
}

/// The line that says the node is up.
fn log_up(log: &Logger, fq_name: &str, mode: TimeMode, model: &Model) {
    log.info(&format!(
        "{fq_name} up: time_mode {}, {} Hz, {} vibration channels, {} meshes, {} planets",
        mode.name(),
        model_rate(model),
        gearbox_twin_core::sensors::VibrationChannels::of(model)
            .names
            .len(),
        model.mesh_names().len(),
        model.planet_names().len()
    ));
}

/// What the async tasks of the runtime share (borrowed from [`run`]).
struct Tasks<'a> {
    log: &'a Logger,
    fq_name: &'a str,
    mode: TimeMode,
    /// The configuration in force (the input limits).
    cfg: &'a Mutex<NodeConfig>,
    stats: &'a Mutex<Stats>,
    targets: &'a Targets,
    /// To the physics thread.
    commands: &'a mpsc::Sender<Command>,
    input_state: &'a Mutex<InputState>,
    config_state: &'a Mutex<ConfigState>,
    /// Set when the physics thread has ended.
    finished: &'a AtomicBool,
}

impl Tasks<'_> {
    /// The limits of input `kind` (0: speed, 1: torque) in force.
    fn input_limits(&self, kind: usize) -> InputLimits {
        let c = self.cfg.lock().expect("config lock");
        let op = &c.gearbox.operating;
        InputLimits {
            limit: if kind == 0 {
                op.max_input_speed_rad_s
            } else {
                op.max_load_torque_n_m
            },
            max_rate: c.settings.max_input_rate_hz,
        }
    }

    /// Runs [`Self::serve`] on a single-threaded tokio runtime.
    fn run(
        &self,
        spinner: Spinner,
        e: RuntimeEndpoints,
        param_events: tokio::sync::mpsc::UnboundedReceiver<ParamEvent>,
        node: &ros2_client::Node,
    ) -> anyhow::Result<&'static str> {
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .context("tokio runtime")?;
        Ok(rt.block_on(self.serve(spinner, e, param_events, node)))
    }

    /// Runs the spinner and the node's tasks until one of them ends or a signal arrives;
    /// returns why.
    async fn serve(
        &self,
        spinner: Spinner,
        e: RuntimeEndpoints,
        param_events: tokio::sync::mpsc::UnboundedReceiver<ParamEvent>,
        node: &ros2_client::Node,
    ) -> &'static str {
        let log = self.log;
        tokio::select! {
            r = spinner.spin() => { if let Err(e) = r { log.warn(&format!("spinner ended: {e:?}")); } "spinner ended" }
            _ = inputs::input_loop(self, &e.input_speed, 0) => "input_speed stream ended",
            _ = inputs::input_loop(self, &e.load_torque, 1) => "load_torque stream ended",
            _ = self.clock_loop(e.clock.as_ref()) => "clock stream ended",
            _ = services::reset_loop(self, &e.reset) => "reset service ended",
            _ = services::pause_loop(self, &e.pause) => "pause service ended",
            _ = param_services::serve(self, node, &e.parameters) => "parameter services ended",
            _ = parameters::parameter_events(param_events, self.config_state, log) => "parameter channel closed",
            _ = diagnostics::diagnostics_loop(self, &e.diagnostics) => "diagnostics ended",
            _ = self.physics_watch() => "physics thread ended",
            s = signals() => s,
        }
    }

    /// Hands each `/clock` reading to the physics thread (time_mode external); never ends
    /// without a subscription.
    async fn clock_loop(&self, sub: Option<&ros2_client::Subscription<Clock>>) {
        use futures::StreamExt;
        match sub {
            Some(sub) => {
                let mut s = std::pin::pin!(sub.async_stream());
                while let Some(r) = s.next().await {
                    if let Ok((c, _)) = r {
                        let _ = self.commands.send(Command::Clock(c.clock.to_nanos()));
                    }
                }
            }
            None => std::future::pending::<()>().await,
        }
    }

    /// Ends when the physics thread has (looked at every 200 ms).
    async fn physics_watch(&self) {
        loop {
            tokio::time::sleep(Duration::from_millis(200)).await;
            if self.finished.load(Ordering::SeqCst) {
                break;
            }
        }
    }
}

/// Ends at SIGINT or SIGTERM, with the signal's name.
async fn signals() -> &'static str {
    let mut term = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())
        .expect("SIGTERM handler");
    tokio::select! {
        _ = tokio::signal::ctrl_c() => "SIGINT",
        _ = term.recv() => "SIGTERM",
    }
}
