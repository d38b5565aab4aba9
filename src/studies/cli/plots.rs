//! The comparison plots of a study: one PNG per swept axis and plot group.

use std::fs;
use std::path::Path;

use anyhow::Result;

use super::super::{Axis, METRIC_COLUMNS, RunMetrics, RunRecord, RunStatus, StudySummary};
use crate::report::plot::{LineChart, Series};

/// Unit of a config path from its suffix (`_m` → m, `_n_m` → N m, ...); empty if none.
pub fn unit_of(path: &str) -> &'static str {
    const SUFFIXES: &[(&str, &str)] = &[
        ("_n_m_rad", "N m/rad"),
        ("_n_mm_um", "N/(mm µm)"),
        ("_kg_m2", "kg m²"),
        ("_kg_m", "kg m"),
        ("_n_m_s", "N m/s"),
        ("_n_m", "N m"),
        ("_rad_s2", "rad/s²"),
        ("_rad_s", "rad/s"),
        ("_mm_s", "mm/s"),
        ("_rpm", "rpm"),
        ("_deg", "deg"),
        ("_hz", "Hz"),
        ("_kg", "kg"),
        ("_m", "m"),
        ("_s", "s"),
    ];
    let last = path.rsplit('.').next().unwrap_or(path);
    if last == "amplitude" && path.contains("transmission_error") {
        return "m";
    }
    SUFFIXES
        .iter()
        .find(|(s, _)| last.ends_with(s))
        .map_or("", |(_, u)| u)
}

/// Plot groups: (file suffix, y label, log y, metric column names).
const PLOT_GROUPS: &[(&str, &str, bool, &[&str])] = &[
    (
        "load_sharing",
        "load-sharing coefficient, window max (Eq. 28) [-]",
        false,
        &["b_s", "b_s_prime", "b_r", "b_r_prime"],
    ),
    (
        "load_sharing_mean",
        "load-sharing coefficient, time mean of max_n (Eq. 28) [-]",
        false,
        &["b_s_mean", "b_s_prime_mean", "b_r_mean", "b_r_prime_mean"],
    ),
    (
        "mesh_force",
        "normal mesh force [N]",
        false,
        &[
            "sun_planet_peak_force_n",
            "sun_planet_rms_force_n",
            "ring_planet_peak_force_n",
            "ring_planet_rms_force_n",
        ],
    ),
    (
        "contact",
        "fraction of samples [-]",
        false,
        &[
            "contact_loss_fraction",
            "contact_loss_fraction_max",
            "backflank_contact_fraction",
            "backflank_contact_fraction_max",
        ],
    ),
    (
        "energy",
        "mean energy [J]",
        true,
        &[
            "sun_vibration_kinetic_energy_j",
            "ring_vibration_kinetic_energy_j",
            "planet1_vibration_kinetic_energy_j",
            "planet1_bearing_right_strain_energy_j",
            "sun_support_strain_energy_j",
            "mesh_strain_energy_j",
        ],
    ),
];

fn metric(name: &str) -> fn(&RunMetrics) -> f64 {
    METRIC_COLUMNS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, f)| *f)
        .expect("plot metric is a table column")
}

/// The x axis of a swept config path: numeric values (scaled to µm for small lengths) or,
/// when a value is not a number, the value's position.
struct XAxis {
    /// The values as numbers, when they all are.
    numeric: Option<Vec<f64>>,
    /// Factor from the config unit to the plotted one.
    scale: f64,
    /// Axis label.
    label: String,
}

impl XAxis {
    fn new(axis: &Axis) -> XAxis {
        let numeric: Option<Vec<f64>> = axis.values.iter().map(|v| v.parse().ok()).collect();
        let mut unit = unit_of(&axis.path).to_string();
        let mut scale = 1.0;
        if let Some(v) = &numeric
            && unit == "m"
            && v.iter().all(|x| x.abs() < 1e-2)
        {
            unit = "µm".into();
            scale = 1e6;
        }
        let label = match (&numeric, unit.is_empty()) {
            (Some(_), false) => format!("{} [{unit}]", axis.path),
            (Some(_), true) => axis.path.clone(),
            (None, _) => format!("{} (value number)", axis.path),
        };
        XAxis {
            numeric,
            scale,
            label,
        }
    }

