//! Transmission path: the forces that the gear set's supports put into the housing, a rigid
//! casing on mounts, and local structural resonances reached through a position-dependent
//! path (docs/sensors.md).

use std::f64::consts::{PI, TAU};

use crate::geometry::Arrangement;
use crate::model::{MeshKind, Model, Row, Support, SupportRow};
use crate::sample::SampleView;

use super::HousingConfig;

/// A second-order oscillator `ẍ + 2ζω ẋ + ω² x = u`, discretised exactly for an input held
/// over each sample (zero-order hold): `[x, v]_{k+1} = Φ [x, v]_k + Γ u_k`.
#[derive(Debug, Clone, PartialEq)]
pub struct Sdof {
    phi: [[f64; 2]; 2],
    gamma: [f64; 2],
    w2: f64,
    two_sigma: f64,
    x: f64,
    v: f64,
    started: bool,
}

impl Sdof {
    /// Oscillator of natural frequency `f_hz`, damping ratio `zeta` (0 < ζ < 1) sampled at `fs`.
    pub fn new(f_hz: f64, zeta: f64, fs: f64) -> Sdof {
        let w = TAU * f_hz;
        let sigma = zeta * w;
        let wd = w * (1.0 - zeta * zeta).sqrt();
        let t = 1.0 / fs;
        let e = (-sigma * t).exp();
        let (s, c) = (wd * t).sin_cos();
        let phi = [
            [e * (c + sigma / wd * s), e * s / wd],
            [-w * w * e * s / wd, e * (c - sigma / wd * s)],
        ];
        Sdof {
            gamma: [(1.0 - phi[0][0]) / (w * w), phi[0][1]],
            phi,
            w2: w * w,
            two_sigma: 2.0 * sigma,
            x: 0.0,
            v: 0.0,
            started: false,
        }
    }

    /// Acceleration at this sample for input `u` (force / mass), then advances one sample.
    /// The first call starts from the static deflection `u / ω²` (no start-up ringing).
    #[inline]
    pub fn step(&mut self, u: f64) -> f64 {
        if !self.started {
            self.x = u / self.w2;
            self.v = 0.0;
            self.started = true;
        }
        let a = u - self.two_sigma * self.v - self.w2 * self.x;
        let (x, v) = (self.x, self.v);
        self.x = self.phi[0][0] * x + self.phi[0][1] * v + self.gamma[0] * u;
        self.v = self.phi[1][0] * x + self.phi[1][1] * v + self.gamma[1] * u;
        a
    }

    /// Back to rest (restarts from the static deflection at the next step).
    pub fn reset(&mut self) {
        self.started = false;
    }
}

/// One support row whose reaction goes into the housing.
#[derive(Debug, Clone, PartialEq)]
struct HousingRow {
    row: Row,
    k: f64,
    c: f64,
    /// Unit axis in the carrier frame (force direction, or moment axis).
    axis: [f64; 3],
    /// Application point in the carrier frame [m] (the update uses `moment_arm`).
    #[cfg_attr(not(test), allow(dead_code))]
    point: [f64; 3],
    moment: bool,
    /// Moment about the casing centre per unit row force, carrier frame: the axis of a
    /// moment row, `p × axis` of a force row applied at `p` [m].
    moment_arm: [f64; 3],
    /// Local source (planet) it belongs to, if any.
    source: Option<usize>,
}

/// Width of a [`HousingBlock`] window (a body's six DOFs).
const BLOCK_WIDTH: usize = 6;

/// Fewest rows worth a [`HousingBlock`].
const MIN_BLOCK_ROWS: usize = 4;

/// The rows of one body (and source) that fit one contiguous window of the state, summed:
/// `[F; M] = A q_w + B v_w` with `q_w`, `v_w` the window and `F`, `M` the carrier-frame
/// force and moment about the casing centre of all those rows.
#[derive(Debug, Clone, PartialEq)]
struct HousingBlock {
    /// First state index of the window.
    start: usize,
    /// Local source the rows' forces belong to, if any.
    source: Option<usize>,
    /// `A` (stiffness part), by output (F x, y, z, M x, y, z) and window entry.
    kq: [[f64; BLOCK_WIDTH]; 6],
    /// `B` (damping part).
    cv: [[f64; BLOCK_WIDTH]; 6],
}

