//! Run-time parameter sets: the validator and set action that ros2-client calls inside the
//! spinner ([`ParamHandler`]), and the async side that logs what they report and keeps the
//! configuration counters of the diagnostics ([`ConfigState`]).
//!
//! A set is validated on a copy of the configuration in force, then applied: the physics
//! thread gets the new engine model (validated and built once, by the validator) or node
//! settings, and in `time_mode: realtime` an engine change is first tried on a copy of its
//! model for its real-time budget ([`crate::budget`]).

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, Mutex};

use ros2_client::{NodeOptions, ParameterValue};
use tokio::sync::mpsc::{UnboundedReceiver, UnboundedSender};

use super::Logger;
use gearbox_twin_core::model::Model;

use crate::budget;
use crate::params::{NodeConfig, TimeMode, parameter_to_yaml};
use crate::physics::{Command, Stats};

/// What the parameter callbacks report to the async side (they run inside the spinner).
#[derive(Debug)]
pub(super) enum ParamEvent {
    Applied(String),
    Refused(String, String),
    /// The trial of an applied engine change: the WARN text when it is slower than real
    /// time, `None` when it keeps pace.
    Budget(Option<String>),
}

/// Counters of the configuration side, for diagnostics.
#[derive(Default)]
pub(super) struct ConfigState {
    pub(super) startup_warnings: Vec<String>,
    pub(super) refused: u64,
    pub(super) last_refusal: String,
    pub(super) applied: u64,
    /// The WARN of the last engine change whose trial was slower than real time (cleared by
    /// the next change that keeps pace).
    pub(super) over_budget: Option<String>,
}

impl ConfigState {
    /// Logs one event of the parameter callbacks and counts it.
    pub(super) fn record(&mut self, ev: ParamEvent, log: &Logger) {
        match ev {
            ParamEvent::Applied(what) => {
                self.applied += 1;
                log.info(&format!("parameter set: {what}"));
            }
            ParamEvent::Budget(warning) => {
                if let Some(w) = &warning {
                    log.warn(w);
                }
                self.over_budget = warning;
            }
            ParamEvent::Refused(name, reason) => {
                self.refused += 1;
                self.last_refusal = format!("{name}: {reason}");
                log.warn(&format!("parameter set refused: {reason}"));
            }
        }
    }
}

/// What the parameter callbacks work on.
#[derive(Clone)]
pub(super) struct ParamHandler {
    /// The configuration in force.
    pub(super) cfg: Arc<Mutex<NodeConfig>>,
    /// False until the node is up (the declared values were validated while loading) and
    /// again while it shuts down.
    pub(super) running: Arc<AtomicBool>,
    /// To the physics thread.
    pub(super) commands: mpsc::Sender<Command>,
    /// To the async side ([`parameter_events`]).
    pub(super) events: UnboundedSender<ParamEvent>,
    /// The physics thread's counters (for the operating point in force).
    pub(super) stats: Arc<Mutex<Stats>>,
    /// The node's time mode (read-only at run time).
    pub(super) mode: TimeMode,
    /// The outcome of the last validation, which the set action that follows takes instead
    /// of applying the same change again.
    pub(super) validated: Arc<Mutex<Option<Validated>>>,
    /// Counts the changes of the configuration in force (changed only under its lock).
    pub(super) generation: Arc<AtomicU64>,
}

/// A validated parameter set: `name = value` applied to the configuration of `generation`,
/// with the model of an engine change (built once, by the validator).
pub(super) struct Validated {
    generation: u64,
    name: String,
    value: ParameterValue,
    cfg: NodeConfig,
    model: Option<Model>,
}

impl ParamHandler {
    /// Installs the validator and the set action in `options`.
    pub(super) fn install(self, options: NodeOptions) -> NodeOptions {
        let validator = self.clone();
        options
            .parameter_validator(Box::new(move |name: &str, value: &ParameterValue| {
                validator.validate(name, value)
            }))
            .parameter_set_action(Box::new(move |name: &str, value: &ParameterValue| {
                self.set(name, value)
            }))
    }

