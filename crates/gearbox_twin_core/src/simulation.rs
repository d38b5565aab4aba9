//! The simulation: the mutable state of a [`Model`] advanced sample by sample, with inputs
//! (input speed, load torque) that may change between calls, and outputs delivered into a
//! caller-supplied [`OutputSink`].
//!
//! Simulated time moves only by [`Simulation::advance`]. Inputs are targets: the speed and
//! torque in force move toward them at the config's slew limits, linearly within each sample
//! interval, and the nominal angles (mesh angle, body angles) are integrated from the speed in
//! force, so mesh phase and frequency follow run-ups and coast-downs.

use crate::config::{ConfigError, OperatingConfig, SolverMethod, ValidConfig};
use crate::faults::{FaultSet, FaultState};
use crate::geometry::wrap_tau;
use crate::mesh::{ContactState, HarmonicBasis, contact_bytes};
use crate::model::{Excitation, ExcitationHooks, MeshOutputs, Model, NominalPoint, mesh_branch};
use crate::outputs::Energies;
pub use crate::sample::{Inputs, NullSink, OutputSink, SampleView};
use crate::sensors::{SensorBank, SensorChannel};
mod interval;
mod plan;
mod stage_trig;
mod step;
#[cfg(test)]
mod tests;

use interval::{
    Interval, IntervalEnd, IntervalStart, LOCAL_BASES, LocalBases, Nominal, SampleRhs,
    excitation_at,
};
pub use plan::{STABILITY_FRACTION, plan_fixed_steps, plan_rattle_steps, steps_per_sample};
use stage_trig::StageTrig;

use crate::solver::{
    Dopri5, ElementTerms, EventRk, EventStats, MERSON, Mode, RK4, StepState, SwitchedSystem,
    Tableau,
};

/// Why an input was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum InputError {
    /// Not a finite number.
    #[error("{name} = {value} is not finite")]
    NotFinite {
        /// Which input.
        name: &'static str,
        /// Value.
        value: f64,
    },
    /// Outside the accepted range.
    #[error("{name} = {value} is outside [{min}, {max}]")]
    OutOfRange {
        /// Which input.
        name: &'static str,
        /// Value.
        value: f64,
        /// Lower bound.
        min: f64,
        /// Upper bound.
        max: f64,
    },
}

/// A failure of the integration. The state is rolled back to the last good sample.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// The state became NaN or infinite.
    #[error("non-finite state in `{dof}` at t = {time_s:.6} s")]
    NonFinite {
        /// Simulated time.
        time_s: f64,
        /// DOF label.
        dof: String,
    },
    /// A displacement exceeded the runaway limit.
    #[error("runaway state: |{dof}| = {value:e} exceeds the limit at t = {time_s:.6} s")]
    Runaway {
        /// Simulated time.
        time_s: f64,
        /// DOF label.
        dof: String,
        /// Value.
        value: f64,
    },
    /// The reference integrator could not meet its tolerance.
    #[error("reference integrator failed at t = {time_s:.6} s: {reason}")]
    Reference {
        /// Simulated time.
        time_s: f64,
        /// Reason.
        reason: String,
    },
}

