//! The equations of motion and the contact switching of the meshes.

use super::*;

impl Model {
    /// The equations of motion: accelerations `acc` of the state (q, v) under `exc` (built by
    /// [`Model::excitation_into`]). Writes mesh quantities into `mesh_out`. No allocation.
    pub fn accelerations(
        &self,
        exc: &Excitation,
        q: &[f64],
        v: &[f64],
        acc: &mut [f64],
        mesh_out: &mut MeshOutputs,
    ) {
        self.accelerations_padded::<false>(exc, q, v, acc, mesh_out, &[]);
    }

    /// [`Model::accelerations`] with every mesh held on the contact branch `frozen[i]`
    /// ([`MESH_BRANCH_OFF`], [`MESH_BRANCH_DRIVE`], [`MESH_BRANCH_BACK`]) whatever its
    /// deflection: the smooth extension of that branch past its switching surface (no force;
    /// or `k (δ ∓ b) + c δ̇` without the dead zone and the no-tension clip), as event location
    /// needs it (docs/solver.md). `mesh_out` still receives the natural quantities (the force
    /// with the dead zone and the clip), so [`mesh_branch`] of its forces is the natural
    /// branch.
    pub fn accelerations_frozen(
        &self,
        exc: &Excitation,
        q: &[f64],
        v: &[f64],
        acc: &mut [f64],
        mesh_out: &mut MeshOutputs,
        frozen: &[u8],
    ) {
        assert_eq!(frozen.len(), self.meshes.len(), "one branch per mesh");
        self.accelerations_padded::<true>(exc, q, v, acc, mesh_out, frozen);
    }

    #[inline(always)]
    fn accelerations_padded<const FROZEN: bool>(
        &self,
        exc: &Excitation,
        q: &[f64],
        v: &[f64],
        acc: &mut [f64],
        mesh_out: &mut MeshOutputs,
        frozen: &[u8],
    ) {
        let n = self.dof_count();
        if n >= SEGMENT_WIDTH {
            self.accelerations_of::<FROZEN>(exc, q, v, acc, mesh_out, frozen);
        } else {
            // the mesh windows are SEGMENT_WIDTH wide: pad a shorter state (on the stack)
            let (mut qp, mut vp, mut ap) = (
                [0.0; SEGMENT_WIDTH],
                [0.0; SEGMENT_WIDTH],
                [0.0; SEGMENT_WIDTH],
            );
            qp[..n].copy_from_slice(&q[..n]);
            vp[..n].copy_from_slice(&v[..n]);
            self.accelerations_of::<FROZEN>(exc, &qp, &vp, &mut ap, mesh_out, frozen);
            acc[..n].copy_from_slice(&ap[..n]);
        }
    }

    /// [`Model::accelerations`] on a state of at least `SEGMENT_WIDTH` entries (the first
    /// `dof_count()` are the DOFs, the rest zero).
    #[inline]
    fn accelerations_of<const FROZEN: bool>(
        &self,
        exc: &Excitation,
        q: &[f64],
        v: &[f64],
        acc: &mut [f64],
        mesh_out: &mut MeshOutputs,
        frozen: &[u8],
    ) {
        let n = self.dof_count();
        // time-only forces (load, unbalance, faults), then the linear supports
        acc[n..].fill(0.0);
        self.support_matrix
            .apply_negative_from(&exc.dof_force, q, v, &mut acc[..n]);
        if !self.mesh_preload.is_empty() {
            self.add_mesh_preload_forces(exc, q, acc);
        }
        self.add_mesh_forces_of::<FROZEN>(exc, q, v, acc, mesh_out, frozen);
        let w = exc.sun_speed_rad_s;
        let al = exc.sun_accel_rad_s2;
        // carrier-frame terms (planetary): Coriolis and centripetal, the stiffness of the
        // steady centrifugal pin loads turning with the carrier, and the centrifugal force of
        // the planets' nominal positions (docs/model.md §5a)
        let wc = self.ratios.carrier * w;
        if wc != 0.0 {
            self.add_frame_terms(wc, q, v, acc);
            for &(i, mc) in &self.centrifugal {
                acc[i] += wc * wc * mc;
            }
            // a torque-driven sun also balances the frame's linearized potential on the free
            // train's rigid-body rotation (TorqueDrive)
            if let Some(d) = &self.sun_drive {
                acc[d.sun_spin] += d.frame_torque(wc, exc.load_torque_n_m, q);
            }
        }
        // gyroscopic moments: I_d θ̈x + I_p Ω θ̇y = M_x, I_d θ̈y − I_p Ω θ̇x = M_y
        let (acc_n, v_n) = (&mut acc[..n], &v[..n]);
        for &(ix, iy, ip, ratio) in &self.gyro {
            let h = ip * ratio * w;
            debug_assert!(ix < n && iy < n);
            // SAFETY: `Model::new` asserts every gyroscopic index below `dof_count()` = n,
            // and both slices hold exactly n entries.
            unsafe {
                let (vx, vy) = (*v_n.get_unchecked(ix), *v_n.get_unchecked(iy));
                *acc_n.get_unchecked_mut(ix) -= h * vy;
                *acc_n.get_unchecked_mut(iy) += h * vx;
            }
        }
        for (a, im) in acc[..n].iter_mut().zip(&self.inv_mass) {
            *a *= im;
        }
        // flexible shafts: dense block forces and mass solve (crate::flex)
        if let Some(f) = &self.flex {
            f.apply(w, al, q, v, acc);
        }
        // nominal spin acceleration: the vibratory coordinate sees −θ̈_nominal
        if al != 0.0 {
            for (bi, &(ix, _)) in self.spin.iter().enumerate() {
                if let Some(ix) = ix {
                    acc[ix] -= self.bodies[bi].absolute_speed_ratio * al;
                }
            }
        }
    }

