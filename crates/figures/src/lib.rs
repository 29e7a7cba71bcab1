//! Figures as data, drawn with plotters to PNG and SVG with readable text.
//!
//! A [`Figure`] is what a reader sees: a title, axis labels, named series (lines, points, bars
//! with error bars) and marked points. It is built by the crate that owns the data and checked
//! by [`Figure::check`] before drawing (labels present, data non-empty and finite, a legend where
//! there is more than one series), so that tests check the data behind a figure, not pixels.
//! Text is drawn with the bundled DejaVu Sans (`assets/fonts`, licence beside it); no system
//! font is needed.
//!
//! ```
//! use figures::{Figure, Series};
//! let f = Figure::new("Gap over time", "time (s)", "gap (m)")
//!     .with(Series::line("15 Hz", vec![(0.0, 3.0), (1.0, 1.0)]));
//! f.check().unwrap();
//! let dir = std::env::temp_dir().join("figures-doc");
//! std::fs::create_dir_all(&dir).unwrap();
//! let (png, svg) = f.save(&dir, "gap").unwrap();
//! assert!(png.exists() && svg.exists());
//! ```

use plotters::coord::Shift;
use plotters::prelude::*;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// The bundled font (DejaVu Sans 2.37, Bitstream Vera licence: `assets/fonts/DejaVu-LICENSE.txt`).
static DEJAVU_SANS: &[u8] = include_bytes!("../../../assets/fonts/DejaVuSans.ttf");