/// The running simulation.
pub struct Simulation {
    model: Model,
    q: Vec<f64>,
    v: Vec<f64>,
    a: Vec<f64>,
    q_prev: Vec<f64>,
    v_prev: Vec<f64>,
    /// Scratch: the meshes' contact states at the start of a watched step.
    contact_at_start: Vec<ContactState>,
    time_s: f64,
    index: u64,
    speed: f64,
    torque: f64,
    target: Inputs,
    mesh_angle: f64,
    body_angle: Vec<f64>,
    /// Scratch: body angles at a stage time.
    stage_angle: Vec<f64>,
    carrier_angle: f64,
    exc: Excitation,
    mesh_out: MeshOutputs,
    scratch_mesh: MeshOutputs,
    /// The fixed-step method with contact-event location ([`plan_fixed_steps`]).
    stepper: EventRk,
    /// Its steps per output sample.
    steps: usize,
    /// The method of the samples in which the meshes rattle ([`plan_fixed_steps`]).
    rattle_stepper: EventRk,
    /// Its steps per output sample (`solver.contact_substeps`, at least `steps`).
    rattle_steps: usize,
    /// Highest undamped natural frequency of the model at mean mesh stiffness [rad/s].
    highest_mode_rad_s: f64,
    /// Contact branch of every mesh at the current state (that of `a`).
    modes: Vec<Mode>,
    /// Scratch: body angles at the interval end.
    end_angle: Vec<f64>,
    /// Samples up to this index use `solver.contact_substeps` (the meshes rattle).
    refine_until: u64,
    /// Scratch mesh-angle basis of the contact switching functions.
    switch_basis: HarmonicBasis,
    /// Scratch mesh-angle bases of the local contact correction.
    local_bases: Box<LocalBases>,
    /// Whether steps with contact events are corrected locally (`solver.local_contact_correction`
    /// and [`Model::supports_local_contact_correction`]).
    local_contact: bool,
    /// The helix partner of every mesh ([`Model::mesh_partner`]).
    partners: Vec<Option<usize>>,
    /// sin/cos of the nominal angles at the stage times ([`StageTrig`]).
    trig: StageTrig,
    dopri: Option<Dopri5>,
    vibration: Vec<f64>,
    spin_angle: Vec<f64>,
    spin_speed: Vec<f64>,
    vib_dofs: Vec<usize>,
    /// Per-DOF multiple of the runaway limit: vibratory spin angles carry the static shaft
    /// twist and get a looser limit (×100, in rad).
    runaway_scale: Vec<f64>,
    sensors: Option<Box<SensorBank>>,
    /// The configured faults, prepared for the model ([`FaultSet::new`]).
    faults: FaultSet,
}

/// Samples after one with located contact events that use `solver.contact_substeps`
/// (about two mesh periods at the default speed and rate).
pub const CONTACT_HOLD_SAMPLES: u64 = 16;

impl Simulation {
    /// A simulation at the config's initial operating point, starting from static
    /// equilibrium when the config asks for it.
    pub fn new(model: Model) -> Simulation {
        let n = model.dof_count();
        let nm = model.meshes().len();
        let nb = model.bodies().len();
        let vib_dofs: Vec<usize> = model.acceleration_dofs().collect();
        let exc = model.new_excitation();
        let mut sim = Simulation {
            q: vec![0.0; n],
            v: vec![0.0; n],
            a: vec![0.0; n],
            q_prev: vec![0.0; n],
            v_prev: vec![0.0; n],
            contact_at_start: vec![ContactState::Separated; nm],
            time_s: 0.0,
            index: 0,
            speed: 0.0,
            torque: 0.0,
            target: Inputs {
                input_speed_rad_s: 0.0,
                load_torque_n_m: 0.0,
            },
            mesh_angle: 0.0,
            body_angle: vec![0.0; nb],
            stage_angle: vec![0.0; nb],
            carrier_angle: 0.0,
            exc,
            mesh_out: MeshOutputs::new(nm),
            scratch_mesh: MeshOutputs::new(nm),
            stepper: EventRk::new(n, nm, MERSON),
            steps: 1,
            rattle_stepper: EventRk::new(n, nm, RK4),
            rattle_steps: 1,
            highest_mode_rad_s: 0.0,
            modes: vec![0; nm],
            end_angle: vec![0.0; nb],
            refine_until: 0,
            switch_basis: HarmonicBasis::new(0.0, 0),
            local_bases: Box::new(LocalBases {
                tau: [f64::NAN; LOCAL_BASES],
                basis: std::array::from_fn(|_| HarmonicBasis::new(0.0, 0)),
                next: 0,
            }),
            local_contact: false,
            partners: (0..nm).map(|i| model.mesh_partner(i)).collect(),
            trig: StageTrig::new(&model),
            dopri: None,
            vibration: vec![0.0; vib_dofs.len()],
            spin_angle: vec![0.0; nb],
            spin_speed: vec![0.0; nb],
            vib_dofs,
            runaway_scale: model
                .dof_labels()
                .iter()
                .map(|l| if l.ends_with(".rz") { 100.0 } else { 1.0 })
                .collect(),
            sensors: SensorBank::new(&model).map(Box::new),
            faults: FaultSet::new(&model.config().faults, &model),
            model,
        };
        sim.plan_steps();
        sim.reset();
        sim
    }

