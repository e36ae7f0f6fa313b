//! The scenario figures (`--plot FILE.svg|FILE.png`), drawn with the embedded font of
//! [`inhand_plot`]:
//!
//! - catch, like the paper's Fig. 7: each trial's response time (caught trials filled, the
//!   others at their closing time, hollow), the run's median, the paper's robot median and the
//!   range of the paper's four human subjects (168-180 ms) as a band; beside it the median
//!   latency breakdown as one stacked bar;
//! - pencil, like Fig. 8, and handover: the positive-pixel count the controller saw per camera
//!   period over time, one line per trial, with the threshold and each trial's trigger.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::catch::{Breakdown, CatchReport};
use super::handover::HandoverReport;
use super::pencil::PencilReport;
use inhand_plot::{Figure, PlotError, Result, text};

const BLUE: RGBColor = RGBColor(31, 119, 180);
const ORANGE: RGBColor = RGBColor(255, 127, 14);
const RED: RGBColor = RGBColor(214, 39, 40);
const GREEN: RGBColor = RGBColor(44, 160, 44);
const GREY: RGBColor = RGBColor(120, 120, 120);
const BAND: RGBColor = RGBColor(255, 224, 178);
const PALETTE: [RGBColor; 8] = [
    BLUE,
    ORANGE,
    GREEN,
    RED,
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

fn fail<E: std::fmt::Display>(e: E) -> PlotError {
    PlotError::Draw {
        what: "the figure",
        detail: e.to_string(),
    }
}

/// Fig. 7-like.
pub struct CatchFigure<'a>(pub &'a CatchReport);

impl Figure for CatchFigure<'_> {
    fn size(&self) -> (u32, u32) {
        (1200, 600)
    }

    fn draw<DB: DrawingBackend>(&self, root: DrawingArea<DB, Shift>) -> Result<()> {
        root.fill(&WHITE).map_err(fail)?;
        let (left, right) = root.split_horizontally(820);
        let r = self.0;
        let s = &r.summary;
        let times: Vec<(u32, f64, bool)> = r
            .trials
            .iter()
            .map(|t| {
                let closing = t
                    .response_ms
                    .unwrap_or(inhand_system::plant::response_ms(t.fallen_mm));
                (t.trial, closing, t.caught)
            })
            .collect();
        let y_max = times
            .iter()
            .map(|t| t.1)
            .fold(200.0f64, f64::max)
            .max(s.paper.humans_ms[1])
            * 1.1;
        let n = r.trials.len().max(1) as f64;
        let title = format!(
            "Ruler catch: {} of {} caught, median {} ms, SD {} ms (paper 154 ms, SD 30.1)",
            s.caught,
            s.trials,
            s.median_ms.map_or("-".into(), |m| format!("{m:.1}")),
            s.sd_ms.map_or("-".into(), |m| format!("{m:.1}")),
        );
        let mut chart = ChartBuilder::on(&left)
            .caption(title, text(18))
            .margin(16)
            .x_label_area_size(44)
            .y_label_area_size(64)
            .build_cartesian_2d(-0.5..n - 0.5, 0.0..y_max)
            .map_err(fail)?;
        chart
            .configure_mesh()
            .x_desc("trial")
            .y_desc("response time t = sqrt(2d/g) (ms)")
            .x_labels(r.trials.len().clamp(2, 20))
            .x_label_formatter(&|x| format!("{x:.0}"))
            .label_style(text(14))
            .axis_desc_style(text(14))
            .draw()
            .map_err(fail)?;
        let [h0, h1] = s.paper.humans_ms;
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(-0.5, h0), (n - 0.5, h1)],
                BAND.filled(),
            )))
            .map_err(fail)?
            .label("humans (paper): 168-180 ms")
            .legend(|(x, y)| Rectangle::new([(x, y - 6), (x + 18, y + 6)], BAND.filled()));
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(-0.5, s.paper.median_ms), (n - 0.5, s.paper.median_ms)],
                GREY.stroke_width(2),
            )))
            .map_err(fail)?
            .label("robot median (paper): 154 ms")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 18, y)], GREY.stroke_width(2)));
        if let Some(m) = s.median_ms {
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(-0.5, m), (n - 0.5, m)],
                    BLUE.stroke_width(2),
                )))
                .map_err(fail)?
                .label(format!("robot median (this model): {m:.1} ms"))
                .legend(|(x, y)| PathElement::new([(x, y), (x + 18, y)], BLUE.stroke_width(2)));
        }
        chart
            .draw_series(
                times
                    .iter()
                    .filter(|t| t.2)
                    .map(|&(i, t, _)| Circle::new((i as f64, t), 6, BLUE.filled())),
            )
            .map_err(fail)?
            .label("caught")
            .legend(|(x, y)| Circle::new((x + 9, y), 6, BLUE.filled()));
        chart
            .draw_series(
                times
                    .iter()
                    .filter(|t| !t.2)
                    .map(|&(i, t, _)| Circle::new((i as f64, t), 6, RED.stroke_width(2))),
            )
            .map_err(fail)?
            .label("not caught (time the trial ended)")
            .legend(|(x, y)| Circle::new((x + 9, y), 6, RED.stroke_width(2)));
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .background_style(WHITE.mix(0.85))
            .border_style(GREY)
            .label_font(text(13))
            .draw()
            .map_err(fail)?;
        if let Some(b) = &s.breakdown_median {
            draw_breakdown(&right, b, y_max)?;
        }
        Ok(())
    }
}

