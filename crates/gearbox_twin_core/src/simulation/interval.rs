//! One sample interval as the solver sees it: the input ramp, the nominal state at its
//! start and end, the excitation at a stage time, and the gearbox as a [`SwitchedSystem`]
//! (the meshes are the switching elements, their contact branches the modes).

use super::*;

/// The scalar nominal state of the simulation at a sample boundary (the body angles are
/// held in `body_angle` / `end_angle`).
#[derive(Debug, Clone, Copy)]
pub(super) struct Nominal {
    pub(super) mesh_angle: f64,
    pub(super) carrier_angle: f64,
    pub(super) speed: f64,
    pub(super) torque: f64,
    pub(super) time_s: f64,
}

/// The nominal state at the end of a sample interval, with the input ramp that leads there.
#[derive(Debug, Clone, Copy)]
pub(super) struct IntervalEnd {
    pub(super) iv: Interval,
    /// Nominal sun angle advanced over the interval [rad].
    pub(super) dphi: f64,
    pub(super) at: Nominal,
}

/// Linear ramp of the inputs over one sample interval.
#[derive(Debug, Clone, Copy)]
pub(super) struct Interval {
    pub(super) w0: f64,
    pub(super) alpha: f64,
    pub(super) t0: f64,
    pub(super) tdot: f64,
}

impl Interval {
    #[inline]
    pub(super) fn dphi(&self, tau: f64) -> f64 {
        self.w0 * tau + 0.5 * self.alpha * tau * tau
    }
}

/// The excitation at `tau` into the interval `start` with the modifiers `hooks` (the faults);
/// `angles` is scratch for the stage's body angles. With `trig` (begun at the start's mesh
/// and body angles by [`StageTrig::begin_sample`]) the sin/cos of the stage angles come by
/// angle addition from the sample start, else from `sin_cos` of the angles (the same to
/// round-off).
pub(super) fn excitation_at(
    model: &Model,
    hooks: &impl ExcitationHooks,
    exc: &mut Excitation,
    angles: &mut [f64],
    start: &IntervalStart<'_>,
    tau: f64,
    trig: Option<&mut StageTrig>,
) {
    let iv = &start.iv;
    let dphi = iv.dphi(tau);
    for ((a, a0), b) in angles.iter_mut().zip(start.angles).zip(model.bodies()) {
        *a = a0 + b.frame_speed_ratio * dphi;
    }
    let at = NominalPoint {
        time_s: start.time_s + tau,
        sun_speed_rad_s: iv.w0 + iv.alpha * tau,
        sun_accel_rad_s2: iv.alpha,
        load_torque_n_m: iv.t0 + iv.tdot * tau,
        mesh_angle_rad: start.mesh_angle + model.mesh_angle_ratio() * dphi,
    };
    match trig {
        Some(tr) => {
            tr.stage(dphi);
            model.excitation_into_with_sin_cos(
                exc,
                &at,
                tr.mesh(),
                angles,
                |bi| tr.body(bi),
                hooks,
            );
        }
        None => model.excitation_into(exc, &at, angles, hooks),
    }
}

/// Slots of [`LocalBases`]: the local correction's nodes of one step (9) and a margin.
pub(super) const LOCAL_BASES: usize = 12;

/// Mesh-angle bases at the local correction's node times within one sample interval (keyed
/// on the time; round-robin), shared by all meshes of all groups of a step.
pub(super) struct LocalBases {
    pub(super) tau: [f64; LOCAL_BASES],
    pub(super) basis: [HarmonicBasis; LOCAL_BASES],
    pub(super) next: usize,
}

/// The nominal state at the start of a linear input ramp: the ramp, the time, the mesh angle
/// and the body angles. The output-style end evaluation of a sample interval with unsteady
/// inputs is one too: the interval end's nominal state with the inputs held.
#[derive(Clone, Copy)]
pub(super) struct IntervalStart<'a> {
    pub(super) iv: Interval,
    pub(super) time_s: f64,
    pub(super) mesh_angle: f64,
    pub(super) angles: &'a [f64],
}

/// The gearbox over one sample interval as a [`SwitchedSystem`] (the meshes are the
/// switching elements, their contact branches the modes). The time-only terms are computed
/// once per distinct stage time (stages at the same node, such as RK4's two midpoint stages
/// or Merson's two at h/3, share theirs).
pub(super) struct SampleRhs<'a> {
    pub(super) model: &'a Model,
    pub(super) faults: &'a FaultSet,
    pub(super) exc: &'a mut Excitation,
    pub(super) angles: &'a mut [f64],
    pub(super) start: IntervalStart<'a>,
    pub(super) last_tau: f64,
    pub(super) out: &'a mut MeshOutputs,
    pub(super) end: Option<IntervalStart<'a>>,
    /// Scratch mesh-angle basis of the switching functions.
    pub(super) basis: &'a mut HarmonicBasis,
    /// sin/cos of the stage angles, begun at `mesh0`, `angles0`.
    pub(super) trig: &'a mut StageTrig,
    /// Whether the local contact correction applies ([`Model::supports_local_contact_correction`]).
    pub(super) local: bool,
    /// Mesh-angle bases of the local correction's time terms (reset per sample).
    pub(super) local_bases: &'a mut LocalBases,
    /// The helix partner of every mesh ([`Model::mesh_partner`]).
    pub(super) partners: &'a [Option<usize>],
    /// Every mesh's contact state at the start of the step being watched
    /// ([`SwitchedSystem::watch_contact`]).
    pub(super) contact_at_start: &'a mut [ContactState],
}

