//! The spectra of planet 1's sun–planet force ([`SPECTRA`]: `spectra/<scenario>/`) and the
//! rows of the report's peak table.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::Result;

use super::runs::{Job, SPECTRA};
use super::{Results, SIZE};
use crate::studies::cli::{SpectrumRequest, spectrum_report};
use crate::studies::peaks::{Peak, PeakOptions};

/// Writes the spectrum of each scenario of [`SPECTRA`] into `out/spectra/<scenario>/` and
/// returns the peak table's rows (markdown, one line per scenario).
pub(super) fn write_spectra(jobs: &[Job], r: Results<'_>, out: &Path) -> Result<String> {
    let mut peak_text = String::new();
    for name in SPECTRA {
        let o = r.get(name);
        let dir = out.join("spectra").join(name);
        let fs_hz = jobs[0].cfg.solver.sample_rate_hz;
        let rep = spectrum_report(&SpectrumRequest {
            x: &o.sp1,
            fs_hz,
            basis: o.metrics.characteristic_frequencies_hz,
            channel: "F_sp1",
            unit: "N",
            source: name,
            segment_s: 0.1,
            peaks: &PeakOptions::default(),
            out: &dir,
            size: SIZE,
        })?;
        // unexplained lines: the nearest natural frequency (linearized modes, mean stiffness)
        let job = jobs.iter().find(|j| j.name == name).expect("spectrum job");
        let modes: Vec<f64> = crate::analysis::modal::modes(&crate::Model::new(&job.cfg)?)
            .iter()
            .map(|m| m.frequency_hz)
            .collect();
        let _ = writeln!(
            peak_text,
            "| `{name}` | {} | ![](spectra/{name}/spectrum.png) |",
            largest_peaks(&rep.peaks, &modes)
        );
    }
    Ok(peak_text)
}

/// The 12 largest peaks, `; `-separated, each as [`peak_entry`].
fn largest_peaks(peaks: &[Peak], mode_frequencies_hz: &[f64]) -> String {
    let mut p = peaks.to_vec();
    p.sort_by(|a, b| b.amplitude.total_cmp(&a.amplitude));
    let list: Vec<String> = p
        .iter()
        .take(12)
        .map(|p| peak_entry(p, mode_frequencies_hz))
        .collect();
    list.join("; ")
}

/// One peak of the table: its label, frequency and amplitude, or, when no combination tone
/// explains it, `unlabelled` with the nearest of `mode_frequencies_hz` (NaN when none).
fn peak_entry(p: &Peak, mode_frequencies_hz: &[f64]) -> String {
    if p.label.within_tolerance {
        format!(
            "{} {:.0} Hz: {:.1} N",
            p.label.text(),
            p.frequency_hz,
            p.amplitude
        )
    } else {
        let near = mode_frequencies_hz
            .iter()
            .copied()
            .min_by(|a, b| {
                (a - p.frequency_hz)
                    .abs()
                    .total_cmp(&(b - p.frequency_hz).abs())
            })
            .unwrap_or(f64::NAN);
        format!(
            "unlabelled {:.0} Hz: {:.1} N (nearest mode {near:.0} Hz)",
            p.frequency_hz, p.amplitude
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::studies::peaks::{Combination, Label};

    fn peak(f: f64, a: f64, explained: bool) -> Peak {
        Peak {
            frequency_hz: f,
            amplitude: a,
            bin_amplitude: a,
            bin: 0,
            label: Label {
                combination: Combination {
                    n: 1,
                    m1: 0,
                    m2: 1,
                    m3: 0,
                },
                frequency_hz: f,
                error_hz: 0.0,
                within_tolerance: explained,
                aliased: false,
            },
        }
    }

    #[test]
    fn unexplained_peaks_name_the_nearest_mode() {
        let modes = [150.0, 980.0, 1210.0];
        assert_eq!(
            peak_entry(&peak(1000.4, 12.34, false), &modes),
            "unlabelled 1000 Hz: 12.3 N (nearest mode 980 Hz)"
        );
        assert_eq!(
            peak_entry(&peak(1000.0, 1.0, false), &[]),
            "unlabelled 1000 Hz: 1.0 N (nearest mode NaN Hz)"
        );
        assert_eq!(
            peak_entry(&peak(7200.0, 5.0, true), &modes),
            format!("{} 7200 Hz: 5.0 N", peak(7200.0, 5.0, true).label.text())
        );
    }

    #[test]
    fn table_lists_the_twelve_largest_by_amplitude() {
        let ps: Vec<Peak> = (1..=14)
            .map(|k| peak(k as f64 * 100.0, k as f64, false))
            .collect();
        let s = largest_peaks(&ps, &[]);
        let entries: Vec<&str> = s.split("; ").collect();
        assert_eq!(entries.len(), 12);
        assert!(entries[0].starts_with("unlabelled 1400 Hz: 14.0 N"));
        assert!(entries[11].starts_with("unlabelled 300 Hz: 3.0 N"));
    }
}
