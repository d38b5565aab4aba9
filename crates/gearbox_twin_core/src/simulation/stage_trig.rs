//! sin/cos of the nominal angles at the stage times of one sample interval, by angle
//! addition instead of `sin_cos` per stage (docs/solver.md, "How the right-hand side is
//! evaluated").
//!
//! Within a sample interval every nominal angle the excitation needs (the mesh angle Φ and
//! the spin angle of each body that carries unbalance) is `θ0 + r · Δφ(τ)`, with the sun's
//! angle increment `Δφ(τ) = ω0 τ + α τ²/2` and a fixed ratio `r` per angle. So
//! `sin/cos(θ0 + r Δφ)` follow from `sin/cos(θ0)` (once per sample) and `sin/cos(r Δφ)`,
//! which at steady speed take the same few values every sample: they are cached, keyed on
//! the exact `Δφ` (a miss, e.g. during a speed ramp, computes them). The start values of the
//! next sample are those of this one turned by `r Δφ(T)`; they are carried over while the
//! next sample starts at exactly the angles they were made for, and recomputed directly every
//! [`RESYNC_SAMPLES`] samples so that the round-off of the repeated rotations stays below
//! ~1e-14. Angle wrapping (`geometry::wrap_tau`) does not matter: sin/cos are periodic and
//! the cache keys are increments, not angles.

use crate::model::Model;

/// Samples between direct `sin_cos` of the sample-start angles (the rotation carried over
/// the samples in between gains at most a few ulp per sample).
pub const RESYNC_SAMPLES: u32 = 64;

/// Slots of the direct-mapped rotation cache (a power of two).
const SLOTS: usize = 32;

/// Marks a body without unbalance in [`StageTrig::body_group`].
const NONE: usize = usize::MAX;

/// The sin/cos of the nominal angles at the stage times; see the module docs.
#[derive(Debug, Clone)]
pub struct StageTrig {
    /// Ratio of each channel's angle to the sun's increment: channel 0 the mesh angle, the
    /// others the distinct `frame_speed_ratio` of the bodies with unbalance.
    ratio: Vec<f64>,
    /// Channel of each body with unbalance ([`NONE`] for the others).
    body_channel: Vec<usize>,
    /// Group of each body with unbalance ([`NONE`] for the others): the bodies of one group
    /// share channel and sample-start angle (the planets), so their values.
    body_group: Vec<usize>,
    /// Channel of each group (the first `groups` entries are in use).
    group_channel: Vec<usize>,
    /// Groups in use, as set by the last direct computation of the start values.
    groups: usize,
    /// Cache keys: the `Δφ` of each slot (NaN when empty).
    key: [f64; SLOTS],
    /// `sin/cos(ratio[k] · key[s])` at `s * ratio.len() + k`.
    rot: Vec<(f64, f64)>,
    /// sin/cos of the sample-start mesh angle.
    start_mesh: (f64, f64),
    /// sin/cos of each group's sample-start angle.
    start_group: Vec<(f64, f64)>,
    /// sin/cos at the last stage: the mesh angle.
    mesh: (f64, f64),
    /// sin/cos at the last stage: each group's angle.
    group: Vec<(f64, f64)>,
    /// Whether the carried start values are set.
    carry_valid: bool,
    /// The mesh angle the carried values belong to.
    carry_mesh_angle: f64,
    /// The body angles the carried values belong to.
    carry_body_angle: Vec<f64>,
    /// Carried start values of the next sample: mesh angle.
    carry_mesh: (f64, f64),
    /// Carried start values of the next sample: groups.
    carry_group: Vec<(f64, f64)>,
    /// Samples since the last direct computation of the start values.
    since_sync: u32,
}

#[inline(always)]
fn turn((s0, c0): (f64, f64), (s, c): (f64, f64)) -> (f64, f64) {
    (s0 * c + c0 * s, c0 * c - s0 * s)
}

