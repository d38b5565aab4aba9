//! Faults act on the physics and their signatures come out of the dynamics; virtual sensors
//! behave as configured. Each test names the physics source of its expectation.
//!
//! Runs are short (0.35 s simulated, the first 0.05 s discarded) so the file stays well under a
//! minute in debug builds.

use gearbox_twin::analysis::spectrum::{Spectrum, amplitude_spectrum};
use gearbox_twin::faults::{FaultConfig, FaultKind, Member};
use gearbox_twin::geometry::{Arrangement, CharacteristicFrequencies};
use gearbox_twin::indicators::{self, ConditionIndicators};
use gearbox_twin::sensors::{Direction, Shaft, TachSignal};
use gearbox_twin::{GearboxConfig, Model, SampleView, Simulation};
use std::sync::OnceLock;

const SETTLE_S: f64 = 0.05;
const RUN_S: f64 = 0.35;

mod common;
use common::{accelerometer as accel, tachometer};

/// Default gearbox with a radial accelerometer over planet 1 (18°), a noise-free twin, and
/// an input-shaft angle tachometer.
fn config(seed: u64) -> GearboxConfig {
    let mut c = GearboxConfig::embedded_default();
    c.sensors.seed = seed;
    let mut bias = accel("acc_bias", 18.0, 0.0);
    bias.bias_m_s2 = 3.0;
    let mut clip = accel("acc_clip", 18.0, 0.0);
    clip.range_m_s2 = 3.0;
    let mut tri = accel("acc_tri", 100.0, 5e-3);
    tri.direction = Direction::Triaxial;
    c.sensors.accelerometers = vec![
        accel("acc", 18.0, 5e-3),
        accel("acc_clean", 18.0, 0.0),
        accel("acc_noisy", 18.0, 2e-2),
        bias,
        clip,
        tri,
    ];
    c.sensors.tachometers = vec![
        tachometer("tach_in", Shaft::Input, TachSignal::Angle),
        tachometer("tach_in_pulse", Shaft::Input, TachSignal::Pulse),
    ];
    c
}

fn crack(member: Member, severity: f64) -> FaultConfig {
    FaultConfig {
        name: None,
        kind: FaultKind::ToothCrack,
        member,
        tooth: 0,
        severity,
        onset_s: 0.0,
        ramp_s: 0.0,
        phase_deg: 0.0,
        extent_mesh_periods: 0.3,
    }
}

struct Run {
    fs: f64,
    /// Channel values per sample after settling (channel-major).
    ch: Vec<Vec<f64>>,
    names: Vec<String>,
    /// Sum of displacements per sample (the physics, free of sensor noise).
    physics: Vec<f64>,
    model: Model,
}

impl Run {
    fn channel(&self, name: &str) -> &[f64] {
        let i = self.names.iter().position(|n| n == name).expect(name);
        &self.ch[i]
    }
    fn input_angle(&self) -> Vec<f64> {
        indicators::unwrap_angles(self.channel("tach_in"))
    }
    fn indicators(&self, name: &str) -> ConditionIndicators {
        indicators::compute(
            &self.model,
            self.channel(name),
            self.fs,
            &self.input_angle(),
        )
    }
    fn spectrum(&self, name: &str) -> Spectrum {
        amplitude_spectrum(self.channel(name), self.fs)
    }
    fn freqs(&self) -> CharacteristicFrequencies {
        let g = &self.model.config().gears;
        CharacteristicFrequencies::new(
            self.model.ratios(),
            g.sun_teeth,
            self.model.planet_count(),
            self.model.config().operating.input_speed_rpm * std::f64::consts::PI / 30.0,
        )
    }
}

