//! `gearbox_twin spectrum` over a `run` time series, and the spectrum analysis and outputs
//! shared by every source of samples ([`spectrum_report`]: a `run` CSV, a recorded bag, the
//! paper report): Welch spectrum, labelled peaks, `peaks.csv`/`peaks.json` and the PNGs.

use std::fs;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use plotters::prelude::*;

use super::read_config;
use crate::analysis::spectrum::averaged_spectrum;
use crate::geometry::{CharacteristicFrequencies, SpeedRatios};
use crate::studies::StudyError;
use crate::studies::peaks::{Basis, Peak, PeakOptions, find_peaks};

/// PNG size (width, height) of the `spectrum` command's plots.
pub const SPECTRUM_PNG_SIZE: (u32, u32) = (1400, 800);

/// Options of `gearbox_twin spectrum` over a `gearbox_twin run` time series.
#[derive(Debug, Clone)]
pub struct SpectrumOptions {
    /// `timeseries.csv` of `gearbox_twin run`, or its directory.
    pub input: PathBuf,
    /// Column (channel) name, e.g. `sun_planet1_left_force_n` or `ring_acc_x_m_s2`.
    pub column: String,
    /// Output directory (created): `peaks.csv`, `peaks.json`, `spectrum.png`,
    /// `spectrum_mesh.png`.
    pub out: PathBuf,
    /// Leading time excluded [s].
    pub settle_s: f64,
    /// Welch segment length [s] (50 % overlap, Hann); the resolution is its inverse.
    pub segment_s: f64,
    /// Config for the characteristic frequencies when the input directory has no
    /// `summary.json` (`None` = embedded default).
    pub config: Option<PathBuf>,
    /// Peak detection and labelling.
    pub peaks: PeakOptions,
}

/// Result of [`spectrum_command`].
#[derive(Debug, Clone, serde::Serialize)]
pub struct SpectrumReport {
    /// Channel.
    pub column: String,
    /// Sample rate [Hz].
    pub sample_rate_hz: f64,
    /// Frequency resolution [Hz].
    pub resolution_hz: f64,
    /// Segments averaged.
    pub segments: usize,
    /// Base frequencies used for the labels [Hz].
    pub basis: Basis,
    /// Label tolerance [Hz].
    pub tolerance_hz: f64,
    /// Significant peaks, by frequency.
    pub peaks: Vec<Peak>,
}

/// `gearbox_twin spectrum`: averaged Hann spectrum of one channel of a run's time series,
/// its significant peaks labelled with the nearest combination tone (Eqs. 23-25), written as
/// `peaks.csv`/`peaks.json` and two PNGs (full band; ± 8 f_s around f_m) with the labels.
/// The sample rate comes from the time column; f_m, f_s, f_p, f_r from `summary.json` next
/// to the CSV (`characteristic_frequencies_hz`), else from the config at its input speed.
/// A missing file or column, or too few samples → `StudyError::Input` (exit 2).
pub fn spectrum_command(opts: &SpectrumOptions) -> Result<SpectrumReport> {
    let csv_path = if opts.input.is_dir() {
        opts.input.join("timeseries.csv")
    } else {
        opts.input.clone()
    };
    let input_err = |m: String| anyhow::Error::from(StudyError::Input(m));
    let (t, x) = read_column(&csv_path, &opts.column, opts.settle_s)?;
    if x.len() < 64 || x.iter().any(|v| !v.is_finite()) {
        return Err(input_err(format!(
            "`{}`: need at least 64 finite samples after {} s, got {}",
            opts.column,
            opts.settle_s,
            x.len()
        )));
    }
    let fs_hz = (t.len() - 1) as f64 / (t[t.len() - 1] - t[0]);
    let summary_path = csv_path.with_file_name("summary.json");
    let basis = match fs::read_to_string(&summary_path)
        .ok()
        .and_then(|s| basis_from_summary(&s))
    {
        Some(b) => b,
        None => basis_from_config(opts.config.as_deref(), None)?,
    };
    let source = csv_path
        .parent()
        .and_then(|p| p.file_name())
        .map_or(String::new(), |s| s.to_string_lossy().into_owned());
    spectrum_report(&SpectrumRequest {
        x: &x,
        fs_hz,
        basis,
        channel: &opts.column,
        unit: unit_of(&opts.column),
        source: &source,
        segment_s: opts.segment_s,
        peaks: &opts.peaks,
        out: &opts.out,
        size: SPECTRUM_PNG_SIZE,
    })
}