impl StageTrig {
    /// Empty state for `model` (its ratios and unbalanced bodies).
    pub fn new(model: &Model) -> StageTrig {
        let mut ratio = vec![model.mesh_angle_ratio()];
        let body_channel: Vec<usize> = model
            .bodies()
            .iter()
            .map(|b| {
                if b.unbalance_kg_m == 0.0 {
                    return NONE;
                }
                match ratio.iter().skip(1).position(|r| *r == b.frame_speed_ratio) {
                    Some(k) => k + 1,
                    None => {
                        ratio.push(b.frame_speed_ratio);
                        ratio.len() - 1
                    }
                }
            })
            .collect();
        let (nb, na) = (
            body_channel.len(),
            body_channel.iter().filter(|c| **c != NONE).count(),
        );
        StageTrig {
            rot: vec![(0.0, 1.0); SLOTS * ratio.len()],
            ratio,
            body_group: vec![NONE; nb],
            body_channel,
            group_channel: vec![0; na],
            groups: 0,
            key: [f64::NAN; SLOTS],
            start_mesh: (0.0, 1.0),
            start_group: vec![(0.0, 1.0); na],
            mesh: (0.0, 1.0),
            group: vec![(0.0, 1.0); na],
            carry_valid: false,
            carry_mesh_angle: f64::NAN,
            carry_body_angle: vec![f64::NAN; nb],
            carry_mesh: (0.0, 1.0),
            carry_group: vec![(0.0, 1.0); na],
            since_sync: 0,
        }
    }

    /// Starts a sample interval at the nominal angles `mesh0`, `angles0`: the carried values
    /// when they belong to exactly these angles (and the last direct computation is less
    /// than [`RESYNC_SAMPLES`] samples old), else `sin_cos` of the angles.
    pub fn begin_sample(&mut self, mesh0: f64, angles0: &[f64]) {
        if self.carry_valid
            && self.since_sync < RESYNC_SAMPLES
            && self.carry_mesh_angle == mesh0
            && self.carry_body_angle.as_slice() == angles0
        {
            // the groups stay: bodies of one channel at one angle stay together
            self.since_sync += 1;
            self.start_mesh = self.carry_mesh;
            self.start_group.copy_from_slice(&self.carry_group);
            return;
        }
        self.since_sync = 0;
        self.start_mesh = mesh0.sin_cos();
        self.groups = 0;
        for bi in 0..self.body_channel.len() {
            let ch = self.body_channel[bi];
            if ch == NONE {
                continue;
            }
            // an earlier body of the same channel at the same angle: its group
            let earlier = (0..bi).find(|&e| {
                self.body_channel[e] == ch
                    && angles0[e] == angles0[bi]
                    && self.body_group[e] != NONE
            });
            self.body_group[bi] = match earlier {
                Some(e) => self.body_group[e],
                None => {
                    let g = self.groups;
                    self.group_channel[g] = ch;
                    self.start_group[g] = angles0[bi].sin_cos();
                    self.groups += 1;
                    g
                }
            };
        }
    }

    /// The cache slot of the rotations by `dphi`, filled on a miss.
    #[inline]
    fn slot(&mut self, dphi: f64) -> usize {
        let bits = dphi.to_bits();
        let h = (bits ^ (bits >> 31)).wrapping_mul(0x9E37_79B9_7F4A_7C15);
        let s = (h >> (64 - SLOTS.trailing_zeros())) as usize;
        if self.key[s].to_bits() != bits {
            self.key[s] = dphi;
            let n = self.ratio.len();
            for (r, k) in self.rot[s * n..(s + 1) * n].iter_mut().zip(&self.ratio) {
                *r = (k * dphi).sin_cos();
            }
        }
        s
    }

    /// Turns the start values by the rotations of `dphi` into `(mesh, groups)`.
    #[inline(always)]
    fn turned(&mut self, dphi: f64, end: bool) {
        let s = self.slot(dphi);
        let n = self.ratio.len();
        let rot = &self.rot[s * n..(s + 1) * n];
        let (mesh, group) = if end {
            (&mut self.carry_mesh, &mut self.carry_group)
        } else {
            (&mut self.mesh, &mut self.group)
        };
        *mesh = turn(self.start_mesh, rot[0]);
        for ((g, s0), ch) in group
            .iter_mut()
            .zip(&self.start_group)
            .zip(&self.group_channel)
            .take(self.groups)
        {
            *g = turn(*s0, rot[*ch]);
        }
    }