    /// The x of run `r` on axis `ai` (whose values are `axis.values`).
    fn value(&self, axis: &Axis, ai: usize, r: &RunRecord) -> f64 {
        let pos = axis
            .values
            .iter()
            .position(|v| *v == r.point[ai].1)
            .unwrap_or(0);
        self.numeric
            .as_ref()
            .map_or(pos as f64, |v| v[pos] * self.scale)
    }
}

/// The runs grouped by the values of the axes other than `ai` (key `leaf=value, ...`), in
/// order of first appearance.
fn group_by_other_axes<'r>(ok: &[&'r RunRecord], ai: usize) -> Vec<(String, Vec<&'r RunRecord>)> {
    let mut groups: Vec<(String, Vec<&RunRecord>)> = Vec::new();
    for r in ok {
        let key: Vec<String> = r
            .point
            .iter()
            .enumerate()
            .filter(|(k, _)| *k != ai)
            .map(|(_, (p, v))| format!("{}={v}", p.rsplit('.').next().unwrap_or(p)))
            .collect();
        let key = key.join(", ");
        match groups.iter_mut().find(|(k, _)| *k == key) {
            Some((_, v)) => v.push(r),
            None => groups.push((key, vec![r])),
        }
    }
    groups
}

/// A file-name stem from a config path: anything but ASCII alphanumerics and `_` becomes `_`.
fn file_stem(path: &str) -> String {
    path.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// The lines of one plot group: with one group of runs, one line per metric of `cols`;
/// with more, the first metric once per group. Each line is (label, x, y).
fn group_lines(
    groups: &[(String, Vec<&RunRecord>)],
    cols: &[&str],
    x: &dyn Fn(&RunRecord) -> f64,
) -> Vec<(String, Vec<f64>, Vec<f64>)> {
    let line = |g: &[&RunRecord], f: fn(&RunMetrics) -> f64| -> (Vec<f64>, Vec<f64>) {
        (
            g.iter().map(|r| x(r)).collect(),
            g.iter()
                .map(|r| f(r.metrics.as_ref().expect("ok run")))
                .collect(),
        )
    };
    let mut data = Vec::new();
    if groups.len() <= 1 {
        let g = groups.first().map(|(_, g)| g.clone()).unwrap_or_default();
        for c in cols {
            let (xs, ys) = line(&g, metric(c));
            data.push((c.to_string(), xs, ys));
        }
    } else {
        let f = metric(cols[0]);
        for (k, g) in groups {
            let (xs, ys) = line(g, f);
            data.push((format!("{} ({k})", cols[0]), xs, ys));
        }
    }
    data
}

/// One PNG per swept axis (with ≥ 2 values) and plot group, in `dir`. With one axis the
/// lines are the group's metrics; with more axes, the group's first metric is drawn once per
/// combination of the other axes (at most 6 lines, labelled with those values).
pub fn write_comparison_plots(summary: &StudySummary, dir: &Path) -> Result<()> {
    fs::create_dir_all(dir)?;
    let axes = &summary.study.axes;
    let st = &summary.study.settings;
    let ok: Vec<&RunRecord> = summary
        .runs
        .iter()
        .filter(|r| r.status == RunStatus::Ok && r.metrics.is_some())
        .collect();
    for (ai, axis) in axes.iter().enumerate() {
        if axis.values.len() < 2 {
            continue;
        }
        let xaxis = XAxis::new(axis);
        let xval = |r: &RunRecord| xaxis.value(axis, ai, r);
        let mut groups = group_by_other_axes(&ok, ai);
        for (_, g) in &mut groups {
            g.sort_by(|a, b| xval(a).total_cmp(&xval(b)));
        }
        groups.truncate(6);
        let stem = file_stem(&axis.path);
        for (suffix, y_label, log_y, cols) in PLOT_GROUPS {
            let data = group_lines(&groups, cols, &xval);
            LineChart {
                title: format!(
                    "{} vs {} — {} ({} runs, {} s after {} s settle)",
                    suffix.replace('_', " "),
                    axis.path,
                    summary.study.name,
                    ok.len(),
                    st.duration_s,
                    st.settle_s
                ),
                x_label: xaxis.label.clone(),
                y_label: y_label.to_string(),
                series: data
                    .iter()
                    .map(|(l, x, y)| Series {
                        label: l.clone(),
                        x,
                        y,
                    })
                    .collect(),
                log_y: *log_y,
                x_names: Vec::new(),
            }
            .write_png(&dir.join(format!("{stem}__{suffix}.png")))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn axis(path: &str, values: &[&str]) -> Axis {
        Axis {
            path: path.into(),
            values: values.iter().map(|v| v.to_string()).collect(),
        }
    }

    fn record(point: &[(&str, &str)]) -> RunRecord {
        RunRecord {
            index: 0,
            id: "run_0".into(),
            point: point
                .iter()
                .map(|(p, v)| (p.to_string(), v.to_string()))
                .collect(),
            status: RunStatus::Ok,
            error: None,
            metrics: None,
            wall_s: 0.0,
            real_time_factor: 0.0,
        }
    }

    #[test]
    fn units_from_path_suffixes() {
        assert_eq!(unit_of("meshes.sun_planet.backlash_m"), "m");
        assert_eq!(unit_of("operating.load_torque_n_m"), "N m");
        assert_eq!(unit_of("operating.input_speed_rpm"), "rpm");
        assert_eq!(
            unit_of("meshes.sun_planet.transmission_error.0.amplitude"),
            "m"
        );
        assert_eq!(unit_of("model.fidelity"), "");
    }

    #[test]
    fn small_lengths_plot_in_micrometres_and_text_by_position() {
        let a = axis("meshes.sun_planet.backlash_m", &["4e-5", "2e-4"]);
        let x = XAxis::new(&a);
        assert_eq!(x.label, "meshes.sun_planet.backlash_m [µm]");
        let r = record(&[("meshes.sun_planet.backlash_m", "2e-4")]);
        assert!((x.value(&a, 0, &r) - 200.0).abs() < 1e-9);
        let t = axis("model.fidelity", &["rigid", "flexible_reduced"]);
        let x = XAxis::new(&t);
        assert_eq!(x.label, "model.fidelity (value number)");
        let r = record(&[("model.fidelity", "flexible_reduced")]);
        assert_eq!(x.value(&t, 0, &r), 1.0);
        let l = axis("operating.load_torque_n_m", &["100", "200"]);
        assert_eq!(XAxis::new(&l).label, "operating.load_torque_n_m [N m]");
    }

    #[test]
    fn runs_grouped_by_the_other_axes_in_order_of_appearance() {
        let rs = [
            record(&[("a.x_m", "1"), ("b.y", "p")]),
            record(&[("a.x_m", "1"), ("b.y", "q")]),
            record(&[("a.x_m", "2"), ("b.y", "p")]),
        ];
        let ok: Vec<&RunRecord> = rs.iter().collect();
        let g = group_by_other_axes(&ok, 0);
        let keys: Vec<&str> = g.iter().map(|(k, _)| k.as_str()).collect();
        assert_eq!(keys, ["y=p", "y=q"]);
        assert_eq!(g[0].1.len(), 2);
        assert_eq!(group_by_other_axes(&ok, 1)[1].0, "x_m=2");
    }

    #[test]
    fn file_stems_keep_only_word_characters() {
        assert_eq!(
            file_stem("unbalance.planets.0.phase_deg"),
            "unbalance_planets_0_phase_deg"
        );
    }
}
