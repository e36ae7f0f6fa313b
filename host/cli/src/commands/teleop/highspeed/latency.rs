//! `inhand teleop highspeed latency`: the end-to-end timeline of one grasp (the paper's 40 ms =
//! 1 + 3 + 36 and Fig. 15), without the debounce and with it, on the synthetic operator's
//! ground-truth points plus CNN-like noise (`docs/teleop/highspeed.md` sections 6.4 and 7).

use std::path::{Path, PathBuf};

use anyhow::{Result, bail};
use inhand_plot::series::{Panel, Series, TimeSeries};
use inhand_teleop_highspeed::controller::ControllerSpec;
use inhand_teleop_highspeed::plant::{Joint, PlantConfig};
use inhand_teleop_highspeed::points::GraspLabel;
use inhand_teleop_highspeed::timeline::{self, TimelineReport, TimelineSpec};
use inhand_teleop_highspeed::tree::Cart;
use serde::Serialize;

#[derive(clap::Args)]
pub struct Args {
    /// The grasp the operator closes to: power or precision.
    #[arg(long, default_value = "power")]
    pub grasp: String,
    /// Debounce frames of the second run (the first has none).
    #[arg(long, default_value_t = 10)]
    pub debounce: u16,
    /// Seed of the CNN-like noise.
    #[arg(long, default_value_t = 15)]
    pub seed: u64,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
    /// Write the Fig. 15 timeline (SVG or PNG by extension).
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
}

#[derive(Serialize)]
struct Summary {
    debounce_frames: u16,
    recognised_ms: Option<f64>,
    decided_ms: Option<f64>,
    sent_ms: Option<f64>,
    control_ms: Option<f64>,
    in_band_ms: Option<f64>,
    slowest_joint: Option<&'static str>,
    result_ms: Option<f64>,
    link_ms: Option<f64>,
    robot_ms: Option<f64>,
    total_ms: Option<f64>,
    human_done_ms: f64,
    before_human: Option<bool>,
    cross_class_raw_frames: usize,
    cross_class_decided_frames: usize,
}

#[derive(Serialize)]
struct Report {
    grasp: &'static str,
    points: &'static str,
    no_debounce: Summary,
    debounced: Summary,
    paper: Paper,
}

#[derive(Serialize)]
struct Paper {
    result_ms: f64,
    link_ms: f64,
    robot_ms: f64,
    total_ms: f64,
    recognised_ms: f64,
    human_done_ms: f64,
}

fn summary(r: &TimelineReport) -> Summary {
    Summary {
        debounce_frames: r.spec.debounce_frames,
        recognised_ms: r.recognised_ms,
        decided_ms: r.decided_ms,
        sent_ms: r.sent_ms,
        control_ms: r.control_ms,
        in_band_ms: r.in_band_ms,
        slowest_joint: r.slowest_joint.map(Joint::name),
        result_ms: r.result_ms,
        link_ms: r.link_ms,
        robot_ms: r.robot_ms,
        total_ms: r.total_ms,
        human_done_ms: r.human_done_ms,
        before_human: r.in_band_ms.map(|t| t < r.human_done_ms),
        cross_class_raw_frames: r.cross_class_raw,
        cross_class_decided_frames: r.cross_class_decided,
    }
}

fn plot(r: &TimelineReport, path: &Path) -> Result<()> {
    plot_fig15(
        &Fig15 {
            debounce_frames: r.spec.debounce_frames,
            human: &r.human,
            robot: &r.robot,
            raw: &r.raw,
            decided: &r.decided,
            controller: &r.controller,
        },
        path,
    )
}

/// The series of a Fig. 15 timeline, one value per 1 ms frame.
pub struct Fig15<'a> {
    pub debounce_frames: u16,
    /// The human's closure and the robot's slowest joint, 0-1.
    pub human: &'a [f64],
    pub robot: &'a [f64],
    /// Tree, debounced and controller labels (255 = none).
    pub raw: &'a [u8],
    pub decided: &'a [u8],
    pub controller: &'a [u8],
}