impl SampleRhs<'_> {
    #[inline]
    fn excitation(&mut self, tau: f64) {
        if tau != self.last_tau {
            excitation_at(
                self.model,
                self.faults,
                self.exc,
                self.angles,
                &self.start,
                tau,
                Some(self.trig),
            );
            self.last_tau = tau;
        }
    }
}

impl SwitchedSystem for SampleRhs<'_> {
    #[inline]
    fn rhs(&mut self, tau: f64, q: &[f64], v: &[f64], a: &mut [f64]) {
        self.excitation(tau);
        self.model.accelerations(self.exc, q, v, a, self.out);
    }

    fn rhs_end(&mut self, tau: f64, q: &[f64], v: &[f64], a: &mut [f64]) {
        match &self.end {
            Some(e) => {
                excitation_at(self.model, self.faults, self.exc, self.angles, e, 0.0, None);
                self.last_tau = f64::NAN;
                self.model.accelerations(self.exc, q, v, a, self.out);
            }
            None => self.rhs(tau, q, v, a),
        }
    }

    fn end_is_stage(&self) -> bool {
        self.end.is_none()
    }

    fn rhs_frozen(&mut self, tau: f64, q: &[f64], v: &[f64], a: &mut [f64], frozen: &[Mode]) {
        self.excitation(tau);
        self.model
            .accelerations_frozen(self.exc, q, v, a, self.out, frozen);
    }

    #[inline]
    fn modes(&self, out: &mut [Mode]) {
        for (m, f) in out.iter_mut().zip(&self.out.force_n) {
            *m = mesh_branch(*f);
        }
    }

    fn watch_contact(&mut self) {
        self.contact_at_start.copy_from_slice(&self.out.contact);
    }

    /// The meshes' contact states (the deflection against the clearance) compared with the
    /// step start's: one byte per mesh, already written by every evaluation. It sees every
    /// change of contact; it misses only the no-tension clip of a mesh that stays in contact
    /// (its force's sign), which the end-of-step comparison of the branches still sees.
    fn contact_changed(&self, _start: &[Mode], _scratch: &mut [Mode]) -> bool {
        contact_bytes(&self.out.contact) != contact_bytes(self.contact_at_start)
    }

    fn local_supported(&self) -> bool {
        self.local
    }

    fn linear_response(
        &mut self,
        tau: f64,
        x: &[f64],
        y: &[f64],
        out: &mut [f64],
        frozen: &[Mode],
        zero: &[f64],
        _scratch: &mut [f64],
    ) {
        self.excitation(tau);
        self.model
            .linear_accelerations(self.exc, x, y, out, frozen, zero);
    }

    fn element_partner(&self, i: usize) -> Option<usize> {
        self.partners[i]
    }

    #[inline]
    fn element_projection(&self, i: usize, x: &[f64]) -> f64 {
        self.model.meshes()[i].row.dot(x)
    }

    #[inline]
    fn element_mobility(&self, i: usize, j: usize) -> f64 {
        self.model.mesh_mobility(i, j).unwrap_or(0.0)
    }

    fn element_terms(&mut self, i: usize, tau: f64) -> ElementTerms {
        let lb = &mut *self.local_bases;
        let slot = match lb.tau.iter().position(|&t| t == tau) {
            Some(k) => k,
            None => {
                let k = lb.next;
                lb.next = (k + 1) % LOCAL_BASES;
                let phi =
                    self.start.mesh_angle + self.model.mesh_angle_ratio() * self.start.iv.dphi(tau);
                lb.basis[k].set(phi, self.model.max_harmonic_order());
                lb.tau[k] = tau;
                k
            }
        };
        let basis = &lb.basis[slot];
        let (k, e, b) = self.model.mesh_time_terms(i, basis);
        let m = &self.model.meshes()[i];
        // dΦ/dt of the nominal kinematics
        let phi_rate =
            self.model.mesh_angle_ratio() * (self.start.iv.w0 + self.start.iv.alpha * tau);
        ElementTerms {
            k,
            e,
            k_rate: m.mean_stiffness_n_m * m.stiffness.eval_derivative(basis) * phi_rate,
            e_rate: m.transmission_error.eval_derivative(basis) * phi_rate,
            b_drive: b,
            b_back: b,
            c: m.damping_n_s_m,
            k_mean: m.mean_stiffness_n_m,
        }
    }

    #[inline]
    fn apply_element_impulse(&self, i: usize, p1: f64, p2: f64, q: &mut [f64], v: &mut [f64]) {
        self.model.apply_mesh_impulse(i, p1, p2, q, v);
    }

    fn switching(&mut self, i: usize, mode: Mode, tau: f64, q: &[f64], v: &[f64]) -> (f64, Mode) {
        if tau != self.last_tau {
            // one mesh's time-only terms, not the whole excitation (same values)
            let phi =
                self.start.mesh_angle + self.model.mesh_angle_ratio() * self.start.iv.dphi(tau);
            if self.faults.is_empty() {
                return self
                    .model
                    .mesh_switching_at_angle(i, phi, self.basis, q, v, mode);
            }
        }
        self.excitation(tau);
        self.model.mesh_switching(i, self.exc, q, v, mode)
    }
}
