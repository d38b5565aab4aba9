//! Significant peaks of an amplitude spectrum, each labelled with its nearest combination
//! tone `n·f_m + m1·f_s + m2·f_p + m3·f_r` (Zhang et al. 2025, Eqs. 23-25: mesh harmonics,
//! first modulation by the sun rotation, second modulation by planet spin and ring rotation).
//!
//! Pure functions over [`Spectrum`]; the labels are chosen by *simplicity first*: among the
//! combinations within the tolerance of a peak, the one with the smallest modulation order
//! `|m1| + |m2| + |m3|` wins, then the nearest. Combination tones are dense (with order ≤ 4
//! there is one every ~12 Hz near each mesh harmonic), so the label's `error_hz` and `order`
//! are reported with it: a high-order label with a large error is a weak explanation.

use serde::{Deserialize, Serialize};
use std::fmt;

use crate::analysis::spectrum::Spectrum;
use crate::geometry::CharacteristicFrequencies;

/// The base frequencies of the combinations [Hz].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Basis {
    /// Mesh frequency f_m.
    pub mesh_hz: f64,
    /// Sun rotation frequency f_s.
    pub sun_hz: f64,
    /// Planet spin frequency f_p (relative to the carrier).
    pub planet_hz: f64,
    /// Ring rotation frequency f_r.
    pub ring_hz: f64,
}

impl From<&CharacteristicFrequencies> for Basis {
    fn from(f: &CharacteristicFrequencies) -> Self {
        Basis {
            mesh_hz: f.mesh_hz,
            sun_hz: f.sun_hz,
            planet_hz: f.planet_hz,
            ring_hz: f.ring_hz,
        }
    }
}

/// A combination tone `n·f_m + m1·f_s + m2·f_p + m3·f_r` (n ≥ 0; m's signed).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Combination {
    /// Mesh harmonic n.
    pub n: u32,
    /// Multiple of the sun rotation frequency.
    pub m1: i32,
    /// Multiple of the planet spin frequency.
    pub m2: i32,
    /// Multiple of the ring rotation frequency.
    pub m3: i32,
}

impl Combination {
    /// Frequency [Hz].
    pub fn frequency_hz(&self, b: &Basis) -> f64 {
        self.n as f64 * b.mesh_hz
            + self.m1 as f64 * b.sun_hz
            + self.m2 as f64 * b.planet_hz
            + self.m3 as f64 * b.ring_hz
    }

    /// Modulation order `|m1| + |m2| + |m3|`.
    pub fn order(&self) -> u32 {
        self.m1.unsigned_abs() + self.m2.unsigned_abs() + self.m3.unsigned_abs()
    }
}

impl fmt::Display for Combination {
    /// `f_m`, `2f_m+f_s-3f_p`, `f_p-f_r`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut out = String::new();
        let mut term = |k: i64, name: &str| {
            if k == 0 {
                return;
            }
            let sign = if k < 0 {
                "-"
            } else if out.is_empty() {
                ""
            } else {
                "+"
            };
            let mag = k.unsigned_abs();
            if mag == 1 {
                out.push_str(&format!("{sign}{name}"));
            } else {
                out.push_str(&format!("{sign}{mag}{name}"));
            }
        };
        term(self.n as i64, "f_m");
        term(self.m1 as i64, "f_s");
        term(self.m2 as i64, "f_p");
        term(self.m3 as i64, "f_r");
        if out.is_empty() {
            out.push('0');
        }
        f.write_str(&out)
    }
}

/// Search space and tolerance of the labelling.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LabelOptions {
    /// Largest mesh harmonic n considered (default 4).
    pub max_mesh_harmonic: u32,
    /// Largest modulation order `|m1| + |m2| + |m3|` considered (default 4).
    pub max_order: u32,
    /// A label within this distance of the peak counts as an explanation [Hz]; `None` takes
    /// 0.75 of the spectrum's bin spacing.
    pub tolerance_hz: Option<f64>,
    /// Sample rate of the signal [Hz]. When given, a combination above the Nyquist frequency
    /// is matched at its alias `|f − k f_s|` in `[0, f_s/2]` (a sampled simulation output
    /// folds 4 f_m = 28.8 kHz to 22.4 kHz at 51.2 kHz) and flagged `aliased`.
    pub sample_rate_hz: Option<f64>,
}