fn run(cfg: &GearboxConfig) -> Run {
    let model = Model::from_config(cfg).unwrap();
    let mut sim = Simulation::new(model.clone());
    let fs = sim.sample_rate_hz();
    let names: Vec<String> = sim
        .sensor_channels()
        .iter()
        .map(|c| c.name.clone())
        .collect();
    let skip = (SETTLE_S * fs) as u64;
    let mut ch = vec![Vec::new(); names.len()];
    let mut physics = Vec::new();
    let mut sink = |s: &SampleView<'_>| {
        if s.index > skip {
            for (c, v) in ch.iter_mut().zip(s.sensors) {
                c.push(*v);
            }
            physics.push(s.displacement.iter().sum::<f64>());
        }
    };
    sim.advance((RUN_S * fs) as usize, &mut sink).unwrap();
    Run {
        fs,
        ch,
        names,
        physics,
        model,
    }
}

/// Amplitude at `f` relative to the median amplitude in `f ± 120 Hz` (the local floor).
fn above_floor(s: &Spectrum, f: f64) -> f64 {
    let k = (f / s.resolution_hz).round() as usize;
    let w = (120.0 / s.resolution_hz) as usize;
    let mut v: Vec<f64> = s.amplitude[k - w..=k + w].to_vec();
    v.sort_by(f64::total_cmp);
    s.amplitude_near(f, 2) / v[v.len() / 2]
}

/// Largest sideband-over-floor ratio at `h f_m ± j spacing`, h = 1..2, j = 1..2.
fn sideband_ratio(s: &Spectrum, f_mesh: f64, spacing: f64) -> f64 {
    let mut best: f64 = 0.0;
    for h in 1..=2 {
        for j in 1..=2 {
            for sg in [-1.0, 1.0] {
                best = best.max(above_floor(s, h as f64 * f_mesh + sg * j as f64 * spacing));
            }
        }
    }
    best
}

fn healthy() -> &'static Run {
    static R: OnceLock<Run> = OnceLock::new();
    R.get_or_init(|| run(&config(1)))
}

fn cracked(member: Member, severity: f64) -> Run {
    let mut c = config(1);
    c.faults = vec![crack(member, severity)];
    run(&c)
}

/// Sum of sideband amplitudes at `h f_m ± j spacing`, h, j = 1..2.
fn sideband_sum(s: &Spectrum, f_mesh: f64, spacing: f64) -> f64 {
    let mut e = 0.0;
    for h in 1..=2 {
        for j in 1..=2 {
            for sg in [-1.0, 1.0] {
                e += s.amplitude_near(h as f64 * f_mesh + sg * j as f64 * spacing, 2);
            }
        }
    }
    e
}

/// A tooth crack modulates the mesh once per meeting of the cracked tooth with a mesh: a sun
/// tooth meets the N planets once per sun revolution (sidebands at N f_s = 750 Hz), a planet
/// tooth meets sun and ring once each per planet revolution (2 f_p = 389.2 Hz), a ring tooth
/// meets N planets per ring revolution (N f_r = 295.1 Hz) — McFadden & Smith 1985 and
/// facts.md §1. A healthy gearbox shows no line at these spacings above the local floor.
#[test]
fn crack_sidebands_sit_at_the_member_fault_frequency_and_healthy_shows_none() {
    let h = healthy();
    let f = h.freqs();
    assert!((f.sun_fault_hz - 750.0).abs() < 1e-9);
    assert!((f.planet_fault_hz - 389.189).abs() < 1e-2);
    assert!((f.ring_fault_hz - 295.082).abs() < 1e-2);
    let sh = h.spectrum("acc");
    for sp in [f.sun_fault_hz, f.planet_fault_hz, f.ring_fault_hz] {
        let r = sideband_ratio(&sh, f.mesh_hz, sp);
        assert!(r < 3.5, "healthy sideband at {sp} Hz is {r:.2} x the floor");
    }
    // the faulty runs are read on the noise-free twin channel, so the comparison with the
    // healthy physics is not limited by the configured sensor noise
    let sh = h.spectrum("acc_clean");
    for (m, sp) in [
        (Member::Sun, f.sun_fault_hz),
        (Member::Planet(0), f.planet_fault_hz),
        (Member::Ring, f.ring_fault_hz),
    ] {
        let r = cracked(m, 0.4);
        let s = r.spectrum("acc_clean");
        let (a, b) = (
            sideband_sum(&s, f.mesh_hz, sp),
            sideband_sum(&sh, f.mesh_hz, sp),
        );
        println!(
            "{m:?}: sidebands {a:.4} vs healthy {b:.4}, floor ratio {:.2}",
            sideband_ratio(&s, f.mesh_hz, sp)
        );
        assert!(
            a > 10.0 * b,
            "{m:?}: sideband sum {a} not > 10 x healthy {b}"
        );
        assert!(sideband_ratio(&s, f.mesh_hz, sp) > 10.0, "{m:?}");
    }
}

