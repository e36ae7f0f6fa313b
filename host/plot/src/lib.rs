//! Figures as SVG or PNG: the [`Figure`] trait, atomic saving ([`save`]), the embedded font
//! and text style ([`text`]) that every figure of the project uses, and the picture behind
//! `inhand estimate --plot FILE.svg|FILE.png`, a timeline of one inference (Fast Reactive
//! Grasping section III-C, Table I's layers). [`series`] holds the generic figures of the
//! teleoperation pipelines (time series in panels, histograms); [`beside`] puts two figures
//! side by side. May depend on `quant` (atomic writes) and `sim`
//! (the estimator's report); library crates that draw (the scenarios' figures, the
//! teleoperation pipelines) depend on it.
//!
//! The timeline:
//!
//! The horizontal axis is simulated time in microseconds from the first cycle of the first
//! layer. Each layer has a row of its own, top to bottom in program order, and a bar from
//! where the layer starts (the end of the previous one; the program runs its layers one after
//! the other) to where it ends, so the bars step down across the inference like a Gantt chart.
//! Each bar is split into the layer's compute cycles (blue) and its IO-stall cycles (orange,
//! the cycles the program control waited for the shadow weight register to be filled over
//! the MCU link). The report only has the two totals per layer, not where the stalls fell, so
//! the stall part is drawn as one block at the end of the bar. Next to each bar is its length
//! and stall share; the title gives the whole inference in ms and cycles, the clock and the
//! stall share of all cycles; a legend names the two colours.
//!
//! The text is drawn with DejaVu Sans embedded in the binary (`host/plot/assets`, licence in
//! `DejaVuSans-LICENSE.txt`), so PNG output needs no system fonts. plotters 0.3.7 lays text
//! out with that font but its ab_glyph rasteriser drops each glyph's side bearing (so "126.7"
//! comes out as "12 6.7"); the PNG is therefore drawn through `Crisp`, a bitmap backend
//! that places the glyphs itself. The file is rendered in memory and then written atomically:
//! a failed plot never leaves a partial file.

pub mod beside;
pub mod series;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use ab_glyph::{Font, FontRef, ScaleFont, point};
use image::ImageEncoder;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{FontStyle, register_font};
use plotters_backend::{
    BackendColor, BackendCoord, BackendStyle, BackendTextStyle, DrawingErrorKind,
};
use sim::report::LayerRow;

/// DejaVu Sans 2.37, unmodified.
const FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
/// The family name the plots ask plotters for.
const FAMILY: &str = "sans-serif";

/// Width of the picture in pixels (SVG user units).
pub const WIDTH: u32 = 1200;
/// Height of one layer's row in pixels.
const ROW_PX: u32 = 44;
/// Title, axis and margins, in pixels.
const FRAME_PX: u32 = 150;

const COMPUTE: RGBColor = RGBColor(31, 119, 180);
const STALL: RGBColor = RGBColor(255, 127, 14);
const INK: RGBColor = RGBColor(40, 40, 40);
const GRID: RGBColor = RGBColor(215, 215, 215);
const GRID_LIGHT: RGBColor = RGBColor(238, 238, 238);

/// Why a figure could not be drawn or written.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    #[error("{}: cannot plot to this file: the name must end in .svg or .png", path.display())]
    Format { path: PathBuf },
    #[error("{}: the report has no layers to plot", path.display())]
    NoLayers { path: PathBuf },
    /// A figure's data was refused when the figure was made.
    #[error("{what}: {detail}")]
    BadFigure { what: &'static str, detail: String },
    #[error("the embedded DejaVu Sans font does not parse")]
    Font,
    #[error("drawing {what}: {detail}")]
    Draw { what: &'static str, detail: String },
    #[error("encoding the PNG: {0}")]
    Encode(String),
    /// Drawing the figure for `path` failed (nothing was written).
    #[error("{}: plotting: {detail}", path.display())]
    Plot {
        path: PathBuf,
        detail: Box<PlotError>,
    },
    #[error(transparent)]
    Write(#[from] quant::QuantError),
}

pub type Result<T, E = PlotError> = std::result::Result<T, E>;

/// Output formats, chosen by the file's extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Format {
    Svg,
    Png,
}

impl Format {
    fn of(path: &Path) -> Result<Self> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        match ext.as_deref() {
            Some("svg") => Ok(Self::Svg),
            Some("png") => Ok(Self::Png),
            _ => Err(PlotError::Format { path: path.into() }),
        }
    }
}

/// Height of the picture of a report with `layers` layers.
pub fn height(layers: usize) -> u32 {
    FRAME_PX + ROW_PX * layers.max(1) as u32
}