impl Default for LabelOptions {
    fn default() -> Self {
        LabelOptions {
            max_mesh_harmonic: 6,
            max_order: 4,
            tolerance_hz: None,
            sample_rate_hz: None,
        }
    }
}

/// Where a tone of frequency `f` appears when sampled at `fs`: in `[0, fs/2]`.
pub fn alias_hz(f: f64, fs: f64) -> f64 {
    let r = f.rem_euclid(fs);
    if r > 0.5 * fs { fs - r } else { r }
}

/// A peak's label.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Label {
    /// The combination.
    pub combination: Combination,
    /// Its frequency [Hz].
    pub frequency_hz: f64,
    /// Peak frequency minus the combination's [Hz].
    pub error_hz: f64,
    /// Whether |error| is within the tolerance; if not, the label is only the nearest
    /// combination and the peak is unexplained by Eqs. 23-25 within the search space.
    pub within_tolerance: bool,
    /// The combination lies above the Nyquist frequency; `frequency_hz` is its alias.
    pub aliased: bool,
}

impl Label {
    /// `f_m+f_s`, with ` (alias)` appended for an aliased combination and `?` prefixed when
    /// outside the tolerance.
    pub fn text(&self) -> String {
        format!(
            "{}{}{}",
            if self.within_tolerance { "" } else { "? " },
            self.combination,
            if self.aliased { " (alias)" } else { "" }
        )
    }
}

/// All combinations of the search space with a positive frequency, sorted by
/// (order, n, m1, m2, m3) so the first hit within tolerance is the simplest.
pub fn combinations(basis: &Basis, opts: &LabelOptions) -> Vec<Combination> {
    let m = opts.max_order as i32;
    let mut v = Vec::new();
    for n in 0..=opts.max_mesh_harmonic {
        for m1 in -m..=m {
            for m2 in -(m - m1.abs())..=(m - m1.abs()) {
                let r = m - m1.abs() - m2.abs();
                for m3 in -r..=r {
                    let c = Combination { n, m1, m2, m3 };
                    if c.frequency_hz(basis) > 1e-9 {
                        v.push(c);
                    }
                }
            }
        }
    }
    v.sort_by_key(|c| {
        (
            c.order(),
            c.n,
            c.m1.abs(),
            c.m2.abs(),
            c.m3.abs(),
            -c.m1,
            -c.m2,
        )
    });
    v
}

/// The modulation orders an aliased combination counts above its own in the ranking of
/// [`label_with`].
pub const ALIAS_PENALTY: u32 = 2;