impl HousingBlock {
    /// Adds `row`'s reaction (the window must hold it).
    fn add(&mut self, r: &HousingRow) {
        let fa = if r.moment { [0.0; 3] } else { r.axis };
        for e in 0..r.row.len {
            let col = r.row.idx[e] as usize - self.start;
            let coef = r.row.coef[e];
            for (o, (&d, &arm)) in fa.iter().zip(&r.moment_arm).enumerate() {
                self.kq[o][col] += r.k * coef * d;
                self.cv[o][col] += r.c * coef * d;
                self.kq[3 + o][col] += r.k * coef * arm;
                self.cv[3 + o][col] += r.c * coef * arm;
            }
        }
    }

    /// `[F; M]` at the window of `q`, `v` (which hold at least `start + BLOCK_WIDTH`).
    #[inline(always)]
    fn eval(&self, q: &[f64], v: &[f64]) -> [f64; 6] {
        let qw: &[f64; BLOCK_WIDTH] = q[self.start..self.start + BLOCK_WIDTH]
            .try_into()
            .expect("window inside the state");
        let vw: &[f64; BLOCK_WIDTH] = v[self.start..self.start + BLOCK_WIDTH]
            .try_into()
            .expect("window inside the state");
        let (q0, q1, q2) = (lane(qw, 0), lane(qw, 2), lane(qw, 4));
        let (v0, v1, v2) = (lane(vw, 0), lane(vw, 2), lane(vw, 4));
        let mut out = [0.0; 6];
        for (o, (a, b)) in out.iter_mut().zip(self.kq.iter().zip(&self.cv)) {
            let acc = (lane(a, 0) * q0 + lane(b, 0) * v0)
                + (lane(a, 2) * q1 + lane(b, 2) * v1)
                + (lane(a, 4) * q2 + lane(b, 4) * v2);
            *o = acc.reduce_add();
        }
        out
    }
}

/// Entries `k, k + 1` of a window as one vector.
#[inline(always)]
fn lane(x: &[f64; BLOCK_WIDTH], k: usize) -> wide::f64x2 {
    wide::f64x2::new([x[k], x[k + 1]])
}

/// A local source: a force entering the housing at an angle around the axis.
#[derive(Debug, Clone, PartialEq)]
struct LocalSource {
    /// Angle in the carrier frame [rad].
    angle: f64,
    /// Ring–planet meshes whose force on the ring is this source (planetary).
    meshes: Vec<usize>,
}

/// The housing: rigid casing on mounts (6 oscillators) plus the local path inputs.
#[derive(Debug, Clone, PartialEq)]
pub struct HousingPath {
    /// All rows (the definition; evaluated through `blocks` and `loose`).
    #[cfg_attr(not(test), allow(dead_code))]
    rows: Vec<HousingRow>,
    /// The rows that fit a body window, summed per (window, source).
    blocks: Vec<HousingBlock>,
    /// The rows that fit no window (a row spanning two bodies), evaluated one by one.
    loose: Vec<HousingRow>,
    sources: Vec<LocalSource>,
    mesh_normals: Vec<[f64; 3]>,
    carrier_body: Option<usize>,
    rigid: [Sdof; 6],
    inertia: [f64; 6],
    /// Housing-frame rigid acceleration of the casing centre [m/s²] and angular
    /// acceleration [rad/s²] of the last sample.
    pub lin: [f64; 3],
    /// Angular acceleration of the casing [rad/s²].
    pub ang: [f64; 3],
    /// Source angles in the housing frame [rad] of the last sample.
    pub source_angle: Vec<f64>,
    /// Source force vectors (on the housing) in the housing frame [N].
    pub source_force: Vec<[f64; 3]>,
    /// Sensor mounting radius [m].
    pub radius_m: f64,
    /// Carrier angle at which `source_angle` was last computed (NaN: not yet).
    angle_at: f64,
}

fn rot(c: f64, s: f64, v: [f64; 3]) -> [f64; 3] {
    [c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]]
}

pub(crate) fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// Where one support's reactions enter the housing: the support's frame (rows `x`, `y`, `z`),
/// its axial position, its local source and its centre in the carrier frame.
struct SupportPlacement {
    frame: [[f64; 3]; 3],
    axial: f64,
    source: Option<usize>,
    centre: [f64; 3],
}

