//! The report's figures of trends (load sharing, force, contact against load, TE and
//! backlash) and of the energies (ideal against actual, per support and per body).

use std::path::Path;

use anyhow::Result;

use super::{Results, SIZE};
use crate::report::plot::{LineChart, Series};
use crate::studies::{MeanStd, RunMetrics};

/// The load runs of Figs. 7/15a and their loads [% of 9840 N m].
pub(super) const LOADS: [&str; 3] = ["load_1pct", "load_10pct", "load_200pct"];
const LOAD_X: [f64; 3] = [1.0, 10.0, 200.0];
/// The transmission-error runs of Figs. 9/15c and their amplitudes [µm].
pub(super) const TES: [&str; 3] = ["te_2um", "te_20um", "te_50um"];
const TE_X: [f64; 3] = [2.0, 20.0, 50.0];
/// The backlash runs of Figs. 8/15b, by increasing backlash, and their backlash [µm].
pub(super) const BACKLASHES: [&str; 4] = [
    "backlash_40um",
    "backlash_46um",
    "backlash_49um",
    "backlash_200um",
];
const BACKLASH_X: [f64; 4] = [40.0, 46.0, 49.0, 200.0];

/// The four time-mean load-sharing coefficients b̄_s, b̄_s', b̄_r, b̄_r' of a run.
pub(super) fn mean_load_sharing(r: &RunMetrics) -> [f64; 4] {
    let l = &r.load_sharing_mean;
    [l.sun_left, l.sun_right, l.ring_left, l.ring_right]
}

/// A load-sharing figure: the four mean coefficients and the window maximum B_s of `runs`
/// against `x`.
struct LoadSharingFigure<'a> {
    file: &'a str,
    title: &'a str,
    x_label: &'a str,
    x: &'a [f64],
    runs: &'a [&'a str],
}

impl LoadSharingFigure<'_> {
    fn write_png(&self, r: Results<'_>, out: &Path) -> Result<()> {
        let labels = [
            "mean b_s (sun, left)",
            "mean b_s' (sun, right)",
            "mean b_r (ring, left)",
            "mean b_r' (ring, right)",
        ];
        let xs = self.x;
        let ys: Vec<Vec<f64>> = (0..4)
            .map(|k| {
                self.runs
                    .iter()
                    .map(|n| mean_load_sharing(r.m(n))[k])
                    .collect()
            })
            .collect();
        let bs: Vec<f64> = self
            .runs
            .iter()
            .map(|n| r.m(n).load_sharing.sun_left)
            .collect();
        let mut series: Vec<Series<'_>> = ys
            .iter()
            .zip(labels)
            .map(|(y, l)| Series {
                label: l.into(),
                x: xs,
                y,
            })
            .collect();
        series.push(Series {
            label: "B_s (window max)".into(),
            x: xs,
            y: &bs,
        });
        LineChart {
            title: self.title.into(),
            x_label: self.x_label.into(),
            y_label: "load-sharing coefficient [-]".into(),
            series,
            log_y: false,
            x_names: Vec::new(),
        }
        .write_png_sized(&out.join(self.file), SIZE)?;
        Ok(())
    }
}

/// The trend figures: load sharing against load, TE and backlash; mesh force against TE;
/// tooth separation against load.
pub(super) fn write_trend_figures(r: Results<'_>, out: &Path) -> Result<()> {
    LoadSharingFigure {
        file: "load_sharing_vs_load.png",
        title: "Load sharing vs load (case 2 unbalance)",
        x_label: "load [% of 9840 N m]",
        x: &LOAD_X,
        runs: &LOADS,
    }
    .write_png(r, out)?;
    LoadSharingFigure {
        file: "load_sharing_vs_te.png",
        title: "Load sharing vs transmission error (10 % load)",
        x_label: "TE amplitude [µm]",
        x: &TE_X,
        runs: &TES,
    }
    .write_png(r, out)?;
    LoadSharingFigure {
        file: "load_sharing_vs_backlash.png",
        title: "Load sharing vs backlash (1 % load, case 1)",
        x_label: "backlash b [µm]",
        x: &BACKLASH_X,
        runs: &BACKLASHES,
    }
    .write_png(r, out)?;
    write_force_vs_te(r, out)?;
    write_contact_vs_load(r, out)
}