/// Labels frequency `f` [Hz] from the pre-sorted `candidates` (see [`combinations`]):
/// the simplest combination within `tolerance_hz`, else the nearest one (flagged). Ranking:
/// the complexity (the modulation order, plus [`ALIAS_PENALTY`] for a combination above
/// Nyquist, compared at its alias [`alias_hz`] when `sample_rate_hz` is given), then the mesh
/// harmonic, then the distance. A fold takes a second mechanism (the sampling) to explain a
/// peak, so it must be simpler by more than that to win: at 7784 Hz `f_m+3f_p` (order 3,
/// 0.2 Hz off) beats `6f_m+f_s+f_r (alias)` (order 2, 7.2 Hz; issue 15), at 22205 Hz
/// `4f_m+f_p (alias)` (order 1, 0.4 Hz) still beats `3f_m+4f_s` (order 4, 5 Hz).
pub fn label_with(
    f: f64,
    basis: &Basis,
    candidates: &[Combination],
    tolerance_hz: f64,
    sample_rate_hz: Option<f64>,
) -> Label {
    type Best = ((u32, u32, f64), f64, Combination, bool);
    let mut best_in: Option<Best> = None;
    let mut nearest: Option<(f64, Combination, bool)> = None;
    for c in candidates {
        let fc = c.frequency_hz(basis);
        let (fa, aliased) = match sample_rate_hz {
            Some(fs) if fc > 0.5 * fs => (alias_hz(fc, fs), true),
            _ => (fc, false),
        };
        let e = f - fa;
        if e.abs() <= tolerance_hz {
            let complexity = c.order() + if aliased { ALIAS_PENALTY } else { 0 };
            let key = (complexity, c.n, e.abs());
            let better = match &best_in {
                None => true,
                Some((k, ..)) => {
                    (key.0, key.1) < (k.0, k.1) || ((key.0, key.1) == (k.0, k.1) && key.2 < k.2)
                }
            };
            if better {
                best_in = Some((key, e, *c, aliased));
            }
        }
        if nearest.is_none_or(|(ne, _, _)| e.abs() < ne.abs()) {
            nearest = Some((e, *c, aliased));
        }
    }
    let (within, e, c, aliased) = match (best_in, nearest) {
        (Some((_, e, c, a)), _) => (true, e, c, a),
        (None, Some((e, c, a))) => (false, e, c, a),
        (None, None) => (
            false,
            f,
            Combination {
                n: 0,
                m1: 0,
                m2: 0,
                m3: 0,
            },
            false,
        ),
    };
    Label {
        combination: c,
        frequency_hz: f - e,
        error_hz: e,
        within_tolerance: within,
        aliased,
    }
}

/// Labels one frequency with a fresh candidate list (convenience for single look-ups).
pub fn label(f: f64, basis: &Basis, opts: &LabelOptions, tolerance_hz: f64) -> Label {
    label_with(
        f,
        basis,
        &combinations(basis, opts),
        tolerance_hz,
        opts.sample_rate_hz,
    )
}

/// Which local maxima count as significant peaks.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PeakOptions {
    /// Ignore peaks below this frequency [Hz] (DC and drift; default 10).
    pub min_frequency_hz: f64,
    /// Ignore peaks above this frequency [Hz] (default: Nyquist).
    pub max_frequency_hz: Option<f64>,
    /// A peak must reach this fraction of the largest amplitude in the band (default 1e-3,
    /// i.e. 60 dB below the largest line).
    pub relative_threshold: f64,
    /// A peak must exceed this multiple of the median amplitude in the band, the noise floor
    /// (default 10).
    pub floor_factor: f64,
    /// A peak is the largest bin within ± this many bins (default 3: the Hann main lobe is
    /// ± 2 bins, so window leakage never counts as a peak).
    pub neighbourhood_bins: usize,
    /// At most this many peaks, the largest (default 40).
    pub max_peaks: usize,
    /// Labelling.
    pub label: LabelOptions,
}

impl Default for PeakOptions {
    fn default() -> Self {
        PeakOptions {
            min_frequency_hz: 10.0,
            max_frequency_hz: None,
            relative_threshold: 1e-3,
            floor_factor: 10.0,
            neighbourhood_bins: 3,
            max_peaks: 40,
            label: LabelOptions::default(),
        }
    }
}

/// One significant peak.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Peak {
    /// Frequency refined by parabolic interpolation of the log amplitude [Hz].
    pub frequency_hz: f64,
    /// Amplitude of the sinusoid, corrected for the Hann scalloping loss at the refined
    /// offset (signal unit).
    pub amplitude: f64,
    /// Amplitude of the largest bin, uncorrected.
    pub bin_amplitude: f64,
    /// Index of the largest bin.
    pub bin: usize,
    /// Nearest combination tone.
    pub label: Label,
}

/// Hann window amplitude response at `d` bins from a tone (d in [-0.5, 0.5] here).
fn hann_response(d: f64) -> f64 {
    if d.abs() < 1e-9 {
        return 1.0;
    }
    let x = std::f64::consts::PI * d;
    (x.sin() / x / (1.0 - d * d)).abs()
}