    /// The mesh part of [`Model::accelerations`]: adds each mesh's generalized force to `f`
    /// (force units, before the mass scaling) and writes the mesh outputs. Time-varying
    /// stiffness, backlash, damping only in contact, no tensile force. `q`, `v` and `f` hold at
    /// least `SEGMENT_WIDTH` entries.
    #[inline]
    pub fn add_mesh_forces(
        &self,
        exc: &Excitation,
        q: &[f64],
        v: &[f64],
        f: &mut [f64],
        mesh_out: &mut MeshOutputs,
    ) {
        self.add_mesh_forces_of::<false>(exc, q, v, f, mesh_out, &[]);
    }

    /// [`Model::add_mesh_forces`], the branches natural or (`FROZEN`) held at `frozen`.
    #[inline(always)]
    fn add_mesh_forces_of<const FROZEN: bool>(
        &self,
        exc: &Excitation,
        q: &[f64],
        v: &[f64],
        f: &mut [f64],
        mesh_out: &mut MeshOutputs,
        frozen: &[u8],
    ) {
        // the two helix halves of a herringbone mesh share their windows: one pass over the
        // state for both
        let segs = &self.mesh_segments;
        let end = self.mesh_window_end;
        assert!(
            q.len() >= end && v.len() >= end && f.len() >= end,
            "mesh windows inside the state"
        );
        let nm = self.meshes.len();
        assert!(
            segs.len() == nm
                && exc.mesh_stiffness_n_m.len() >= nm
                && exc.mesh_transmission_error_m.len() >= nm
                && exc.mesh_backlash_m.len() >= nm
                && mesh_out.force_n.len() >= nm
                && mesh_out.deflection_m.len() >= nm
                && mesh_out.stiffness_n_m.len() >= nm
                && mesh_out.contact.len() >= nm
                && (!FROZEN || frozen.len() >= nm),
            "one entry per mesh"
        );
        for &(i, pair) in &self.mesh_groups {
            // `Model::new` builds the groups with i (+ 1 for a pair) < nm; the fields are
            // private and not changed after construction
            debug_assert!(i + (pair as usize) < nm);
            if pair {
                // SAFETY: i + 1 < nm = segs.len() (construction, above)
                let (r, o) = unsafe { (segs.get_unchecked(i), segs.get_unchecked(i + 1)) };
                // SAFETY: `Model::new` groups only rows with equal windows as pairs, and every
                // window ends at or before `mesh_window_end`, checked against the three
                // lengths above.
                let [(dq1, dv1), (dq2, dv2)] = unsafe { r.dot2_pair_unchecked(o, q, v) };
                // SAFETY: i, i + 1 < nm and every per-mesh vector holds nm entries (checked
                // above).
                let (f1, f2) = unsafe {
                    (
                        self.force_of::<FROZEN>(i, exc, dq1, dv1, mesh_out, frozen),
                        self.force_of::<FROZEN>(i + 1, exc, dq2, dv2, mesh_out, frozen),
                    )
                };
                if f1 != 0.0 || f2 != 0.0 {
                    // SAFETY: as above.
                    unsafe { r.scatter_pair_unchecked(-f1, o, -f2, f) };
                }
            } else {
                // SAFETY: i < nm = segs.len() (construction, above)
                let r = unsafe { segs.get_unchecked(i) };
                // SAFETY: the window ends at or before `mesh_window_end` (checked above).
                let (dq, dv) = unsafe { r.dot2_unchecked(q, v) };
                // SAFETY: i < nm and every per-mesh vector holds nm entries (checked above).
                let force = unsafe { self.force_of::<FROZEN>(i, exc, dq, dv, mesh_out, frozen) };
                if force != 0.0 {
                    // SAFETY: as above.
                    unsafe { r.scatter_unchecked(-force, f) };
                }
            }
        }
    }

