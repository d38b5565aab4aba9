//! Validation of the shaft model against analytical beam and rotor results. Each test names
//! the source of its reference numbers.

use std::f64::consts::PI;

use super::config::*;
use super::modal::{ModeKind, RotorModalModel, RotorMode, Whirl, shaft_modes_from_yaml};
use super::section::CircularSection;
use super::{ShaftLine, campbell};

const E: f64 = 2.1e11;
const NU: f64 = 0.3;
const RHO: f64 = 7800.0;

fn steel(rho: f64) -> MaterialConfig {
    MaterialConfig {
        youngs_modulus_pa: E,
        poissons_ratio: Some(NU),
        shear_modulus_pa: None,
        density_kg_m3: rho,
    }
}

fn segment(length_m: f64, d: f64, subdivisions: usize) -> SegmentConfig {
    SegmentConfig {
        length_m,
        outer_diameter_m: d,
        inner_diameter_m: 0.0,
        subdivisions,
        shear_coefficient: None,
        material: None,
    }
}

fn fix(station: usize, dofs: &[Dof]) -> ConstraintConfig {
    ConstraintConfig {
        station,
        dofs: dofs.to_vec(),
    }
}

fn line(material: MaterialConfig, segments: Vec<SegmentConfig>) -> ShaftLineConfig {
    ShaftLineConfig {
        material,
        segments,
        disks: vec![],
        bearings: vec![],
        constraints: vec![],
        rayleigh: RayleighConfig::default(),
        analysis: AnalysisConfig {
            max_modes: None,
            ..AnalysisConfig::default()
        },
    }
}

fn modes(cfg: &ShaftLineConfig, speed: f64) -> Vec<RotorMode> {
    let l: ShaftLine = cfg.validate().expect("valid config");
    RotorModalModel::new(&l)
        .expect("model")
        .modes_at(speed)
        .expect("modes")
}

/// Distinct lateral frequencies [Hz] (degenerate x/y pairs merged), lowest first.
fn lateral_distinct(ms: &[RotorMode], rel_tol: f64) -> Vec<f64> {
    let mut out: Vec<f64> = Vec::new();
    for m in ms.iter().filter(|m| m.kind == ModeKind::Lateral) {
        if out
            .last()
            .is_none_or(|&f| (m.frequency_hz - f).abs() > rel_tol * f)
        {
            out.push(m.frequency_hz);
        }
    }
    out
}

fn props(d: f64) -> (f64, f64, f64, f64) {
    let s = CircularSection {
        outer_radius_m: d / 2.0,
        inner_radius_m: 0.0,
    };
    (
        s.area_m2(),
        s.second_moment_m4(),
        E / (2.0 * (1.0 + NU)),
        s.cowper_shear_coefficient(NU),
    )
}

/// Closed-form Timoshenko frequency of a simply supported uniform beam, mode `n`
/// (Timoshenko 1921; Han, Benaroya & Wei 1999, J. Sound Vib. 225(5), Eq. for the
/// hinged-hinged case): with `k = nπ/L`, `ω²` is the lower root of
/// `(κGAk² − ρAω²)(EIk² + κGA − ρIω²) − (κGAk)² = 0` [rad/s].
fn timoshenko_ss(n: usize, l: f64, d: f64) -> f64 {
    let (a, i, g, kappa) = props(d);
    let k = n as f64 * PI / l;
    let kga = kappa * g * a;
    let qa = RHO * a * RHO * i;
    let qb = RHO * a * (E * i * k * k + kga) + RHO * i * kga * k * k;
    let qc = kga * E * i * k.powi(4);
    ((qb - (qb * qb - 4.0 * qa * qc).sqrt()) / (2.0 * qa)).sqrt()
}

fn simply_supported(l: f64, d: f64, n_el: usize) -> ShaftLineConfig {
    let mut c = line(steel(RHO), vec![segment(l, d, n_el)]);
    c.constraints = vec![
        fix(0, &[Dof::X, Dof::Y, Dof::Z, Dof::ThetaZ]),
        fix(1, &[Dof::X, Dof::Y]),
    ];
    c
}