    /// sin/cos of the angles `θ0 + r · dphi`, `dphi` being the sun's angle increment since
    /// the sample start; read them with [`StageTrig::mesh`] and [`StageTrig::body`].
    #[inline]
    pub fn stage(&mut self, dphi: f64) {
        self.turned(dphi, false);
    }

    /// sin/cos of the mesh angle at the last [`StageTrig::stage`].
    #[inline(always)]
    pub fn mesh(&self) -> (f64, f64) {
        self.mesh
    }

    /// sin/cos of body `bi`'s angle at the last [`StageTrig::stage`] (bodies with
    /// unbalance only).
    #[inline(always)]
    pub fn body(&self, bi: usize) -> (f64, f64) {
        self.group[self.body_group[bi]]
    }

    /// Ends the sample interval whose nominal angles advance by `r · dphi_end` to the
    /// (wrapped) `mesh_end`, `angles_end`: carries their sin/cos to the next
    /// [`StageTrig::begin_sample`].
    pub fn end_sample(&mut self, dphi_end: f64, mesh_end: f64, angles_end: &[f64]) {
        self.turned(dphi_end, true);
        self.carry_mesh_angle = mesh_end;
        self.carry_body_angle.copy_from_slice(angles_end);
        self.carry_valid = true;
    }
}

#[cfg(test)]
mod tests {
    use super::super::{Interval, IntervalStart, excitation_at};
    use super::*;
    use crate::config::GearboxConfig;
    use crate::geometry::Arrangement;
    use crate::geometry::wrap_tau;
    use crate::model::{Excitation, Healthy};

    /// `cfg` with unbalance on the sun, every planet (each its own phase) and the ring.
    fn unbalanced(mut cfg: GearboxConfig) -> GearboxConfig {
        let u = &mut cfg.unbalance;
        u.sun.multiple_of_permissible = 3.0;
        u.sun.phase_deg = 17.0;
        u.ring.multiple_of_permissible = 2.0;
        u.ring.phase_deg = -40.0;
        for (i, p) in u.planets.iter_mut().enumerate() {
            p.multiple_of_permissible = 1.0 + i as f64;
            p.phase_deg = 30.0 * i as f64;
        }
        cfg
    }

    /// The largest difference of the mesh-angle basis and of the unbalance forces (relative
    /// to the largest force) between two excitations of one stage; the generalized forces and
    /// the mesh stiffnesses are asserted equal to 1e-12.
    fn stage_difference(via: &Excitation, direct: &Excitation) -> (f64, f64) {
        let mut basis = 0.0_f64;
        for j in 0..=crate::mesh::MAX_HARMONICS {
            basis = basis
                .max((via.basis.sin[j] - direct.basis.sin[j]).abs())
                .max((via.basis.cos[j] - direct.basis.cos[j]).abs());
        }
        let scale = direct
            .unbalance_force_n
            .iter()
            .map(|f| f[0].hypot(f[1]))
            .fold(0.0, f64::max);
        assert!(scale > 0.0);
        let mut force = 0.0_f64;
        for (a, b) in via.unbalance_force_n.iter().zip(&direct.unbalance_force_n) {
            force = force
                .max((a[0] - b[0]).abs() / scale)
                .max((a[1] - b[1]).abs() / scale);
        }
        for (a, b) in via.dof_force.iter().zip(&direct.dof_force) {
            assert!((a - b).abs() <= 1e-12 * (scale + 9840.0), "{a} vs {b}");
        }
        assert_eq!(
            via.mesh_stiffness_n_m.len(),
            direct.mesh_stiffness_n_m.len()
        );
        for (a, b) in via
            .mesh_stiffness_n_m
            .iter()
            .zip(&direct.mesh_stiffness_n_m)
        {
            assert!((a - b).abs() <= 1e-12 * b.abs(), "{a} vs {b}");
        }
        (basis, force)
    }