/// The `time_s` column and the column `column` of a CSV file, from the first row at or after
/// `settle_s`; an unparsable value reads as NaN. Unreadable file or a missing column →
/// `StudyError::Input`.
fn read_column(csv_path: &Path, column: &str, settle_s: f64) -> Result<(Vec<f64>, Vec<f64>)> {
    let input_err = |m: String| anyhow::Error::from(StudyError::Input(m));
    let mut rd = csv::Reader::from_path(csv_path)
        .map_err(|e| input_err(format!("cannot read {}: {e}", csv_path.display())))?;
    let header = rd.headers()?.clone();
    let col = header.iter().position(|h| h == column).ok_or_else(|| {
        input_err(format!(
            "{} has no column `{}` (columns: {})",
            csv_path.display(),
            column,
            header.iter().collect::<Vec<_>>().join(", ")
        ))
    })?;
    let tcol = header
        .iter()
        .position(|h| h == "time_s")
        .ok_or_else(|| input_err(format!("{} has no `time_s` column", csv_path.display())))?;
    let (mut t, mut x) = (Vec::new(), Vec::new());
    for rec in rd.records() {
        let rec = rec?;
        let tv: f64 = rec[tcol].parse().unwrap_or(f64::NAN);
        let xv: f64 = rec[col].parse().unwrap_or(f64::NAN);
        if tv >= settle_s {
            t.push(tv);
            x.push(xv);
        }
    }
    Ok((t, x))
}

/// f_m, f_s, f_p, f_r from the `characteristic_frequencies_hz` of a `run`'s `summary.json`
/// text; `None` when the text is not JSON or lacks one of them.
fn basis_from_summary(text: &str) -> Option<Basis> {
    let v = serde_json::from_str::<serde_json::Value>(text).ok()?;
    let f = v.get("characteristic_frequencies_hz")?;
    Some(Basis {
        mesh_hz: f.get("mesh_hz")?.as_f64()?,
        sun_hz: f.get("sun_hz")?.as_f64()?,
        planet_hz: f.get("planet_hz")?.as_f64()?,
        ring_hz: f.get("ring_hz")?.as_f64()?,
    })
}

/// f_m, f_s, f_p, f_r of the config at `path` (embedded default when `None`), at
/// `sun_speed_rad_s` when given, else at the config's input speed.
pub(super) fn basis_from_config(
    path: Option<&Path>,
    sun_speed_rad_s: Option<f64>,
) -> Result<Basis> {
    let c = read_config(path)?;
    let g = &c.gears;
    let r = SpeedRatios::new(g.arrangement, g.sun_teeth, g.planet_teeth, g.ring_teeth);
    let w = sun_speed_rad_s.unwrap_or(c.operating.input_speed_rpm * std::f64::consts::PI / 30.0);
    Ok(Basis::from(&CharacteristicFrequencies::new(
        &r,
        g.sun_teeth,
        g.planet_angles_deg.len(),
        w,
    )))
}
/// What [`spectrum_report`] analyses and where it writes: samples from any source (a `run`
/// CSV, a recorded bag, the paper report's runs).
#[derive(Debug, Clone, Copy)]
pub struct SpectrumRequest<'a> {
    /// Samples of one channel.
    pub x: &'a [f64],
    /// Their sample rate [Hz].
    pub fs_hz: f64,
    /// Base frequencies of the labels.
    pub basis: Basis,
    /// Channel name: the report's `column` and the plot titles.
    pub channel: &'a str,
    /// Unit of the samples (the plots' amplitude axis): `N`, `m/s²`, … (`1` for a
    /// dimensionless channel).
    pub unit: &'a str,
    /// Where the samples came from (plot titles).
    pub source: &'a str,
    /// Welch segment length [s].
    pub segment_s: f64,
    /// Peak detection and labelling.
    pub peaks: &'a PeakOptions,
    /// Output directory (created).
    pub out: &'a Path,
    /// PNG size in pixels (width, height); the command's is [`SPECTRUM_PNG_SIZE`].
    pub size: (u32, u32),
}

