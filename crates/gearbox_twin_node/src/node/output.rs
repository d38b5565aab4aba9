//! The output pump: the publisher thread, which takes the physics thread's messages from the
//! bounded output channel, holds each until its release instant and writes it to DDS, and the
//! features thread, which computes the condition indicators of each features window at a
//! lower priority and publishes them.

use std::sync::mpsc::{Receiver, SyncSender};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use anyhow::Context as _;
use ros2_client::Publisher;

use gearbox_twin_core::messages::gearbox_twin_msgs::ConditionFeatures;
use gearbox_twin_core::recording::ground_truth::FeatureWindow;

use super::Logger;
use super::endpoints::DataPublishers;
use super::startup::lower_own_priority;
use crate::physics::{Output, Release, Stats};

/// Starts the features thread: it publishes the indicators of each window it receives.
pub(super) fn spawn_features(
    publisher: Publisher<ConditionFeatures>,
    windows: Receiver<Box<FeatureWindow>>,
    log: Arc<Logger>,
    stats: Arc<Mutex<Stats>>,
) -> anyhow::Result<JoinHandle<()>> {
    std::thread::Builder::new()
        .name("gearbox_feat".into())
        .spawn(move || {
            lower_own_priority(10, &log);
            for w in windows {
                match w.message() {
                    Some(m) => {
                        if let Err(e) = publisher.publish(m) {
                            stats.lock().expect("stats lock").dropped_batches += 1;
                            log.warn(&format!("features publish failed: {e:?}"));
                        }
                    }
                    None => stats.lock().expect("stats lock").nonfinite_batches += 1,
                }
            }
        })
        .context("starting the features thread")
}

/// Where the publisher thread sends what it takes from the output channel.
pub(super) struct Pump {
    /// The data topics.
    pub(super) publishers: DataPublishers,
    /// To the features thread.
    pub(super) features: SyncSender<Box<FeatureWindow>>,
    /// Warnings and notes of the physics thread go to the log.
    pub(super) log: Arc<Logger>,
    /// Counters of dropped batches and release delays.
    pub(super) stats: Arc<Mutex<Stats>>,
}

impl Pump {
    /// Starts the publisher thread; it ends when the output channel closes.
    pub(super) fn spawn(self, outputs: Receiver<Release>) -> anyhow::Result<JoinHandle<()>> {
        std::thread::Builder::new()
            .name("gearbox_publish".into())
            .spawn(move || self.run(outputs))
            .context("starting the publisher thread")
    }

    fn run(self, outputs: Receiver<Release>) {
        let mut failures = 0u64;
        let mut last_warn: Option<Instant> = None;
        for Release { at, output } in outputs {
            if let Some(at) = at {
                self.wait_until(at);
            }
            if let Err(e) = self.publish(output) {
                failures += 1;
                self.stats.lock().expect("stats lock").dropped_batches += 1;
                if last_warn.is_none_or(|t| t.elapsed() > Duration::from_secs(5)) {
                    last_warn = Some(Instant::now());
                    self.log
                        .warn(&format!("publish failed ({failures} so far): {e}"));
                }
            }
        }
    }

    /// Data computed ahead (realtime.lead_s) waits until it has happened; data released late
    /// counts towards `max_release_delay_s`.
    fn wait_until(&self, at: Instant) {
        let now = Instant::now();
        if at > now {
            std::thread::sleep(at - now);
        } else {
            let late = (now - at).as_secs_f64();
            let mut st = self.stats.lock().expect("stats lock");
            st.max_release_delay_s = st.max_release_delay_s.max(late);
        }
    }

    /// Publishes (or logs, or hands to the features thread) one output.
    fn publish(&self, output: Output) -> Result<(), String> {
        let p = &self.publishers;
        match output {
            Output::Vibration(m) => p.vibration.publish(m).map_err(|e| format!("{e:?}")),
            Output::MeshForces(m) => p.mesh_forces.publish(m).map_err(|e| format!("{e:?}")),
            Output::BearingForces(m) => p.bearing_forces.publish(m).map_err(|e| format!("{e:?}")),
            Output::LoadSharing(m) => p.load_sharing.publish(m).map_err(|e| format!("{e:?}")),
            Output::Energies(m) => p.energies.publish(m).map_err(|e| format!("{e:?}")),
            Output::FaultState(m) => p.fault_state.publish(m).map_err(|e| format!("{e:?}")),
            Output::Features(w) => self
                .features
                .try_send(w)
                .map_err(|_| "features thread busy or gone".to_string()),
            Output::JointState(m) => p.joint_states.publish(m).map_err(|e| format!("{e:?}")),
            Output::Clock(m) => match &p.clock {
                Some(c) => c.publish(m).map(|_| ()).or(Ok(())),
                None => Ok(()),
            },
            Output::Warning(w) => {
                self.log.warn(&w);
                Ok(())
            }
            Output::Info(w) => {
                self.log.info(&w);
                Ok(())
            }
        }
    }
}