    /// The excitation with the stage sin/cos by angle addition and the carried start values
    /// ([`StageTrig`]) equals the direct one (`sin_cos` of every stage angle, the definition)
    /// to 1e-12: the mesh-angle basis of every order, each body's unbalance force (relative
    /// to the largest) and the generalized forces, over samples at steady speed (cache hits,
    /// carried starts across [`RESYNC_SAMPLES`]) and through a speed ramp up and down (cache
    /// misses every sample), with the stage times of Kutta–Merson at one step per sample and
    /// of four RK4 steps, in the star and the planetary arrangement (rotating carrier) with
    /// unbalance on the sun, every planet and the ring; the angles advance and wrap as in
    /// `Simulation::advance`.
    #[test]
    fn stage_trig_equals_direct_sin_cos_at_steady_speed_and_over_a_ramp() {
        let star = GearboxConfig::embedded_default();
        let mut planetary = star.clone();
        planetary.gears.arrangement = Arrangement::Planetary;
        for cfg in [star, planetary] {
            let cfg = unbalanced(cfg);
            let model = Model::from_config(&cfg).unwrap();
            let unbalanced = model
                .bodies()
                .iter()
                .filter(|b| b.unbalance_kg_m != 0.0)
                .count();
            assert!(unbalanced >= 3, "sun, planets and ring unbalanced");
            let mut trig = StageTrig::new(&model);
            let (mut via, mut direct) = (model.new_excitation(), model.new_excitation());
            let nb = model.bodies().len();
            let (mut scratch, mut end) = (vec![0.0; nb], vec![0.0; nb]);
            let dt = 1.0 / 51_200.0;
            let mut mesh = 1.234;
            let mut angles: Vec<f64> = (0..nb).map(|i| wrap_tau(0.3 * i as f64)).collect();
            let mut speed = 942.0;
            let (mut worst_basis, mut worst_force) = (0.0_f64, 0.0_f64);
            for k in 0..4000_usize {
                // steady, ramp up, steady, ramp down, steady
                let alpha = match k {
                    1000..1500 => 2.0e3,
                    2500..3000 => -3.0e3,
                    _ => 0.0,
                };
                let iv = Interval {
                    w0: speed,
                    alpha,
                    t0: 9840.0,
                    tdot: 0.0,
                };
                let taus: Vec<f64> = if k % 7 == 3 {
                    let h = dt / 4.0;
                    (0..4)
                        .flat_map(|s| [0.0, 0.5, 1.0].map(|c| s as f64 * h + c * h))
                        .collect()
                } else {
                    vec![0.0, dt / 3.0, dt / 2.0, dt]
                };
                let start = IntervalStart {
                    iv,
                    time_s: k as f64 * dt,
                    mesh_angle: mesh,
                    angles: &angles,
                };
                trig.begin_sample(mesh, &angles);
                for tau in taus {
                    excitation_at(
                        &model,
                        &Healthy,
                        &mut via,
                        &mut scratch,
                        &start,
                        tau,
                        Some(&mut trig),
                    );
                    excitation_at(
                        &model,
                        &Healthy,
                        &mut direct,
                        &mut scratch,
                        &start,
                        tau,
                        None,
                    );
                    let (b, f) = stage_difference(&via, &direct);
                    worst_basis = worst_basis.max(b);
                    worst_force = worst_force.max(f);
                }
                // the interval end as Simulation::advance has it
                let dphi = iv.dphi(dt);
                let mesh_end = wrap_tau(mesh + model.mesh_angle_ratio() * dphi);
                for ((e, a), b) in end.iter_mut().zip(&angles).zip(model.bodies()) {
                    *e = wrap_tau(a + b.frame_speed_ratio * dphi);
                }
                trig.end_sample(dphi, mesh_end, &end);
                mesh = mesh_end;
                std::mem::swap(&mut angles, &mut end);
                speed += alpha * dt;
            }
            assert!(worst_basis < 1e-12, "basis off by {worst_basis:e}");
            assert!(worst_force < 1e-12, "unbalance off by {worst_force:e}");
            // the angles really were shared by rotation, not recomputed every sample
            assert!(trig.groups >= 3);
            eprintln!("basis {worst_basis:e}, unbalance {worst_force:e}");
        }
    }
}