/// FM0 = peak-to-peak of the TSA over the mesh-harmonic sum (Stewart 1977) grows with the
/// stiffness loss of a cracked sun tooth; the healthy value does not depend on the noise seed.
#[test]
fn fm0_of_the_sun_rises_monotonically_with_crack_severity_and_healthy_is_seed_stable() {
    let sun = |r: &Run| {
        r.indicators("acc")
            .members
            .into_iter()
            .find(|m| m.member == "sun")
            .unwrap()
    };
    let h1 = sun(healthy());
    let h2 = sun(&run(&config(2)));
    println!(
        "healthy fm0 {:.3} {:.3} fm4 {:.3} {:.3}",
        h1.fm0, h2.fm0, h1.fm4, h2.fm4
    );
    assert!((h1.fm0 - h2.fm0).abs() < 0.05 * h1.fm0);
    assert!((h1.fm4 - h2.fm4).abs() < 0.1 * h1.fm4);
    let mut prev = h1.fm0;
    for sev in [0.2, 0.4, 0.9] {
        let m = sun(&cracked(Member::Sun, sev));
        println!(
            "severity {sev}: fm0 {:.3} fm4 {:.3} residual kurtosis {:.3}",
            m.fm0, m.fm4, m.residual_kurtosis
        );
        assert!(m.fm0 > 1.3 * prev, "fm0 {} after {prev}", m.fm0);
        prev = m.fm0;
    }
}

/// FM4 = kurtosis of the difference signal (TSA minus shaft orders 1-2, mesh harmonics and
/// their first-order sidebands; Stewart 1977, Decker 2002) is a shape statistic: it rises
/// while a localized tooth event grows out of the Gaussian background of the healthy
/// difference signal (kurtosis ≈ 3 for Gaussian noise, scale-invariant), and saturates at
/// the value set by the shape of the event once that dominates. A cracked ring tooth meets
/// the N planets once each per ring revolution (events 3.4 ms apart, longer than the
/// ring-down of the support modes), so its events stay impulsive in the ring's TSA and FM4
/// rises with the tooth's stiffness loss. The healthy value is set by the sensor noise and
/// does not depend on the seed beyond the sampling scatter of a kurtosis.
///
/// (The sun's five events per revolution, 1.3 ms apart, and a planet's two, overlap with the
/// ring-down of the planet-bearing modes, so their difference signals are not impulsive at
/// the housing; docs/sensors.md, "What FM4 sees".)
#[test]
fn fm4_of_the_ring_rises_monotonically_with_crack_severity_and_healthy_is_seed_stable() {
    let ring = |r: &Run| {
        r.indicators("acc")
            .members
            .into_iter()
            .find(|m| m.member == "ring")
            .unwrap()
    };
    let healthy: Vec<f64> = [healthy(), &run(&config(2)), &run(&config(3))]
        .iter()
        .map(|r| ring(r).fm4)
        .collect();
    let lo = healthy.iter().cloned().fold(f64::MAX, f64::min);
    let hi = healthy.iter().cloned().fold(f64::MIN, f64::max);
    println!("healthy ring fm4 over seeds 1-3: {healthy:?}");
    assert!(
        hi - lo < 0.1 * lo,
        "healthy fm4 not seed-stable: {healthy:?}"
    );
    let mut prev = hi;
    for sev in [0.05, 0.1, 0.2] {
        let m = ring(&cracked(Member::Ring, sev));
        println!(
            "ring crack {sev}: fm4 {:.3} residual kurtosis {:.3} fm0 {:.3}",
            m.fm4, m.residual_kurtosis, m.fm0
        );
        assert!(m.fm4 > prev + 0.1, "fm4 {} after {prev} at {sev}", m.fm4);
        prev = m.fm4;
    }
    assert!(prev > 1.5 * hi, "fm4 {prev} vs healthy {hi}");
}