    /// Chooses the fixed-step method and its steps per sample for the current model
    /// ([`plan_fixed_steps`]); a new method gets a new stepper (outside the step loop).
    fn plan_steps(&mut self) {
        self.highest_mode_rad_s =
            crate::analysis::modal::highest_natural_frequency_rad_s(&self.model);
        let sv = &self.model.config().solver;
        let (tab, steps) = plan_fixed_steps(
            sv.method,
            sv.substeps,
            1.0 / sv.sample_rate_hz,
            self.highest_mode_rad_s,
        );
        let (rattle_tab, rattle_steps) = plan_rattle_steps(
            sv.method,
            sv.contact_substeps,
            1.0 / sv.sample_rate_hz,
            self.highest_mode_rad_s,
            (tab, steps),
        );
        let (n, nm) = (self.model.dof_count(), self.model.meshes().len());
        for (stepper, t) in [
            (&mut self.stepper, tab),
            (&mut self.rattle_stepper, rattle_tab),
        ] {
            if *stepper.tableau() != t {
                let stats = stepper.stats;
                *stepper = EventRk::new(n, nm, t);
                stepper.stats = stats;
            }
            stepper.locate = sv.locate_contact_events;
            stepper.local = sv.local_contact_correction;
        }
        // the rattle stepper always evaluates its stages on the start branches; the normal
        // one does while the meshes rattle (set per sample in `advance`)
        self.rattle_stepper.held_stages = true;
        self.local_contact = sv.local_contact_correction
            && self.model.supports_local_contact_correction()
            && self.faults.is_empty();
        self.partners = (0..nm).map(|i| self.model.mesh_partner(i)).collect();
        self.steps = steps;
        self.rattle_steps = rattle_steps;
        self.trig = StageTrig::new(&self.model);
    }

    /// Back to t = 0 at the config's initial operating point.
    pub fn reset(&mut self) {
        let op = &self.model.config().operating;
        let start = Inputs {
            input_speed_rad_s: op.input_speed_rpm * std::f64::consts::PI / 30.0,
            load_torque_n_m: op.load_torque_n_m,
        };
        self.reset_to(start);
    }

    /// [`Simulation::reset`] at the operating point `inputs` instead of the config's (as a
    /// model built with that operating point would start); refused, with nothing changed,
    /// when the inputs are out of limits.
    pub fn reset_at(&mut self, inputs: Inputs) -> Result<(), InputError> {
        self.check_inputs(inputs)?;
        self.reset_to(inputs);
        Ok(())
    }

    fn reset_to(&mut self, start: Inputs) {
        self.speed = start.input_speed_rad_s;
        self.torque = start.load_torque_n_m;
        self.target = Inputs {
            input_speed_rad_s: self.speed,
            load_torque_n_m: self.torque,
        };
        self.time_s = 0.0;
        self.index = 0;
        self.refine_until = 0;
        self.mesh_angle = 0.0;
        self.carrier_angle = 0.0;
        self.body_angle.fill(0.0);
        self.q.fill(0.0);
        self.v.fill(0.0);
        if self.model.config().solver.start_from_static_equilibrium
            && let Some(q0) = self.model.static_equilibrium(self.torque, self.speed)
            && q0.iter().all(|x| x.is_finite())
        {
            self.q.copy_from_slice(q0.as_slice());
        }
        self.stepper.locate = self.model.config().solver.locate_contact_events;
        self.rattle_stepper.locate = self.stepper.locate;
        self.dopri = match self.model.config().solver.method {
            SolverMethod::Auto | SolverMethod::Merson | SolverMethod::Rk4 => None,
            SolverMethod::Reference => Some(Dopri5::new(
                self.model.dof_count(),
                self.model.config().solver.reference_tolerance,
                0.25 / self.model.config().solver.sample_rate_hz,
            )),
        };
        self.evaluate_end_at(0.0);
        if let Some(b) = self.sensors.as_mut() {
            b.reset();
        }
        self.q_prev.copy_from_slice(&self.q);
        self.v_prev.copy_from_slice(&self.v);
    }