    /// Force of mesh `i` from its deflection functional `dq = r·q` and rate `dv = r·v`,
    /// written into `mesh_out` with the deflection, stiffness and contact state.
    ///
    /// # Safety
    /// `i < self.meshes.len()`, and the per-mesh vectors of `exc` (stiffness, transmission
    /// error, backlash) and of `mesh_out` hold at least `self.meshes.len()` entries.
    #[inline(always)]
    unsafe fn mesh_force(
        &self,
        i: usize,
        exc: &Excitation,
        dq: f64,
        dv: f64,
        mesh_out: &mut MeshOutputs,
    ) -> f64 {
        debug_assert!(i < self.meshes.len());
        // SAFETY: `i` is below every length involved (the caller's contract).
        unsafe {
            let k = *exc.mesh_stiffness_n_m.get_unchecked(i);
            let delta = dq + *exc.mesh_transmission_error_m.get_unchecked(i);
            let (g, state) = backlash(delta, *exc.mesh_backlash_m.get_unchecked(i));
            let c = self.meshes.get_unchecked(i).damping_n_s_m;
            let force = match state {
                ContactState::Separated => 0.0,
                ContactState::Drive => (k * g + c * dv).max(0.0),
                ContactState::Back => (k * g + c * dv).min(0.0),
            };
            *mesh_out.force_n.get_unchecked_mut(i) = force;
            *mesh_out.deflection_m.get_unchecked_mut(i) = delta;
            *mesh_out.stiffness_n_m.get_unchecked_mut(i) = k;
            *mesh_out.contact.get_unchecked_mut(i) = state;
            force
        }
    }

    /// The force of mesh `i`: natural, or (`FROZEN`) on the branch `frozen[i]`.
    ///
    /// # Safety
    /// As [`Model::mesh_force`], and with `FROZEN` also `i < frozen.len()`.
    #[inline(always)]
    unsafe fn force_of<const FROZEN: bool>(
        &self,
        i: usize,
        exc: &Excitation,
        dq: f64,
        dv: f64,
        mesh_out: &mut MeshOutputs,
        frozen: &[u8],
    ) -> f64 {
        // SAFETY: the caller's contract, passed on.
        unsafe {
            if FROZEN {
                self.mesh_force_frozen(i, exc, dq, dv, mesh_out, *frozen.get_unchecked(i))
            } else {
                self.mesh_force(i, exc, dq, dv, mesh_out)
            }
        }
    }

