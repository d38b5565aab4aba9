//! A secured DDS peer for the DDS Security tests (tests/interop/test_node_security.py), run as
//! the binary `gearbox_twin_secure_peer` (feature `security`; not installed by colcon): joins
//! the domain with the SROS2 files of one enclave (RustDDS's builtin plugins, as the node
//! does), subscribes to a node's `vibration` topic for a while, and prints one JSON line with
//! what it received. The Fast DDS and Cyclone DDS wheels installable here carry no security
//! plugins, so the secured peer of the tests is this program.
//!
//!   gearbox_twin_secure_peer ENCLAVE_DIR NAMESPACE SECONDS
//!
//! Exit status 0 when it ran (whatever it received), 2 on bad usage, 1 when the secured
//! participant could not be created.

use std::time::{Duration, Instant};

use gearbox_twin_core::messages::gearbox_twin_msgs::VibrationBatch;
use ros2_client::qos::{History, WhenFull};
use ros2_client::{
    Context, ContextOptions, MessageTypeName, Name, NodeName, NodeOptions, QosProfile,
};

/// Runs the peer on the arguments after the program name; returns the exit status.
pub fn main_with_args(args: &[String]) -> u8 {
    let [dir, ns, seconds] = args else {
        eprintln!("usage: gearbox_twin_secure_peer ENCLAVE_DIR NAMESPACE SECONDS");
        return 2;
    };
    let Ok(seconds) = seconds.parse::<f64>() else {
        eprintln!("gearbox_twin_secure_peer: SECONDS must be a number");
        return 2;
    };
    match run(dir, ns, seconds) {
        Ok((batches, samples)) => {
            println!("{{\"batches\": {batches}, \"samples\": {samples}}}");
            0
        }
        Err(e) => {
            eprintln!("gearbox_twin_secure_peer: {e}");
            1
        }
    }
}

/// Receives `ns/vibration` for `seconds`; returns the batches and samples per channel.
pub fn run(dir: &str, ns: &str, seconds: f64) -> Result<(u64, u64), String> {
    let ctx = Context::with_options(ContextOptions::new().enable_security(dir, String::new()))
        .map_err(|e| format!("secured participant: {e:?}"))?;
    let node = ctx
        .new_node(
            NodeName::new("/", "secure_peer").map_err(|e| format!("{e:?}"))?,
            NodeOptions::new().enable_rosout(false),
        )
        .map_err(|e| format!("node: {e:?}"))?;
    let qos = QosProfile::subscription_default()
        .reliability_reliable(WhenFull::Wait(Duration::from_millis(100)))
        .history(History::KeepLast { depth: 50 });
    let topic = node
        .create_topic(
            &Name::new(ns, "vibration").map_err(|e| format!("{e:?}"))?,
            MessageTypeName::new("gearbox_twin_msgs", "VibrationBatch"),
            &qos,
        )
        .map_err(|e| format!("topic: {e:?}"))?;
    let mut node = node;
    let sub = node
        .create_subscription::<VibrationBatch>(&topic, Some(qos))
        .map_err(|e| format!("subscription: {e:?}"))?;
    let (mut batches, mut samples) = (0u64, 0u64);
    let end = Instant::now() + Duration::from_secs_f64(seconds);
    while Instant::now() < end {
        match sub.take() {
            Ok(Some((m, _))) => {
                batches += 1;
                samples += u64::from(m.samples_per_channel);
            }
            Ok(None) | Err(_) => std::thread::sleep(Duration::from_millis(5)),
        }
    }
    Ok((batches, samples))
}
