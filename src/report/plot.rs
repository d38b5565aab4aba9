//! Simple, readable PNG line plots (plotters with an embedded DejaVu Sans font).

use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

static FONT: &[u8] = include_bytes!("DejaVuSans.ttf");
static REGISTER: Once = Once::new();

pub(crate) fn register_font() {
    REGISTER.call_once(|| {
        // the font is embedded and valid; a failure would only lose text
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// One labelled line.
pub struct Series<'a> {
    /// Legend label.
    pub label: String,
    /// x values.
    pub x: &'a [f64],
    /// y values.
    pub y: &'a [f64],
}

/// A line chart.
pub struct LineChart<'a> {
    /// Title (what the run was).
    pub title: String,
    /// x-axis label with unit.
    pub x_label: String,
    /// y-axis label with unit.
    pub y_label: String,
    /// Lines.
    pub series: Vec<Series<'a>>,
    /// Logarithmic y axis.
    pub log_y: bool,
    /// Names of the integer x positions `1, 2, …` (a chart over named items: bodies,
    /// supports), written on the x axis instead of the numbers; empty for a numeric x axis.
    pub x_names: Vec<String>,
}

/// Whether two lines lie on each other: the same x values, and y values equal to 1e-9 of
/// their magnitude.
fn coincide(a: &Series<'_>, b: &Series<'_>) -> bool {
    a.x.len() == b.x.len()
        && !a.x.is_empty()
        && a.x.iter().zip(b.x).all(|(p, q)| p == q)
        && a.y.iter().zip(b.y).all(|(p, q)| {
            (p - q).abs() <= 1e-9 * p.abs().max(q.abs()) || (p.is_nan() && q.is_nan())
        })
}

/// A y tick label of a logarithmic axis: the ticks at 1, 2 and 5 of each decade, in
/// scientific notation with one digit (`2e-4`); the others unlabelled, so that the labels of
/// a decade do not run into each other.
fn log_tick(v: &f64) -> String {
    if !(v.is_finite() && *v > 0.0) {
        return String::new();
    }
    let mantissa = v / 10f64.powf(v.log10().floor());
    if [1.0, 2.0, 5.0, 10.0]
        .iter()
        .any(|m| (mantissa - m).abs() < 1e-6 * m)
    {
        format!("{v:.0e}")
    } else {
        String::new()
    }
}

/// Error writing a plot.
#[derive(Debug, thiserror::Error)]
#[error("cannot draw {path}: {reason}")]
pub struct PlotError {
    /// File.
    pub path: String,
    /// Why.
    pub reason: String,
}

fn bounds(series: &[Series<'_>], log_y: bool) -> (f64, f64, f64, f64) {
    let mut x = (f64::INFINITY, f64::NEG_INFINITY);
    let mut y = (f64::INFINITY, f64::NEG_INFINITY);
    for s in series {
        for (&a, &b) in s.x.iter().zip(s.y) {
            if !a.is_finite() || !b.is_finite() || (log_y && b <= 0.0) {
                continue;
            }
            x = (x.0.min(a), x.1.max(a));
            y = (y.0.min(b), y.1.max(b));
        }
    }
    if !x.0.is_finite() {
        return (0.0, 1.0, if log_y { 1e-3 } else { 0.0 }, 1.0);
    }
    if x.1 <= x.0 {
        x.1 = x.0 + 1.0;
    }
    if log_y {
        let lo = y.0.max(y.1 * 1e-6);
        (x.0, x.1, lo, y.1 * 2.0)
    } else {
        let pad = 0.05 * (y.1 - y.0).max(1e-12);
        (x.0, x.1, y.0 - pad, y.1 + pad)
    }
}

impl LineChart<'_> {
    /// Writes a 1200×700 PNG.
    pub fn write_png(&self, path: &Path) -> Result<(), PlotError> {
        self.write_png_sized(path, (1200, 700))
    }

    /// Writes a PNG of `size` pixels (width, height). Series of at most 20 points get a
    /// marker on each point.
    pub fn write_png_sized(&self, path: &Path, size: (u32, u32)) -> Result<(), PlotError> {
        register_font();
        let err = |e: &dyn std::fmt::Display| PlotError {
            path: path.display().to_string(),
            reason: e.to_string(),
        };
        let root = BitMapBackend::new(path, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let (x0, x1, y0, y1) = bounds(&self.series, self.log_y);
        let colors = [BLUE, RED, GREEN, MAGENTA, CYAN, BLACK];
        let mut builder = ChartBuilder::on(&root);
        builder
            .caption(&self.title, ("sans-serif", 26))
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(90);
        let name_of = |x: &f64| -> String {
            let i = x.round();
            if (x - i).abs() < 1e-9 && i >= 1.0 && (i as usize) <= self.x_names.len() {
                self.x_names[i as usize - 1].clone()
            } else {
                String::new()
            }
        };
        macro_rules! draw {
            ($chart:expr, $y_format:expr) => {{
                let mut chart = $chart;
                let mut mesh = chart.configure_mesh();
                mesh.x_desc(self.x_label.as_str())
                    .y_desc(self.y_label.as_str())
                    .label_style(("sans-serif", 16))
                    .axis_desc_style(("sans-serif", 18));
                if !self.x_names.is_empty() {
                    mesh.x_labels(self.x_names.len())
                        .x_label_formatter(&name_of);
                }
                if let Some(f) = $y_format {
                    mesh.y_labels(60).y_label_formatter(f);
                }
                mesh.draw().map_err(|e| err(&e))?;
                for (i, s) in self.series.iter().enumerate() {
                    let c = colors[i % colors.len()];
                    // a line drawn over an earlier one hides it: say so in the legend
                    let label = match self.series[..i].iter().find(|e| coincide(e, s)) {
                        Some(e) => format!("{} (= {})", s.label, e.label),
                        None => s.label.clone(),
                    };
                    chart
                        .draw_series(LineSeries::new(
                            s.x.iter()
                                .zip(s.y)
                                .filter(|(a, b)| {
                                    a.is_finite() && b.is_finite() && (!self.log_y || **b > 0.0)
                                })
                                .map(|(a, b)| (*a, *b)),
                            c.stroke_width(1),
                        ))
                        .map_err(|e| err(&e))?
                        .label(label)
                        .legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(3))
                        });
                    if s.x.len() <= 20 {
                        chart
                            .draw_series(
                                s.x.iter()
                                    .zip(s.y)
                                    .filter(|(a, b)| {
                                        a.is_finite() && b.is_finite() && (!self.log_y || **b > 0.0)
                                    })
                                    .map(|(a, b)| Circle::new((*a, *b), 4, c.filled())),
                            )
                            .map_err(|e| err(&e))?;
                    }
                }
                chart
                    .configure_series_labels()
                    .background_style(WHITE.mix(0.85))
                    .border_style(BLACK)
                    .label_font(("sans-serif", 16))
                    .draw()
                    .map_err(|e| err(&e))?;
            }};
        }
        if self.log_y {
            let f: &dyn Fn(&f64) -> String = &log_tick;
            draw!(
                builder
                    .build_cartesian_2d(x0..x1, (y0..y1).log_scale())
                    .map_err(|e| err(&e))?,
                Some(f)
            );
        } else {
            let none: Option<&dyn Fn(&f64) -> String> = None;
            draw!(
                builder
                    .build_cartesian_2d(x0..x1, y0..y1)
                    .map_err(|e| err(&e))?,
                none
            );
        }
        root.present().map_err(|e| err(&e))?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coincident_lines_are_named_in_the_legend_and_others_are_not() {
        let x = [1.0, 2.0, 3.0];
        let (a, b, c) = ([1.0, 2.0, 4.0], [1.0, 2.0, 4.0 + 1e-12], [1.0, 2.0, 4.1]);
        let s = |label: &str, y| Series {
            label: label.into(),
            x: &x,
            y,
        };
        assert!(coincide(&s("a", &a), &s("b", &b)));
        assert!(!coincide(&s("a", &a), &s("c", &c)));
        assert_eq!(log_tick(&2e-4), "2e-4");
        assert_eq!(log_tick(&1e-3), "1e-3");
        assert_eq!(log_tick(&7e-4), "");
    }

    #[test]
    fn a_log_chart_over_named_items_is_drawn() {
        let dir = std::env::temp_dir().join(format!("gearbox_twin_plot_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let x = [1.0, 2.0, 3.0];
        let (a, b) = ([3e-5, 7e-4, 2e-5], [3e-5, 7e-4, 2e-5]);
        let path = dir.join("named.png");
        LineChart {
            title: "named items".into(),
            x_label: "body".into(),
            y_label: "energy [J]".into(),
            series: vec![
                Series {
                    label: "ideal".into(),
                    x: &x,
                    y: &a,
                },
                Series {
                    label: "actual".into(),
                    x: &x,
                    y: &b,
                },
            ],
            log_y: true,
            x_names: vec!["sun".into(), "planet1".into(), "ring".into()],
        }
        .write_png(&path)
        .unwrap();
        assert!(std::fs::metadata(&path).unwrap().len() > 1000);
        let keep = std::env::var_os("GEARBOX_TWIN_KEEP_PLOT").is_some();
        if !keep {
            std::fs::remove_dir_all(&dir).unwrap();
        }
    }
}
