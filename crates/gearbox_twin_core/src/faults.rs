//! Fault models: configured faults that act on the physics (mesh stiffness, transmission
//! error, backlash, geometry, forces) at every right-hand-side evaluation, never on an output
//! signal, and the ground truth ([`FaultState`]) a detector is scored against.
//!
//! # Which tooth is in a mesh
//!
//! Tooth `k` (0-based) of body `B` with `Z_B` teeth sits at the body-fixed angle `2πk/Z_B`,
//! so in the carrier frame it is at `θ_B + 2πk/Z_B`, where `θ_B` is the body's nominal angle
//! relative to the carrier frame ([`crate::model::Excitation::body_angle_rad`]). A mesh lies at
//! the angle `χ` on that body: for the sun and the ring `χ = ψ_n` (the planet's position angle),
//! for a planet `χ = ψ_n + π` in its sun mesh and `χ = ψ_n` in its ring mesh. The continuous
//! tooth coordinate of the mesh on body `B` is
//!
//! `u = Z_B (χ − θ_B) / 2π − s_B h_m`   (mod `Z_B`),
//!
//! one unit per tooth pitch (= one mesh period); tooth `k` passes the pitch point when
//! `u = k`. `h_m = γ_half / 2π` is the helix-half mesh phase of the mesh (the same offset the
//! mesh series use, so a tooth enters each half of a herringbone gear at its own instant) and
//! `s_B = sign(dθ_B/dt)`. Tooth `k` is in contact while `|u − k| < ε_γ / 2`, with the total
//! contact ratio `ε_γ = ε_α + ε_β` (transverse plus overlap ratio of one helix half); the
//! window [`contact_window`] has raised-cosine edges 0.15 mesh periods wide so the RK4 stages
//! never see a step. Over one revolution of `B` relative to the carrier the tooth meets every
//! mesh of `B` once: a sun tooth gives `N` events per sun revolution (`N f_s` in star), a ring
//! tooth `N f_r`, a planet tooth two (sun side and ring side, `2 f_p`).
//!
//! # Fault models (severity units per kind)
//!
//! | kind | severity | acts on |
//! | --- | --- | --- |
//! | `tooth_crack` | fractional stiffness loss of the cracked tooth while it is in contact, 0-0.9 | `k(t) × (1 − s w(u−k)/ε_γ)`: the tooth carries 1/ε_γ of the mesh stiffness (Chaari et al. 2009: a root crack lowers the tooth-pair stiffness); s = 1 would equal a missing tooth |
//! | `spall` | spall depth [m] | over `extent_mesh_periods` about the pitch point: TE `−depth·w` (material removed) and contact loss of that tooth's share, `k × (1 − w/ε_γ)` |
//! | `missing_tooth` | fraction of the tooth lost, 0-1 (1 = missing, < 1 = chipped) | `k × (1 − s w/ε_γ)`: the tooth's share of the mesh stiffness vanishes |
//! | `wear` | uniform wear depth [m] of all flanks of the member | backlash `+depth` on its meshes and TE `−depth (1 + cos(Φ+γ))/2` (wear concentrates away from the pitch line, Flodin & Andersson 1997) |
//! | `eccentricity` | run-out e [m] of the member's pitch circle | TE `s_m ε(t)·n` with `ε = e [cos(θ_B+φ), sin(θ_B+φ)]`, `s_m = +1` for sun/ring, `−1` for a planet |
//! | `pin_position_error` | offset [m] of a planet pin in the carrier | TE `−ε·n` on both meshes of that planet, `ε` fixed at `phase_deg` from the planet's radial direction toward its tangential one |
//! | `unbalance` | extra m·e [kg m] | rotating force `m e (ω² cos + α sin, ω² sin − α cos)` at `θ_B + φ` (paper Eq. 20, Table 5) |
//! | `backlash_change` | Δb [m] | backlash of the member's meshes (sun: all sun–planet, ring: all ring–planet, planet: both of its meshes) |
//!
//! The geometric errors (eccentricity, pin error) enter as a deflection offset because the
//! state measures each body's displacement from its (displaced) bearing seat: substituting
//! `u = u' + ε` in the mesh row and keeping the bearing row in `u'` is exact.
//!
//! Each fault has `onset_s` and `ramp_s`: its level is 0 before the onset, rises linearly to
//! 1 over the ramp, and scales the severity.