/// The analysis and outputs of `spectrum` for samples from any source: averaged Hann
/// spectrum of `req.x` sampled at `req.fs_hz` with segments of `req.segment_s`, peaks
/// labelled against `req.basis` (aliases at `fs_hz` considered unless
/// `peaks.label.sample_rate_hz` is set), and `peaks.csv`, `peaks.json`, `spectrum.png`,
/// `spectrum_mesh.png` in `req.out` (created). `channel` and `source` go into the titles.
pub fn spectrum_report(req: &SpectrumRequest<'_>) -> Result<SpectrumReport> {
    let SpectrumRequest {
        x,
        fs_hz,
        basis,
        channel,
        unit,
        source,
        segment_s,
        peaks,
        out,
        size,
    } = *req;
    if x.len() < 64 || x.iter().any(|v| !v.is_finite()) || !(fs_hz.is_finite() && fs_hz > 0.0) {
        return Err(StudyError::Input(format!(
            "`{channel}`: need at least 64 finite samples and a positive sample rate, got {} samples at {fs_hz} Hz",
            x.len()
        ))
        .into());
    }
    if !(segment_s.is_finite() && segment_s > 0.0) {
        return Err(StudyError::BadSettings(format!("segment {} s must be > 0", segment_s)).into());
    }
    let seg = ((segment_s * fs_hz).round() as usize).clamp(64, x.len());
    let spec = averaged_spectrum(x, fs_hz, seg);
    let tol = peaks
        .label
        .tolerance_hz
        .unwrap_or(0.75 * spec.resolution_hz);
    let mut popts = *peaks;
    popts.label.sample_rate_hz.get_or_insert(fs_hz);
    let found = find_peaks(&spec, &basis, &popts);
    fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    write_peaks_csv(&out.join("peaks.csv"), &found)?;
    let report = SpectrumReport {
        column: channel.to_string(),
        sample_rate_hz: fs_hz,
        resolution_hz: spec.resolution_hz,
        segments: welch_segments(x.len(), seg),
        basis,
        tolerance_hz: tol,
        peaks: found,
    };
    fs::write(
        out.join("peaks.json"),
        serde_json::to_string_pretty(&report)? + "\n",
    )?;
    let title = format!(
        "{} — {} ({:.2} Hz resolution)",
        channel, source, spec.resolution_hz
    );
    LabelledSpectrum {
        title: &title,
        unit,
        frequency_hz: &spec.frequency_hz,
        amplitude: &spec.amplitude,
        peaks: &report.peaks,
        band: (0.0, fs_hz / 2.0),
        max_labels: 14,
        size,
    }
    .write_png(&out.join("spectrum.png"))?;
    let span = 8.0 * basis.sun_hz.max(basis.planet_hz);
    LabelledSpectrum {
        title: &format!("{title}, around f_m = {:.1} Hz", basis.mesh_hz),
        unit,
        frequency_hz: &spec.frequency_hz,
        amplitude: &spec.amplitude,
        peaks: &report.peaks,
        band: ((basis.mesh_hz - span).max(0.0), basis.mesh_hz + span),
        max_labels: 24,
        size,
    }
    .write_png(&out.join("spectrum_mesh.png"))?;
    Ok(report)
}

/// The unit of a channel from the suffix of its name, the convention of the CSV and bag
/// columns (`sun_planet1_left_force_n`: N; `housing_acc_radial_0deg_m_s2`: m/s²); a name
/// without a unit suffix is dimensionless (a tachometer's pulse train), as in the CSV.
fn unit_of(channel: &str) -> &'static str {
    // longest suffixes first: `_n_m` before `_m`, `_m_s2` before `_s2`
    const SUFFIXES: &[(&str, &str)] = &[
        ("_force_n", "N"),
        ("_n_m", "N·m"),
        ("_m_s2", "m/s²"),
        ("_rad_s", "rad/s"),
        ("_rad", "rad"),
        ("_j", "J"),
        ("_n", "N"),
        ("_m", "m"),
    ];
    SUFFIXES
        .iter()
        .find(|(suffix, _)| channel.ends_with(suffix))
        .map_or("1", |(_, unit)| unit)
}

/// Segments of a Welch average of `n` samples with segments of `seg` and 50 % overlap
/// (one when `n < seg`).
fn welch_segments(n: usize, seg: usize) -> usize {
    if n >= seg {
        (n - seg) / (seg / 2) + 1
    } else {
        1
    }
}