    /// [`Model::mesh_force`] with the mesh held on `branch`: writes the natural quantities
    /// into `mesh_out` and returns the force of the held branch, `0` or `k (δ ∓ b) + c δ̇`
    /// (the same expression as the natural one, so equal to it when the branches agree).
    ///
    /// # Safety
    /// As [`Model::mesh_force`].
    #[inline(always)]
    unsafe fn mesh_force_frozen(
        &self,
        i: usize,
        exc: &Excitation,
        dq: f64,
        dv: f64,
        mesh_out: &mut MeshOutputs,
        branch: u8,
    ) -> f64 {
        // SAFETY: the caller's contract, passed on.
        unsafe {
            // the natural quantities as `mesh_force` computes them (same expressions, so the
            // same bits), the terms loaded once
            let k = *exc.mesh_stiffness_n_m.get_unchecked(i);
            let delta = dq + *exc.mesh_transmission_error_m.get_unchecked(i);
            let b = *exc.mesh_backlash_m.get_unchecked(i);
            let c = self.meshes.get_unchecked(i).damping_n_s_m;
            let (g, state) = backlash(delta, b);
            let natural = match state {
                ContactState::Separated => 0.0,
                ContactState::Drive => (k * g + c * dv).max(0.0),
                ContactState::Back => (k * g + c * dv).min(0.0),
            };
            *mesh_out.force_n.get_unchecked_mut(i) = natural;
            *mesh_out.deflection_m.get_unchecked_mut(i) = delta;
            *mesh_out.stiffness_n_m.get_unchecked_mut(i) = k;
            *mesh_out.contact.get_unchecked_mut(i) = state;
            match branch {
                MESH_BRANCH_DRIVE => k * (delta - b) + c * dv,
                MESH_BRANCH_BACK => k * (delta + b) + c * dv,
                _ => 0.0,
            }
        }
    }

    /// Switching function of mesh `i` out of `branch` at the state `(q, v)` under `exc`
    /// (positive while the mesh stays on `branch`), and the natural branch there. With
    /// `δ` the deflection, `b` the backlash, `k`, `c` stiffness and damping and `k̄` the mean
    /// stiffness, the drive branch holds while `g_D = min(δ − b, (k (δ − b) + c r·q̇) / k̄) > 0`
    /// (flank contact and a compressive force), the back branch while
    /// `g_B = min(−δ − b, −(k (δ + b) + c r·q̇) / k̄) > 0`, the force-free branch while
    /// `−max(g_D, g_B) ≥ 0`. Both parts are continuous in time along a trajectory: the first
    /// is the contact onset (where the force jumps by `c r·q̇`), the second the no-tension
    /// clip (a kink). Units: metres.
    pub fn mesh_switching(
        &self,
        i: usize,
        exc: &Excitation,
        q: &[f64],
        v: &[f64],
        branch: u8,
    ) -> (f64, u8) {
        self.switching_of(
            i,
            (
                exc.mesh_stiffness_n_m[i],
                exc.mesh_transmission_error_m[i],
                exc.mesh_backlash_m[i],
            ),
            q,
            v,
            branch,
        )
    }

    /// [`Model::mesh_switching`] at the mesh angle `mesh_angle` without building a whole
    /// [`Excitation`]: only mesh `i`'s stiffness and transmission error are evaluated (the
    /// same expressions as [`Model::fill_time_terms`], so the same values) for an excitation
    /// without modifiers ([`Healthy`]): a caller with faults uses [`Model::mesh_switching`]
    /// (their modifiers need the whole excitation).
    pub fn mesh_switching_at_angle(
        &self,
        i: usize,
        mesh_angle: f64,
        basis: &mut HarmonicBasis,
        q: &[f64],
        v: &[f64],
        branch: u8,
    ) -> (f64, u8) {
        let m = &self.meshes[i];
        basis.set(mesh_angle, self.max_order);
        let k = m.mean_stiffness_n_m * (1.0 + m.stiffness.eval(basis)) * 1.0;
        let e = m.transmission_error.eval(basis) + 0.0;
        let b = m.backlash_m + 0.0;
        self.switching_of(i, (k, e, b), q, v, branch)
    }

    /// The switching function of mesh `i` on `branch` with its stiffness, transmission
    /// error and backlash `(k, e, b)` at the instant, and its natural branch.
    #[inline]
    fn switching_of(
        &self,
        i: usize,
        (k, e, b): (f64, f64, f64),
        q: &[f64],
        v: &[f64],
        branch: u8,
    ) -> (f64, u8) {
        let m = &self.meshes[i];
        let (dq, dv) = (m.row.dot(q), m.row.dot(v));
        let delta = dq + e;
        let c = m.damping_n_s_m;
        let inv_k = 1.0 / m.mean_stiffness_n_m;
        let gd = (delta - b).min((k * (delta - b) + c * dv) * inv_k);
        let gb = (-delta - b).min(-(k * (delta + b) + c * dv) * inv_k);
        let natural = if gd > 0.0 {
            MESH_BRANCH_DRIVE
        } else if gb > 0.0 {
            MESH_BRANCH_BACK
        } else {
            MESH_BRANCH_OFF
        };
        let g = match branch {
            MESH_BRANCH_DRIVE => gd,
            MESH_BRANCH_BACK => gb,
            _ => -gd.max(gb),
        };
        (g, natural)
    }