    /// Fixed steps per output sample ([`plan_fixed_steps`]: `solver.substeps`, raised where
    /// the model's highest mode needs it for stability). Unused by the reference mode.
    pub fn steps_per_sample(&self) -> usize {
        self.steps
    }

    /// Highest undamped natural frequency of the model at mean mesh stiffness [rad/s] (what
    /// bounds the stable fixed step).
    pub fn highest_mode_rad_s(&self) -> f64 {
        self.highest_mode_rad_s
    }

    /// The fixed-step method in use ([`plan_fixed_steps`]).
    pub fn tableau(&self) -> &Tableau {
        self.stepper.tableau()
    }

    /// The model.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// Output sample rate [Hz].
    pub fn sample_rate_hz(&self) -> f64 {
        self.model.config().solver.sample_rate_hz
    }

    /// Simulated time [s].
    pub fn time_s(&self) -> f64 {
        self.time_s
    }

    /// Index of the last produced sample.
    pub fn sample_index(&self) -> u64 {
        self.index
    }

    /// Counters of the contact-event location (docs/solver.md) since construction.
    pub fn event_stats(&self) -> EventStats {
        self.stepper.stats.merged(&self.rattle_stepper.stats)
    }

    /// Inputs in force now (after slew limiting).
    pub fn inputs_in_force(&self) -> Inputs {
        Inputs {
            input_speed_rad_s: self.speed,
            load_torque_n_m: self.torque,
        }
    }

    /// Target inputs.
    pub fn target_inputs(&self) -> Inputs {
        self.target
    }

    /// Checks inputs against the config's limits without applying them.
    pub fn check_inputs(&self, inputs: Inputs) -> Result<(), InputError> {
        let op = &self.model.config().operating;
        for (name, v, lo, hi) in [
            (
                "input_speed_rad_s",
                inputs.input_speed_rad_s,
                0.0,
                op.max_input_speed_rad_s,
            ),
            (
                "load_torque_n_m",
                inputs.load_torque_n_m,
                -op.max_load_torque_n_m,
                op.max_load_torque_n_m,
            ),
        ] {
            if !v.is_finite() {
                return Err(InputError::NotFinite { name, value: v });
            }
            if v < lo || v > hi {
                return Err(InputError::OutOfRange {
                    name,
                    value: v,
                    min: lo,
                    max: hi,
                });
            }
        }
        Ok(())
    }

    /// Sets new target inputs; refused (and nothing changes) when out of limits.
    pub fn set_inputs(&mut self, inputs: Inputs) -> Result<(), InputError> {
        self.check_inputs(inputs)?;
        self.target = inputs;
        Ok(())
    }

    /// Replaces the model by one built from `config`, keeping the state. Structural changes
    /// are refused; so is a config whose model does not build. On error nothing changes.
    pub fn reconfigure(&mut self, config: &ValidConfig) -> Result<(), ConfigError> {
        if let Some(p) = self.model.config().structural_difference(config) {
            return Err(ConfigError::Structural(p));
        }
        self.replace_model(Model::new(config)?)
    }

    /// Replaces the model by `model` (built by the caller, e.g. once for a checked parameter
    /// change), keeping the state: [`Simulation::reconfigure`] without the build. A model of
    /// another structure is refused. On error nothing changes.
    pub fn replace_model(&mut self, model: Model) -> Result<(), ConfigError> {
        if let Some(p) = self.model.config().structural_difference(model.config()) {
            return Err(ConfigError::Structural(p));
        }
        if model.dof_count() != self.model.dof_count() {
            return Err(ConfigError::Structural("bodies".into()));
        }
        let method_changed = model.config().solver.method != self.model.config().solver.method;
        match self.sensors.as_mut() {
            Some(b) if b.config() == &model.config().sensors => b.refresh(&model),
            _ => self.sensors = SensorBank::new(&model).map(Box::new),
        }
        self.faults = FaultSet::new(&model.config().faults, &model);
        self.model = model;
        self.plan_steps();
        if method_changed {
            self.dopri = None;
        }
        let t = self.time_s;
        self.evaluate_end_at(t);
        Ok(())
    }