/// Simply supported Timoshenko beam (L/d = 10, shear and rotary inertia matter at the % level):
/// the first three bending frequencies converge to the closed-form Timoshenko values. The
/// element's shear strain is constant per element, so the error falls as O(h²) (observed
/// ratio ≈ 4 per halving); the Richardson extrapolation of the two finest meshes then agrees
/// with the closed form to 2e-5 (≥ 20× closer than the finest mesh).
#[test]
fn simply_supported_timoshenko_beam_matches_closed_form_and_converges() {
    let (l, d) = (1.0, 0.1);
    let exact: Vec<f64> = (1..=3)
        .map(|n| timoshenko_ss(n, l, d) / (2.0 * PI))
        .collect();
    let mut prev = [f64::INFINITY; 3];
    let mut last = Vec::new();
    let mut before_last = Vec::new();
    for n_el in [4, 8, 16, 32] {
        let f = lateral_distinct(&modes(&simply_supported(l, d, n_el), 0.0), 1e-6);
        for j in 0..3 {
            let err = (f[j] - exact[j]).abs() / exact[j];
            assert!(
                err < prev[j] / 3.5,
                "mode {j}: error {err} did not fall as h² at {n_el} elements"
            );
            prev[j] = err;
        }
        before_last = std::mem::replace(&mut last, f);
    }
    assert!(
        prev[0] < 1e-5 && prev[1] < 2e-4 && prev[2] < 1e-3,
        "final errors {prev:?}"
    );
    for j in 0..3 {
        let extrapolated = (4.0 * last[j] - before_last[j]) / 3.0;
        let e = (extrapolated / exact[j] - 1.0).abs();
        assert!(
            e < 2e-5 && e < prev[j] / 20.0,
            "mode {j}: {extrapolated} vs {}",
            exact[j]
        );
    }
    // The Euler–Bernoulli value is > 1 % higher here: the test does see shear/rotary inertia.
    let (a, i, _, _) = props(d);
    let eb1 = (PI / l).powi(2) * (E * i / (RHO * a)).sqrt() / (2.0 * PI);
    assert!(eb1 / exact[0] - 1.0 > 0.01);
}

/// Euler–Bernoulli `β_n L` roots (Blevins, *Formulas for Natural Frequency and Mode Shape*,
/// 1979, Table 8-1): cantilever 1.87510407, 4.69409113, 7.85475744; free-free 4.73004074,
/// 7.85320462. `ω = (βL)² √(EI/(ρAL⁴))`.
fn euler_bernoulli(beta_l: f64, l: f64, d: f64) -> f64 {
    let (a, i, _, _) = props(d);
    beta_l * beta_l * (E * i / (RHO * a * l.powi(4))).sqrt() / (2.0 * PI)
}

const CANTILEVER: [f64; 3] = [1.875_104_07, 4.694_091_13, 7.854_757_44];
const FREE_FREE: [f64; 2] = [4.730_040_74, 7.853_204_62];

fn cantilever(l: f64, d: f64, n_el: usize) -> ShaftLineConfig {
    let mut c = line(steel(RHO), vec![segment(l, d, n_el)]);
    c.constraints = vec![fix(
        0,
        &[
            Dof::X,
            Dof::Y,
            Dof::Z,
            Dof::ThetaX,
            Dof::ThetaY,
            Dof::ThetaZ,
        ],
    )];
    c
}

/// Slender cantilever (L/d = 100): the Timoshenko model reproduces the Euler–Bernoulli
/// cantilever roots, and the deviation shrinks as the beam gets more slender
/// (Euler–Bernoulli limit); the error also falls with mesh refinement.
#[test]
fn slender_cantilever_approaches_euler_bernoulli() {
    let l = 1.0;
    let rel = |d: f64, n_el: usize| -> Vec<f64> {
        let f = lateral_distinct(&modes(&cantilever(l, d, n_el), 0.0), 1e-6);
        (0..3)
            .map(|j| (f[j] / euler_bernoulli(CANTILEVER[j], l, d) - 1.0).abs())
            .collect()
    };
    let slender = rel(0.01, 16);
    assert!(
        slender[0] < 1e-4 && slender[1] < 5e-4 && slender[2] < 1.5e-3,
        "{slender:?}"
    );
    let stocky = rel(0.05, 16);
    let mid = rel(0.02, 16);
    for j in 0..3 {
        assert!(
            stocky[j] > mid[j] && mid[j] > slender[j],
            "mode {j} not converging to EB"
        );
    }
    let coarse = rel(0.01, 2);
    let fine = rel(0.01, 8);
    assert!(coarse[2] > fine[2]);
}