/// `peaks.csv`: one row per peak, frequency, amplitude and its label.
fn write_peaks_csv(path: &Path, found: &[Peak]) -> Result<()> {
    let mut w = csv::Writer::from_path(path)?;
    w.write_record([
        "frequency_hz",
        "amplitude",
        "label",
        "label_frequency_hz",
        "error_hz",
        "order",
        "explained",
        "aliased",
    ])?;
    for p in found {
        w.write_record([
            format!("{:.3}", p.frequency_hz),
            format!("{:.6e}", p.amplitude),
            p.label.text(),
            format!("{:.3}", p.label.frequency_hz),
            format!("{:.3}", p.label.error_hz),
            p.label.combination.order().to_string(),
            p.label.within_tolerance.to_string(),
            p.label.aliased.to_string(),
        ])?;
    }
    w.flush()?;
    Ok(())
}

/// A log-amplitude spectrum in `band` with markers on every peak and labels on the largest
/// `max_labels` that do not overlap an already placed label.
struct LabelledSpectrum<'a> {
    title: &'a str,
    /// Unit of the channel's amplitude (the y axis).
    unit: &'a str,

    frequency_hz: &'a [f64],
    amplitude: &'a [f64],
    peaks: &'a [Peak],
    /// Frequency range drawn `[f0, f1]` [Hz].
    band: (f64, f64),
    max_labels: usize,
    /// PNG size (width, height).
    size: (u32, u32),
}

/// The peaks to label, largest first, at most `max_labels`, each skipped when its label
/// position (the peak's frequency, 1.6 times its amplitude) lies within `dx` in frequency
/// and a factor e^1.2 in amplitude of one already placed; with the label positions.
fn place_labels<'p>(
    inside: &[&'p Peak],
    max_labels: usize,
    dx: f64,
) -> Vec<(&'p Peak, (f64, f64))> {
    let mut by_amp = inside.to_vec();
    by_amp.sort_by(|x, y| y.amplitude.total_cmp(&x.amplitude));
    let mut placed: Vec<(&Peak, (f64, f64))> = Vec::new();
    for p in by_amp {
        if placed.len() >= max_labels {
            break;
        }
        let (x, y) = (p.frequency_hz, p.amplitude * 1.6);
        if placed
            .iter()
            .any(|(_, (px, py))| (px - x).abs() < dx && (py / y).ln().abs() < 1.2)
        {
            continue;
        }
        placed.push((p, (x, y)));
    }
    placed
}