/// Registers the bundled font as plotters' `sans-serif` (once).
fn register_font() -> Result<(), FigureError> {
    static DONE: OnceLock<bool> = OnceLock::new();
    let ok = *DONE.get_or_init(|| {
        plotters::style::register_font("sans-serif", FontStyle::Normal, DEJAVU_SANS).is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(FigureError::Invalid(
            "the bundled font does not load".into(),
        ))
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FigureError {
    #[error("figure `{title}`: {message}")]
    Check { title: String, message: String },
    #[error("{0}")]
    Invalid(String),
    #[error("cannot draw {path}: {message}")]
    Draw { path: String, message: String },
}

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SeriesKind {
    Line,
    Points,
    /// One bar per point at category `x` (0, 1, ...), with the error bar `err` if given.
    Bars,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Series {
    pub name: String,
    pub kind: SeriesKind,
    pub points: Vec<(f64, f64)>,
    /// Symmetric error per point (bars only).
    pub err: Vec<f64>,
    /// Palette index (default: the series' position), so that a category keeps its colour
    /// across figures.
    pub colour: Option<usize>,
}

impl Series {
    pub fn line(name: &str, points: Vec<(f64, f64)>) -> Self {
        Series {
            name: name.into(),
            kind: SeriesKind::Line,
            points,
            err: Vec::new(),
            colour: None,
        }
    }

    /// Draw in palette colour `k` (0 blue, 1 red, 2 green, 3 purple, 4 orange, 5 brown).
    pub fn colour(mut self, k: usize) -> Self {
        self.colour = Some(k);
        self
    }
    pub fn points(name: &str, points: Vec<(f64, f64)>) -> Self {
        Series {
            kind: SeriesKind::Points,
            ..Series::line(name, points)
        }
    }
    /// Bars with heights `values` and errors `err` (empty: none) at categories 0, 1, ...
    pub fn bars(name: &str, values: &[f64], err: &[f64]) -> Self {
        Series {
            name: name.into(),
            kind: SeriesKind::Bars,
            points: values
                .iter()
                .enumerate()
                .map(|(i, &v)| (i as f64, v))
                .collect(),
            err: err.to_vec(),
            colour: None,
        }
    }
}

/// A marked point with a label (for example the crash).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Marker {
    pub label: String,
    pub at: (f64, f64),
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Figure {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    pub markers: Vec<Marker>,
    /// Category names of a bar chart (its x axis).
    pub categories: Vec<String>,
}

const COLOURS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(140, 86, 75),
];

impl Figure {
    pub fn new(title: &str, x_label: &str, y_label: &str) -> Self {
        Figure {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            series: Vec::new(),
            markers: Vec::new(),
            categories: Vec::new(),
        }
    }

    pub fn with(mut self, s: Series) -> Self {
        self.series.push(s);
        self
    }

    pub fn mark(mut self, label: &str, at: (f64, f64)) -> Self {
        self.markers.push(Marker {
            label: label.into(),
            at,
        });
        self
    }

    pub fn categories(mut self, names: &[&str]) -> Self {
        self.categories = names.iter().map(|s| s.to_string()).collect();
        self
    }

    /// Whether the figure says what it shows: a title and both axis labels, at least one series,
    /// every series named with data, all values finite, bar charts with their categories, and
    /// distinct series names (the legend tells them apart whenever there are two or more).
    pub fn check(&self) -> Result<(), FigureError> {
        let fail = |m: String| {
            Err(FigureError::Check {
                title: self.title.clone(),
                message: m,
            })
        };
        if self.title.trim().is_empty()
            || self.x_label.trim().is_empty()
            || self.y_label.trim().is_empty()
        {
            return fail("a title and both axis labels are needed".into());
        }
        if self.series.is_empty() {
            return fail("no series".into());
        }
        let mut names = std::collections::BTreeSet::new();
        for s in &self.series {
            if s.name.trim().is_empty() {
                return fail("a series without a name".into());
            }
            if !names.insert(s.name.as_str()) {
                return fail(format!("two series named `{}`", s.name));
            }
            if s.points.is_empty() {
                return fail(format!("series `{}` has no data", s.name));
            }
            let finite = s.points.iter().all(|(x, y)| x.is_finite() && y.is_finite())
                && s.err.iter().all(|e| e.is_finite() && *e >= 0.0);
            if !finite {
                return fail(format!("series `{}` has a non-finite value", s.name));
            }
            if s.kind == SeriesKind::Bars {
                if !s.err.is_empty() && s.err.len() != s.points.len() {
                    return fail(format!("series `{}`: one error per bar", s.name));
                }
                if s.points
                    .iter()
                    .any(|(x, _)| *x as usize >= self.categories.len())
                {
                    return fail(format!("series `{}`: a bar without a category", s.name));
                }
            }
        }
        if self
            .markers
            .iter()
            .any(|m| !(m.at.0.is_finite() && m.at.1.is_finite()))
        {
            return fail("a marker at a non-finite point".into());
        }
        Ok(())
    }

    /// Whether the drawing has a legend (two or more series, or markers beside a series).
    pub fn has_legend(&self) -> bool {
        self.series.len() + self.markers.len() > 1
    }

    fn ranges(&self) -> ((f64, f64), (f64, f64)) {
        let bars = self.series.iter().any(|s| s.kind == SeriesKind::Bars);
        let mut xs: Vec<f64> = Vec::new();
        let mut ys: Vec<f64> = Vec::new();
        for s in &self.series {
            for (i, &(x, y)) in s.points.iter().enumerate() {
                let e = s.err.get(i).copied().unwrap_or(0.0);
                xs.push(x);
                ys.push(y + e);
                ys.push(y - e);
            }
        }
        for m in &self.markers {
            xs.push(m.at.0);
            ys.push(m.at.1);
        }
        // Bar charts get room above the bars for the legend.
        let span = |v: &[f64], pad_zero: bool| {
            let mut lo = v.iter().copied().fold(f64::INFINITY, f64::min);
            let mut hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            if pad_zero {
                lo = lo.min(0.0);
                hi = hi.max(0.0);
            }
            if hi - lo < 1e-12 {
                lo -= 0.5;
                hi += 0.5;
            }
            let pad = 0.05 * (hi - lo);
            let top = if pad_zero { 0.3 * (hi - lo) } else { pad };
            (lo - pad, hi + top)
        };
        let x = if bars {
            (-0.5, self.categories.len() as f64 - 0.5)
        } else {
            span(&xs, false)
        };
        (x, span(&ys, bars))
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String>
    where
        DB::ErrorType: 'static,
    {
        let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
        root.fill(&WHITE).map_err(e)?;
        let ((x0, x1), (y0, y1)) = self.ranges();
        let mut chart = ChartBuilder::on(root)
            .caption(&self.title, ("sans-serif", 22))
            .margin(14)
            .x_label_area_size(48)
            .y_label_area_size(64)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(e)?;
        let cats = self.categories.clone();
        let mut mesh = chart.configure_mesh();
        mesh.x_desc(self.x_label.as_str())
            .y_desc(self.y_label.as_str())
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 16));
        let fmt = move |x: &f64| {
            let i = x.round();
            if (x - i).abs() < 1e-9 && i >= 0.0 {
                cats.get(i as usize).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        };
        if !self.categories.is_empty() {
            mesh.x_labels(self.categories.len() * 2 + 1)
                .x_label_formatter(&fmt)
                .disable_x_mesh();
        }
        mesh.draw().map_err(e)?;
        let n_bars = self
            .series
            .iter()
            .filter(|s| s.kind == SeriesKind::Bars)
            .count()
            .max(1);
        let mut bar_index = 0;
        for (k, s) in self.series.iter().enumerate() {
            let colour = COLOURS[s.colour.unwrap_or(k) % COLOURS.len()];
            match s.kind {
                SeriesKind::Line => {
                    chart
                        .draw_series(LineSeries::new(s.points.clone(), colour.stroke_width(2)))
                        .map_err(e)?
                        .label(&s.name)
                        .legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(2))
                        });
                }
                SeriesKind::Points => {
                    chart
                        .draw_series(
                            s.points
                                .iter()
                                .map(|&p| Circle::new(p, 3, colour.mix(0.7).filled())),
                        )
                        .map_err(e)?
                        .label(&s.name)
                        .legend(move |(x, y)| Circle::new((x + 9, y), 4, colour.filled()));
                }
                SeriesKind::Bars => {
                    let w = 0.8 / n_bars as f64;
                    let off = -0.4 + w * bar_index as f64;
                    bar_index += 1;
                    chart
                        .draw_series(s.points.iter().map(|&(x, y)| {
                            Rectangle::new(
                                [(x + off + 0.05 * w, 0.0), (x + off + 0.95 * w, y)],
                                colour.mix(0.85).filled(),
                            )
                        }))
                        .map_err(e)?
                        .label(&s.name)
                        .legend(move |(x, y)| {
                            Rectangle::new([(x, y - 5), (x + 14, y + 5)], colour.filled())
                        });
                    let errs: Vec<_> = s
                        .points
                        .iter()
                        .zip(&s.err)
                        .filter(|(_, &err)| err > 0.0)
                        .map(|(&(x, y), &err)| {
                            let c = x + off + 0.5 * w;
                            PathElement::new(
                                vec![(c, y - err), (c, y + err)],
                                BLACK.stroke_width(1),
                            )
                        })
                        .collect();
                    chart.draw_series(errs).map_err(e)?;
                }
            }
        }
        for m in &self.markers {
            let label = m.label.clone();
            chart
                .draw_series(std::iter::once(Cross::new(m.at, 8, BLACK.stroke_width(3))))
                .map_err(e)?
                .label(label)
                .legend(|(x, y)| Cross::new((x + 9, y), 5, BLACK.stroke_width(2)));
        }
        if self.has_legend() {
            chart
                .configure_series_labels()
                .label_font(("sans-serif", 14))
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .position(SeriesLabelPosition::UpperRight)
                .draw()
                .map_err(e)?;
        }
        Ok(())
    }

    /// Checks the figure, then writes `DIR/NAME.png` (900x560) and `DIR/NAME.svg`.
    pub fn save(&self, dir: &Path, name: &str) -> Result<(PathBuf, PathBuf), FigureError> {
        save_stacked(std::slice::from_ref(self), dir, name)
    }
}