/// Free-free slender beam (L/d = 100): six rigid-body modes are dropped (below
/// `min_frequency_hz`) and the first two bending frequencies match Euler–Bernoulli.
#[test]
fn free_free_slender_beam_matches_euler_bernoulli() {
    let (l, d) = (1.0, 0.01);
    let f = lateral_distinct(
        &modes(&line(steel(RHO), vec![segment(l, d, 16)]), 0.0),
        1e-6,
    );
    for j in 0..2 {
        let r = f[j] / euler_bernoulli(FREE_FREE[j], l, d) - 1.0;
        assert!(r.abs() < 1e-3, "mode {j}: rel error {r}");
    }
}

/// Tip stiffness `[[k11, k12], [k12, k22]]` in (w, φ) of a massless Timoshenko cantilever
/// (clamped at the base), from the exact Timoshenko beam solution under tip force and moment:
/// `EI/((1+Φ)L³) [[12, −6L], [−6L, (4+Φ)L²]]` (Przemieniecki 1968, Ch. 5).
fn cantilever_tip_stiffness(l: f64, d: f64) -> (f64, f64, f64) {
    let (a, i, g, kappa) = props(d);
    let phi = 12.0 * E * i / (kappa * g * a * l * l);
    let c = E * i / ((1.0 + phi) * l.powi(3));
    (12.0 * c, -6.0 * l * c, (4.0 + phi) * l * l * c)
}

/// Positive roots of the overhung-rotor frequency equation
/// `(k11 − mω²)(k22 − I_d ω² + s I_p Ω ω) − k12² = 0`, `s = +1` forward, `−1` backward
/// (Friswell et al. 2010, §3.6, Eq. 3.88 analogue; Genta, *Dynamics of Rotating Systems*,
/// 2005, §4.4), by scanning and bisection [rad/s].
fn overhung_roots(k: (f64, f64, f64), m: f64, id: f64, ip: f64, spin: f64, s: f64) -> Vec<f64> {
    let p = |w: f64| (k.0 - m * w * w) * (k.2 - id * w * w + s * ip * spin * w) - k.1 * k.1;
    let mut roots = Vec::new();
    let (mut w0, mut p0) = (1e-3, p(1e-3));
    let mut w1 = w0;
    while w1 < 1e6 {
        w1 = w0 * 1.001;
        let p1 = p(w1);
        if p0 * p1 < 0.0 {
            let (mut a, mut b) = (w0, w1);
            for _ in 0..200 {
                let c = 0.5 * (a + b);
                if p(a) * p(c) <= 0.0 {
                    b = c;
                } else {
                    a = c;
                }
            }
            roots.push(0.5 * (a + b));
        }
        (w0, p0) = (w1, p1);
    }
    roots
}

fn overhung(l: f64, d: f64, m: f64, id: f64, ip: f64) -> ShaftLineConfig {
    let mut c = cantilever(l, d, 1);
    c.material = steel(0.0);
    c.disks = vec![DiskConfig {
        station: 1,
        mass_kg: Some(m),
        polar_inertia_kg_m2: Some(ip),
        diametral_inertia_kg_m2: Some(id),
        outer_diameter_m: None,
        inner_diameter_m: None,
        width_m: None,
        density_kg_m3: None,
    }];
    c
}

