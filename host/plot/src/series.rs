//! Generic figures of the teleoperation pipelines, drawn with the embedded font and saved by
//! [`crate::save`] as SVG or PNG by extension:
//!
//! - [`TimeSeries`]: one panel per channel stacked top to bottom on a shared time axis, each
//!   with several named lines (the human's against the robot's angle over time, like the
//!   MediaPipe-to-uHand paper's Fig. 11);
//! - [`HistogramFigure`]: counts in equal bins with named vertical markers (a latency
//!   histogram with its median and 99th percentile);
//! - [`Scatter`]: named point clouds and curves on one x-y plane, optionally with equal scales
//!   on both axes (the human and robot fingertip workspaces of the paper's Fig. 12).
//!
//! All are validated when made: at least one panel, series and point, every coordinate
//! finite, at least one bin.

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::{Figure, PlotError, Result, WIDTH, text};

const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];
const BAR: RGBColor = RGBColor(31, 119, 180);
const GRID: RGBColor = RGBColor(215, 215, 215);
/// Height of one panel of a [`TimeSeries`], pixels.
pub const PANEL_PX: u32 = 260;
/// Height of the title strip of a [`TimeSeries`], pixels.
const TITLE_PX: u32 = 44;

fn bad(what: &'static str, detail: String) -> PlotError {
    PlotError::BadFigure { what, detail }
}

fn fail<E: std::fmt::Display>(e: E) -> PlotError {
    PlotError::Draw {
        what: "the figure",
        detail: e.to_string(),
    }
}

/// The colour of the `i`-th series of a panel (the same order in every panel).
pub fn colour(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// One named line: (x, y) points in drawing order.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
}

/// One channel: its title, the y axis label and its lines.
#[derive(Debug, Clone, PartialEq)]
pub struct Panel {
    pub title: String,
    pub y_desc: String,
    pub series: Vec<Series>,
}

/// Panels on a shared x axis (validated by [`TimeSeries::new`]).
#[derive(Debug, Clone, PartialEq)]
pub struct TimeSeries {
    title: String,
    x_desc: String,
    panels: Vec<Panel>,
    x_range: (f64, f64),
}

/// `(lo, hi)` widened to a non-empty range with a margin of `pad` of its span.
fn padded(lo: f64, hi: f64, pad: f64) -> (f64, f64) {
    if hi > lo {
        let m = (hi - lo) * pad;
        (lo - m, hi + m)
    } else {
        (lo - 1.0, hi + 1.0)
    }
}

fn bounds(values: impl Iterator<Item = f64>) -> (f64, f64) {
    values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    })
}

impl TimeSeries {
    /// Refuses no panels, a panel without series, a series without points and any
    /// non-finite coordinate (naming the panel and series).
    pub fn new(title: &str, x_desc: &str, panels: Vec<Panel>) -> Result<Self> {
        if panels.is_empty() {
            return Err(bad("time series", "no panels".into()));
        }
        for p in &panels {
            if p.series.is_empty() {
                return Err(bad(
                    "time series",
                    format!("panel {:?} has no series", p.title),
                ));
            }
            for s in &p.series {
                if s.points.is_empty() {
                    return Err(bad(
                        "time series",
                        format!("panel {:?}, series {:?} has no points", p.title, s.name),
                    ));
                }
                if let Some(i) = s
                    .points
                    .iter()
                    .position(|(x, y)| !(x.is_finite() && y.is_finite()))
                {
                    return Err(bad(
                        "time series",
                        format!(
                            "panel {:?}, series {:?}: point {i} = {:?} is not finite",
                            p.title, s.name, s.points[i]
                        ),
                    ));
                }
            }
        }
        let (lo, hi) = bounds(
            panels
                .iter()
                .flat_map(|p| p.series.iter().flat_map(|s| s.points.iter().map(|q| q.0))),
        );
        let x_range = if hi > lo {
            (lo, hi)
        } else {
            padded(lo, hi, 0.0)
        };
        Ok(Self {
            title: title.into(),
            x_desc: x_desc.into(),
            panels,
            x_range,
        })
    }

    pub fn panels(&self) -> &[Panel] {
        &self.panels
    }
}

impl Figure for TimeSeries {
    fn size(&self) -> (u32, u32) {
        (WIDTH, TITLE_PX + PANEL_PX * self.panels.len() as u32)
    }