/// [`save_stacked`] named by a path: `path`'s stem (or `default_stem` when it has none) in
/// `path`'s directory (the working directory when it has none), as `.png` and `.svg`.
pub fn save_stacked_at(
    figs: &[Figure],
    path: &Path,
    default_stem: &str,
) -> Result<(PathBuf, PathBuf), FigureError> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| default_stem.into());
    save_stacked(figs, dir, &stem)
}

/// Checks the figures, then draws them one above the other (900 wide; 560 high for one figure,
/// 420 per panel for several) into `DIR/NAME.png` and `DIR/NAME.svg`.
pub fn save_stacked(
    figs: &[Figure],
    dir: &Path,
    name: &str,
) -> Result<(PathBuf, PathBuf), FigureError> {
    if figs.is_empty() {
        return Err(FigureError::Invalid("no figure to draw".into()));
    }
    for f in figs {
        f.check()?;
    }
    register_font()?;
    let png = dir.join(format!("{name}.png"));
    let svg = dir.join(format!("{name}.svg"));
    let height = if figs.len() == 1 {
        560
    } else {
        420 * figs.len() as u32
    };
    let draw_err = |p: &Path, m: String| FigureError::Draw {
        path: p.display().to_string(),
        message: m,
    };
    fn panels<DB: DrawingBackend>(
        root: DrawingArea<DB, Shift>,
        figs: &[Figure],
    ) -> Result<(), String>
    where
        DB::ErrorType: 'static,
    {
        for (f, area) in figs.iter().zip(root.split_evenly((figs.len(), 1))) {
            f.draw(&area)?;
        }
        root.present().map_err(|e| e.to_string())
    }
    panels(
        BitMapBackend::new(&png, (900, height)).into_drawing_area(),
        figs,
    )
    .map_err(|m| draw_err(&png, m))?;
    panels(
        SVGBackend::new(&svg, (900, height)).into_drawing_area(),
        figs,
    )
    .map_err(|m| draw_err(&svg, m))?;
    Ok((png, svg))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn figures_without_labels_or_data_are_refused() {
        let ok = Figure::new("t", "x", "y").with(Series::line("a", vec![(0.0, 1.0)]));
        assert!(ok.check().is_ok());
        assert!(Figure::new("", "x", "y")
            .with(Series::line("a", vec![(0.0, 1.0)]))
            .check()
            .is_err());
        assert!(Figure::new("t", "x", "")
            .with(Series::line("a", vec![(0.0, 1.0)]))
            .check()
            .is_err());
        assert!(Figure::new("t", "x", "y").check().is_err());
        assert!(Figure::new("t", "x", "y")
            .with(Series::line("a", vec![]))
            .check()
            .is_err());
        assert!(Figure::new("t", "x", "y")
            .with(Series::line("a", vec![(0.0, f64::NAN)]))
            .check()
            .is_err());
        let twins = ok.clone().with(Series::line("a", vec![(1.0, 1.0)]));
        assert!(twins.check().is_err());
        let bars = Figure::new("t", "x", "y").with(Series::bars("a", &[1.0, 2.0], &[0.1, 0.2]));
        assert!(bars.check().is_err(), "bars need categories");
        assert!(bars.categories(&["p", "q"]).check().is_ok());
    }

    #[test]
    fn drawing_writes_png_and_svg_with_the_text() {
        let dir = std::env::temp_dir().join(format!("figures-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = Figure::new("Crash trajectory", "time (s)", "position (m)")
            .with(Series::line("ego", vec![(0.0, 0.0), (1.0, 20.0)]))
            .with(Series::line("front car", vec![(0.0, 10.0), (1.0, 22.0)]))
            .mark("crash", (1.0, 21.0));
        assert!(f.has_legend());
        let (png, svg) = f.save(&dir, "t").unwrap();
        assert!(std::fs::metadata(&png).unwrap().len() > 10_000);
        let text = std::fs::read_to_string(&svg).unwrap();
        for needle in [
            "Crash trajectory",
            "time (s)",
            "position (m)",
            "front car",
            "crash",
        ] {
            assert!(text.contains(needle), "{needle} not in the SVG");
        }
        let bars = Figure::new("Table 1", "controller", "reward")
            .with(Series::bars("IDM", &[17.6, 16.7], &[0.2, 0.3]))
            .with(Series::bars("braking", &[6.3, 16.4], &[2.1, 0.1]))
            .categories(&["NN", "monitor"]);
        let (_, svg) = bars.save(&dir, "bars").unwrap();
        let text = std::fs::read_to_string(&svg).unwrap();
        assert!(text.contains("monitor") && text.contains("braking"));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
