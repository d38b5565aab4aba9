//! The time-only excitation terms: the nominal operating point, the unbalance forces, the
//! mesh series and the generalized forces, with the hooks through which time-varying
//! modifiers (the fault models of [`crate::faults`]) act on them.

use super::*;

/// The nominal operating point at one instant: the time-only inputs of an [`Excitation`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NominalPoint {
    /// Time [s].
    pub time_s: f64,
    /// Nominal sun speed [rad/s].
    pub sun_speed_rad_s: f64,
    /// Nominal sun acceleration [rad/s²].
    pub sun_accel_rad_s2: f64,
    /// Load torque [N m].
    pub load_torque_n_m: f64,
    /// Mesh angle Φ (wrapped) [rad].
    pub mesh_angle_rad: f64,
}

/// Time-varying modifiers of an excitation: they write its hooks (per-mesh stiffness factor,
/// extra transmission error and backlash change, extra generalized forces) from its time and
/// nominal angles, before the derived terms are computed. The fault models
/// ([`crate::faults::FaultSet`]) are one; [`Healthy`] is the gearbox without any.
pub trait ExcitationHooks {
    /// Writes the hooks of `exc` (leaving them at their healthy values when inactive).
    fn apply(&self, exc: &mut Excitation);
}

/// No modifiers: the hooks stay at their healthy values.
#[derive(Debug, Clone, Copy, Default)]
pub struct Healthy;

impl ExcitationHooks for Healthy {
    #[inline(always)]
    fn apply(&self, _exc: &mut Excitation) {}
}

impl Model {
    /// Builds the excitation at the nominal point `at` with the nominal body angles
    /// `body_angles` (wrapped, relative to the frame): the mesh-angle basis and every
    /// time-only term ([`Model::fill_time_terms`]) with the modifiers `hooks`. The one way to
    /// build an [`Excitation`].
    pub fn excitation_into(
        &self,
        exc: &mut Excitation,
        at: &NominalPoint,
        body_angles: &[f64],
        hooks: &impl ExcitationHooks,
    ) {
        self.set_nominal(exc, at, body_angles);
        exc.basis.set(at.mesh_angle_rad, self.max_order);
        self.fill_time_terms(exc, hooks);
    }

    /// [`Model::excitation_into`] with the sin/cos of the angles given: `mesh_sin_cos` of
    /// `at.mesh_angle_rad` and `body_sin_cos(i)` of `body_angles[i]` (asked only for the
    /// bodies with unbalance), e.g. by angle addition from the sample start (the simulation's
    /// stage times). Equal to [`Model::excitation_into`] to the round-off of the given values.
    pub fn excitation_into_with_sin_cos(
        &self,
        exc: &mut Excitation,
        at: &NominalPoint,
        mesh_sin_cos: (f64, f64),
        body_angles: &[f64],
        body_sin_cos: impl Fn(usize) -> (f64, f64),
        hooks: &impl ExcitationHooks,
    ) {
        self.set_nominal(exc, at, body_angles);
        exc.basis
            .set_sin_cos(mesh_sin_cos.0, mesh_sin_cos.1, self.max_order);
        self.fill_time_terms_with(exc, |bi, _| body_sin_cos(bi), hooks);
    }

    #[inline(always)]
    fn set_nominal(&self, exc: &mut Excitation, at: &NominalPoint, body_angles: &[f64]) {
        exc.time_s = at.time_s;
        exc.sun_speed_rad_s = at.sun_speed_rad_s;
        exc.sun_accel_rad_s2 = at.sun_accel_rad_s2;
        exc.load_torque_n_m = at.load_torque_n_m;
        exc.mesh_angle_rad = at.mesh_angle_rad;
        exc.body_angle_rad.copy_from_slice(body_angles);
    }

    /// Computes the time-only terms of `exc` from its time, speed, acceleration, load and
    /// angles, once per distinct stage time rather than in every right-hand side:
    /// - the unbalance forces `U [ω² cos φ + ω̇ sin φ, ω² sin φ − ω̇ cos φ]` at each body's
    ///   nominal angle plus its unbalance phase (bodies at the same nominal angle, the
    ///   planets, share one `sin_cos`);
    /// - the modifiers `hooks` ([`ExcitationHooks`], e.g. the fault models);
    /// - per mesh, k(t) = k0 [1 + Σ ε_j sin(·)] × fault factor, e(t) + fault TE and the
    ///   backlash with its fault change;
    /// - the generalized force of the load torque, the unbalance and the fault forces.
    pub fn fill_time_terms(&self, exc: &mut Excitation, hooks: &impl ExcitationHooks) {
        let mut last = f64::NAN;
        let mut sc = (0.0, 1.0);
        self.fill_time_terms_with(
            exc,
            |_, ang| {
                if ang != last {
                    sc = ang.sin_cos();
                    last = ang;
                }
                sc
            },
            hooks,
        );
    }

