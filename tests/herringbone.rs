//! The two helix halves of a herringbone (issue 15, issue 14): mirror images with aligned
//! apexes, so they mesh in phase; a staggered gear only on request
//! (`gears.herringbone_apex_offset_m`); the apex hand (`gears.herringbone_sun_left_hand`)
//! turns the halves' thrust around and nothing else. docs/model.md §4.

use std::f64::consts::PI;

use gearbox_twin::model::MeshKind;
use gearbox_twin::simulation::SampleView;
use gearbox_twin::{GearboxConfig, Model, Simulation};

mod common;
use common::set;

/// The default gearbox with aligned apexes (`gears.herringbone_apex_offset_m: 0`).
fn aligned() -> GearboxConfig {
    let mut c = GearboxConfig::embedded_default();
    set(&mut c, "gears.herringbone_apex_offset_m", "0");
    c
}

/// The aligned gearbox at rated load with mirror-symmetric planet bearings (the right bearing
/// made the left one's mirror image), so that the whole gear set is symmetric about the apex
/// plane.
fn mirrored() -> GearboxConfig {
    let mut c = aligned();
    let left = c.supports.planet_bearing_left.clone();
    c.supports.planet_bearing_right.stiffness = left.stiffness;
    c.supports.planet_bearing_right.damping_ratio = left.damping_ratio;
    c.supports.planet_bearing_right.axial_position_m = -left.axial_position_m;
    c
}

/// The complex amplitude at the mesh frequency of each mesh force and of the net axial force
/// of planet 1's sun mesh (`Σ F n_z` over its two halves), over 0.1 s (720 mesh periods at
/// 9000 rpm) after 0.05 s.
struct MeshHarmonic {
    names: Vec<String>,
    force: Vec<(f64, f64)>,
    axial_planet1: (f64, f64),
    mean: Vec<f64>,
}

fn mesh_harmonic(cfg: &GearboxConfig) -> MeshHarmonic {
    let model = Model::from_config(cfg).unwrap();
    let mut sim = Simulation::new(model.clone());
    let fs = sim.sample_rate_hz();
    sim.advance((0.05 * fs) as usize, &mut |_: &SampleView<'_>| {})
        .unwrap();
    let f_mesh = gearbox_twin::geometry::CharacteristicFrequencies::new(
        model.ratios(),
        cfg.gears.sun_teeth,
        cfg.gears.planet_angles_deg.len(),
        cfg.operating.input_speed_rpm * PI / 30.0,
    )
    .mesh_hz;
    let nm = model.meshes().len();
    let (mut force, mut axial, mut mean) = (vec![(0.0, 0.0); nm], (0.0, 0.0), vec![0.0; nm]);
    let n = (0.1 * fs) as usize;
    sim.advance(n, &mut |s: &SampleView<'_>| {
        let (sn, cs) = (2.0 * PI * f_mesh * s.time_s).sin_cos();
        let mut fz = 0.0;
        for (i, (&f, m)) in s.mesh_force_n.iter().zip(model.meshes()).enumerate() {
            force[i].0 += f * cs;
            force[i].1 -= f * sn;
            mean[i] += f;
            if m.planet == 0 && m.kind == MeshKind::SunPlanet {
                fz += f * m.normal[2];
            }
        }
        axial.0 += fz * cs;
        axial.1 -= fz * sn;
    })
    .unwrap();
    let scale = 2.0 / n as f64;
    MeshHarmonic {
        names: model.mesh_names().to_vec(),
        force: force.iter().map(|(a, b)| (a * scale, b * scale)).collect(),
        axial_planet1: (axial.0 * scale, axial.1 * scale),
        mean: mean.iter().map(|m| m / n as f64).collect(),
    }
}

impl MeshHarmonic {
    fn of(&self, name: &str) -> (f64, f64) {
        self.force[self.names.iter().position(|n| n == name).unwrap()]
    }
    fn mean_of(&self, name: &str) -> f64 {
        self.mean[self.names.iter().position(|n| n == name).unwrap()]
    }
}

/// The phase of `b` relative to `a` in degrees, in (−180, 180].
fn phase_deg(a: (f64, f64), b: (f64, f64)) -> f64 {
    let d = (b.1.atan2(b.0) - a.1.atan2(a.0)).to_degrees();
    (d + 180.0).rem_euclid(360.0) - 180.0
}

fn amplitude(a: (f64, f64)) -> f64 {
    a.0.hypot(a.1)
}

