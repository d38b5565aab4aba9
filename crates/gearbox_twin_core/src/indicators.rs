//! Condition indicators: a baseline gear-fault detector over a window of one vibration
//! channel and the input-shaft angle from a tachometer.
//!
//! Formulas (x: signal of n samples, x̄ its mean):
//! - RMS `√(Σx²/n)`, peak `max |x|`, crest factor `peak / RMS`, kurtosis
//!   `n Σ(x−x̄)⁴ / (Σ(x−x̄)²)²` (3 for Gaussian noise).
//! - Mesh-harmonic amplitudes: Hann-windowed amplitude spectrum at `h f_m`, h = 1..H.
//! - Sideband energy of a member: `Σ_h Σ_{j=1..J} A(h f_m ± j f_fault)²` with the member's
//!   characteristic fault frequency (sun `N f_s`, planet `2 f_p`, ring `N f_r`; McFadden &
//!   Smith 1985, and the reference facts of this project).
//! - Time-synchronous average (TSA) of a member: the signal resampled at `M` equal angle
//!   steps per revolution of the member (relative to the carrier) and averaged over the whole
//!   revolutions in the window (McFadden 1987, "A revised model for the extraction of
//!   periodic waveforms by time domain averaging", MSSP 1(1)). The member angle is the
//!   tachometer's input-shaft angle times the member's nominal speed ratio.
//! - Residual `r`: TSA minus its mean, shaft orders 1-2 and all mesh harmonics `hZ`;
//!   difference signal `d`: residual minus the first-order sidebands `hZ ± 1` (Stewart 1977,
//!   "Some useful data analysis techniques for gearbox diagnostics", Univ. Southampton
//!   MHM/R/10/77; as reviewed by Decker 2002, NASA TM-2002-211491).
//! - FM0 = `(max TSA − min TSA) / Σ_h A_TSA(hZ)` (Stewart 1977);
//!   FM4 = kurtosis of `d` (Stewart 1977; Decker 2002), ≈ 3 for a healthy gear.

use realfft::RealFftPlanner;
use realfft::num_complex::Complex;
use std::f64::consts::TAU;

use crate::analysis::spectrum::{Spectrum, amplitude_spectrum};
use crate::geometry::CharacteristicFrequencies;
use crate::model::{BodyKind, Model};

/// Root mean square.
pub fn rms(x: &[f64]) -> f64 {
    (x.iter().map(|v| v * v).sum::<f64>() / x.len().max(1) as f64).sqrt()
}

/// Largest absolute value.
pub fn peak(x: &[f64]) -> f64 {
    x.iter().fold(0.0, |m, v| m.max(v.abs()))
}

/// Peak / RMS.
pub fn crest_factor(x: &[f64]) -> f64 {
    let r = rms(x);
    if r > 0.0 { peak(x) / r } else { 0.0 }
}

/// Normalised fourth central moment `n Σ(x−x̄)⁴ / (Σ(x−x̄)²)²`.
pub fn kurtosis(x: &[f64]) -> f64 {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    let (mut s2, mut s4) = (0.0, 0.0);
    for v in x {
        let d = (v - m) * (v - m);
        s2 += d;
        s4 += d * d;
    }
    if s2 > 0.0 { n * s4 / (s2 * s2) } else { 0.0 }
}

/// Amplitudes at `h f0`, h = 1..=n (largest bin within ±2 bins).
pub fn harmonic_amplitudes(spec: &Spectrum, f0: f64, n: usize) -> Vec<f64> {
    (1..=n)
        .map(|h| spec.amplitude_near(h as f64 * f0, 2))
        .collect()
}