    fn draw<DB: DrawingBackend>(&self, root: DrawingArea<DB, Shift>) -> Result<()> {
        root.fill(&WHITE).map_err(fail)?;
        let (head, body) = root.split_vertically(TITLE_PX);
        head.titled(&self.title, text(20)).map_err(fail)?;
        let areas = body.split_evenly((self.panels.len(), 1));
        let (x0, x1) = self.x_range;
        let last = self.panels.len() - 1;
        for (k, (panel, area)) in self.panels.iter().zip(areas).enumerate() {
            let (lo, hi) = bounds(
                panel
                    .series
                    .iter()
                    .flat_map(|s| s.points.iter().map(|q| q.1)),
            );
            let (y0, y1) = padded(lo, hi, 0.08);
            let mut chart = ChartBuilder::on(&area)
                .caption(&panel.title, text(16))
                .margin(10)
                .x_label_area_size(if k == last { 40 } else { 24 })
                .y_label_area_size(72)
                .build_cartesian_2d(x0..x1, y0..y1)
                .map_err(fail)?;
            let mut mesh = chart.configure_mesh();
            mesh.light_line_style(WHITE)
                .bold_line_style(GRID)
                .y_desc(panel.y_desc.as_str())
                .label_style(text(13))
                .axis_desc_style(text(13));
            if k == last {
                mesh.x_desc(self.x_desc.as_str());
            }
            mesh.draw().map_err(fail)?;
            for (i, s) in panel.series.iter().enumerate() {
                let c = colour(i);
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        s.points.clone(),
                        c.stroke_width(2),
                    )))
                    .map_err(fail)?
                    .label(s.name.as_str())
                    .legend(move |(x, y)| {
                        PathElement::new([(x, y), (x + 18, y)], c.stroke_width(2))
                    });
            }
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .background_style(WHITE.mix(0.85))
                .border_style(GRID)
                .label_font(text(13))
                .draw()
                .map_err(fail)?;
        }
        root.present().map_err(fail)?;
        Ok(())
    }
}

/// A histogram with named vertical markers (validated by [`HistogramFigure::new`]).
#[derive(Debug, Clone, PartialEq)]
pub struct HistogramFigure {
    title: String,
    x_desc: String,
    start: f64,
    width: f64,
    counts: Vec<u64>,
    markers: Vec<(String, f64)>,
}

impl HistogramFigure {
    /// Bins `[start + k width, start + (k + 1) width)` holding `counts`, and `markers`
    /// (name, x) drawn as vertical lines. Refuses no bins, a non-finite start, a width that is
    /// not positive and finite, and non-finite markers.
    pub fn new(
        title: &str,
        x_desc: &str,
        start: f64,
        width: f64,
        counts: Vec<u64>,
        markers: Vec<(String, f64)>,
    ) -> Result<Self> {
        if counts.is_empty() {
            return Err(bad("histogram", "no bins".into()));
        }
        if !start.is_finite() {
            return Err(bad("histogram", format!("start {start} is not finite")));
        }
        if !(width.is_finite() && width > 0.0) {
            return Err(bad(
                "histogram",
                format!("bin width {width} must be positive and finite"),
            ));
        }
        if let Some((name, x)) = markers.iter().find(|m| !m.1.is_finite()) {
            return Err(bad(
                "histogram",
                format!("marker {name:?} at {x} is not finite"),
            ));
        }
        Ok(Self {
            title: title.into(),
            x_desc: x_desc.into(),
            start,
            width,
            counts,
            markers,
        })
    }
}

impl Figure for HistogramFigure {
    fn size(&self) -> (u32, u32) {
        (WIDTH, 600)
    }

    fn draw<DB: DrawingBackend>(&self, root: DrawingArea<DB, Shift>) -> Result<()> {
        root.fill(&WHITE).map_err(fail)?;
        let end = self.start + self.width * self.counts.len() as f64;
        let (x0, x1) = bounds(
            [self.start, end]
                .into_iter()
                .chain(self.markers.iter().map(|m| m.1)),
        );
        let (x0, x1) = padded(x0, x1, 0.02);
        let top = self.counts.iter().copied().max().unwrap_or(0).max(1) as f64 * 1.1;
        let mut chart = ChartBuilder::on(&root)
            .caption(&self.title, text(20))
            .margin(16)
            .x_label_area_size(44)
            .y_label_area_size(64)
            .build_cartesian_2d(x0..x1, 0.0..top)
            .map_err(fail)?;
        chart
            .configure_mesh()
            .light_line_style(WHITE)
            .bold_line_style(GRID)
            .x_desc(self.x_desc.as_str())
            .y_desc("count")
            .y_label_formatter(&|y| format!("{y:.0}"))
            .label_style(text(14))
            .axis_desc_style(text(14))
            .draw()
            .map_err(fail)?;
        chart
            .draw_series(self.counts.iter().enumerate().map(|(k, &n)| {
                let a = self.start + self.width * k as f64;
                let mut bar = Rectangle::new([(a, 0.0), (a + self.width, n as f64)], BAR.filled());
                bar.set_margin(0, 0, 1, 1);
                bar
            }))
            .map_err(fail)?;
        for (i, (name, x)) in self.markers.iter().enumerate() {
            // The bar colour is the palette's first; markers start at the second.
            let c = colour(i + 1);
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(*x, 0.0), (*x, top)],
                    c.stroke_width(2),
                )))
                .map_err(fail)?
                .label(name.as_str())
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], c.stroke_width(2)));
        }
        if !self.markers.is_empty() {
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .background_style(WHITE.mix(0.85))
                .border_style(GRID)
                .label_font(text(14))
                .draw()
                .map_err(fail)?;
        }
        root.present().map_err(fail)?;
        Ok(())
    }
}