/// The significant peaks of a Hann-windowed amplitude spectrum (from
/// [`crate::analysis::spectrum::amplitude_spectrum`] or `averaged_spectrum`), sorted by
/// frequency, each labelled (see [`label_with`]).
pub fn find_peaks(spec: &Spectrum, basis: &Basis, opts: &PeakOptions) -> Vec<Peak> {
    let a = &spec.amplitude;
    let res = spec.resolution_hz;
    if a.len() < 3 || res.is_nan() || res <= 0.0 {
        return Vec::new();
    }
    let lo = ((opts.min_frequency_hz / res).ceil() as usize).max(1);
    let hi_f = opts.max_frequency_hz.unwrap_or(f64::INFINITY);
    let hi = ((hi_f / res).floor().min((a.len() - 2) as f64)) as usize;
    if lo > hi {
        return Vec::new();
    }
    let band = &a[lo..=hi];
    let max = band.iter().cloned().fold(0.0, f64::max);
    let mut sorted = band.to_vec();
    sorted.sort_by(|x, y| x.total_cmp(y));
    let median = sorted[sorted.len() / 2];
    let threshold = (opts.relative_threshold * max).max(opts.floor_factor * median);
    let w = opts.neighbourhood_bins.max(1);
    let tol = opts.label.tolerance_hz.unwrap_or(0.75 * res);
    let cands = combinations(basis, &opts.label);
    let mut peaks = Vec::new();
    for k in lo..=hi {
        let v = a[k];
        if v.is_nan() || v <= threshold {
            continue;
        }
        let l = k.saturating_sub(w);
        let r = (k + w).min(a.len() - 1);
        // strict maximum to the left, non-strict to the right: one bin per plateau
        if a[l..k].iter().any(|&x| x >= v) || a[k + 1..=r].iter().any(|&x| x > v) {
            continue;
        }
        let (y0, y1, y2) = (
            a[k - 1].max(1e-300).ln(),
            v.max(1e-300).ln(),
            a[k + 1].max(1e-300).ln(),
        );
        let den = y0 - 2.0 * y1 + y2;
        let d = if den.abs() > 1e-300 {
            (0.5 * (y0 - y2) / den).clamp(-0.5, 0.5)
        } else {
            0.0
        };
        let f = (k as f64 + d) * res;
        peaks.push(Peak {
            frequency_hz: f,
            amplitude: v / hann_response(d),
            bin_amplitude: v,
            bin: k,
            label: label_with(f, basis, &cands, tol, opts.label.sample_rate_hz),
        });
    }
    peaks.sort_by(|x, y| y.amplitude.total_cmp(&x.amplitude));
    peaks.truncate(opts.max_peaks);
    peaks.sort_by(|x, y| x.frequency_hz.total_cmp(&y.frequency_hz));
    peaks
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::spectrum::averaged_spectrum;
    use crate::geometry::{Arrangement, SpeedRatios};

    fn paper_basis() -> Basis {
        let r = SpeedRatios::new(Arrangement::Star, 48, 37, 122);
        let f = CharacteristicFrequencies::new(&r, 48, 5, 9000.0 * std::f64::consts::PI / 30.0);
        Basis::from(&f)
    }

    fn c(n: u32, m1: i32, m2: i32, m3: i32) -> Combination {
        Combination { n, m1, m2, m3 }
    }

    #[test]
    fn combinations_print_like_the_paper() {
        assert_eq!(c(1, 0, 0, 0).to_string(), "f_m");
        assert_eq!(c(2, 1, -3, 0).to_string(), "2f_m+f_s-3f_p");
        assert_eq!(c(0, 0, 1, -1).to_string(), "f_p-f_r");
        assert_eq!(c(0, -1, 2, 0).to_string(), "-f_s+2f_p");
        assert_eq!(c(0, 0, 0, 0).to_string(), "0");
    }

    #[test]
    fn exact_combination_tones_get_their_own_label() {
        // reference: f_s = 150, f_m = 7200, f_p = 7200/37, f_r = 7200/122 Hz (facts.md §1);
        // no two combinations of order <= 4 coincide (37 f_p = 48 f_s = 122 f_r needs order
        // >= 24), so an exact tone must be labelled with itself
        let b = paper_basis();
        let opts = LabelOptions::default();
        let cands = combinations(&b, &opts);
        for want in [
            c(1, 0, 0, 0),
            c(3, 0, 0, 0),
            c(1, 1, 0, 0),
            c(1, -2, 0, 0),
            c(1, 0, -1, 0),
            c(2, 0, 0, 1),
            c(0, 0, 1, 0),
            c(0, 0, 0, 1),
            c(0, 0, 1, -1),
            c(0, 0, 2, 0),
            c(1, 1, -1, 1),
        ] {
            let f = want.frequency_hz(&b);
            let l = label_with(f, &b, &cands, 0.2, None);
            assert_eq!(
                l.combination, want,
                "{want} at {f} Hz got {}",
                l.combination
            );
            assert!(l.within_tolerance && l.error_hz.abs() < 1e-9);
        }
        // a frequency far from everything simple is flagged
        let l = label_with(3333.3, &b, &cands, 0.2, None);
        assert!(!l.within_tolerance, "{:?}", l);
    }

    #[test]
    fn tones_above_nyquist_are_labelled_at_their_alias() {
        // 51.2 kHz sampling: 4 f_m = 28.8 kHz folds to 22.4 kHz, 5 f_m = 36 kHz to 15.2 kHz,
        // 4 f_m + f_p to 22.4 kHz - f_p
        let b = paper_basis();
        let opts = LabelOptions {
            sample_rate_hz: Some(51200.0),
            ..Default::default()
        };
        for (f, want) in [
            (22400.0, c(4, 0, 0, 0)),
            (15200.0, c(5, 0, 0, 0)),
            (22400.0 - b.planet_hz, c(4, 0, 1, 0)),
        ] {
            let l = label(f, &b, &opts, 1.0);
            assert_eq!(l.combination, want, "{f}: {}", l.text());
            assert!(l.aliased && l.within_tolerance);
            assert_eq!(l.text(), format!("{want} (alias)"));
        }
        // below Nyquist nothing changes
        let l = label(7200.0, &b, &opts, 1.0);
        assert!(!l.aliased && l.combination == c(1, 0, 0, 0));
        assert!((alias_hz(28800.0, 51200.0) - 22400.0).abs() < 1e-9);
    }

    #[test]
    fn a_tone_of_the_band_wins_over_an_aliased_one() {
        // issue 15: at 51.2 kHz, 6 f_m + f_s + f_r = 43409.0 Hz folds to 7791.0 Hz, and
        // f_m + 3 f_p = 7783.8 Hz; a peak at 7784 Hz is f_m + 3 f_p (0.2 Hz), not the alias
        // of order 2 (7.2 Hz), although both are within an 8 Hz tolerance
        let b = paper_basis();
        let opts = LabelOptions {
            sample_rate_hz: Some(51200.0),
            ..Default::default()
        };
        let alias = alias_hz(c(6, 1, 0, 1).frequency_hz(&b), 51200.0);
        assert!((alias - 7784.0).abs() < 8.0, "{alias}");
        let l = label(7784.0, &b, &opts, 8.0);
        assert_eq!(l.combination, c(1, 0, 3, 0), "{}", l.text());
        assert!(!l.aliased && l.within_tolerance);
        // where no tone of the band fits, the alias still labels the peak
        let l = label(alias, &b, &opts, 0.5);
        assert_eq!(l.combination, c(6, 1, 0, 1), "{}", l.text());
        assert!(l.aliased);
        // and a much simpler fold still wins over a complicated tone of the band: at
        // 22205.4 Hz, 4 f_m + f_p folds to within 0.01 Hz, 3 f_m + 4 f_s = 22200 Hz lies 5 Hz off
        let f = alias_hz(c(4, 0, 1, 0).frequency_hz(&b), 51200.0);
        let l = label(f, &b, &opts, 8.0);
        assert_eq!(l.combination, c(4, 0, 1, 0), "{}", l.text());
        assert!(l.aliased);
    }

    #[test]
    fn simplest_label_within_tolerance_wins_over_nearest() {
        let b = paper_basis();
        // 0.4 Hz above f_m: f_m (order 0) wins even if a higher-order tone were nearer
        let l = label(7200.4, &b, &LabelOptions::default(), 1.0);
        assert_eq!(l.combination, c(1, 0, 0, 0));
        assert!((l.error_hz - 0.4).abs() < 1e-9);
    }

    /// Deterministic pseudo-random numbers in [-1, 1) (64-bit LCG, Knuth's constants).
    fn noise(n: usize, seed: u64) -> Vec<f64> {
        let mut s = seed;
        (0..n)
            .map(|_| {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
            })
            .collect()
    }

    #[test]
    fn synthetic_spectrum_peaks_are_found_labelled_and_measured() {
        let b = paper_basis();
        let fs = 51200.0;
        let n = 51200; // 1 s
        let tones = [
            (c(1, 0, 0, 0), 100.0),
            (c(2, 0, 0, 0), 30.0),
            (c(1, 1, 0, 0), 10.0),
            (c(1, 0, -1, 0), 8.0),
            (c(0, 0, 1, 0), 20.0),
            (c(0, 0, 0, 1), 15.0),
            (c(0, 0, 1, -1), 5.0),
            (c(3, 0, 0, -2), 4.0),
        ];
        let nz = noise(n, 7);
        let x: Vec<f64> = (0..n)
            .map(|i| {
                let t = i as f64 / fs;
                let mut v = 500.0 + 0.05 * nz[i];
                for (k, (cmb, a)) in tones.iter().enumerate() {
                    v += a * (std::f64::consts::TAU * cmb.frequency_hz(&b) * t + k as f64).sin();
                }
                v
            })
            .collect();
        let spec = averaged_spectrum(&x, fs, 8192);
        let peaks = find_peaks(&spec, &b, &PeakOptions::default());
        assert_eq!(peaks.len(), tones.len(), "{peaks:#?}");
        for (cmb, a) in tones {
            let p = peaks
                .iter()
                .find(|p| p.label.combination == cmb)
                .unwrap_or_else(|| panic!("{cmb} not found in {peaks:#?}"));
            assert!(p.label.within_tolerance);
            // refined frequency within 0.1 bin, amplitude within 2 % after the Hann
            // scalloping correction (the raw bin can be 15 % low off-bin)
            assert!(
                (p.frequency_hz - cmb.frequency_hz(&b)).abs() < 0.1 * spec.resolution_hz,
                "{cmb}: {} vs {}",
                p.frequency_hz,
                cmb.frequency_hz(&b)
            );
            assert!(
                (p.amplitude / a - 1.0).abs() < 0.02,
                "{cmb}: {} vs {a}",
                p.amplitude
            );
        }
    }

    #[test]
    fn a_pure_tone_gives_exactly_one_peak_and_noise_gives_none() {
        let b = paper_basis();
        let fs = 51200.0;
        let x: Vec<f64> = (0..16384)
            .map(|i| 3.0 * (std::f64::consts::TAU * 7213.7 * i as f64 / fs).sin())
            .collect();
        let p = find_peaks(
            &averaged_spectrum(&x, fs, 4096),
            &b,
            &PeakOptions::default(),
        );
        assert_eq!(p.len(), 1, "{p:#?}");
        let y = noise(16384, 3);
        let q = find_peaks(
            &averaged_spectrum(&y, fs, 4096),
            &b,
            &PeakOptions::default(),
        );
        assert!(q.is_empty(), "{q:#?}");
    }
}