fn planetary_config() -> GearboxConfig {
    let mut c = config(1);
    c.gears.arrangement = Arrangement::Planetary;
    c.solver.start_from_static_equilibrium = false;
    c
}

/// In a planetary gearbox each planet's mesh passes the housing sensor once per carrier
/// revolution, so the mesh vibration is amplitude-modulated at the planet-pass rate N f_c
/// (McFadden & Smith 1985); in the star arrangement the planets stand still and no such
/// modulation exists.
#[test]
fn planet_pass_modulation_in_planetary_and_not_in_star() {
    let p = run(&planetary_config());
    let fp = p.freqs();
    let h = healthy();
    let fsr = h.freqs();
    let depth = |r: &Run, f_mesh: f64, f_mod: f64| {
        let e = indicators::band_envelope(
            r.channel("acc_clean"),
            r.fs,
            f_mesh - 1000.0,
            f_mesh + 1000.0,
        );
        let mean = e.iter().sum::<f64>() / e.len() as f64;
        let s = amplitude_spectrum(&e, r.fs);
        (
            s.amplitude_near(f_mod, 2) / mean,
            indicators::rms(&e.iter().map(|v| v - mean).collect::<Vec<_>>()) / mean,
        )
    };
    let (line_p, std_p) = depth(&p, fp.mesh_hz, fp.planet_pass_hz);
    // star: the same probe at the planetary's planet-pass frequency and overall
    let (line_s, std_s) = depth(h, fsr.mesh_hz, fp.planet_pass_hz);
    println!(
        "planetary: pp {:.1} Hz line {line_p:.3} std {std_p:.3}; star line {line_s:.3} std {std_s:.3}",
        fp.planet_pass_hz
    );
    assert_eq!(fsr.planet_pass_hz, 0.0);
    assert!(line_p > 0.1, "{line_p}");
    assert!(line_p > 5.0 * line_s, "{line_p} vs {line_s}");
    assert!(std_p > 2.0 * std_s, "{std_p} vs {std_s}");
}

/// Same seed and inputs: bit-identical; another seed changes only the noise (the physics and
/// the noise-free channel are identical, the noisy channel differs by √2 σ of white noise).
#[test]
fn determinism_same_seed_identical_other_seed_differs_only_in_noise() {
    let a = healthy();
    let b = run(&config(1));
    assert_eq!(a.physics, b.physics);
    for (x, y) in a.ch.iter().zip(&b.ch) {
        assert!(x.iter().zip(y).all(|(p, q)| p.to_bits() == q.to_bits()));
    }
    let c = run(&config(7));
    assert_eq!(a.physics, c.physics);
    assert_eq!(a.channel("acc_clean"), c.channel("acc_clean"));
    let d: Vec<f64> = a
        .channel("acc")
        .iter()
        .zip(c.channel("acc"))
        .map(|(p, q)| p - q)
        .collect();
    let sigma = 5e-3 * (0.5 * a.fs).sqrt();
    let s = indicators::rms(&d);
    assert!(
        (s / (2f64.sqrt() * sigma) - 1.0).abs() < 0.05,
        "{s} vs {}",
        2f64.sqrt() * sigma
    );
}

