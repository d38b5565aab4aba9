//! # gearbox_twin_core
//!
//! A virtual gearbox sensor: a nonlinear, time-varying lumped-parameter dynamic model of a
//! herringbone star (or planetary) gearbox after Zhang, Zhao, Zhai & Han (2025), *The meshing
//! characteristics of planetary gear transmission system considering the effects of load and
//! system parameters*, J. Vibroengineering, doi:10.21595/jve.2025.24800.
//!
//! This crate is the pure physics core: no ROS, no file system, no wall clock. Simulated time
//! moves only by the solver's step. Front ends (the `gearbox_twin` crate with the offline
//! program, the `gearbox_twin_node` crate with the ROS 2 node) are thin adapters over it.
//!
//! Data flows: [`config`] → [`geometry`] → [`mesh`] → [`model`] → [`solver`] → [`simulation`]
//! → [`outputs`] → [`analysis`] → [`sensors`] → [`indicators`]; [`faults`] act inside the
//! excitation at every solver stage.

#![warn(missing_docs)]

pub mod analysis;
pub mod config;
pub mod convergence;
pub mod faults;
pub mod flex;
pub mod geometry;
pub mod indicators;
pub mod mesh;
pub mod messages;
pub mod model;
pub mod outputs;
pub mod recording;
pub mod sample;
pub mod sensors;
pub mod shaft;
pub mod simulation;
pub mod solver;
pub mod structure;
pub mod studies;

pub use config::{ConfigError, GearboxConfig, ValidConfig};
pub use model::Model;
pub use simulation::{Inputs, OutputSink, SampleView, SimError, Simulation};