/// Draw the per-layer timeline of `report` to `path`: SVG if it ends in `.svg`, PNG if it
/// ends in `.png` (any case); other names are refused before anything is written.
pub fn timeline(report: &sim::Report, path: &Path) -> Result<()> {
    Format::of(path)?;
    if report.layers.is_empty() {
        return Err(PlotError::NoLayers { path: path.into() });
    }
    save(&Timeline(report), path)
}

/// Register the embedded font once per process.
fn font() -> Result<()> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| register_font(FAMILY, FontStyle::Normal, FONT).is_ok());
    if ok { Ok(()) } else { Err(PlotError::Font) }
}

/// A picture that can be drawn on any plotters backend (the timeline here, the scenario
/// figures in `inhand-scenario`).
pub trait Figure {
    /// Size in pixels (SVG user units).
    fn size(&self) -> (u32, u32);
    fn draw<DB: DrawingBackend>(&self, root: DrawingArea<DB, Shift>) -> Result<()>;
}

/// Draw `figure` to `path` (SVG or PNG by the extension, refused otherwise before anything
/// is written), atomically.
pub fn save<F: Figure>(figure: &F, path: &Path) -> Result<()> {
    let format = Format::of(path)?;
    let bytes = render(figure, format).map_err(|e| PlotError::Plot {
        path: path.into(),
        detail: Box::new(e),
    })?;
    quant::io::write_atomic(path, |w| w.write_all(&bytes))?;
    Ok(())
}

/// The text style of the plots: the embedded font at `px` in ink colour.
pub fn text(px: u32) -> TextStyle<'static> {
    (FAMILY, px).into_font().color(&INK)
}

struct Timeline<'a>(&'a sim::Report);

impl Figure for Timeline<'_> {
    fn size(&self) -> (u32, u32) {
        (WIDTH, height(self.0.layers.len()))
    }

    fn draw<DB: DrawingBackend>(&self, root: DrawingArea<DB, Shift>) -> Result<()> {
        draw(root, self.0)
    }
}

/// The picture as the bytes of an SVG or PNG file.
fn render<F: Figure>(figure: &F, format: Format) -> Result<Vec<u8>> {
    font()?;
    let size = figure.size();
    match format {
        Format::Svg => {
            let mut svg = String::new();
            figure.draw(SVGBackend::with_string(&mut svg, size).into_drawing_area())?;
            Ok(svg.into_bytes())
        }
        Format::Png => {
            let mut rgb = vec![0u8; size.0 as usize * size.1 as usize * 3];
            let glyphs = FontRef::try_from_slice(FONT).map_err(|_| PlotError::Font)?;
            let crisp = Crisp {
                inner: BitMapBackend::with_buffer(&mut rgb, size),
                font: glyphs,
            };
            figure.draw(crisp.into_drawing_area())?;
            let mut png = Vec::new();
            image::codecs::png::PngEncoder::new(&mut png)
                .write_image(&rgb, size.0, size.1, image::ExtendedColorType::Rgb8)
                .map_err(|e| PlotError::Encode(e.to_string()))?;
            Ok(png)
        }
    }
}

/// The in-memory bitmap backend with text drawn glyph by glyph at its proper place (side
/// bearing, kerning and baseline), in the layout box plotters computed for it.
struct Crisp<'a> {
    inner: BitMapBackend<'a>,
    font: FontRef<'static>,
}