/// `force_vs_te.png`: peak, std and ideal sun–planet force of the TE runs.
fn write_force_vs_te(r: Results<'_>, out: &Path) -> Result<()> {
    let peak: Vec<f64> = TES.iter().map(|n| r.m(n).sun_planet_peak_force_n).collect();
    let std: Vec<f64> = TES.iter().map(|n| r.m(n).sun_planet_force_std_n).collect();
    let ideal: Vec<f64> = TES.iter().map(|n| r.m(n).ideal_mesh_force_n).collect();
    LineChart {
        title: "Sun-planet mesh force vs TE (10 % load)".into(),
        x_label: "TE amplitude [µm]".into(),
        y_label: "force [N]".into(),
        series: vec![
            Series {
                label: "peak (largest mesh)".into(),
                x: &TE_X,
                y: &peak,
            },
            Series {
                label: "std (largest mesh)".into(),
                x: &TE_X,
                y: &std,
            },
            Series {
                label: "ideal quasi-static".into(),
                x: &TE_X,
                y: &ideal,
            },
        ],
        log_y: false,
        x_names: Vec::new(),
    }
    .write_png_sized(&out.join("force_vs_te.png"), SIZE)?;
    Ok(())
}

/// `contact_vs_load.png`: contact-loss and back-flank fractions of the load runs.
fn write_contact_vs_load(r: Results<'_>, out: &Path) -> Result<()> {
    let cl: Vec<f64> = LOADS.iter().map(|n| r.m(n).contact_loss_fraction).collect();
    let bf: Vec<f64> = LOADS
        .iter()
        .map(|n| r.m(n).backflank_contact_fraction)
        .collect();
    LineChart {
        title: "Tooth separation vs load (case 2 unbalance)".into(),
        x_label: "load [% of 9840 N m]".into(),
        y_label: "fraction of samples [-]".into(),
        series: vec![
            Series {
                label: "contact loss (mean over meshes)".into(),
                x: &LOAD_X,
                y: &cl,
            },
            Series {
                label: "back-flank contact".into(),
                x: &LOAD_X,
                y: &bf,
            },
        ],
        log_y: false,
        x_names: Vec::new(),
    }
    .write_png_sized(&out.join("contact_vs_load.png"), SIZE)?;
    Ok(())
}

/// An energy figure: mean and std per item (support or body, named on the x axis) of the ideal
/// and the actual state, log scale.
struct IdealVsActual<'a> {
    title: &'a str,
    /// `support` or `body` (the x label).
    item: &'a str,
    /// The items' names, in x order.
    names: &'a [String],
    y_label: &'a str,
    ideal: &'a [MeanStd],
    actual: &'a [MeanStd],
}

/// The means (or, with `std`, the standard deviations) of `e`.
fn component(e: &[MeanStd], std: bool) -> Vec<f64> {
    e.iter().map(|e| if std { e.std } else { e.mean }).collect()
}

impl IdealVsActual<'_> {
    fn write_png(&self, path: &Path) -> Result<()> {
        let x: Vec<f64> = (1..=self.names.len()).map(|i| i as f64).collect();
        let (im, am) = (component(self.ideal, false), component(self.actual, false));
        let (is, as_) = (component(self.ideal, true), component(self.actual, true));
        LineChart {
            title: self.title.into(),
            x_label: self.item.into(),
            y_label: self.y_label.into(),
            series: vec![
                Series {
                    label: "ideal: mean".into(),
                    x: &x,
                    y: &im,
                },
                Series {
                    label: "actual: mean".into(),
                    x: &x,
                    y: &am,
                },
                Series {
                    label: "ideal: std".into(),
                    x: &x,
                    y: &is,
                },
                Series {
                    label: "actual: std".into(),
                    x: &x,
                    y: &as_,
                },
            ],
            log_y: true,
            x_names: self.names.to_vec(),
        }
        .write_png_sized(path, SIZE)?;
        Ok(())
    }
}

/// The energy figures (Figs. 10/12): support strain energy and vibratory kinetic energy per
/// body, ideal against actual at rated load.
pub(super) fn write_energy_figures(r: Results<'_>, out: &Path) -> Result<()> {
    let (ei, ea) = (r.m("energy_ideal"), r.m("energy_actual"));
    IdealVsActual {
        title: "Support strain energy (Eq. 26), rated load: ideal vs actual",
        item: "support",
        names: &ei.support_names,
        y_label: "strain energy [J]",
        ideal: &ei.support_strain_energy_j,
        actual: &ea.support_strain_energy_j,
    }
    .write_png(&out.join("strain_energy_supports.png"))?;
    IdealVsActual {
        title: "Vibratory kinetic energy per body (Eq. 27), rated load",
        item: "body",
        names: &ei.body_names,
        y_label: "kinetic energy [J]",
        ideal: &ei.vibration_kinetic_energy_j,
        actual: &ea.vibration_kinetic_energy_j,
    }
    .write_png(&out.join("kinetic_energy_bodies.png"))
}