    /// The linear part of [`Model::accelerations_frozen`]: `out = J_q x + J_v y`, the
    /// accelerations of the displacement `x` and velocity `y` through the supports, the meshes
    /// held on `frozen` (stiffness `k(t)` of `exc`, damping) and the carrier-frame and
    /// gyroscopic terms, without the time-only forces (`zero`: a zero vector of the DOFs).
    /// The right-hand side on held branches is this plus terms of time alone, so
    /// `accelerations_frozen(q + x, v + y) − accelerations_frozen(q, v)` equals it to
    /// round-off. Rigid models (diagonal mass matrix).
    pub fn linear_accelerations(
        &self,
        exc: &Excitation,
        x: &[f64],
        y: &[f64],
        out: &mut [f64],
        frozen: &[u8],
        zero: &[f64],
    ) {
        let (w, stiffness) = (exc.sun_speed_rad_s, &exc.mesh_stiffness_n_m);
        let n = self.dof_count();
        let acc = &mut out[..n];
        self.support_matrix.apply_negative_from(zero, x, y, acc);
        self.add_mesh_preload_forces(exc, x, acc);
        for (i, m) in self.meshes.iter().enumerate() {
            if frozen[i] == MESH_BRANCH_DRIVE || frozen[i] == MESH_BRANCH_BACK {
                let f = stiffness[i] * m.row.dot(x) + m.damping_n_s_m * m.row.dot(y);
                for (c, &k) in m.row.coef[..m.row.len].iter().zip(&m.row.idx) {
                    acc[k as usize] -= c * f;
                }
            }
        }
        let wc = self.ratios.carrier * w;
        if wc != 0.0 {
            self.add_frame_terms(wc, x, y, acc);
            if let Some(d) = &self.sun_drive {
                acc[d.sun_spin] += d.frame_torque(wc, exc.load_torque_n_m, x);
            }
        }
        for &(ix, iy, ip, ratio) in &self.gyro {
            let h = ip * ratio * w;
            let (vx, vy) = (y[ix], y[iy]);
            acc[ix] -= h * vy;
            acc[iy] += h * vx;
        }
        for (a, im) in acc.iter_mut().zip(&self.inv_mass) {
            *a *= im;
        }
    }

    /// The geometric stiffness forces of the mesh forces at the operating point's mean mesh
    /// force `F̄ = T / (N · halves · arm · cos β_b)` (planetary arrangement), `−F̄ G q`,
    /// added to `f` (force units; docs/model.md §5a).
    #[inline(never)]
    pub(super) fn add_mesh_preload_forces(&self, exc: &Excitation, q: &[f64], f: &mut [f64]) {
        if self.mesh_preload.is_empty() {
            return;
        }
        let f_bar = exc.load_torque_n_m * self.mesh_force_per_torque;
        for pair in &self.mesh_preload {
            pair.scatter(-f_bar * pair.c * pair.projection(q), f);
        }
    }

    /// The carrier-frame forces linear in the state (planetary, carrier speed `wc`), added to
    /// `f` (force units): Coriolis `−2 m Ω_c ẑ × u̇` and centripetal `m Ω_c² u` on the
    /// translations in the frame, and on the carrier's spin `−Ω_c² Σ m_p |C_n|² θ_c`, the
    /// steady centrifugal pin loads turning with the carrier, which cancels the centripetal
    /// torque of the planets following a rigid carrier rotation (docs/model.md §5a).
    #[inline]
    pub(super) fn add_frame_terms(&self, wc: f64, q: &[f64], v: &[f64], f: &mut [f64]) {
        for &(ix, iy) in &self.frame_xy {
            let m = self.mass[ix];
            f[ix] += m * (2.0 * wc * v[iy] + wc * wc * q[ix]);
            f[iy] += m * (-2.0 * wc * v[ix] + wc * wc * q[iy]);
        }
        if let Some((ic, k)) = self.pin_load_stiffness {
            f[ic] -= wc * wc * k * q[ic];
        }
    }