/// Overhung disk on a massless Timoshenko cantilever: forward and backward whirl frequencies
/// equal the roots of the closed-form 2-DOF gyroscopic frequency equation at every speed, and
/// the whirl classifier labels the stiffened branch forward.
#[test]
fn overhung_disk_gyroscopic_splitting_matches_two_dof_equation() {
    let (l, d, m, id, ip) = (0.3, 0.03, 10.0, 0.1, 0.2);
    let k = cantilever_tip_stiffness(l, d);
    for spin in [0.0, 500.0, 2000.0] {
        let ms = modes(&overhung(l, d, m, id, ip), spin);
        let lat: Vec<&RotorMode> = ms.iter().filter(|m| m.kind == ModeKind::Lateral).collect();
        assert_eq!(lat.len(), 4);
        for (s, whirl) in [(1.0, Whirl::Forward), (-1.0, Whirl::Backward)] {
            let exact = overhung_roots(k, m, id, ip, spin, s);
            assert_eq!(exact.len(), 2, "spin {spin}, s {s}: roots {exact:?}");
            let fe: Vec<f64> = lat
                .iter()
                .filter(|m| m.whirl == whirl)
                .map(|m| m.eigenvalue.im)
                .collect();
            assert_eq!(fe.len(), 2, "spin {spin}: {whirl:?} modes {fe:?}");
            for (a, b) in fe.iter().zip(&exact) {
                assert!(
                    (a / b - 1.0).abs() < 1e-8,
                    "spin {spin} {whirl:?}: {a} vs {b}"
                );
            }
        }
        for m in &lat {
            assert!(
                m.orbit_ellipticity.abs() > 0.999_999,
                "circular orbit expected"
            );
        }
    }
}

/// Disk at midspan of a symmetric massless clamped-clamped shaft: the translational mode has
/// no disk tilt, so its frequency `√(k/m)` with `1/k = L³/(192EI) + L/(4κGA)` (Timoshenko
/// midspan deflection of a fixed-fixed beam: Roark's Formulas for Stress and Strain, 8th ed.,
/// Table 8.1 case 1d, plus the shear term) does not split with speed, while the tilt
/// (conical) pair does.
#[test]
fn midspan_disk_translational_mode_does_not_split() {
    let (l, d, m, id, ip): (f64, f64, f64, f64, f64) = (0.6, 0.04, 20.0, 0.15, 0.3);
    let (a, i, g, kappa) = props(d);
    let k = 1.0 / (l.powi(3) / (192.0 * E * i) + l / (4.0 * kappa * g * a));
    let exact = (k / m).sqrt();
    let mut c = line(
        steel(0.0),
        vec![segment(l / 2.0, d, 1), segment(l / 2.0, d, 1)],
    );
    let all = [
        Dof::X,
        Dof::Y,
        Dof::Z,
        Dof::ThetaX,
        Dof::ThetaY,
        Dof::ThetaZ,
    ];
    c.constraints = vec![fix(0, &all), fix(2, &all)];
    c.disks = vec![DiskConfig {
        station: 1,
        mass_kg: Some(m),
        polar_inertia_kg_m2: Some(ip),
        diametral_inertia_kg_m2: Some(id),
        outer_diameter_m: None,
        inner_diameter_m: None,
        width_m: None,
        density_kg_m3: None,
    }];
    let conical = |spin: f64| -> (f64, f64) {
        let ms = modes(&c, spin);
        let lat: Vec<&RotorMode> = ms.iter().filter(|m| m.kind == ModeKind::Lateral).collect();
        let (trans, tilt): (Vec<&RotorMode>, Vec<&RotorMode>) = lat
            .iter()
            .partition(|m| (m.eigenvalue.im / exact - 1.0).abs() < 1e-9);
        let whirls: Vec<Whirl> = trans.iter().map(|m| m.whirl).collect();
        assert!(
            whirls.contains(&Whirl::Forward)
                && whirls.contains(&Whirl::Backward)
                && trans.len() == 2,
            "spin {spin}: translational pair at {exact} rad/s not found unsplit: {lat:?}"
        );
        let f = |w: Whirl| {
            tilt.iter()
                .find(|m| m.whirl == w)
                .map_or(0.0, |m| m.eigenvalue.im)
        };
        (f(Whirl::Forward), f(Whirl::Backward))
    };
    let (f_rest, b_rest) = conical(0.0);
    assert!((f_rest / b_rest - 1.0).abs() < 1e-6);
    let (f_spin, b_spin) = conical(3000.0);
    assert!(
        f_spin > f_rest * 1.01 && b_spin < b_rest * 0.99,
        "conical pair must split"
    );
}

