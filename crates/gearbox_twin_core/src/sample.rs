//! The per-sample interface between the simulation and everything that consumes it: the
//! operating [`Inputs`], the borrowed [`SampleView`] of one output sample and the
//! [`OutputSink`] that receives samples. A low module: the model's consumers (outputs,
//! sensors, recording) depend on it, and it depends on nothing above the mesh.

use crate::mesh::ContactState;

/// Operating inputs.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Inputs {
    /// Input (sun) speed [rad/s], ≥ 0.
    pub input_speed_rad_s: f64,
    /// Load torque on the output [N m]; positive resists the drive.
    pub load_torque_n_m: f64,
}

/// One output sample, borrowed from the simulation.
#[derive(Debug, Clone, Copy)]
pub struct SampleView<'a> {
    /// Running sample index since start or reset (the first advanced sample is 1; index 0 is
    /// the initial state).
    pub index: u64,
    /// Simulated time [s].
    pub time_s: f64,
    /// Inputs in force at this instant.
    pub inputs: Inputs,
    /// Mesh force per mesh [N].
    pub mesh_force_n: &'a [f64],
    /// Mesh deflection per mesh (including transmission error) [m].
    pub mesh_deflection_m: &'a [f64],
    /// Mesh stiffness per mesh [N/m].
    pub mesh_stiffness_n_m: &'a [f64],
    /// Backlash in effect per mesh [m]: the configured one with the faults' changes (wear,
    /// backlash change), as the mesh forces see it.
    pub mesh_backlash_m: &'a [f64],
    /// Contact state per mesh.
    pub contact: &'a [ContactState],
    /// Vibration channels [m/s²].
    pub vibration: &'a [f64],
    /// Absolute spin angle per body (wrapped to [0, 2π)) [rad].
    pub spin_angle_rad: &'a [f64],
    /// Absolute spin speed per body [rad/s].
    pub spin_speed_rad_s: &'a [f64],
    /// Displacements (state order) [m, rad].
    pub displacement: &'a [f64],
    /// Velocities [m/s, rad/s].
    pub velocity: &'a [f64],
    /// Accelerations [m/s², rad/s²].
    pub acceleration: &'a [f64],
    /// Mesh angle Φ (wrapped) [rad].
    pub mesh_angle_rad: f64,
    /// Virtual sensor channels ([`crate::simulation::Simulation::sensor_channels`] order); empty when the
    /// config has no sensors.
    pub sensors: &'a [f64],
}

/// Receives samples.
pub trait OutputSink {
    /// Called once per sample, in order.
    fn sample(&mut self, s: &SampleView<'_>);
}

/// A sink that drops everything (benchmarks).
pub struct NullSink;
impl OutputSink for NullSink {
    fn sample(&mut self, _s: &SampleView<'_>) {}
}

impl<F: FnMut(&SampleView<'_>)> OutputSink for F {
    fn sample(&mut self, s: &SampleView<'_>) {
        self(s)
    }
}