/// The accelerometer chain: bias adds its value, clipping holds the range, the white noise
/// has the configured one-sided density (measured as a PSD over 1-20 kHz of noisy − clean).
#[test]
fn clipping_bias_and_noise_density_are_as_configured() {
    let h = healthy();
    let clean = h.channel("acc_clean");
    let bias: Vec<f64> = h
        .channel("acc_bias")
        .iter()
        .zip(clean)
        .map(|(b, c)| b - c)
        .collect();
    assert!(bias.iter().all(|d| (d - 3.0).abs() < 1e-9));
    let clip = h.channel("acc_clip");
    let top = clip.iter().cloned().fold(f64::MIN, f64::max);
    assert_eq!(top, 3.0);
    assert!(clip.iter().all(|v| v.abs() <= 3.0));
    let clipped = clip.iter().filter(|v| v.abs() == 3.0).count();
    assert!(clipped > 100, "{clipped}");
    for (c, v) in clean.iter().zip(clip) {
        if c.abs() < 3.0 {
            assert_eq!(c, v);
        }
    }
    let noise: Vec<f64> = h
        .channel("acc_noisy")
        .iter()
        .zip(clean)
        .map(|(b, c)| b - c)
        .collect();
    let s = amplitude_spectrum(&noise, h.fs);
    // amplitude spectrum with Hann: PSD = A² N_eff... use the periodogram directly
    let n = noise.len() as f64;
    let enbw = 1.5 * h.fs / n; // Hann equivalent noise bandwidth
    let band: Vec<f64> = s
        .frequency_hz
        .iter()
        .zip(&s.amplitude)
        .filter(|(f, _)| **f > 1000.0 && **f < 20000.0)
        .map(|(_, a)| a * a / 2.0 / enbw)
        .collect();
    let psd = band.iter().sum::<f64>() / band.len() as f64;
    let rho = psd.sqrt();
    assert!((rho / 2e-2 - 1.0).abs() < 0.05, "measured {rho} vs 2e-2");
    // triaxial: three channels
    for suffix in ["radial", "tangential", "axial"] {
        assert!(h.names.contains(&format!("acc_tri_{suffix}")));
    }
    // tachometer: one pulse per sun revolution (150 Hz)
    let pulses = h
        .channel("tach_in_pulse")
        .iter()
        .filter(|p| **p > 0.5)
        .count() as f64;
    let expect = 150.0 * clean.len() as f64 / h.fs;
    assert!((pulses - expect).abs() <= 1.0, "{pulses} vs {expect}");
}

/// Ground truth follows onset and ramp; a fault switched on at run time (reconfigure, as a
/// ROS parameter change does) appears in the fault state and in the signal.
#[test]
fn fault_state_follows_onset_and_ramp_and_run_time_faults_reach_the_signal() {
    let mut c = config(1);
    let mut f = crack(Member::Planet(1), 0.4);
    f.onset_s = 0.01;
    f.ramp_s = 0.02;
    c.faults = vec![f];
    let mut sim = Simulation::new(Model::from_config(&c).unwrap());
    assert!(!sim.fault_state().faults[0].active);
    let fs = sim.sample_rate_hz();
    sim.advance((0.02 * fs) as usize, &mut |_: &SampleView<'_>| {})
        .unwrap();
    let st = sim.fault_state();
    assert!(st.faults[0].active);
    assert_eq!(st.faults[0].name, "tooth_crack@planet2#0");
    assert!((st.faults[0].current_severity - 0.2).abs() < 1e-6);
    // run-time switch on through the config path interface
    let mut c = config(1);
    let mut sim = Simulation::new(Model::from_config(&c).unwrap());
    c.set_path(
        "faults",
        "[{kind: tooth_crack, member: sun, tooth: 3, severity: 0.4}]",
    )
    .unwrap();
    sim.reconfigure(&c.validated().unwrap()).unwrap();
    let st = sim.fault_state();
    assert_eq!(st.active().count(), 1);
    assert_eq!(st.faults[0].member, "sun");
    let i = sim
        .sensor_channels()
        .iter()
        .position(|c| c.name == "acc_clean")
        .unwrap();
    let mut x = Vec::new();
    let skip = (SETTLE_S * fs) as u64;
    sim.advance((RUN_S * fs) as usize, &mut |s: &SampleView<'_>| {
        if s.index > skip {
            x.push(s.sensors[i]);
        }
    })
    .unwrap();
    let f = healthy().freqs();
    let sh = amplitude_spectrum(healthy().channel("acc_clean"), fs);
    let s = amplitude_spectrum(&x, fs);
    assert!(
        sideband_sum(&s, f.mesh_hz, f.sun_fault_hz)
            > 3.0 * sideband_sum(&sh, f.mesh_hz, f.sun_fault_hz)
    );
}