fn draw_breakdown<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    b: &Breakdown,
    y_max: f64,
) -> Result<()> {
    let parts = [
        ("wait for frame", b.wait_for_frame),
        ("exposure + readout", b.exposure_and_readout),
        ("five-camera processing", b.five_camera_processing),
        ("EtherCAT to PC", b.ethercat_to_pc),
        ("controller", b.controller),
        ("EtherCAT to hand", b.ethercat_to_hand),
        ("finger motion", b.finger_motion),
    ];
    let mut chart = ChartBuilder::on(area)
        .caption("median breakdown (ms)", text(16))
        .margin(16)
        .x_label_area_size(44)
        .y_label_area_size(48)
        .build_cartesian_2d(0.0..1.0, 0.0..y_max)
        .map_err(fail)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(0)
        .label_style(text(14))
        .draw()
        .map_err(fail)?;
    // Labels at the middle of their block, pushed up so that they never overlap.
    let gap = y_max / 22.0;
    let mut y = 0.0;
    let mut label_y = f64::NEG_INFINITY;
    for (i, (name, ms)) in parts.iter().enumerate() {
        let c = PALETTE[i % PALETTE.len()];
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(0.05, y), (0.35, y + ms)],
                c.filled(),
            )))
            .map_err(fail)?;
        label_y = (y + ms / 2.0).max(label_y + gap);
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(0.35, y + ms / 2.0), (0.4, label_y)],
                c.stroke_width(1),
            )))
            .map_err(fail)?;
        chart
            .draw_series(std::iter::once(Text::new(
                format!("{name}: {ms:.1}"),
                (0.42, label_y),
                text(13),
            )))
            .map_err(fail)?;
        y += ms;
    }
    Ok(())
}

/// One trial's line: label, points (s, count), trigger time (s) and success.
pub type Trace = (String, Vec<(f64, u32)>, Option<f64>, bool);

/// Count over time (Fig. 8-like for the pencil; the handover's per-period sums).
pub struct TraceFigure {
    pub title: String,
    pub y_desc: String,
    pub traces: Vec<Trace>,
    pub threshold: u32,
}

impl Figure for TraceFigure {
    fn size(&self) -> (u32, u32) {
        (1200, 600)
    }