/// Reference: the mirror symmetry of a herringbone gear set with aligned apexes (the halves
/// have opposite hands at opposite axial positions, so each is the other's mirror image
/// about the apex plane). With mirror-symmetric bearings the left and right mesh forces
/// must be equal at every instant: their f_m components agree to 1e-6 in amplitude and
/// 0.01° in phase, for the sun and the ring meshes, and the net axial force of a planet's
/// sun mesh at f_m vanishes (below 1e-6 of a half's f_m force). Before the fix the halves were
/// staggered by mistake (`2 z_h tan β / m_t` without the hand): 48° apart at f_m and about
/// 1.9 kN of spurious axial excitation. With the default, asymmetric planet bearings (left
/// stiffer) the response of the halves differs a little, but they stay within 5° at f_m.
#[test]
fn herringbone_halves_with_aligned_apexes_mesh_in_phase() {
    let h = mesh_harmonic(&mirrored());
    for central in ["sun", "ring"] {
        let (l, r) = (
            h.of(&format!("{central}_planet1_left")),
            h.of(&format!("{central}_planet1_right")),
        );
        let (al, ar) = (amplitude(l), amplitude(r));
        println!(
            "mirrored, {central}: f_m amplitude left {al:.3} N, right {ar:.3} N, phase {:.4}°",
            phase_deg(l, r)
        );
        assert!(al > 10.0, "{central}: no f_m component ({al} N)");
        assert!((al - ar).abs() < 1e-6 * al, "{central}: {al} vs {ar} N");
        assert!(
            phase_deg(l, r).abs() < 0.01,
            "{central}: {}°",
            phase_deg(l, r)
        );
    }
    let axial = amplitude(h.axial_planet1);
    let half = amplitude(h.of("sun_planet1_left"));
    println!("mirrored: net axial force of planet 1's sun mesh at f_m {axial:.3e} N");
    assert!(axial < 1e-6 * half, "axial {axial} N vs {half} N");

    let d = mesh_harmonic(&aligned());
    for central in ["sun", "ring"] {
        let (l, r) = (
            d.of(&format!("{central}_planet1_left")),
            d.of(&format!("{central}_planet1_right")),
        );
        println!(
            "default bearings, {central}: f_m left {:.3} N, right {:.3} N, phase {:.3}°",
            amplitude(l),
            amplitude(r),
            phase_deg(l, r)
        );
        assert!(
            phase_deg(l, r).abs() < 5.0,
            "{central}: {}°",
            phase_deg(l, r)
        );
    }
    println!(
        "default bearings: net axial force of planet 1's sun mesh at f_m {:.3} N",
        amplitude(d.axial_planet1)
    );
    let staggered = mesh_harmonic(&GearboxConfig::embedded_default());
    let phase = phase_deg(
        staggered.of("sun_planet1_left"),
        staggered.of("sun_planet1_right"),
    );
    println!("embedded default (staggered): phase {phase:.3}°");
    assert!((phase.abs() - 48.0).abs() < 5.0, "{phase}°");
}

/// Reference: the mesh phase of a staggered herringbone, `2 s / m_t` for an apex offset `s`
/// on the pitch circle (docs/model.md §4). Half a transverse pitch (`s = π m_t / 2`) puts the
/// halves half a mesh period apart: their f_m components are in antiphase (180° ± 1°, mirror-
/// symmetric bearings), and the net axial force of a planet's sun mesh at f_m is then the
/// halves' difference, `2 sin β_b` times a half's f_m force (above half of that), not zero.
#[test]
fn an_apex_offset_of_half_a_pitch_staggers_the_halves_by_half_a_mesh_period() {
    let mut c = mirrored();
    let m_t = Model::from_config(&c)
        .unwrap()
        .geometry()
        .transverse_module_m;
    set(
        &mut c,
        "gears.herringbone_apex_offset_m",
        &(PI * m_t / 2.0).to_string(),
    );
    let h = mesh_harmonic(&c);
    let (l, r) = (h.of("sun_planet1_left"), h.of("sun_planet1_right"));
    let phase = phase_deg(l, r);
    println!(
        "half-pitch stagger: phase {phase:.3}°, net axial f_m force {:.1} N",
        amplitude(h.axial_planet1)
    );
    assert!((phase.abs() - 180.0).abs() < 1.0, "{phase}°");
    let sb = Model::from_config(&c)
        .unwrap()
        .geometry()
        .base_helix_angle_rad
        .sin();
    assert!(
        amplitude(h.axial_planet1) > 0.5 * 2.0 * sb * amplitude(l),
        "{} vs {} N",
        amplitude(h.axial_planet1),
        amplitude(l)
    );
}

/// Reference: the symmetry about the apex plane. Flipping the apex hand (the sun's left half
/// right-hand instead of left-hand) turns each half's axial direction around: the axial
/// component of every mesh normal changes sign, the transverse ones stay. On the
/// mirror-symmetric gear set the two halves' axial forces and the moments of their forces
/// cancel pairwise for either hand, so the motion stays in the plane and the mean mesh forces
/// are unchanged (to 1e-6). An unknown hand is refused with the field's name.
#[test]
fn the_apex_hand_turns_the_thrust_of_each_half_around() {
    let c = mirrored();
    let mut flipped = c.clone();
    set(&mut flipped, "gears.herringbone_sun_left_hand", "right");
    let (a, b) = (
        Model::from_config(&c).unwrap(),
        Model::from_config(&flipped).unwrap(),
    );
    for (ma, mb) in a.meshes().iter().zip(b.meshes()) {
        assert!(ma.normal[2].abs() > 0.1, "{}", ma.name);
        assert_eq!(ma.normal[2], -mb.normal[2], "{}", ma.name);
        assert_eq!(ma.normal[..2], mb.normal[..2], "{}", ma.name);
    }
    let (ha, hb) = (mesh_harmonic(&c), mesh_harmonic(&flipped));
    for name in &ha.names {
        let (fa, fb) = (ha.mean_of(name), hb.mean_of(name));
        assert!((fa - fb).abs() < 1e-6 * fa, "{name}: {fa} vs {fb} N");
    }
    let e = c
        .clone()
        .set_path("gears.herringbone_sun_left_hand", "up")
        .unwrap_err()
        .to_string();
    assert!(e.contains("herringbone_sun_left_hand"), "{e}");
}