    /// The name of each support row's force ([`Model::support_forces`]), with its unit:
    /// `<support>_<axis>_n` for a force, `<support>_<axis>_n_m` for a moment. Planet bearings
    /// use the planet's axes (`radial`, `tangential`, `axial`, `tilt_radial`,
    /// `tilt_tangential`), the other supports the frame's (`x`, `y`, `z`, `rx`, `ry`, `rz`).
    pub fn support_force_names(&self) -> Vec<String> {
        let mut names = vec![String::new(); self.support_rows.len()];
        for s in &self.supports {
            let bearing = s.name.contains("_bearing_");
            for (k, label) in s.row_labels.iter().enumerate() {
                let axis = match (bearing, *label) {
                    (true, "x") => "radial",
                    (true, "y") => "tangential",
                    (true, "z") => "axial",
                    (true, "rx") => "tilt_radial",
                    (true, "ry") => "tilt_tangential",
                    (_, other) => other,
                };
                let unit = if label.starts_with('r') { "n_m" } else { "n" };
                names[s.first_row + k] = format!("{}_{axis}_{unit}", s.name);
            }
        }
        names
    }

    /// The force (or moment) each support row carries at the state `(q, v)`, `k r·q + c r·q̇`
    /// along its axis [N, N m]: the load the body puts on its support (the support pushes
    /// back with the opposite), e.g. a planet bearing's radial load, positive outward, in the
    /// planet's axes. Names in [`Model::support_force_names`]. No allocation.
    pub fn support_forces(&self, q: &[f64], v: &[f64], out: &mut [f64]) {
        for (o, s) in out.iter_mut().zip(&self.support_rows) {
            *o = s.force(q, v);
        }
    }

    /// The mobility `W_ij = r_i M⁻¹ r_jᵀ` of meshes `i` and `j` (the acceleration of mesh
    /// `i`'s deflection per unit force of mesh `j`, which acts on the bodies as `−r_jᵀ F_j`);
    /// `None` with flexible shafts (no diagonal mass matrix). Local contact corrections
    /// (`solver::EventRk`, docs/solver.md) use it.
    pub fn mesh_mobility(&self, i: usize, j: usize) -> Option<f64> {
        let nm = self.meshes.len();
        self.mesh_mobility.get(i * nm + j).copied()
    }

    /// The other helix half of mesh `i` (the mesh evaluated in one pass with it, on the same
    /// two body windows), if any.
    pub fn mesh_partner(&self, i: usize) -> Option<usize> {
        self.mesh_groups
            .iter()
            .find_map(|&(f, pair)| match (pair, i) {
                (true, x) if x == f => Some(f + 1),
                (true, x) if x == f + 1 => Some(f),
                _ => None,
            })
    }

    /// Whether the local contact correction can apply: a diagonal mass matrix (no flexible
    /// shafts). It also needs an excitation without modifiers (no faults: their mesh
    /// modifiers need the whole excitation), which the caller checks.
    pub fn supports_local_contact_correction(&self) -> bool {
        !self.mesh_mobility.is_empty()
    }

    /// Mesh `i`'s stiffness `k(t)`, transmission error `e(t)` and backlash at the mesh-angle
    /// basis `basis` (the same expressions as [`Model::fill_time_terms`] without faults).
    pub fn mesh_time_terms(&self, i: usize, basis: &HarmonicBasis) -> (f64, f64, f64) {
        let m = &self.meshes[i];
        let k = m.mean_stiffness_n_m * (1.0 + m.stiffness.eval(basis)) * 1.0;
        let e = m.transmission_error.eval(basis) + 0.0;
        (k, e, m.backlash_m + 0.0)
    }

    /// Adds to `(q, v)` the response of the bodies of mesh `i` to its force impulses
    /// `p1 = ∫ F dt` and `p2 = ∫ (t_end − t) F dt`: `q −= M⁻¹ r_iᵀ p2`, `v −= M⁻¹ r_iᵀ p1`
    /// (the mesh force acts as `−r_iᵀ F`). Rigid models (diagonal mass matrix).
    pub fn apply_mesh_impulse(&self, i: usize, p1: f64, p2: f64, q: &mut [f64], v: &mut [f64]) {
        let r = &self.meshes[i].row;
        for (c, &k) in r.coef[..r.len].iter().zip(&r.idx) {
            let w = c * self.inv_mass[k as usize];
            q[k as usize] -= w * p2;
            v[k as usize] -= w * p1;
        }
    }
}