/// The source of planet `pi` in `sources` (added, with those before it, if missing).
fn source_mut(sources: &mut Vec<LocalSource>, pi: usize) -> &mut LocalSource {
    while sources.len() <= pi {
        sources.push(LocalSource {
            angle: 0.0,
            meshes: Vec::new(),
        });
    }
    &mut sources[pi]
}

/// Where the reactions of support `sup` enter the housing, or `None` when they do not (a
/// support inside the gear set). A star set's planet bearings are local sources at their
/// planet's angle (added to `sources`).
fn support_placement(
    model: &Model,
    sup: &Support,
    star: bool,
    sources: &mut Vec<LocalSource>,
) -> Option<SupportPlacement> {
    let cfg = model.config();
    let global = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let a = model.geometry().centre_distance_m;
    let at = |axial: f64| SupportPlacement {
        frame: global,
        axial,
        source: None,
        centre: [0.0; 3],
    };
    if sup.name == "sun_support" {
        Some(at(cfg.supports.sun.axial_position_m))
    } else if sup.name == "ring_support" {
        Some(at(cfg.supports.ring.axial_position_m))
    } else if sup.name == "carrier_support" {
        Some(at(cfg.supports.carrier.axial_position_m))
    } else if star && sup.name.starts_with("planet") && sup.name.contains("_bearing_") {
        // star: the carrier is the housing's torsion bracket, so planet bearing
        // reactions enter the housing at the planet's position
        let pi: usize = sup.name["planet".len()..sup.name.find('_').unwrap()]
            .parse::<usize>()
            .unwrap()
            - 1;
        let psi = cfg.gears.planet_angles_deg[pi].to_radians();
        let (s, c) = psi.sin_cos();
        let axial = if sup.name.ends_with("left") {
            cfg.supports.planet_bearing_left.axial_position_m
        } else {
            cfg.supports.planet_bearing_right.axial_position_m
        };
        source_mut(sources, pi).angle = psi;
        Some(SupportPlacement {
            frame: [[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]],
            axial,
            source: Some(pi),
            centre: [a * c, a * s, 0.0],
        })
    } else {
        None
    }
}

/// The housing rows of support `sup` placed at `at` (its force rows and tilt rows; the
/// torsional row does not enter the housing here).
fn placed_rows(sup: &Support, srows: &[SupportRow], at: &SupportPlacement) -> Vec<HousingRow> {
    let mut rows = Vec::new();
    for (j, lab) in sup.row_labels.iter().enumerate() {
        let r = &srows[sup.first_row + j];
        let (k, moment) = match *lab {
            "x" => (0, false),
            "y" => (1, false),
            "z" => (2, false),
            "rx" => (0, true),
            "ry" => (1, true),
            _ => continue, // rz: torsional, not into the housing here
        };
        let point = [at.centre[0], at.centre[1], at.centre[2] + at.axial];
        rows.push(HousingRow {
            row: r.row,
            k: r.stiffness,
            c: r.damping,
            axis: at.frame[k],
            point,
            moment,
            moment_arm: if moment {
                at.frame[k]
            } else {
                cross(point, at.frame[k])
            },
            source: at.source,
        });
    }
    rows
}

/// The rigid casing on its mounts: one oscillator per casing DOF (x, y, z, tilt x, tilt y,
/// roll) and the mass or inertia of each.
fn rigid_casing(h: &HousingConfig, fs: f64) -> ([Sdof; 6], [f64; 6]) {
    let ms = &h.mount_stiffness;
    let inertia = [
        h.mass_kg,
        h.mass_kg,
        h.mass_kg,
        h.diametral_inertia_kg_m2,
        h.diametral_inertia_kg_m2,
        h.polar_inertia_kg_m2,
    ];
    let rigid = std::array::from_fn(|i| {
        let f = (ms[i] / inertia[i]).sqrt() / TAU;
        Sdof::new(f, h.mount_damping_ratio, fs)
    });
    (rigid, inertia)
}