use serde::Serialize;
use std::f64::consts::{PI, TAU};

pub use crate::config::faults::{FaultConfig, FaultKind, Member};
use crate::model::{BodyKind, Excitation, ExcitationHooks, MeshKind, Model, Row};

/// The body of a fault's member.
fn member_body(m: Member) -> BodyKind {
    match m {
        Member::Sun => BodyKind::Sun,
        Member::Ring => BodyKind::Ring,
        Member::Carrier => BodyKind::Carrier,
        Member::Planet(i) => BodyKind::Planet(i),
    }
}

/// Smooth contact window of half-width `a` with raised-cosine edges of half-width `r`:
/// 1 for `|x| ≤ a − r`, 0 for `|x| ≥ a + r`.
#[inline]
pub fn contact_window(x: f64, a: f64, r: f64) -> f64 {
    let d = x.abs() - a;
    if d <= -r {
        1.0
    } else if d >= r {
        0.0
    } else {
        0.5 * (1.0 - (0.5 * PI * d / r).sin())
    }
}

/// Edge half-width of the contact windows [mesh periods].
const EDGE: f64 = 0.15;

/// One mesh touched by a fault, with what is needed to evaluate it quickly.
#[derive(Debug, Clone, PartialEq)]
struct MeshTap {
    mesh: usize,
    /// Mesh angle χ on the faulty body [rad].
    chi: f64,
    /// Helix-half offset in tooth pitches, with the direction sign folded in.
    half_offset: f64,
    /// Half contact length ε_γ/2 [mesh periods].
    half_contact: f64,
    /// Total contact ratio ε_γ.
    contact_ratio: f64,
    /// Transverse normal (x, y) of the mesh (force on the planet).
    normal_xy: [f64; 2],
    /// +1 when the faulty body is the central member of the mesh, −1 for the planet.
    side: f64,
    /// Mesh phase γ [rad].
    phase: f64,
}

/// A fault prepared for evaluation on one model.
#[derive(Debug, Clone, PartialEq)]
struct Prepared {
    cfg: FaultConfig,
    body: usize,
    teeth: f64,
    taps: Vec<MeshTap>,
    /// The rows of the body's centre along x and y (`Model::centre_row`), for unbalance.
    xy: [Row; 2],
    frame_ratio: f64,
    /// Planet radial direction angle ψ (pin error).
    psi: f64,
}

/// The faults of a model, ready to be applied to an [`Excitation`] at every stage.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FaultSet {
    faults: Vec<Prepared>,
}