/// Sideband energy `Σ_{h=1..harmonics} Σ_{j=1..orders} A(h f_m ± j spacing)²` [unit²].
pub fn sideband_energy(
    spec: &Spectrum,
    f_mesh: f64,
    harmonics: usize,
    spacing: f64,
    orders: usize,
) -> f64 {
    let mut e = 0.0;
    for h in 1..=harmonics {
        for j in 1..=orders {
            for sgn in [-1.0, 1.0] {
                let f = h as f64 * f_mesh + sgn * j as f64 * spacing;
                if f > 0.0 {
                    e += spec.amplitude_near(f, 2).powi(2);
                }
            }
        }
    }
    e
}

/// Unwraps angles wrapped to [0, 2π) (or any 2π range) into a continuous angle [rad].
pub fn unwrap_angles(wrapped: &[f64]) -> Vec<f64> {
    let mut out = Vec::with_capacity(wrapped.len());
    let mut acc = 0.0;
    let mut prev: Option<f64> = None;
    for &a in wrapped {
        if let Some(p) = prev {
            acc += (a - p + std::f64::consts::PI).rem_euclid(TAU) - std::f64::consts::PI;
        } else {
            acc = a;
        }
        out.push(acc);
        prev = Some(a);
    }
    out
}

/// Shaft angle [rad] at every sample from a pulse train (`> 0.5` = pulse), interpolated
/// linearly between pulses and extrapolated at the ends; `None` with fewer than 2 pulses.
pub fn angle_from_pulses(pulses: &[f64], pulses_per_rev: u32) -> Option<Vec<f64>> {
    let idx: Vec<usize> = (0..pulses.len()).filter(|&i| pulses[i] > 0.5).collect();
    if idx.len() < 2 {
        return None;
    }
    let step = TAU / pulses_per_rev as f64;
    let mut out = vec![0.0; pulses.len()];
    for (i, o) in out.iter_mut().enumerate() {
        let k = match idx.binary_search(&i) {
            Ok(k) => k.min(idx.len() - 2),
            Err(k) => k.saturating_sub(1).min(idx.len() - 2),
        };
        let (a, b) = (idx[k] as f64, idx[k + 1] as f64);
        *o = step * (k as f64 + (i as f64 - a) / (b - a));
    }
    Some(out)
}

/// A time-synchronous average over one revolution.
#[derive(Debug, Clone, PartialEq)]
pub struct Tsa {
    /// Averaged waveform, `points_per_rev` values over one revolution.
    pub average: Vec<f64>,
    /// Revolutions averaged.
    pub revolutions: usize,
}

/// TSA of `x` against the member angle `angle_rev` [revolutions] (monotonic, either
/// direction), resampled by linear interpolation at `points_per_rev` points per revolution.
/// `None` when the window holds less than one whole revolution.
pub fn time_synchronous_average(
    x: &[f64],
    angle_rev: &[f64],
    points_per_rev: usize,
) -> Option<Tsa> {
    let n = x.len().min(angle_rev.len());
    if n < 2 {
        return None;
    }
    let sgn = if angle_rev[n - 1] >= angle_rev[0] {
        1.0
    } else {
        -1.0
    };
    let a = |i: usize| sgn * angle_rev[i];
    let start = a(0).ceil();
    let revs = (a(n - 1) - start).floor();
    if revs < 1.0 {
        return None;
    }
    let revs = revs as usize;
    let m = points_per_rev;
    let mut avg = vec![0.0; m];
    let mut i = 0usize;
    for r in 0..revs {
        for (j, s) in avg.iter_mut().enumerate() {
            let target = start + r as f64 + j as f64 / m as f64;
            while i + 1 < n && a(i + 1) < target {
                i += 1;
            }
            let (a0, a1) = (a(i), a((i + 1).min(n - 1)));
            let f = if a1 > a0 {
                ((target - a0) / (a1 - a0)).clamp(0.0, 1.0)
            } else {
                0.0
            };
            *s += x[i] + f * (x[(i + 1).min(n - 1)] - x[i]);
        }
    }
    for s in avg.iter_mut() {
        *s /= revs as f64;
    }
    Some(Tsa {
        average: avg,
        revolutions: revs,
    })
}

