//! # gearbox_twin: the offline program
//!
//! The front end of the virtual gearbox sensor: the `gearbox_twin` command line program, its
//! parameter studies (parallel sweeps, data sets), plots, the generated paper report and
//! rosbag2/MCAP bag files. The physics is the pure core crate [`gearbox_twin_core`], re-exported
//! here whole so that `gearbox_twin::model::Model` and `gearbox_twin_core::model::Model` are the
//! same item; the ROS 2 node is the `gearbox_twin_node` crate.
//!
//! Dependency rule (enforced by the crate boundaries): core ← this crate; core ← node. The core
//! knows neither; this crate does not link the node's library (the `gearbox_twin_node` binary of
//! this package, there for colcon and `ros2 run`, is a thin entry point into it).

pub use gearbox_twin_core::*;

pub mod recording;
pub mod report;
pub mod schedule;
pub mod studies;