/// Mass-proportional Rayleigh damping `C = αM` gives `ζ = α / (2ω_n)` for every mode of a
/// non-rotating shaft (classical proportional damping, Friswell et al. 2010, §2.5).
#[test]
fn rayleigh_mass_proportional_damping_ratio() {
    let mut c = simply_supported(1.0, 0.1, 8);
    c.rayleigh.alpha_per_s = 50.0;
    for m in modes(&c, 0.0).iter().take(6) {
        let wn = 2.0 * PI * m.undamped_frequency_hz;
        assert!(
            (m.damping_ratio - 50.0 / (2.0 * wn)).abs() < 1e-9,
            "{}",
            m.damping_ratio
        );
    }
}

/// Synchronous critical speed of the overhung rotor: Ω = ω solves
/// `(k11 − mω²)(k22 − (I_d − I_p)ω²) − k12² = 0`; the Campbell interpolation finds it.
#[test]
fn campbell_finds_synchronous_critical_speed_of_overhung_rotor() {
    let (l, d, m, id, ip) = (0.3, 0.03, 10.0, 0.1, 0.2);
    let k = cantilever_tip_stiffness(l, d);
    // Quadratic in ω²: m(Id−Ip) ω⁴ − (m k22 + (Id−Ip) k11) ω² + k11 k22 − k12² = 0; with
    // Ip > Id the only positive root is the cylindrical branch.
    let (qa, qb, qc) = (
        m * (id - ip),
        -(m * k.2 + (id - ip) * k.0),
        k.0 * k.2 - k.1 * k.1,
    );
    let w2 = (-qb - (qb * qb - 4.0 * qa * qc).sqrt()) / (2.0 * qa);
    let exact = w2
        .max((-qb + (qb * qb - 4.0 * qa * qc).sqrt()) / (2.0 * qa))
        .sqrt();
    let line = overhung(l, d, m, id, ip).validate().expect("valid");
    let model = RotorModalModel::new(&line).expect("model");
    let speeds: Vec<f64> = (0..=200)
        .map(|i| exact * (0.5 + i as f64 / 200.0))
        .collect();
    let diag = campbell(&model, &speeds, &[1.0]).expect("campbell");
    let fwd: Vec<_> = diag
        .critical_speeds
        .iter()
        .filter(|c| c.whirl == Whirl::Forward && c.kind == ModeKind::Lateral)
        .collect();
    assert_eq!(fwd.len(), 1, "{:?}", diag.critical_speeds);
    assert!(
        (fwd[0].speed_rad_s / exact - 1.0).abs() < 1e-4,
        "{} vs {exact}",
        fwd[0].speed_rad_s
    );
}

/// Modal truncation to 12 modes per group keeps the lowest lateral frequencies of a
/// 24-element rotating shaft on bearings within 1e-5 of the complete basis.
#[test]
fn truncated_basis_matches_full_solution_for_low_modes() {
    let mut c = line(steel(RHO), vec![segment(1.2, 0.06, 24)]);
    let brg = |station| BearingConfig {
        station,
        kxx_n_per_m: 5e7,
        kyy_n_per_m: 8e7,
        kxy_n_per_m: 1e7,
        kzz_n_per_m: 1e8,
        cxx_n_s_per_m: 500.0,
        cyy_n_s_per_m: 500.0,
        ..BearingConfig::default()
    };
    c.bearings = vec![brg(0), brg(1)];
    c.constraints = vec![fix(0, &[Dof::ThetaZ])];
    let full = modes(&c, 1500.0);
    c.analysis.retained_modes = Some(12);
    let red = modes(&c, 1500.0);
    for (a, b) in full.iter().zip(&red).take(8) {
        assert_eq!(a.whirl, b.whirl);
        assert!(
            (a.frequency_hz / b.frequency_hz - 1.0).abs() < 1e-5,
            "{} vs {}",
            a.frequency_hz,
            b.frequency_hz
        );
    }
}