/// `rows` grouped by (window, source) into blocks where a group has enough rows, and the
/// rest (rows fitting no window or in a small group) left row by row: `(blocks, loose)`.
fn block_rows(rows: &[HousingRow], n_state: usize) -> (Vec<HousingBlock>, Vec<HousingRow>) {
    // a block (72 products per pair of windows) pays only for several rows (about 8
    // products each), the rest stay row by row
    let mut groups: Vec<(usize, Option<usize>, Vec<HousingRow>)> = Vec::new();
    let mut loose = Vec::new();
    for r in rows {
        let idx = &r.row.idx[..r.row.len];
        let fits = n_state >= BLOCK_WIDTH && !idx.is_empty();
        let start = idx.iter().min().map_or(0, |&i| {
            (i as usize).min(n_state.saturating_sub(BLOCK_WIDTH))
        });
        if fits && idx.iter().all(|&i| (i as usize) < start + BLOCK_WIDTH) {
            match groups.iter_mut().find(|g| g.0 == start && g.1 == r.source) {
                Some(g) => g.2.push(r.clone()),
                None => groups.push((start, r.source, vec![r.clone()])),
            }
        } else {
            loose.push(r.clone());
        }
    }
    let mut blocks = Vec::new();
    for (start, source, members) in groups {
        if members.len() < MIN_BLOCK_ROWS {
            loose.extend(members);
            continue;
        }
        let mut b = HousingBlock {
            start,
            source,
            kq: [[0.0; BLOCK_WIDTH]; 6],
            cv: [[0.0; BLOCK_WIDTH]; 6],
        };
        members.iter().for_each(|r| b.add(r));
        blocks.push(b);
    }
    (blocks, loose)
}

impl HousingPath {
    /// Builds the path for `model` with housing data `h` at sample rate `fs`.
    pub fn new(model: &Model, h: &HousingConfig, fs: f64) -> HousingPath {
        let cfg = model.config();
        let star = cfg.gears.arrangement == Arrangement::Star;
        let mut rows = Vec::new();
        let mut sources = Vec::new();
        let srows = model.support_rows();
        for sup in model.supports() {
            let Some(at) = support_placement(model, sup, star, &mut sources) else {
                continue;
            };
            rows.extend(placed_rows(sup, srows, &at));
        }
        if !star {
            // planetary: the ring is held by the housing; each ring–planet mesh force is
            // a local source that turns with the carrier
            for (mi, m) in model.meshes().iter().enumerate() {
                if m.kind != MeshKind::RingPlanet {
                    continue;
                }
                let src = source_mut(&mut sources, m.planet);
                src.angle = cfg.gears.planet_angles_deg[m.planet].to_radians();
                src.meshes.push(mi);
            }
        }
        let (rigid, inertia) = rigid_casing(h, fs);
        let (blocks, loose) = block_rows(&rows, model.dof_count());
        let n = sources.len();
        HousingPath {
            blocks,
            loose,
            rows,
            sources,
            mesh_normals: model.meshes().iter().map(|m| m.normal).collect(),
            carrier_body: model
                .bodies()
                .iter()
                .position(|b| b.kind == crate::model::BodyKind::Carrier),
            rigid,
            inertia,
            lin: [0.0; 3],
            ang: [0.0; 3],
            source_angle: vec![0.0; n],
            source_force: vec![[0.0; 3]; n],
            radius_m: h.sensor_radius_m,
            angle_at: f64::NAN,
        }
    }

    /// Restarts the casing from rest.
    pub fn reset(&mut self) {
        for s in self.rigid.iter_mut() {
            s.reset();
        }
    }