/// Faults act on the physics only: a spall, wear, eccentricity, pin error, unbalance and a
/// backlash change each change the simulated displacements (not only an output), and the
/// config parses from YAML.
#[test]
fn every_fault_kind_changes_the_dynamics() {
    let yaml = |kind: &str, member: &str, sev: f64| {
        format!("[{{kind: {kind}, member: {member}, severity: {sev}}}]")
    };
    let base = GearboxConfig::embedded_default();
    let mut sim0 = Simulation::new(Model::from_config(&base).unwrap());
    let mut q0 = Vec::new();
    sim0.advance(400, &mut |s: &SampleView<'_>| {
        q0.push(s.displacement.iter().sum::<f64>())
    })
    .unwrap();
    for (k, m, s) in [
        ("spall", "sun", 2e-5),
        ("missing_tooth", "planet3", 1.0),
        ("wear", "ring", 2e-5),
        ("eccentricity", "sun", 2e-5),
        ("pin_position_error", "planet2", 2e-5),
        ("unbalance", "planet1", 1e-3),
        ("backlash_change", "sun", 5e-5),
    ] {
        let mut c = base.clone();
        c.set_path("faults", &yaml(k, m, s)).unwrap();
        let mut sim = Simulation::new(Model::from_config(&c).unwrap());
        let mut q = Vec::new();
        sim.advance(400, &mut |s: &SampleView<'_>| {
            q.push(s.displacement.iter().sum::<f64>())
        })
        .unwrap();
        let diff = q
            .iter()
            .zip(&q0)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(diff > 0.0, "{k} did not change the dynamics");
    }
}

/// The mesh strain energy (`outputs::Energies`, the `energies` topic) uses the backlash in
/// effect, as the mesh force does (issue 15): for an undamped mesh in contact the force is
/// `F = k g` with `g` the compression beyond the backlash, so its strain energy must be
/// `½ k g² = F² / (2 k)` (Hooke's law) at every sample, to 1e-9, also under a fault that
/// widens the sun meshes' backlash by 50 µm (five times the 9 µm mesh compression at rated
/// load), where the nominal backlash would give an energy of the wrong compression.
#[test]
fn mesh_strain_energy_follows_the_backlash_in_effect() {
    let mut c = GearboxConfig::embedded_default();
    common::make_undamped(&mut c);
    c.set_path(
        "faults",
        "[{kind: backlash_change, member: sun, severity: 5.0e-5}]",
    )
    .unwrap();
    let model = Model::from_config(&c).unwrap();
    let mut sim = Simulation::new(model.clone());
    let mut checked = 0;
    sim.advance(2000, &mut |s: &SampleView<'_>| {
        if !s.index.is_multiple_of(100) {
            return;
        }
        let e = gearbox_twin::outputs::Energies::of(&model, s);
        for (i, m) in model.meshes().iter().enumerate() {
            let (f, k) = (s.mesh_force_n[i], s.mesh_stiffness_n_m[i]);
            if f > 0.0 {
                let hooke = f * f / (2.0 * k);
                let got = e.mesh_strain_energy_j[i];
                assert!(
                    (got - hooke).abs() <= 1e-9 * hooke,
                    "{} at sample {}: {got} J vs F²/2k {hooke} J",
                    m.name,
                    s.index
                );
                checked += 1;
            }
        }
    })
    .unwrap();
    assert!(checked > 100, "{checked} meshes in contact checked");
}