impl LabelledSpectrum<'_> {
    fn write_png(&self, path: &Path) -> Result<()> {
        let (f0, f1) = self.band;
        let size = self.size;
        crate::report::plot::register_font();
        let err = |e: &dyn std::fmt::Display| anyhow::anyhow!("drawing {}: {e}", path.display());
        let pts: Vec<(f64, f64)> = self
            .frequency_hz
            .iter()
            .zip(self.amplitude)
            .filter(|(x, y)| **x >= f0 && **x <= f1 && **y > 0.0 && y.is_finite())
            .map(|(x, y)| (*x, *y))
            .collect();
        let ymax = pts.iter().map(|p| p.1).fold(1e-300, f64::max);
        let (y0, y1) = (ymax * 1e-6, ymax * 8.0);
        let root = BitMapBackend::new(path, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                self.title,
                ("sans-serif", (f64::from(size.0) / 56.0).clamp(14.0, 24.0)),
            )
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(90)
            .build_cartesian_2d(f0..f1.max(f0 + 1.0), (y0..y1).log_scale())
            .map_err(|e| err(&e))?;
        chart
            .configure_mesh()
            .x_desc("frequency [Hz]")
            .y_desc(format!("amplitude [{}]", self.unit))
            .label_style(("sans-serif", 16))
            .axis_desc_style(("sans-serif", 18))
            .draw()
            .map_err(|e| err(&e))?;
        chart
            .draw_series(LineSeries::new(
                pts.iter().map(|p| (p.0, p.1.max(y0))),
                BLUE.stroke_width(1),
            ))
            .map_err(|e| err(&e))?;
        let inside: Vec<&Peak> = self
            .peaks
            .iter()
            .filter(|p| p.frequency_hz >= f0 && p.frequency_hz <= f1)
            .collect();
        chart
            .draw_series(
                inside
                    .iter()
                    .map(|p| Circle::new((p.frequency_hz, p.amplitude), 4, RED.filled())),
            )
            .map_err(|e| err(&e))?;
        for (p, (x, y)) in place_labels(&inside, self.max_labels, 0.06 * (f1 - f0)) {
            let txt = if p.label.within_tolerance {
                p.label.text()
            } else {
                format!("? {:.0} Hz", p.frequency_hz)
            };
            chart
                .draw_series(std::iter::once(Text::new(
                    txt,
                    (x, y),
                    ("sans-serif", 15).into_font().color(&BLACK),
                )))
                .map_err(|e| err(&e))?;
        }
        root.present().map_err(|e| err(&e))?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::studies::peaks::{Combination, Label};

    /// A peak at `f` Hz of amplitude `a`, labelled `f_m`, within tolerance.
    fn peak(f: f64, a: f64) -> Peak {
        Peak {
            frequency_hz: f,
            amplitude: a,
            bin_amplitude: a,
            bin: 0,
            label: Label {
                combination: Combination {
                    n: 1,
                    m1: 0,
                    m2: 0,
                    m3: 0,
                },
                frequency_hz: f,
                error_hz: 0.0,
                within_tolerance: true,
                aliased: false,
            },
        }
    }

    #[test]
    fn basis_from_a_run_summary() {
        let b = basis_from_summary(
            r#"{"characteristic_frequencies_hz": {"mesh_hz": 7200.0, "sun_hz": 150.0, "planet_hz": 195.0, "ring_hz": 59.0, "carrier_hz": 0.0}}"#,
        )
        .unwrap();
        assert_eq!(
            (b.mesh_hz, b.sun_hz, b.planet_hz, b.ring_hz),
            (7200.0, 150.0, 195.0, 59.0)
        );
        assert!(
            basis_from_summary(r#"{"characteristic_frequencies_hz": {"mesh_hz": 1.0}}"#).is_none()
        );
        assert!(basis_from_summary("not json").is_none());
    }

    #[test]
    fn columns_after_the_settle() {
        let dir = std::env::temp_dir().join(format!("gbt_read_column_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("timeseries.csv");
        std::fs::write(&p, "time_s,a,b\n0.0,1,x\n0.1,2,3\n0.2,4,5\n").unwrap();
        let (t, x) = read_column(&p, "b", 0.1).unwrap();
        assert_eq!(t, [0.1, 0.2]);
        assert_eq!(x, [3.0, 5.0]);
        let (_, x) = read_column(&p, "b", 0.0).unwrap();
        assert!(x[0].is_nan());
        let e = read_column(&p, "c", 0.0).unwrap_err();
        assert_eq!(
            e.to_string(),
            format!("{} has no column `c` (columns: time_s, a, b)", p.display())
        );
        assert!(e.downcast_ref::<StudyError>().is_some());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_amplitude_unit_comes_from_the_channel_name() {
        assert_eq!(unit_of("sun_planet1_left_force_n"), "N");
        assert_eq!(unit_of("housing_acc_radial_0deg_m_s2"), "m/s²");
        assert_eq!(unit_of("load_torque_n_m"), "N·m");
        assert_eq!(unit_of("input_speed_rad_s"), "rad/s");
        assert_eq!(unit_of("tach_sun"), "1");
    }

    #[test]
    fn welch_segments_with_half_overlap() {
        assert_eq!(welch_segments(1000, 100), 19);
        assert_eq!(welch_segments(100, 100), 1);
        assert_eq!(welch_segments(50, 100), 1);
        assert_eq!(welch_segments(149, 100), 1);
        assert_eq!(welch_segments(150, 100), 2);
    }

    #[test]
    fn labels_largest_first_skipping_crowded_and_capped() {
        let ps = [
            // crowded out by the larger 105 Hz peak (within dx, similar amplitude)
            peak(100.0, 1.0),
            peak(105.0, 2.0),
            // same place, far smaller: not crowded
            peak(105.0, 0.01),
            peak(500.0, 0.5),
            peak(900.0, 0.1),
        ];
        let inside: Vec<&Peak> = ps.iter().collect();
        let placed = place_labels(&inside, 3, 10.0);
        let f: Vec<(f64, f64)> = placed
            .iter()
            .map(|(p, _)| (p.frequency_hz, p.amplitude))
            .collect();
        assert_eq!(f, [(105.0, 2.0), (500.0, 0.5), (900.0, 0.1)]);
        assert_eq!(placed[0].1, (105.0, 3.2));
        let all = place_labels(&inside, 10, 10.0);
        assert_eq!(all.len(), 4);
        assert_eq!(all[3].0.amplitude, 0.01);
    }
}