/// How a [`Scatter`] series is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mark {
    /// A small filled dot per point.
    Dots,
    /// A line through the points in order.
    Line,
}

/// One named series of a [`Scatter`], in its own colour.
#[derive(Debug, Clone, PartialEq)]
pub struct ScatterSeries {
    pub name: String,
    pub points: Vec<(f64, f64)>,
    pub mark: Mark,
    pub colour: RGBColor,
}

/// Series on one x-y plane, drawn in order (later ones on top); validated by [`Scatter::new`].
#[derive(Debug, Clone, PartialEq)]
pub struct Scatter {
    title: String,
    x_desc: String,
    y_desc: String,
    series: Vec<ScatterSeries>,
    x_range: (f64, f64),
    y_range: (f64, f64),
}

/// Width and height of a [`Scatter`], pixels.
pub const SCATTER_PX: (u32, u32) = (1000, 900);
/// The plotting area of a [`Scatter`] inside its margins and label areas, pixels.
const SCATTER_PLOT_PX: (f64, f64) = (1000.0 - 2.0 * 16.0 - 72.0, 900.0 - 2.0 * 16.0 - 48.0 - 44.0);

impl Scatter {
    /// Refuses no series, a series without points and any non-finite coordinate (naming the
    /// series). With `equal_aspect`, the ranges are widened so that one unit is about as long on
    /// both axes (the plotting area is estimated from the fixed margins and label areas).
    pub fn new(
        title: &str,
        x_desc: &str,
        y_desc: &str,
        series: Vec<ScatterSeries>,
        equal_aspect: bool,
    ) -> Result<Self> {
        if series.is_empty() {
            return Err(bad("scatter", "no series".into()));
        }
        for s in &series {
            if s.points.is_empty() {
                return Err(bad("scatter", format!("series {:?} has no points", s.name)));
            }
            if let Some(i) = s
                .points
                .iter()
                .position(|(x, y)| !(x.is_finite() && y.is_finite()))
            {
                return Err(bad(
                    "scatter",
                    format!(
                        "series {:?}: point {i} = {:?} is not finite",
                        s.name, s.points[i]
                    ),
                ));
            }
        }
        let all = || series.iter().flat_map(|s| s.points.iter());
        let (x0, x1) = bounds(all().map(|p| p.0));
        let (y0, y1) = bounds(all().map(|p| p.1));
        let (mut x_range, mut y_range) = (padded(x0, x1, 0.05), padded(y0, y1, 0.05));
        if equal_aspect {
            // Units per pixel: the larger of the two, applied to both axes about their centres.
            let (w, h) = SCATTER_PLOT_PX;
            let per_px = ((x_range.1 - x_range.0) / w).max((y_range.1 - y_range.0) / h);
            let widen = |(lo, hi): (f64, f64), px: f64| {
                let (c, half) = (0.5 * (lo + hi), 0.5 * per_px * px);
                (c - half, c + half)
            };
            x_range = widen(x_range, w);
            y_range = widen(y_range, h);
        }
        Ok(Self {
            title: title.into(),
            x_desc: x_desc.into(),
            y_desc: y_desc.into(),
            series,
            x_range,
            y_range,
        })
    }

    /// The drawn ranges `(x, y)`.
    pub fn ranges(&self) -> ((f64, f64), (f64, f64)) {
        (self.x_range, self.y_range)
    }
}

impl Figure for Scatter {
    fn size(&self) -> (u32, u32) {
        SCATTER_PX
    }