    /// [`Model::fill_time_terms`] with `sin_cos(body, angle)` giving the sin/cos of each
    /// unbalanced body's nominal angle.
    #[inline]
    fn fill_time_terms_with(
        &self,
        exc: &mut Excitation,
        mut sin_cos: impl FnMut(usize, f64) -> (f64, f64),
        hooks: &impl ExcitationHooks,
    ) {
        let w = exc.sun_speed_rad_s;
        let al = exc.sun_accel_rad_s2;
        for (bi, b) in self.bodies.iter().enumerate() {
            if b.unbalance_kg_m == 0.0 {
                exc.unbalance_force_n[bi] = [0.0, 0.0];
                continue;
            }
            let (s0, c0) = sin_cos(bi, exc.body_angle_rad[bi]);
            let (sp, cp) = b.unbalance_phase_sin_cos;
            let (s, c) = (s0 * cp + c0 * sp, c0 * cp - s0 * sp);
            let wb = b.frame_speed_ratio * w;
            let ab = b.frame_speed_ratio * al;
            exc.unbalance_force_n[bi] = [
                b.unbalance_kg_m * (wb * wb * c + ab * s),
                b.unbalance_kg_m * (wb * wb * s - ab * c),
            ];
        }
        // fault models act inside the dynamics, at every stage time
        hooks.apply(exc);
        self.mesh_series.fill(exc);
        let f = &mut exc.dof_force;
        if exc.extra_force_active {
            f.copy_from_slice(&exc.dof_extra_force);
        } else {
            f.fill(0.0);
        }
        if let Some(ix) = self.output_spin {
            f[ix] += self.output_sign * exc.load_torque_n_m;
        }
        if let Some(d) = &self.sun_drive {
            f[d.sun_spin] += d.torque(exc.load_torque_n_m, exc.sun_accel_rad_s2);
        }
        for (b, u) in self.bodies.iter().zip(&exc.unbalance_force_n) {
            if b.unbalance_kg_m == 0.0 {
                continue;
            }
            if let Some(ix) = b.dof_index[0] {
                f[ix] += u[0];
            }
            if let Some(iy) = b.dof_index[1] {
                f[iy] += u[1];
            }
        }
        // a planet riding on its pin passes its unbalance force on to the carrier
        for (bi, [rx, ry]) in &self.riding_centre_rows {
            let u = exc.unbalance_force_n[*bi];
            if self.bodies[*bi].unbalance_kg_m != 0.0 {
                if self.bodies[*bi].dof_index[0].is_none() {
                    rx.scatter(u[0], f);
                }
                if self.bodies[*bi].dof_index[1].is_none() {
                    ry.scatter(u[1], f);
                }
            }
        }
    }

    /// A fresh excitation buffer.
    pub fn new_excitation(&self) -> Excitation {
        Excitation {
            time_s: 0.0,
            sun_speed_rad_s: 0.0,
            sun_accel_rad_s2: 0.0,
            load_torque_n_m: 0.0,
            mesh_angle_rad: 0.0,
            basis: HarmonicBasis::new(0.0, 0),
            body_angle_rad: vec![0.0; self.bodies.len()],
            unbalance_force_n: vec![[0.0; 2]; self.bodies.len()],
            mesh_stiffness_factor: vec![1.0; self.meshes.len()],
            mesh_extra_te_m: vec![0.0; self.meshes.len()],
            mesh_backlash_change_m: vec![0.0; self.meshes.len()],
            dof_extra_force: vec![0.0; self.mass.len()],
            extra_force_active: false,
            mesh_stiffness_n_m: self.meshes.iter().map(|m| m.mean_stiffness_n_m).collect(),
            mesh_transmission_error_m: vec![0.0; self.meshes.len()],
            mesh_backlash_m: self.meshes.iter().map(|m| m.backlash_m).collect(),
            dof_force: vec![0.0; self.mass.len()],
        }
    }

    /// Mesh frequency of the nominal kinematics per unit sun speed [rad of mesh angle per rad].
    pub fn mesh_angle_ratio(&self) -> f64 {
        self.config.gears.sun_teeth as f64 * (self.ratios.sun - self.ratios.carrier)
    }
}