    /// Evaluates accelerations and mesh outputs at the current state and nominal angles.
    fn evaluate_end_at(&mut self, t: f64) {
        let iv = Interval {
            w0: self.speed,
            alpha: 0.0,
            t0: self.torque,
            tdot: 0.0,
        };
        let start = IntervalStart {
            iv,
            time_s: t,
            mesh_angle: self.mesh_angle,
            angles: &self.body_angle,
        };
        excitation_at(
            &self.model,
            &self.faults,
            &mut self.exc,
            &mut self.stage_angle,
            &start,
            0.0,
            None,
        );
        self.evaluate_end();
    }

    /// Evaluates accelerations and mesh outputs at the current state under the current
    /// excitation.
    fn evaluate_end(&mut self) {
        self.model
            .accelerations(&self.exc, &self.q, &self.v, &mut self.a, &mut self.mesh_out);
        for (m, f) in self.modes.iter_mut().zip(&self.mesh_out.force_n) {
            *m = mesh_branch(*f);
        }
        self.fill_views();
    }

    fn fill_views(&mut self) {
        for (c, &ix) in self.vibration.iter_mut().zip(&self.vib_dofs) {
            *c = self.a[ix];
        }
        let wc = self.model.ratios().carrier * self.speed;
        for (bi, b) in self.model.bodies().iter().enumerate() {
            let (ix, _) = self.model.spin_dofs()[bi];
            let (dq, dv) = ix.map_or((0.0, 0.0), |i| (self.q[i], self.v[i]));
            // body angles are relative to the carrier frame (0 for the carrier itself), so
            // every body's absolute angle, the carrier's included, adds the carrier angle
            self.spin_angle[bi] =
                crate::geometry::wrap_tau(self.body_angle[bi] + self.carrier_angle + dq);
            self.spin_speed[bi] = b.frame_speed_ratio * self.speed + wc + dv;
        }
    }

    /// The current sample (state after the last advance).
    pub fn view(&self) -> SampleView<'_> {
        SampleView {
            index: self.index,
            time_s: self.time_s,
            inputs: self.inputs_in_force(),
            mesh_force_n: &self.mesh_out.force_n,
            mesh_deflection_m: &self.mesh_out.deflection_m,
            mesh_stiffness_n_m: &self.mesh_out.stiffness_n_m,
            mesh_backlash_m: &self.exc.mesh_backlash_m,
            contact: &self.mesh_out.contact,
            vibration: self
                .sensors
                .as_ref()
                .map_or(&self.vibration, |b| b.values()),
            spin_angle_rad: &self.spin_angle,
            spin_speed_rad_s: &self.spin_speed,
            displacement: &self.q,
            velocity: &self.v,
            acceleration: &self.a,
            mesh_angle_rad: self.mesh_angle,
            sensors: self.sensors.as_ref().map_or(&[], |b| b.values()),
        }
    }

    /// Virtual sensor channels (names, frame ids, units), in [`SampleView::sensors`] order.
    pub fn sensor_channels(&self) -> &[SensorChannel] {
        self.sensors.as_ref().map_or(&[], |b| b.channels())
    }

    /// The sensor bank, if the config has sensors.
    pub fn sensor_bank(&self) -> Option<&SensorBank> {
        self.sensors.as_deref()
    }

    /// Ground truth: the configured faults and their state now.
    pub fn fault_state(&self) -> FaultState {
        self.faults.state(self.time_s)
    }

    /// Energies at the current instant.
    pub fn energies(&self) -> Energies {
        Energies::of(&self.model, &self.view())
    }

    /// Overrides the state (tests, analysis). Lengths must equal the DOF count.
    pub fn set_state(&mut self, q: &[f64], v: &[f64]) {
        self.q.copy_from_slice(q);
        self.v.copy_from_slice(v);
        let t = self.time_s;
        self.evaluate_end_at(t);
    }
}