    fn draw<DB: DrawingBackend>(&self, root: DrawingArea<DB, Shift>) -> Result<()> {
        root.fill(&WHITE).map_err(fail)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(&self.title, text(20))
            .margin(16)
            .x_label_area_size(44)
            .y_label_area_size(72)
            .build_cartesian_2d(
                self.x_range.0..self.x_range.1,
                self.y_range.0..self.y_range.1,
            )
            .map_err(fail)?;
        chart
            .configure_mesh()
            .light_line_style(WHITE)
            .bold_line_style(GRID)
            .x_desc(self.x_desc.as_str())
            .y_desc(self.y_desc.as_str())
            .label_style(text(14))
            .axis_desc_style(text(14))
            .draw()
            .map_err(fail)?;
        for s in &self.series {
            let c = s.colour;
            match s.mark {
                Mark::Dots => chart
                    .draw_series(s.points.iter().map(|&p| Circle::new(p, 2, c.filled())))
                    .map_err(fail)?
                    .label(s.name.as_str())
                    .legend(move |(x, y)| Circle::new((x + 9, y), 4, c.filled())),
                Mark::Line => chart
                    .draw_series(std::iter::once(PathElement::new(
                        s.points.clone(),
                        c.stroke_width(3),
                    )))
                    .map_err(fail)?
                    .label(s.name.as_str())
                    .legend(move |(x, y)| {
                        PathElement::new([(x, y), (x + 18, y)], c.stroke_width(3))
                    }),
            };
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.85))
            .border_style(GRID)
            .label_font(text(14))
            .draw()
            .map_err(fail)?;
        root.present().map_err(fail)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::save;

    fn figure() -> TimeSeries {
        let wave = |phase: f64| -> Vec<(f64, f64)> {
            (0..240)
                .map(|k| {
                    let t = k as f64 / 24.0;
                    (t, 90.0 + 80.0 * (t + phase).sin())
                })
                .collect()
        };
        let panel = |name: &str| Panel {
            title: name.into(),
            y_desc: "servo angle (deg)".into(),
            series: vec![
                Series {
                    name: "human".into(),
                    points: wave(0.0),
                },
                Series {
                    name: "robot".into(),
                    points: wave(-0.2),
                },
            ],
        };
        TimeSeries::new(
            "Human against robot",
            "time (s)",
            vec![panel("index"), panel("thumb"), panel("wrist")],
        )
        .unwrap()
    }

    fn histogram() -> HistogramFigure {
        HistogramFigure::new(
            "Latency",
            "latency (ms)",
            100.0,
            10.0,
            vec![1, 4, 12, 30, 22, 9, 3, 1],
            vec![
                ("median 134 ms".into(), 134.0),
                ("p99 178 ms".into(), 178.0),
            ],
        )
        .unwrap()
    }

