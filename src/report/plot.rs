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
        macro_rules! draw {
            ($chart:expr) => {{
                let mut chart = $chart;
                chart
                    .configure_mesh()
                    .x_desc(self.x_label.as_str())
                    .y_desc(self.y_label.as_str())
                    .label_style(("sans-serif", 16))
                    .axis_desc_style(("sans-serif", 18))
                    .draw()
                    .map_err(|e| err(&e))?;
                for (i, s) in self.series.iter().enumerate() {
                    let c = colors[i % colors.len()];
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
                        .label(s.label.as_str())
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
            draw!(
                builder
                    .build_cartesian_2d(x0..x1, (y0..y1).log_scale())
                    .map_err(|e| err(&e))?
            );
        } else {
            draw!(
                builder
                    .build_cartesian_2d(x0..x1, y0..y1)
                    .map_err(|e| err(&e))?
            );
        }
        root.present().map_err(|e| err(&e))?;
        Ok(())
    }
}