impl FaultSet {
    /// Prepares the config's faults for `model` (the config was validated).
    pub fn new(faults: &[FaultConfig], model: &Model) -> FaultSet {
        let geo = model.geometry();
        let g = &model.config().gears;
        let tan_beta = if g.gear_type == crate::config::GearType::Spur {
            0.0
        } else {
            g.helix_angle_deg.to_radians().tan()
        };
        let mut out = Vec::new();
        for f in faults {
            let kind = member_body(f.member);
            let Some(body) = model.bodies().iter().position(|b| b.kind == kind) else {
                continue;
            };
            let b = &model.bodies()[body];
            let teeth = match f.member {
                Member::Sun => g.sun_teeth,
                Member::Ring => g.ring_teeth,
                Member::Planet(_) => g.planet_teeth,
                Member::Carrier => 1,
            } as f64;
            let dir = if b.frame_speed_ratio >= 0.0 {
                1.0
            } else {
                -1.0
            };
            let mut taps = Vec::new();
            for (mi, m) in model.meshes().iter().enumerate() {
                let psi = g.planet_angles_deg[m.planet].to_radians();
                let (chi, side) = match (f.member, m.kind) {
                    (Member::Sun, MeshKind::SunPlanet) => (psi, 1.0),
                    (Member::Ring, MeshKind::RingPlanet) => (psi, 1.0),
                    (Member::Planet(p), MeshKind::SunPlanet) if p == m.planet => (psi + PI, -1.0),
                    (Member::Planet(p), MeshKind::RingPlanet) if p == m.planet => (psi, -1.0),
                    _ => continue,
                };
                let eps_a = match m.kind {
                    MeshKind::SunPlanet => geo.contact_ratio_sun_planet,
                    MeshKind::RingPlanet => geo.contact_ratio_ring_planet,
                };
                let eps = eps_a
                    + if tan_beta > 0.0 {
                        geo.overlap_ratio
                    } else {
                        0.0
                    };
                // the helix half's phase along the tooth (model/build.rs `helix_halves`)
                taps.push(MeshTap {
                    mesh: mi,
                    chi,
                    half_offset: dir * m.half_phase_rad / TAU,
                    half_contact: 0.5 * eps,
                    contact_ratio: eps,
                    normal_xy: [m.normal[0], m.normal[1]],
                    side,
                    phase: m.phase_rad,
                });
            }
            let psi = match f.member {
                Member::Planet(p) => g.planet_angles_deg[p].to_radians(),
                _ => 0.0,
            };
            out.push(Prepared {
                cfg: f.clone(),
                body,
                teeth,
                taps,
                xy: [model.centre_row(body, 0), model.centre_row(body, 1)],
                frame_ratio: b.frame_speed_ratio,
                psi,
            });
        }
        FaultSet { faults: out }
    }

    /// Whether there is any fault.
    pub fn is_empty(&self) -> bool {
        self.faults.is_empty()
    }

    /// The configured faults.
    pub fn configs(&self) -> impl Iterator<Item = &FaultConfig> {
        self.faults.iter().map(|p| &p.cfg)
    }