impl DrawingBackend for Crisp<'_> {
    type ErrorType = <BitMapBackend<'static> as DrawingBackend>::ErrorType;

    fn get_size(&self) -> (u32, u32) {
        self.inner.get_size()
    }

    fn ensure_prepared(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.ensure_prepared()
    }

    fn present(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.present()
    }

    fn draw_pixel(
        &mut self,
        point: BackendCoord,
        color: BackendColor,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_pixel(point, color)
    }

    fn draw_line<S: BackendStyle>(
        &mut self,
        from: BackendCoord,
        to: BackendCoord,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_line(from, to, style)
    }

    fn draw_rect<S: BackendStyle>(
        &mut self,
        upper_left: BackendCoord,
        bottom_right: BackendCoord,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_rect(upper_left, bottom_right, style, fill)
    }

    fn draw_path<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_path(path, style)
    }

    fn draw_circle<S: BackendStyle>(
        &mut self,
        center: BackendCoord,
        radius: u32,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_circle(center, radius, style, fill)
    }

    fn fill_polygon<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        vert: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.fill_polygon(vert, style)
    }

    fn blit_bitmap(
        &mut self,
        pos: BackendCoord,
        size: (u32, u32),
        src: &[u8],
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.blit_bitmap(pos, size, src)
    }

    /// As plotters' own `draw_text` (same layout box, anchor and rotation, baseline half the
    /// font size below the box's top), with each glyph rasterised at its caret position.
    fn draw_text<S: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &S,
        pos: BackendCoord,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        let color = style.color();
        if color.alpha == 0.0 {
            return Ok(());
        }
        let ((min_x, min_y), (max_x, max_y)) = style
            .layout_box(text)
            .map_err(|e| DrawingErrorKind::FontError(Box::new(e)))?;
        let dx = match style.anchor().h_pos {
            HPos::Left => 0,
            HPos::Right => min_x - max_x,
            HPos::Center => (min_x - max_x) / 2,
        };
        let dy = match style.anchor().v_pos {
            VPos::Top => 0,
            VPos::Center => (min_y - max_y) / 2,
            VPos::Bottom => min_y - max_y,
        };
        let trans = style.transform();
        let size = style.size() as f32;
        let font = self.font.as_scaled(size);
        let mut caret = 0.0f32;
        let mut prev = None;
        for c in text.chars() {
            let id = font.glyph_id(c);
            if let Some(p) = prev {
                caret += font.kern(p, id);
            }
            prev = Some(id);
            let glyph = id.with_scale_and_position(size, point(caret, size / 2.0));
            caret += font.h_advance(id);
            let Some(outline) = font.outline_glyph(glyph) else {
                continue;
            };
            let bounds = outline.px_bounds();
            let mut coverage = Vec::new();
            outline.draw(|x, y, c| coverage.push((x, y, c)));
            for (x, y, c) in coverage {
                let gx = bounds.min.x as i32 + x as i32 + dx - min_x;
                let gy = bounds.min.y as i32 + y as i32 + dy - min_y;
                let (tx, ty) = trans.transform(gx, gy);
                let ink = BackendColor {
                    alpha: color.alpha * f64::from(c.min(1.0)),
                    rgb: color.rgb,
                };
                self.inner.draw_pixel((pos.0 + tx, pos.1 + ty), ink)?;
            }
        }
        Ok(())
    }
}

/// One layer's bar, in microseconds.
struct Bar<'a> {
    row: &'a LayerRow,
    start: f64,
    compute_end: f64,
    end: f64,
}

/// Lay the layers end to end: each starts where the previous one ends.
fn bars(report: &sim::Report) -> (Vec<Bar<'_>>, f64) {
    let total = &report.total.row;
    let us_per_cycle = if total.cycles > 0 {
        total.ms * 1e3 / total.cycles as f64
    } else {
        0.0
    };
    let mut cycle = 0u64;
    let bars = report
        .layers
        .iter()
        .map(|row| {
            let bar = Bar {
                row,
                start: cycle as f64 * us_per_cycle,
                compute_end: (cycle + row.compute_cycles) as f64 * us_per_cycle,
                end: (cycle + row.cycles) as f64 * us_per_cycle,
            };
            cycle += row.cycles;
            bar
        })
        .collect();
    (bars, cycle as f64 * us_per_cycle)
}

/// `1234567` as `1,234,567`.
fn thousands(n: u64) -> String {
    let digits = n.to_string();
    let mut out = String::with_capacity(digits.len() + digits.len() / 3);
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    out
}

fn percent(part: u64, whole: u64) -> f64 {
    if whole > 0 {
        100.0 * part as f64 / whole as f64
    } else {
        0.0
    }
}

/// The title: total time, cycles, clock and stall share.
fn title(report: &sim::Report) -> String {
    let t = &report.total.row;
    let clock = if t.ms > 0.0 {
        format!(" at {:.0} MHz", t.cycles as f64 / t.ms / 1e3)
    } else {
        String::new()
    };
    format!(
        "One inference: {:.3} ms ({} cycles{clock}), IO stall {:.1} % of cycles",
        t.ms,
        thousands(t.cycles),
        percent(t.stall_cycles, t.cycles)
    )
}

/// The text next to a bar: its length and stall share.
fn bar_label(bar: &Bar<'_>) -> String {
    let us = bar.end - bar.start;
    let r = bar.row;
    if r.stall_cycles > 0 {
        format!(
            "{us:.1} µs, {:.1} % stall",
            percent(r.stall_cycles, r.cycles)
        )
    } else {
        format!("{us:.1} µs")
    }
}