    /// A set of a read-only parameter to its value in force ([`NodeConfig::is_unchanged_read_only`]).
    fn unchanged_read_only(&self, name: &str, value: &ParameterValue) -> bool {
        self.cfg
            .lock()
            .expect("config lock")
            .is_unchanged_read_only(name, value)
    }

    /// The validator: would `name = value` apply to the configuration in force?
    pub(super) fn validate(&self, name: &str, value: &ParameterValue) -> Result<(), String> {
        if !self.running.load(Ordering::SeqCst) {
            return Ok(()); // declared values were validated while loading
        }
        if self.unchanged_read_only(name, value) {
            *self.validated.lock().expect("validated lock") = None;
            return Ok(());
        }
        let (mut trial, generation) = {
            let c = self.cfg.lock().expect("config lock");
            (c.clone(), self.generation.load(Ordering::SeqCst))
        };
        let r = trial.apply(name, value, true);
        let mut validated = self.validated.lock().expect("validated lock");
        *validated = None;
        match r {
            Ok(model) => {
                *validated = Some(Validated {
                    generation,
                    name: name.to_string(),
                    value: value.clone(),
                    cfg: trial,
                    model,
                });
                Ok(())
            }
            Err(e) => {
                let _ = self
                    .events
                    .send(ParamEvent::Refused(name.to_string(), e.clone()));
                Err(e)
            }
        }
    }

    /// Applies `name = value` to the configuration in force `c`: takes the configuration and
    /// the model the validator made of this very change when it validated it against `c` (an
    /// engine change is validated and built once), applies it otherwise. Returns the model of
    /// an engine change.
    fn apply(
        &self,
        c: &mut NodeConfig,
        name: &str,
        value: &ParameterValue,
    ) -> Result<Option<Model>, String> {
        let generation = self.generation.load(Ordering::SeqCst);
        let cached = self
            .validated
            .lock()
            .expect("validated lock")
            .take()
            .filter(|v| v.generation == generation && v.name == name && v.value == *value);
        let model = match cached {
            Some(v) => {
                *c = v.cfg;
                v.model
            }
            None => c.apply(name, value, true)?,
        };
        self.generation.fetch_add(1, Ordering::SeqCst);
        Ok(model)
    }

    /// The set action: applies `name = value` and hands the result to the physics thread
    /// (after the budget trial of an engine change in realtime mode).
    pub(super) fn set(&self, name: &str, value: &ParameterValue) -> Result<(), String> {
        if !self.running.load(Ordering::SeqCst) {
            return Ok(());
        }
        if self.unchanged_read_only(name, value) {
            let _ = self.events.send(ParamEvent::Applied(format!(
                "{name} unchanged (read-only, set to the value in force)"
            )));
            return Ok(());
        }
        let mut c = self.cfg.lock().expect("config lock");
        let model = self.apply(&mut c, name, value)?;
        // the real-time budget: what the new engine model costs at the operating point in
        // force (docs/ros_node.md "Real-time budget"), on a copy of the model
        let trial = match &model {
            Some(m) if self.mode == TimeMode::Realtime => {
                let inputs = self.stats.lock().expect("stats lock").inputs_in_force;
                budget::trial_cost(m, inputs, budget::TRIAL_SIM_S).ok()
            }
            _ => None,
        };
        let cmd = match model {
            Some(m) => Command::Reconfigure(Box::new(m)),
            None => Command::Settings(Box::new(c.settings.clone())),
        };
        let _ = self.commands.send(cmd);
        let _ = self
            .events
            .send(ParamEvent::Applied(format!("{name} = {value:?}")));
        if let Some(cost) = trial {
            let text = parameter_to_yaml(value).unwrap_or_else(|_| format!("{value:?}"));
            let w = budget::change_warning(&format!("{name} = {text}"), &cost);
            let _ = self.events.send(ParamEvent::Budget(w));
        }
        Ok(())
    }
}

/// Logs and counts what the parameter callbacks report, until their channel closes.
pub(super) async fn parameter_events(
    mut events: UnboundedReceiver<ParamEvent>,
    state: &Mutex<ConfigState>,
    log: &Logger,
) {
    while let Some(ev) = events.recv().await {
        state.lock().expect("config state lock").record(ev, log);
    }
}