/// TSA-based indicators of one member.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct MemberIndicators {
    /// Member name.
    pub member: String,
    /// Revolutions averaged.
    pub revolutions: usize,
    /// RMS of the TSA.
    pub tsa_rms: f64,
    /// FM0 (Stewart 1977).
    pub fm0: f64,
    /// FM4: kurtosis of the difference signal (Stewart 1977).
    pub fm4: f64,
    /// FM4 of the difference signal without the orders below Z/2 (the shaft-order and
    /// support-resonance band), i.e. of the tooth-meshing band only.
    pub fm4_high_orders: f64,
    /// Kurtosis of the residual signal (McFadden 1987).
    pub residual_kurtosis: f64,
}

/// FM0, FM4 and residual kurtosis of a TSA of a member with `teeth` teeth.
pub fn member_indicators(member: &str, tsa: &Tsa, teeth: usize) -> MemberIndicators {
    let m = tsa.average.len();
    let mut planner = RealFftPlanner::<f64>::new();
    let fwd = planner.plan_fft_forward(m);
    let inv = planner.plan_fft_inverse(m);
    let mut buf = tsa.average.clone();
    let mut spec = fwd.make_output_vec();
    fwd.process(&mut buf, &mut spec).expect("fft sizes");
    let nb = spec.len();
    let mut mesh_sum = 0.0;
    let mut h = 1;
    while h * teeth < nb {
        mesh_sum += 2.0 * spec[h * teeth].norm() / m as f64;
        h += 1;
    }
    let zero = Complex::new(0.0, 0.0);
    let mut resid = spec.clone();
    resid[0] = zero;
    for k in [1usize, 2] {
        if k < nb {
            resid[k] = zero;
        }
    }
    let mut h = 1;
    while h * teeth < nb {
        resid[h * teeth] = zero;
        h += 1;
    }
    let mut diff = resid.clone();
    let mut h = 1;
    while h * teeth < nb {
        for k in [h * teeth - 1, h * teeth + 1] {
            if k < nb {
                diff[k] = zero;
            }
        }
        h += 1;
    }
    // keep the inverse input Hermitian-valid: imaginary parts of DC and Nyquist are zero
    let back = |mut s: Vec<Complex<f64>>| {
        s[0].im = 0.0;
        if m.is_multiple_of(2) {
            s[nb - 1].im = 0.0;
        }
        let mut out = inv.make_output_vec();
        inv.process(&mut s, &mut out).expect("fft sizes");
        out
    };
    let mut hp = diff.clone();
    for c in hp.iter_mut().take(teeth / 2) {
        *c = zero;
    }
    let r = back(resid);
    let d = back(diff);
    let dh = back(hp);
    let max = tsa.average.iter().cloned().fold(f64::MIN, f64::max);
    let min = tsa.average.iter().cloned().fold(f64::MAX, f64::min);
    MemberIndicators {
        member: member.to_string(),
        revolutions: tsa.revolutions,
        tsa_rms: rms(&tsa.average),
        fm0: if mesh_sum > 0.0 {
            (max - min) / mesh_sum
        } else {
            0.0
        },
        fm4: kurtosis(&d),
        fm4_high_orders: kurtosis(&dh),
        residual_kurtosis: kurtosis(&r),
    }
}

/// The baseline indicator set of one window.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ConditionIndicators {
    /// RMS [unit].
    pub rms: f64,
    /// Peak [unit].
    pub peak: f64,
    /// Crest factor.
    pub crest_factor: f64,
    /// Kurtosis.
    pub kurtosis: f64,
    /// Mesh frequency used [Hz].
    pub mesh_frequency_hz: f64,
    /// Amplitudes at the first mesh harmonics [unit].
    pub mesh_harmonic_amplitudes: Vec<f64>,
    /// Sideband energy around the mesh harmonics at the sun, planet and ring fault
    /// frequencies [unit²].
    pub sideband_energy_sun: f64,
    /// Planet (2 f_p) sideband energy [unit²].
    pub sideband_energy_planet: f64,
    /// Ring (N f_r) sideband energy [unit²].
    pub sideband_energy_ring: f64,
    /// TSA indicators of sun, planet (all planets together) and ring.
    pub members: Vec<MemberIndicators>,
}