/// Fig. 15: the human's and the robot's closure and the labels over time (SVG or PNG).
pub fn plot_fig15(r: &Fig15, path: &Path) -> Result<()> {
    let series = |name: &str, v: &[f64]| Series {
        name: name.into(),
        points: v.iter().enumerate().map(|(k, y)| (k as f64, *y)).collect(),
    };
    let labels = |v: &[u8]| -> Vec<f64> {
        v.iter()
            .map(|l| if *l == 255 { -1.0 } else { f64::from(*l) })
            .collect()
    };
    let panels = vec![
        Panel {
            title: "closure: human (minimum jerk) and the robot's slowest joint".into(),
            y_desc: "fraction".into(),
            series: vec![series("human", r.human), series("robot", r.robot)],
        },
        Panel {
            title: "grasp label (0 non-grasp, 1 power, 2 precision, -1 none)".into(),
            y_desc: "label".into(),
            series: vec![
                series("tree", &labels(r.raw)),
                series("debounced", &labels(r.decided)),
                series("controller", &labels(r.controller)),
            ],
        },
    ];
    let fig = TimeSeries::new(
        &format!(
            "Human and robot grasp timeline (Fig. 15), debounce {} frames",
            r.debounce_frames
        ),
        "time from the start of the human motion (ms)",
        panels,
    )?;
    inhand_plot::save(&fig, path)?;
    Ok(())
}

pub fn run(a: Args) -> Result<()> {
    let grasp = match a.grasp.as_str() {
        "power" => GraspLabel::Power,
        "precision" => GraspLabel::Precision,
        other => bail!("--grasp {other}: must be power or precision"),
    };
    let tree = Cart::from_json(include_str!(
        "../../../../../../weights/highspeed_tree.json"
    ))?;
    let plant = PlantConfig::default();
    let controller = ControllerSpec::for_plant(&plant);
    let go = |n: u16| {
        let spec = TimelineSpec {
            grasp,
            seed: a.seed,
            ..TimelineSpec::paper(n)
        };
        timeline::run(&spec, &tree, plant, controller)
    };
    let (plain, debounced) = (go(0)?, go(a.debounce)?);
    if let Some(p) = &a.plot {
        plot(&debounced, p)?;
    }
    let report = Report {
        grasp: grasp.name(),
        points: "synthetic operator ground truth plus CNN-like noise (not the tracker)",
        no_debounce: summary(&plain),
        debounced: summary(&debounced),
        paper: Paper {
            result_ms: 1.0,
            link_ms: 3.0,
            robot_ms: 36.0,
            total_ms: 40.0,
            recognised_ms: 80.0,
            human_done_ms: 150.0,
        },
    };
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    let ms = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.0} ms"));
    println!(
        "highspeed latency: {} grasp, 150 ms human closure, points = {}",
        report.grasp, report.points
    );
    for s in [&report.no_debounce, &report.debounced] {
        println!("  debounce {} frames:", s.debounce_frames);
        println!(
            "    recognised at {}, decided at {}, sent at {}, control output at {}, all joints in band at {} (human done at {:.0} ms)",
            ms(s.recognised_ms),
            ms(s.decided_ms),
            ms(s.sent_ms),
            ms(s.control_ms),
            ms(s.in_band_ms),
            s.human_done_ms
        );
        println!(
            "    exposure -> result {}, -> control output {}, -> slowest joint ({}) in band {}: total {} (paper 1 + 3 + 36 = 40 ms)",
            ms(s.result_ms),
            ms(s.link_ms),
            s.slowest_joint.unwrap_or("-"),
            ms(s.robot_ms),
            ms(s.total_ms)
        );
        println!(
            "    cross-class frames: {} from the tree, {} after the debounce",
            s.cross_class_raw_frames, s.cross_class_decided_frames
        );
    }
    Ok(())
}