    /// Writes the fault hooks of `exc` (stiffness factor, extra TE, backlash change, extra
    /// forces) for its time and nominal angles. No allocation. With no faults the hooks are
    /// left at their healthy values.
    pub fn apply(&self, exc: &mut Excitation) {
        if self.faults.is_empty() {
            return;
        }
        exc.mesh_stiffness_factor.fill(1.0);
        exc.mesh_extra_te_m.fill(0.0);
        exc.mesh_backlash_change_m.fill(0.0);
        exc.dof_extra_force.fill(0.0);
        exc.extra_force_active = false;
        let t = exc.time_s;
        for f in &self.faults {
            let lvl = f.cfg.level(t);
            if lvl == 0.0 {
                continue;
            }
            let s = lvl * f.cfg.severity;
            let theta = exc.body_angle_rad[f.body];
            let ph = f.cfg.phase_deg.to_radians();
            match f.cfg.kind {
                FaultKind::ToothCrack | FaultKind::Spall | FaultKind::MissingTooth => {
                    let k = f.cfg.tooth as f64;
                    for tap in &f.taps {
                        let u = f.teeth * (tap.chi - theta) / TAU - tap.half_offset;
                        let x = (u - k + 0.5 * f.teeth).rem_euclid(f.teeth) - 0.5 * f.teeth;
                        match f.cfg.kind {
                            FaultKind::ToothCrack => {
                                // the crack weakens the cracked tooth only: its share of the
                                // mesh stiffness is 1/ε_γ of the teeth in contact
                                let w = contact_window(x, tap.half_contact, EDGE);
                                exc.mesh_stiffness_factor[tap.mesh] *=
                                    1.0 - s * w / tap.contact_ratio;
                            }
                            FaultKind::MissingTooth => {
                                let w = contact_window(x, tap.half_contact, EDGE);
                                exc.mesh_stiffness_factor[tap.mesh] *=
                                    1.0 - s * w / tap.contact_ratio;
                            }
                            _ => {
                                let a = 0.5 * f.cfg.extent_mesh_periods;
                                let w = contact_window(x, a, (0.5 * a).min(EDGE));
                                exc.mesh_extra_te_m[tap.mesh] -= s * w;
                                exc.mesh_stiffness_factor[tap.mesh] *=
                                    1.0 - lvl * w / tap.contact_ratio;
                            }
                        }
                    }
                }
                FaultKind::Wear => {
                    for tap in &f.taps {
                        exc.mesh_backlash_change_m[tap.mesh] += s;
                        exc.mesh_extra_te_m[tap.mesh] -=
                            s * 0.5 * (1.0 + (exc.mesh_angle_rad + tap.phase).cos());
                    }
                }
                FaultKind::BacklashChange => {
                    for tap in &f.taps {
                        exc.mesh_backlash_change_m[tap.mesh] += s;
                    }
                }
                FaultKind::Eccentricity => {
                    let (sn, cs) = (theta + ph).sin_cos();
                    for tap in &f.taps {
                        exc.mesh_extra_te_m[tap.mesh] +=
                            tap.side * s * (cs * tap.normal_xy[0] + sn * tap.normal_xy[1]);
                    }
                }
                FaultKind::PinPositionError => {
                    let (sn, cs) = (f.psi + ph).sin_cos();
                    for tap in &f.taps {
                        exc.mesh_extra_te_m[tap.mesh] -=
                            s * (cs * tap.normal_xy[0] + sn * tap.normal_xy[1]);
                    }
                }
                FaultKind::Unbalance => {
                    let wb = f.frame_ratio * exc.sun_speed_rad_s;
                    let ab = f.frame_ratio * exc.sun_accel_rad_s2;
                    let (sn, cs) = (theta + ph).sin_cos();
                    // on the body's centre: its own DOFs, or through the pin of a planet
                    // riding on the carrier
                    let [rx, ry] = &f.xy;
                    rx.scatter(s * (wb * wb * cs + ab * sn), &mut exc.dof_extra_force);
                    ry.scatter(s * (wb * wb * sn - ab * cs), &mut exc.dof_extra_force);
                    exc.extra_force_active |= rx.len + ry.len > 0;
                }
            }
        }
    }

    /// Ground truth at time `t`.
    pub fn state(&self, t: f64) -> FaultState {
        FaultState {
            time_s: t,
            faults: self
                .faults
                .iter()
                .map(|p| {
                    let lvl = p.cfg.level(t);
                    FaultStatus {
                        name: p.cfg.label(),
                        kind: p.cfg.kind,
                        member: p.cfg.member.name(),
                        tooth: p.cfg.kind.is_local().then_some(p.cfg.tooth),
                        severity: p.cfg.severity,
                        current_severity: lvl * p.cfg.severity,
                        onset_s: p.cfg.onset_s,
                        ramp_s: p.cfg.ramp_s,
                        active: lvl > 0.0,
                    }
                })
                .collect(),
        }
    }
}

/// The fault models act on the excitation through its hooks, at every stage time.
impl ExcitationHooks for FaultSet {
    #[inline]
    fn apply(&self, exc: &mut Excitation) {
        FaultSet::apply(self, exc)
    }
}

/// Ground truth of one fault.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FaultStatus {
    /// Label.
    pub name: String,
    /// Kind.
    pub kind: FaultKind,
    /// Member (`sun`, `planet2`, `ring`).
    pub member: String,
    /// Tooth index for local faults.
    pub tooth: Option<u32>,
    /// Configured (full) severity, unit per kind.
    pub severity: f64,
    /// Severity in force now (level × severity).
    pub current_severity: f64,
    /// Onset time [s].
    pub onset_s: f64,
    /// Ramp duration [s].
    pub ramp_s: f64,
    /// Whether the fault has started (t ≥ onset).
    pub active: bool,
}

/// Ground truth: all configured faults and their state at `time_s`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FaultState {
    /// Simulated time [s].
    pub time_s: f64,
    /// Every configured fault (active or not yet).
    pub faults: Vec<FaultStatus>,
}