    #[test]
    fn time_series_svg_names_panels_and_series() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("angles.svg");
        save(&figure(), &path).unwrap();
        let svg = std::fs::read_to_string(&path).unwrap();
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        assert!(svg.len() > 20_000, "{}", svg.len());
        for word in [
            "Human against robot",
            "index",
            "thumb",
            "wrist",
            "time (s)",
            "servo angle (deg)",
        ] {
            assert!(svg.contains(word), "missing {word:?}");
        }
        // One legend entry per series per panel.
        assert_eq!(
            svg.matches(">human<").count() + svg.matches(">\nhuman\n<").count(),
            3
        );
        let hex = |c: RGBColor| format!("#{:02X}{:02X}{:02X}", c.0, c.1, c.2);
        assert!(svg.contains(&hex(colour(0))) && svg.contains(&hex(colour(1))));
    }

    #[test]
    fn time_series_png_has_the_size_and_the_lines() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("angles.png");
        let fig = figure();
        save(&fig, &path).unwrap();
        let img = image::open(&path).unwrap().to_rgb8();
        assert_eq!(img.dimensions(), (WIDTH, TITLE_PX + 3 * PANEL_PX));
        for i in 0..2 {
            let c = colour(i);
            let n = img.pixels().filter(|p| p.0 == [c.0, c.1, c.2]).count();
            assert!(n > 1000, "series {i}: {n} pixels");
        }
    }

    #[test]
    fn histogram_svg_and_png() {
        let dir = tempfile::tempdir().unwrap();
        let svg_path = dir.path().join("latency.svg");
        save(&histogram(), &svg_path).unwrap();
        let svg = std::fs::read_to_string(&svg_path).unwrap();
        for word in [
            "Latency",
            "latency (ms)",
            "count",
            "median 134 ms",
            "p99 178 ms",
        ] {
            assert!(svg.contains(word), "missing {word:?}");
        }
        let hex = format!("fill=\"#{:02X}{:02X}{:02X}\"", BAR.0, BAR.1, BAR.2);
        assert!(svg.matches(&hex).count() >= 8, "one bar per bin");
        let png_path = dir.path().join("latency.png");
        save(&histogram(), &png_path).unwrap();
        let img = image::open(&png_path).unwrap().to_rgb8();
        assert_eq!(img.dimensions(), (WIDTH, 600));
        let blue = img
            .pixels()
            .filter(|p| p.0 == [BAR.0, BAR.1, BAR.2])
            .count();
        assert!(blue > 20_000, "{blue}");
    }

    #[test]
    fn bad_figures_are_refused() {
        assert!(TimeSeries::new("t", "x", vec![]).is_err());
        let panel = |points: Vec<(f64, f64)>| Panel {
            title: "index".into(),
            y_desc: "deg".into(),
            series: vec![Series {
                name: "robot".into(),
                points,
            }],
        };
        let err = TimeSeries::new("t", "x", vec![panel(vec![])])
            .unwrap_err()
            .to_string();
        assert!(err.contains("\"robot\" has no points"), "{err}");
        let err = TimeSeries::new("t", "x", vec![panel(vec![(0.0, 1.0), (1.0, f64::NAN)])])
            .unwrap_err()
            .to_string();
        assert!(err.contains("point 1"), "{err}");
        assert!(HistogramFigure::new("h", "x", 0.0, 1.0, vec![], vec![]).is_err());
        assert!(HistogramFigure::new("h", "x", 0.0, 0.0, vec![1], vec![]).is_err());
        let err = HistogramFigure::new(
            "h",
            "x",
            0.0,
            1.0,
            vec![1],
            vec![("p99".into(), f64::INFINITY)],
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("\"p99\""), "{err}");
        // A single point and a constant series still draw.
        let one = TimeSeries::new("t", "x", vec![panel(vec![(2.0, 5.0)])]).unwrap();
        let dir = tempfile::tempdir().unwrap();
        save(&one, &dir.path().join("one.svg")).unwrap();
    }

    fn scatter(equal: bool) -> Scatter {
        let ring: Vec<(f64, f64)> = (0..200)
            .map(|k| {
                let a = k as f64 / 200.0 * std::f64::consts::TAU;
                (80.0 * a.cos(), 20.0 * a.sin())
            })
            .collect();
        Scatter::new(
            "Workspaces",
            "x (mm)",
            "z (mm)",
            vec![
                ScatterSeries {
                    name: "human".into(),
                    points: ring.iter().map(|&(x, y)| (1.1 * x, 1.1 * y)).collect(),
                    mark: Mark::Dots,
                    colour: colour(1),
                },
                ScatterSeries {
                    name: "robot".into(),
                    points: ring.clone(),
                    mark: Mark::Line,
                    colour: colour(0),
                },
            ],
            equal,
        )
        .unwrap()
    }

    #[test]
    fn scatter_svg_and_png_with_equal_aspect() {
        let fig = scatter(true);
        let ((x0, x1), (y0, y1)) = fig.ranges();
        let (w, h) = SCATTER_PLOT_PX;
        assert!(((x1 - x0) / w - (y1 - y0) / h).abs() < 1e-12);
        assert!(x0 <= -88.0 && x1 >= 88.0 && y0 <= -22.0 && y1 >= 22.0);
        let ((_, _), (sy0, sy1)) = scatter(false).ranges();
        assert!(sy1 - sy0 < y1 - y0, "equal aspect widens the short axis");

        let dir = tempfile::tempdir().unwrap();
        let svg_path = dir.path().join("ws.svg");
        save(&fig, &svg_path).unwrap();
        let svg = std::fs::read_to_string(&svg_path).unwrap();
        for word in ["Workspaces", "x (mm)", "z (mm)", "human", "robot"] {
            assert!(svg.contains(word), "missing {word:?}");
        }
        assert!(svg.matches("<circle").count() >= 200, "one dot per point");
        let png_path = dir.path().join("ws.png");
        save(&fig, &png_path).unwrap();
        let img = image::open(&png_path).unwrap().to_rgb8();
        assert_eq!(img.dimensions(), SCATTER_PX);
        for c in [colour(0), colour(1)] {
            let n = img.pixels().filter(|p| p.0 == [c.0, c.1, c.2]).count();
            assert!(n > 500, "{c:?}: {n} pixels");
        }
        assert!(Scatter::new("s", "x", "y", vec![], false).is_err());
        let mut nan = scatter(false).series;
        nan[1].points[3].1 = f64::NAN;
        let err = Scatter::new("s", "x", "y", nan, true)
            .unwrap_err()
            .to_string();
        assert!(err.contains("\"robot\": point 3"), "{err}");
    }
}