fn draw<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, report: &sim::Report) -> Result<()> {
    let fail = |e: DrawingAreaErrorKind<DB::ErrorType>| PlotError::Draw {
        what: "the timeline",
        detail: e.to_string(),
    };
    root.fill(&WHITE).map_err(fail)?;
    let (bars, total_us) = bars(report);
    let n = bars.len() as i32;
    // Room on the right of the last bar for the legend and labels.
    let x_max = if total_us > 0.0 { total_us * 1.02 } else { 1.0 };
    let font = |px: u32| (FAMILY, px).into_font().color(&INK);

    let mut chart = ChartBuilder::on(&root)
        .caption(title(report), font(22))
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(80)
        // An i32 range is inclusive here: 0..n - 1 gives the n rows.
        .build_cartesian_2d(0.0..x_max, (0..n - 1).into_segmented())
        .map_err(fail)?;

    // The first layer is in the top row: row r of the plot holds layer n - 1 - r.
    let name_of = |v: &SegmentValue<i32>| match v {
        SegmentValue::CenterOf(r) if (0..n).contains(r) => {
            bars[(n - 1 - r) as usize].row.name.clone()
        }
        _ => String::new(),
    };
    chart
        .configure_mesh()
        .disable_y_mesh()
        .x_max_light_lines(1)
        .light_line_style(GRID_LIGHT)
        .bold_line_style(GRID)
        .axis_style(INK)
        .x_desc("simulated time (µs)")
        .x_labels(12)
        .x_label_formatter(&|x| format!("{x:.0}"))
        .y_labels(bars.len())
        .y_label_formatter(&name_of)
        .label_style(font(16))
        .axis_desc_style(font(16))
        .draw()
        .map_err(fail)?;

    let row_of = |i: usize| n - 1 - i as i32;
    let block = |x0: f64, x1: f64, r: i32, color: RGBColor| {
        let mut rect = Rectangle::new(
            [
                (x0, SegmentValue::Exact(r)),
                (x1, SegmentValue::Exact(r + 1)),
            ],
            color.filled(),
        );
        rect.set_margin(8, 8, 0, 0);
        rect
    };
    chart
        .draw_series(
            bars.iter()
                .enumerate()
                .map(|(i, b)| block(b.start, b.compute_end, row_of(i), COMPUTE)),
        )
        .map_err(fail)?
        .label("compute")
        .legend(|(x, y)| Rectangle::new([(x, y - 7), (x + 18, y + 7)], COMPUTE.filled()));
    chart
        .draw_series(
            bars.iter()
                .enumerate()
                .map(|(i, b)| block(b.compute_end, b.end, row_of(i), STALL)),
        )
        .map_err(fail)?
        .label("IO stall (waiting for weights over the MCU link)")
        .legend(|(x, y)| Rectangle::new([(x, y - 7), (x + 18, y + 7)], STALL.filled()));

    // Labels right of a bar, or left of it when the bar ends near the right edge, or inside
    // it (white) when it spans most of the axis.
    let gap = x_max * 0.006;
    for (i, b) in bars.iter().enumerate() {
        let at = SegmentValue::CenterOf(row_of(i));
        let text = bar_label(b);
        let (x, anchor, color) = if b.end < x_max * 0.7 {
            (b.end + gap, HPos::Left, INK)
        } else if b.start > x_max * 0.3 {
            (b.start - gap, HPos::Right, INK)
        } else {
            (b.start + gap, HPos::Left, WHITE)
        };
        let style = (FAMILY, 16)
            .into_font()
            .color(&color)
            .pos(Pos::new(anchor, VPos::Center));
        chart
            .draw_series(std::iter::once(Text::new(text, (x, at), style)))
            .map_err(fail)?;
    }

    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .margin(12)
        .legend_area_size(26)
        .border_style(GRID)
        .background_style(WHITE.mix(0.9))
        .label_font(font(16))
        .draw()
        .map_err(fail)?;
    root.present().map_err(fail)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn report() -> sim::Report {
        let hw = sim::HwConfig::default()
            .validate()
            .expect("the default configuration is valid");
        sim::estimate(&hw)
    }

    /// Every file name in `dir`, so a test can check nothing was left behind.
    fn listing(dir: &Path) -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(dir)
            .expect("the temporary directory is readable")
            .map(|e| {
                e.expect("a directory entry")
                    .file_name()
                    .into_string()
                    .unwrap()
            })
            .collect();
        names.sort();
        names
    }

    #[test]
    fn svg_names_every_layer_and_the_legend() {
        let report = report();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("timeline.svg");
        timeline(&report, &path).unwrap();
        let svg = std::fs::read_to_string(&path).unwrap();
        assert!(svg.starts_with("<svg"), "{}", &svg[..80.min(svg.len())]);
        assert!(svg.trim_end().ends_with("</svg>"));
        assert_eq!(
            svg.matches("<text").count(),
            svg.matches("</text>").count(),
            "balanced text elements"
        );
        // The content of every text element, trimmed.
        let texts: Vec<&str> = svg
            .split("</text>")
            .filter_map(|chunk| chunk.rsplit_once('>').map(|(_, t)| t.trim()))
            .collect();
        let names = [
            "conv1", "conv2", "pool1", "pool2", "conv3", "up1", "up2", "conv4", "conv5",
        ];
        assert_eq!(
            report
                .layers
                .iter()
                .map(|l| l.name.as_str())
                .collect::<Vec<_>>(),
            names
        );
        for name in names {
            assert_eq!(texts.iter().filter(|t| **t == name).count(), 1, "{name}");
        }
        // One length label per layer.
        assert_eq!(
            texts.iter().filter(|t| t.contains(" µs")).count(),
            names.len()
        );
        for word in [
            "compute",
            "IO stall",
            "simulated time (µs)",
            "One inference: 5.464 ms",
        ] {
            assert!(svg.contains(word), "missing {word:?}");
        }
        assert!(svg.contains("273,188 cycles at 50 MHz"));
        assert_eq!(listing(dir.path()), ["timeline.svg"]);
    }

    #[test]
    fn svg_bars_use_both_colours_when_there_are_stalls() {
        let report = report();
        let svg = String::from_utf8(render(&Timeline(&report), Format::Svg).unwrap()).unwrap();
        let hex = |c: RGBColor| format!("#{:02X}{:02X}{:02X}", c.0, c.1, c.2);
        let count = |c| svg.matches(&format!("fill=\"{}\"", hex(c))).count();
        // One bar part per layer plus the legend swatch.
        assert!(count(COMPUTE) > report.layers.len(), "{}", count(COMPUTE));
        if report.total.row.stall_cycles > 0 {
            assert!(count(STALL) >= 2, "{}", count(STALL));
        }
    }

    #[test]
    fn png_decodes_with_the_expected_size() {
        let report = report();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("timeline.PNG");
        timeline(&report, &path).unwrap();
        let img = image::open(&path).unwrap().to_rgb8();
        assert_eq!(img.dimensions(), (WIDTH, height(report.layers.len())));
        // Not blank: the bars' blue is there, and so is dark text.
        assert!(
            img.pixels()
                .any(|p| p.0 == [COMPUTE.0, COMPUTE.1, COMPUTE.2])
        );
        assert!(
            img.pixels()
                .filter(|p| p.0.iter().all(|&v| v < 100))
                .count()
                > 500
        );
        assert_eq!(listing(dir.path()), ["timeline.PNG"]);
    }

    #[test]
    fn other_extensions_are_refused_and_write_nothing() {
        let report = report();
        let dir = tempfile::tempdir().unwrap();
        for name in ["timeline.pdf", "timeline", "timeline.svg.txt"] {
            let path = dir.path().join(name);
            let err = timeline(&report, &path).unwrap_err().to_string();
            assert!(err.contains(&path.display().to_string()), "{err}");
            assert!(err.contains(".svg or .png"), "{err}");
        }
        assert!(listing(dir.path()).is_empty());
    }

    #[test]
    fn unwritable_path_errors_naming_it_and_leaves_no_file() {
        let report = report();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("no-such-dir").join("timeline.png");
        let err = format!("{:#}", timeline(&report, &path).unwrap_err());
        assert!(err.contains(&path.display().to_string()), "{err}");
        assert!(!path.exists());
        assert!(listing(dir.path()).is_empty());

        // A directory in the way of the file.
        let blocked = dir.path().join("blocked.svg");
        std::fs::create_dir(&blocked).unwrap();
        let err = format!("{:#}", timeline(&report, &blocked).unwrap_err());
        assert!(err.contains(&blocked.display().to_string()), "{err}");
        assert_eq!(listing(dir.path()), ["blocked.svg"]);
        assert!(listing(&blocked).is_empty());
    }

    #[test]
    fn a_report_without_layers_is_refused() {
        let mut report = report();
        report.layers.clear();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("empty.svg");
        let err = timeline(&report, &path).unwrap_err().to_string();
        assert!(err.contains(&path.display().to_string()), "{err}");
        assert!(!path.exists());
    }

    #[test]
    fn thousands_separators() {
        assert_eq!(thousands(0), "0");
        assert_eq!(thousands(999), "999");
        assert_eq!(thousands(1000), "1,000");
        assert_eq!(thousands(273_188), "273,188");
        assert_eq!(thousands(1_234_567), "1,234,567");
    }
}