impl FaultState {
    /// The active faults only.
    pub fn active(&self) -> impl Iterator<Item = &FaultStatus> {
        self.faults.iter().filter(|f| f.active)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::GearboxConfig;

    #[test]
    fn window_is_one_inside_zero_outside_and_continuous() {
        assert_eq!(contact_window(0.0, 1.3, 0.15), 1.0);
        assert_eq!(contact_window(1.5, 1.3, 0.15), 0.0);
        assert!((contact_window(1.3, 1.3, 0.15) - 0.5).abs() < 1e-12);
        let mut prev = 1.0;
        for i in 0..=300 {
            let w = contact_window(i as f64 * 0.01, 1.3, 0.15);
            assert!(w <= prev + 1e-15 && (prev - w) < 0.06);
            prev = w;
        }
    }

    #[test]
    fn member_names_round_trip() {
        for m in [
            Member::Sun,
            Member::Ring,
            Member::Planet(4),
            Member::Carrier,
        ] {
            assert_eq!(Member::try_from(m.name()).unwrap(), m);
        }
        assert!(Member::try_from("planet0".to_string()).is_err());
        assert!(Member::try_from("moon".to_string()).is_err());
    }

    fn crack(member: &str, tooth: u32) -> GearboxConfig {
        let mut c = GearboxConfig::embedded_default();
        c.faults = vec![FaultConfig {
            name: None,
            kind: FaultKind::ToothCrack,
            member: Member::try_from(member.to_string()).unwrap(),
            tooth,
            severity: 0.3,
            onset_s: 0.0,
            ramp_s: 0.0,
            phase_deg: 0.0,
            extent_mesh_periods: 0.3,
        }];
        c
    }

    #[test]
    fn validation_names_fault_fields() {
        let c = crack("sun", 48);
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("faults.0.tooth") && e.contains("< 48"), "{e}");
        let mut c = crack("planet6", 0);
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("faults.0.member"), "{e}");
        c = crack("sun", 1);
        c.faults[0].severity = 1.5;
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("faults.0.severity"), "{e}");
    }

    /// The cracked sun tooth meets each of the N planets once per sun revolution, for
    /// ε_γ mesh periods each time (module docs formula).
    #[test]
    fn cracked_sun_tooth_is_in_each_mesh_once_per_revolution() {
        let c = crack("sun", 5);
        let model = Model::from_config(&c).unwrap();
        let fs = FaultSet::new(&c.faults, &model);
        let mut exc = model.new_excitation();
        let n = 48 * 200;
        let mut low = vec![0usize; model.meshes().len()];
        let mut entries = vec![0usize; model.meshes().len()];
        let mut was = vec![false; model.meshes().len()];
        // the crack removes its severity of the tooth's share (1/ε_γ) of the mesh stiffness
        let eps = model.geometry().contact_ratio_sun_planet + model.geometry().overlap_ratio;
        let low_factor = 1.0 - 0.5 * 0.3 / eps;
        for i in 0..n {
            let th = TAU * i as f64 / n as f64;
            exc.body_angle_rad[0] = th;
            fs.apply(&mut exc);
            for (m, f) in exc.mesh_stiffness_factor.iter().enumerate() {
                let is = *f < low_factor;
                if is {
                    low[m] += 1;
                }
                if is && !was[m] {
                    entries[m] += 1;
                }
                was[m] = is;
            }
        }
        let geo = model.geometry();
        for (m, mesh) in model.meshes().iter().enumerate() {
            if mesh.kind == MeshKind::SunPlanet {
                assert_eq!(entries[m], 1, "{}", mesh.name);
                let eps = geo.contact_ratio_sun_planet + geo.overlap_ratio;
                let periods = low[m] as f64 / 200.0;
                assert!((periods - eps).abs() < 0.1, "{} {periods} {eps}", mesh.name);
            } else {
                assert_eq!(low[m], 0);
            }
        }
    }
}