/// Number of mesh harmonics in the amplitude and sideband indicators.
pub const MESH_HARMONICS: usize = 3;

/// Computes the indicators of `x` (sampled at `fs`) with the input-shaft angle
/// `input_angle_rad` (unwrapped, same samples) for the gear set of `model`.
pub fn compute(model: &Model, x: &[f64], fs: f64, input_angle_rad: &[f64]) -> ConditionIndicators {
    let n = x.len().min(input_angle_rad.len());
    let dur = n as f64 / fs;
    let w = if n > 1 {
        (input_angle_rad[n - 1] - input_angle_rad[0]).abs() / ((n - 1) as f64 / fs)
    } else {
        0.0
    };
    let g = &model.config().gears;
    let f = CharacteristicFrequencies::new(model.ratios(), g.sun_teeth, model.planet_count(), w);
    let spec = amplitude_spectrum(&x[..n], fs);
    let mut members = Vec::new();
    let _ = dur;
    for (name, kind, teeth) in [
        ("sun", BodyKind::Sun, g.sun_teeth),
        ("planet", BodyKind::Planet(0), g.planet_teeth),
        ("ring", BodyKind::Ring, g.ring_teeth),
    ] {
        let Some(b) = model.bodies().iter().find(|b| b.kind == kind) else {
            continue;
        };
        if b.frame_speed_ratio == 0.0 {
            continue;
        }
        let rev: Vec<f64> = input_angle_rad[..n]
            .iter()
            .map(|a| a * b.frame_speed_ratio / TAU)
            .collect();
        let spr = fs / (w * b.frame_speed_ratio.abs() / TAU).max(1e-9);
        let ppr = (spr.ceil() as usize).next_power_of_two().clamp(64, 8192);
        if let Some(t) = time_synchronous_average(&x[..n], &rev, ppr) {
            members.push(member_indicators(name, &t, teeth as usize));
        }
    }
    ConditionIndicators {
        rms: rms(&x[..n]),
        peak: peak(&x[..n]),
        crest_factor: crest_factor(&x[..n]),
        kurtosis: kurtosis(&x[..n]),
        mesh_frequency_hz: f.mesh_hz,
        mesh_harmonic_amplitudes: harmonic_amplitudes(&spec, f.mesh_hz, MESH_HARMONICS),
        sideband_energy_sun: sideband_energy(&spec, f.mesh_hz, MESH_HARMONICS, f.sun_fault_hz, 2),
        sideband_energy_planet: sideband_energy(
            &spec,
            f.mesh_hz,
            MESH_HARMONICS,
            f.planet_fault_hz,
            2,
        ),
        sideband_energy_ring: sideband_energy(&spec, f.mesh_hz, MESH_HARMONICS, f.ring_fault_hz, 2),
        members,
    }
}