/// Anisotropic bearings at Ω = 0 give planar (straight-line) modes, classified `none`.
#[test]
fn anisotropic_supports_at_rest_give_straight_line_orbits() {
    let mut c = line(steel(RHO), vec![segment(1.0, 0.05, 10)]);
    let brg = |station| BearingConfig {
        station,
        kxx_n_per_m: 1e6,
        kyy_n_per_m: 3e6,
        kzz_n_per_m: 1e7,
        k_torsion_n_m_per_rad: 1e4,
        ..BearingConfig::default()
    };
    c.bearings = vec![brg(0), brg(1)];
    let ms = modes(&c, 0.0);
    let lat: Vec<_> = ms
        .iter()
        .filter(|m| m.kind == ModeKind::Lateral)
        .take(4)
        .collect();
    assert!(
        lat.iter().all(|m| m.whirl == Whirl::None),
        "{:?}",
        lat.iter().map(|m| m.whirl).collect::<Vec<_>>()
    );
}

/// CLI contract: records sorted by speed then frequency, `whirl` serialised in lowercase.
#[test]
fn shaft_modes_report_is_sorted_and_serialises_whirl_lowercase() {
    let yaml = "
material: { youngs_modulus_pa: 2.1e11, poissons_ratio: 0.3, density_kg_m3: 7800 }
segments:
  - { length_m: 0.4, outer_diameter_m: 0.04, subdivisions: 6 }
bearings:
  - { station: 0, kxx_n_per_m: 1.0e7, kyy_n_per_m: 1.0e7, kzz_n_per_m: 1.0e7, k_torsion_n_m_per_rad: 1.0e4 }
  - { station: 1, kxx_n_per_m: 1.0e7, kyy_n_per_m: 1.0e7 }
disks:
  - { station: 1, outer_diameter_m: 0.2, width_m: 0.02 }
analysis: { max_modes: 6 }
";
    let r = shaft_modes_from_yaml(yaml, &[1000.0, 0.0]).expect("report");
    assert_eq!(r.modes.len(), 12);
    for w in r.modes.windows(2) {
        let ok = w[0].speed_rad_s < w[1].speed_rad_s
            || (w[0].speed_rad_s == w[1].speed_rad_s && w[0].frequency_hz <= w[1].frequency_hz);
        assert!(ok);
    }
    let json = serde_json::to_string(&r).expect("json");
    assert!(json.contains("\"whirl\":\"forward\"") && json.contains("\"whirl\":\"backward\""));
    let err = shaft_modes_from_yaml(yaml, &[f64::NAN]).expect_err("NaN speed");
    assert!(err.to_string().contains("speeds_rad_s[0]"));
}

/// The shipped planet-shaft config parses and validates; at rest this axisymmetric rotor's
/// lateral modes come in degenerate pairs that the classifier resolves into one circular
/// forward and one circular backward mode each (|e| = 1), and at the planet's operating speed
/// (194.6 Hz = 1222.7 rad/s, Zhang et al. 2025 §4) the forward mode of each pair lies above the
/// backward one.
#[test]
fn planet_shaft_config_pairs_resolve_into_forward_and_backward() {
    let yaml = include_str!("../../../../config/shaft_planet.yaml");
    let l = ShaftLineConfig::from_yaml_str(yaml)
        .and_then(|c| c.validate())
        .expect("valid");
    let model = RotorModalModel::new(&l).expect("model");
    let lat = |w: f64| -> Vec<RotorMode> {
        model
            .modes_at(w)
            .expect("modes")
            .into_iter()
            .filter(|m| m.kind == ModeKind::Lateral)
            .collect()
    };
    let rest = lat(0.0);
    assert!(rest.len() >= 6);
    for pair in rest.chunks(2).take(3) {
        let mut w: Vec<Whirl> = pair.iter().map(|m| m.whirl).collect();
        w.sort_by_key(|x| *x as u8);
        assert_eq!(w, vec![Whirl::Forward, Whirl::Backward]);
        assert!(
            pair.iter()
                .all(|m| (m.orbit_ellipticity.abs() - 1.0).abs() < 1e-6)
        );
    }
    let run = lat(1222.7);
    let first = |w: Whirl, n: usize| {
        run.iter()
            .filter(|m| m.whirl == w)
            .nth(n)
            .map(|m| m.frequency_hz)
    };
    for n in 0..2 {
        assert!(first(Whirl::Forward, n) > first(Whirl::Backward, n));
    }
}