    fn draw<DB: DrawingBackend>(&self, root: DrawingArea<DB, Shift>) -> Result<()> {
        root.fill(&WHITE).map_err(fail)?;
        let t_max = self
            .traces
            .iter()
            .flat_map(|t| t.1.iter().map(|p| p.0))
            .fold(1.0f64, f64::max)
            * 1.02;
        let y_max = self
            .traces
            .iter()
            .flat_map(|t| t.1.iter().map(|p| p.1))
            .fold(self.threshold, u32::max) as f64
            * 1.15;
        let mut chart = ChartBuilder::on(&root)
            .caption(&self.title, text(18))
            .margin(16)
            .x_label_area_size(44)
            .y_label_area_size(72)
            .build_cartesian_2d(0.0..t_max, 0.0..y_max)
            .map_err(fail)?;
        chart
            .configure_mesh()
            .x_desc("time (s)")
            .y_desc(self.y_desc.as_str())
            .label_style(text(14))
            .axis_desc_style(text(14))
            .draw()
            .map_err(fail)?;
        let th = self.threshold as f64;
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(0.0, th), (t_max, th)],
                RED.stroke_width(2),
            )))
            .map_err(fail)?
            .label(format!("threshold {}", self.threshold))
            .legend(|(x, y)| PathElement::new([(x, y), (x + 18, y)], RED.stroke_width(2)));
        for (i, (label, points, trigger, ok)) in self.traces.iter().enumerate() {
            let c = PALETTE[i % PALETTE.len()];
            let pts: Vec<(f64, f64)> = points.iter().map(|&(t, v)| (t, v as f64)).collect();
            chart
                .draw_series(std::iter::once(PathElement::new(
                    pts.clone(),
                    c.stroke_width(2),
                )))
                .map_err(fail)?
                .label(format!("{label}{}", if *ok { "" } else { " (failed)" }))
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], c.stroke_width(2)));
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 3, c.filled())))
                .map_err(fail)?;
            if let Some(t) = trigger {
                // A dashed vertical line: 20 dashes.
                let dash = y_max / 40.0;
                chart
                    .draw_series((0..20).map(|k| {
                        let y0 = 2.0 * k as f64 * dash;
                        PathElement::new(vec![(*t, y0), (*t, y0 + dash)], c.stroke_width(1))
                    }))
                    .map_err(fail)?;
            }
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.85))
            .border_style(GREY)
            .label_font(text(13))
            .draw()
            .map_err(fail)?;
        Ok(())
    }
}

impl TraceFigure {
    /// One trace per trial: (trial, points (ms, count), trigger ms, success).
    fn of<'a>(
        title: String,
        y_desc: &str,
        threshold: u32,
        trials: impl Iterator<Item = (u32, &'a [(f64, u32)], Option<f64>, bool)>,
    ) -> Self {
        Self {
            title,
            y_desc: y_desc.into(),
            traces: trials
                .map(|(trial, trace, trigger_ms, success)| {
                    (
                        format!("trial {trial}"),
                        trace.iter().map(|&(ms, n)| (ms / 1e3, n)).collect(),
                        trigger_ms.map(|ms| ms / 1e3),
                        success,
                    )
                })
                .collect(),
            threshold,
        }
    }

    /// The handover's per-period sums over the five fingers.
    pub fn handover(r: &HandoverReport) -> Self {
        Self::of(
            format!(
                "Drill handover: positive pixels over 5 fingers per camera period ({} of {} taken)",
                r.successes,
                r.trials.len()
            ),
            "positive pixels (5 fingers)",
            r.config.threshold,
            r.trials
                .iter()
                .map(|t| (t.trial, &t.trace[..], t.trigger_ms, t.success)),
        )
    }

    /// Fig. 8-like: thumb + index counts during the pencil sweep.
    pub fn pencil(r: &PencilReport) -> Self {
        Self::of(
            format!(
                "Pencil: thumb + index positive pixels during the 20 cm sweep ({} of {} grasped)",
                r.successes,
                r.trials.len()
            ),
            "positive pixels (thumb + index)",
            r.config.threshold,
            r.trials
                .iter()
                .map(|t| (t.trial, &t.trace[..], t.halt_ms, t.success)),
        )
    }
}
