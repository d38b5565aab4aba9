//! The ROS 2 adapter: the `gearbox_twin_node` node over ros2-client / RustDDS.
//!
//! - [`args`]: `--ros-args` parsing and name resolution (namespace, remaps).
//! - [`budget`]: the real-time budget: trial costs of parameter changes, why the node is
//!   behind real time.
//! - [`params`]: ROS parameters ↔ engine configuration and node settings, parameter files.
//! - [`physics`]: the physics thread (pacing, batching, drop-and-count).
//! - [`node`]: DDS participant, topics, services, parameters, diagnostics.
//! - [`security`]: DDS Security (SROS2 keystores) from the ROS 2 environment (and, with the
//!   feature `security`, `secure_peer`: the secured peer of its tests).
//! - [`services`]: the `std_srvs` types of `~/reset` and `~/pause`.
//!
//! Nothing here opens DDS unless [`node::run`] is called, so `cargo test` runs without a
//! network.

pub mod args;
pub mod budget;
pub mod node;
pub mod params;
pub mod physics;
#[cfg(feature = "security")]
pub mod secure_peer;
pub mod security;
pub mod services;