    /// Evaluates the housing inputs of sample `s` and advances the casing one sample.
    ///
    /// The row reactions are summed in the carrier frame and the sums rotated into the
    /// housing frame once (a rotation about the axis is linear and preserves cross products,
    /// so `Σ R(v_r) = R(Σ v_r)` and `R p × R f = R (p × f)`); the rows of one body window
    /// and source are pre-summed into one 6 × 6 block pair (`[F; M] = A q_w + B v_w`).
    pub fn update(&mut self, s: &SampleView<'_>) {
        let th = self.carrier_body.map_or(0.0, |i| s.spin_angle_rad[i]);
        let (sn, cs) = th.sin_cos();
        let mut f = [0.0; 3];
        let mut m = [0.0; 3];
        for sf in self.source_force.iter_mut() {
            *sf = [0.0; 3];
        }
        for b in &self.blocks {
            let out = b.eval(s.displacement, s.velocity);
            for i in 0..3 {
                f[i] += out[i];
                m[i] += out[3 + i];
            }
            if let Some(k) = b.source {
                for (acc, o) in self.source_force[k].iter_mut().zip(&out[..3]) {
                    *acc += o;
                }
            }
        }
        for r in &self.loose {
            let (dq, dv) = r.row.dot2(s.displacement, s.velocity);
            let val = r.k * dq + r.c * dv;
            for (m, a) in m.iter_mut().zip(r.moment_arm) {
                *m += val * a;
            }
            if !r.moment {
                let fv = [val * r.axis[0], val * r.axis[1], val * r.axis[2]];
                for i in 0..3 {
                    f[i] += fv[i];
                }
                if let Some(k) = r.source {
                    for (acc, f) in self.source_force[k].iter_mut().zip(fv) {
                        *acc += f;
                    }
                }
            }
        }
        let (f, m) = (rot(cs, sn, f), rot(cs, sn, m));
        let recompute_angles = th.to_bits() != self.angle_at.to_bits();
        self.angle_at = th;
        for (k, src) in self.sources.iter().enumerate() {
            if recompute_angles {
                self.source_angle[k] = crate::geometry::wrap_tau(src.angle + th);
            }
            let sf = &mut self.source_force[k];
            *sf = rot(cs, sn, *sf);
            for &mi in &src.meshes {
                // force on the ring is −F n (n: force on the planet)
                let n = rot(cs, sn, self.mesh_normals[mi]);
                let fm = s.mesh_force_n[mi];
                for (acc, ni) in sf.iter_mut().zip(n) {
                    *acc -= fm * ni;
                }
            }
        }
        for i in 0..3 {
            self.lin[i] = self.rigid[i].step(f[i] / self.inertia[i]);
            self.ang[i] = self.rigid[3 + i].step(m[i] / self.inertia[3 + i]);
        }
    }

    /// Rigid-casing acceleration at point `p` (housing frame) along `d`:
    /// `d · (a_c + α × p)` (rotation rates are tiny: no centripetal term).
    #[inline]
    pub fn rigid_acceleration(&self, p: [f64; 3], d: [f64; 3]) -> f64 {
        let t = cross(self.ang, p);
        (0..3).map(|i| d[i] * (self.lin[i] + t[i])).sum()
    }
}