/// Envelope of the band `[f_lo, f_hi]` of `x` (FFT band-pass and Hilbert transform).
pub fn band_envelope(x: &[f64], fs: f64, f_lo: f64, f_hi: f64) -> Vec<f64> {
    let n = x.len();
    let mut planner = RealFftPlanner::<f64>::new();
    let fwd = planner.plan_fft_forward(n);
    let inv = planner.plan_fft_inverse(n);
    let mut buf = x.to_vec();
    let mut spec = fwd.make_output_vec();
    fwd.process(&mut buf, &mut spec).expect("fft sizes");
    let res = fs / n as f64;
    for (k, c) in spec.iter_mut().enumerate() {
        let f = k as f64 * res;
        if f < f_lo || f > f_hi {
            *c = Complex::new(0.0, 0.0);
        }
    }
    let mut hil: Vec<Complex<f64>> = spec.iter().map(|c| Complex::new(c.im, -c.re)).collect();
    spec[0].im = 0.0;
    hil[0] = Complex::new(0.0, 0.0);
    if n.is_multiple_of(2) {
        let l = spec.len() - 1;
        spec[l].im = 0.0;
        hil[l] = Complex::new(0.0, 0.0);
    }
    let mut a = inv.make_output_vec();
    let mut b = inv.make_output_vec();
    inv.process(&mut spec, &mut a).expect("fft sizes");
    inv.process(&mut hil, &mut b).expect("fft sizes");
    a.iter()
        .zip(&b)
        .map(|(p, q)| (p * p + q * q).sqrt() / n as f64)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statistics_of_known_signals() {
        let x: Vec<f64> = (0..10000).map(|i| (TAU * i as f64 / 100.0).sin()).collect();
        assert!((rms(&x) - 0.5f64.sqrt()).abs() < 1e-6);
        assert!((crest_factor(&x) - 2f64.sqrt()).abs() < 1e-3);
        assert!((kurtosis(&x) - 1.5).abs() < 1e-3);
    }

    #[test]
    fn tsa_recovers_a_synchronous_waveform_and_fm4_sees_an_impulse() {
        // member turning at a slowly varying speed; waveform: mesh tone of 20 teeth plus one
        // impulse per revolution
        let n = 40000;
        let mut ang = vec![0.0; n];
        for i in 1..n {
            ang[i] = ang[i - 1] + (1.0 + 0.05 * (i as f64 * 1e-4).sin()) / 400.0;
        }
        let wave = |a: f64, imp: f64| {
            let p = a.rem_euclid(1.0);
            (TAU * 20.0 * p).sin() + imp * (-((p - 0.5) / 0.004).powi(2)).exp()
        };
        let healthy: Vec<f64> = ang.iter().map(|&a| wave(a, 0.0)).collect();
        let faulty: Vec<f64> = ang.iter().map(|&a| wave(a, 0.5)).collect();
        let t = time_synchronous_average(&healthy, &ang, 256).unwrap();
        assert!(t.revolutions >= 98);
        for (j, v) in t.average.iter().enumerate() {
            assert!((v - wave(j as f64 / 256.0, 0.0)).abs() < 0.01);
        }
        let t2 = time_synchronous_average(&faulty, &ang, 256).unwrap();
        let h = member_indicators("x", &t, 20);
        let f = member_indicators("x", &t2, 20);
        assert!(
            f.fm4 > 10.0 && f.fm4 > 2.0 * h.fm4.max(1.0),
            "{} {}",
            h.fm4,
            f.fm4
        );
        assert!((h.fm0 - 2.0).abs() < 0.05, "{}", h.fm0);
    }

    #[test]
    fn pulses_give_the_angle() {
        let mut p = vec![0.0; 1000];
        for k in 0..10 {
            p[50 + 100 * k] = 1.0;
        }
        let a = angle_from_pulses(&p, 1).unwrap();
        assert!((a[150] - TAU).abs() < 1e-12 && (a[200] - 1.5 * TAU).abs() < 1e-12);
    }

    #[test]
    fn envelope_of_am_tone() {
        let fs = 10000.0;
        let x: Vec<f64> = (0..10000)
            .map(|i| {
                let t = i as f64 / fs;
                (1.0 + 0.5 * (TAU * 20.0 * t).cos()) * (TAU * 2000.0 * t).sin()
            })
            .collect();
        let e = band_envelope(&x, fs, 1500.0, 2500.0);
        assert!(
            (e[2500] - (1.0 + 0.5 * (TAU * 20.0 * 0.25).cos())).abs() < 0.01,
            "{}",
            e[2500]
        );
    }
}