/// Path weight of a source at angular distance `delta` from the sensor: a Gaussian of width
/// `sigma` over a floor (McFadden & Smith 1985 model the path as a window that peaks when the
/// planet passes the sensor).
#[inline]
pub fn path_weight(delta: f64, sigma: f64, floor: f64) -> f64 {
    let d = (delta + PI).rem_euclid(TAU) - PI;
    floor + (1.0 - floor) * (-0.5 * (d / sigma) * (d / sigma)).exp()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The housing inputs as first written (each row's reaction rotated into the housing
    /// frame and its moment taken about the rotated point), the definition that
    /// `HousingPath::update` (sums in the carrier frame, rotated once) must reproduce.
    fn reference_update(h: &mut HousingPath, s: &SampleView<'_>) {
        let th = h.carrier_body.map_or(0.0, |i| s.spin_angle_rad[i]);
        let (sn, cs) = th.sin_cos();
        let mut f = [0.0; 3];
        let mut m = [0.0; 3];
        for sf in h.source_force.iter_mut() {
            *sf = [0.0; 3];
        }
        for r in &h.rows {
            let val = r.k * r.row.dot(s.displacement) + r.c * r.row.dot(s.velocity);
            let axis = rot(cs, sn, r.axis);
            if r.moment {
                (0..3).for_each(|i| m[i] += val * axis[i]);
            } else {
                let fv = [val * axis[0], val * axis[1], val * axis[2]];
                let mm = cross(rot(cs, sn, r.point), fv);
                (0..3).for_each(|i| {
                    f[i] += fv[i];
                    m[i] += mm[i];
                });
                if let Some(k) = r.source {
                    (0..3).for_each(|i| h.source_force[k][i] += fv[i]);
                }
            }
        }
        for (k, src) in h.sources.iter().enumerate() {
            h.source_angle[k] = (src.angle + th).rem_euclid(TAU);
            for &mi in &src.meshes {
                let n = rot(cs, sn, h.mesh_normals[mi]);
                let fm = s.mesh_force_n[mi];
                (0..3).for_each(|i| h.source_force[k][i] -= fm * n[i]);
            }
        }
        for i in 0..3 {
            h.lin[i] = h.rigid[i].step(f[i] / h.inertia[i]);
            h.ang[i] = h.rigid[3 + i].step(m[i] / h.inertia[3 + i]);
        }
    }

    /// `HousingPath::update` equals the row-by-row definition to round-off, in the star
    /// default (fixed carrier) and in the planetary arrangement after the carrier has turned
    /// (the rotation into the housing frame is then not the identity).
    #[test]
    fn carrier_frame_sums_equal_the_row_by_row_reactions() {
        use crate::config::GearboxConfig;
        use crate::simulation::Simulation;
        let star = GearboxConfig::embedded_default();
        let mut planetary = star.clone();
        planetary.gears.arrangement = Arrangement::Planetary;
        planetary.solver.start_from_static_equilibrium = false;
        let close = |x: &[f64], y: &[f64]| {
            let scale = y.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            assert!(scale > 0.0);
            for (x, y) in x.iter().zip(y) {
                assert!((x - y).abs() <= 1e-12 * scale, "{x} vs {y}");
            }
        };
        for cfg in [star, planetary] {
            let mut sim = Simulation::new(Model::from_config(&cfg).unwrap());
            sim.advance(300, &mut |_: &SampleView<'_>| {}).unwrap();
            let s = sim.view();
            let h0 = sim.sensor_bank().unwrap().housing().clone();
            // blocks are in use (small groups stay row by row); the row-by-row path alone
            // is checked by moving every row there
            assert!(!h0.blocks.is_empty());
            let mut c = h0.clone();
            c.loose = c.rows.clone();
            c.blocks.clear();
            let (mut a, mut b) = (h0.clone(), h0);
            for _ in 0..3 {
                a.update(&s);
                c.update(&s);
                reference_update(&mut b, &s);
                assert_eq!(a.source_angle, b.source_angle);
                close(&c.lin, &b.lin);
                close(&c.ang, &b.ang);
                close(&a.lin, &b.lin);
                close(&a.ang, &b.ang);
                let flat = |h: &HousingPath| h.source_force.concat();
                close(&flat(&a), &flat(&b));
            }
            if cfg.gears.arrangement == Arrangement::Planetary {
                let ci = a.carrier_body.unwrap();
                assert!(s.spin_angle_rad[ci].abs() > 1e-3, "the carrier has turned");
            }
        }
    }

    #[test]
    fn sdof_matches_static_gain_and_free_decay_rate() {
        let fs = 51200.0;
        let mut s = Sdof::new(100.0, 0.05, fs);
        // constant input: starts at static deflection, acceleration zero
        for _ in 0..100 {
            assert!(s.step(3.0).abs() < 1e-9);
        }
        // step change: ringing decays with envelope e^{-ζωt}
        let mut peak1: f64 = 0.0;
        let mut peak2: f64 = 0.0;
        let n = (fs / 100.0) as usize;
        for i in 0..(20 * n) {
            let a = s.step(0.0).abs();
            if i < n {
                peak1 = peak1.max(a);
            } else if i >= 10 * n && i < 11 * n {
                peak2 = peak2.max(a);
            }
        }
        let expected = (-0.05 * TAU * 100.0 * 10.0 / 100.0f64).exp();
        assert!(
            (peak2 / peak1 / expected - 1.0).abs() < 0.03,
            "{}",
            peak2 / peak1
        );
    }

    #[test]
    fn path_weight_peaks_at_the_sensor() {
        let s = 30f64.to_radians();
        assert!((path_weight(0.0, s, 0.1) - 1.0).abs() < 1e-12);
        assert!((path_weight(TAU, s, 0.1) - 1.0).abs() < 1e-12);
        assert!((path_weight(PI, s, 0.1) - 0.1).abs() < 1e-6);
    }
}
