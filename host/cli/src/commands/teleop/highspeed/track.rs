//! `inhand teleop highspeed track`: the tracking experiment of the high-speed hand paper
//! (Exp. 1-A, Table 2, Fig. 9; `docs/teleop/highspeed.md` sections 4 and 7): 1000 frames of the
//! hand opening and closing, the CNN's results arriving after the delay model's delays, the
//! fused points against the hold-last-CNN baseline, against the CNN on every frame (the paper's
//! reference) and against the ground truth.

use std::path::PathBuf;

use anyhow::{Context, Result};
use inhand_plot::series::{Panel, Series, TimeSeries};
use inhand_teleop_highspeed::cnn::{Cnn, CnnEngine, shipped_path};
use inhand_teleop_highspeed::delay::DelayModel;
use inhand_teleop_highspeed::oracle::{CnnOracle, OracleConfig};
use inhand_teleop_highspeed::points::Site;
use inhand_teleop_highspeed::sequence::Sequence;
use inhand_teleop_highspeed::track::eval::{CnnTiming, EvalConfig, Run, Table2, simulate};
use inhand_teleop_highspeed::track::{CrefAt, Mode, TrackConfig};
use serde::Serialize;

use super::synth::parse_sequence;

/// The paper's Table 2 (with / without finger tracking), thumb to pinky, and the average.
pub const PAPER_FUSED: [f64; 5] = [0.99, 0.95, 0.97, 1.19, 1.18];
pub const PAPER_HOLD: [f64; 5] = [1.02, 1.03, 1.24, 1.60, 1.47];
pub const PAPER_AVERAGE: [f64; 2] = [1.06, 1.27];

#[derive(clap::Args)]
pub struct Args {
    /// low-latency (Algorithm 1) or high-accuracy (Algorithm A1, T = 10, timeout 3T).
    #[arg(long, default_value = "low-latency", value_parser = super::parse_mode)]
    pub mode: Mode,
    /// trained (weights/highspeed_cnn.safetensors) or oracle (truth + smooth bias + noise).
    #[arg(long, default_value = "trained", value_parser = ["trained", "oracle"])]
    pub cnn: String,
    /// Where C_n is taken: receive (the paper's Algorithm 1) or cnn-input (Eq. 5).
    #[arg(long, default_value = "receive", value_parser = parse_cref)]
    pub cref: CrefAt,
    /// The sequence (Table 2 is open-close).
    #[arg(long, default_value = "open-close", value_parser = parse_sequence)]
    pub sequence: Sequence,
    /// A fixed CNN delay in frames instead of the paper's timing (the delay model).
    #[arg(long, value_name = "FRAMES")]
    pub cnn_frames: Option<u32>,
    /// Seed of the operator, the noise, the oracle and the delays.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
    /// Fig. 9-like plot (x and y of the six points over the frames), SVG or PNG.
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
}

fn parse_cref(s: &str) -> Result<CrefAt, String> {
    match s {
        "receive" => Ok(CrefAt::Receive),
        "cnn-input" => Ok(CrefAt::CnnInput),
        _ => Err(format!("unknown C_n frame {s:?} (receive, cnn-input)")),
    }
}

/// The CNN the flag names; `trained` fails naming the missing weights file.
pub fn engine(name: &str, seed: u64) -> Result<CnnEngine> {
    if name == "oracle" {
        return Ok(CnnEngine::Oracle(CnnOracle::new(
            OracleConfig::default(),
            seed,
        )));
    }
    let path = shipped_path();
    let net = Cnn::load(&path)
        .with_context(|| "--cnn trained (use --cnn oracle to run without trained weights)")?;
    Ok(CnnEngine::trained(net))
}

#[derive(Serialize)]
struct Report<'a> {
    sequence: Sequence,
    mode: &'static str,
    cref: &'static str,
    cnn: &'static str,
    timing: String,
    table2: &'a Table2,
    paper: PaperTable,
    targets: Targets,
}

#[derive(Serialize)]
struct PaperTable {
    fused: [f64; 5],
    hold: [f64; 5],
    average: [f64; 2],
}

#[derive(Serialize)]
struct Targets {
    ratio_in_band: bool,
    fingers_below_hold: bool,
    one_output_per_frame: bool,
}

pub fn run(a: Args) -> Result<()> {
    let mut engine = engine(&a.cnn, a.seed)?;
    let timing = match a.cnn_frames {
        Some(n) => CnnTiming::Frames(n),
        None => CnnTiming::Paper(DelayModel::paper()),
    };
    let cfg = EvalConfig {
        sequence: a.sequence,
        frames: a.sequence.frames(),
        track: TrackConfig {
            mode: a.mode,
            cref: a.cref,
            ..TrackConfig::default()
        },
        timing,
        ..EvalConfig::table2(a.seed)
    };
    let run = simulate(&cfg, &mut engine)?;
    let t = run.table2();
    if let Some(path) = &a.plot {
        plot(&run, path)?;
    }
    let targets = Targets {
        ratio_in_band: (1.05..=1.6).contains(&t.ratio),
        fingers_below_hold: t.fingers_below_hold >= 4,
        one_output_per_frame: t.outputs == t.frames,
    };
    let timing_name = match timing {
        CnnTiming::Paper(_) => "paper (delay model 7.03 +- 1.46 ms)".to_string(),
        CnnTiming::Frames(n) => format!("fixed {n} frames"),
    };
    if a.json {
        let r = Report {
            sequence: a.sequence,
            mode: a.mode.name(),
            cref: a.cref.name(),
            cnn: engine.name(),
            timing: timing_name,
            table2: &t,
            paper: PaperTable {
                fused: PAPER_FUSED,
                hold: PAPER_HOLD,
                average: PAPER_AVERAGE,
            },
            targets,
        };
        outln!("{}", serde_json::to_string_pretty(&r)?);
        return Ok(());
    }
    outln!(
        "Table 2 ({}, {} mode, C_n on the {} frame, CNN {}, timing {}): mean Euclidean error, px",
        a.sequence,
        a.mode.name(),
        a.cref.name(),
        engine.name(),
        timing_name
    );
    outln!("  finger   fused  hold   | vs truth: fused  hold  CNN | paper fused  hold");
    for (i, r) in t.rows.iter().enumerate() {
        let paper = if i < 5 {
            format!("{:.2}  {:.2}", PAPER_FUSED[i], PAPER_HOLD[i])
        } else {
            "(not in Table 2; held at the CNN's rate)".to_string()
        };
        outln!(
            "  {:7}  {:5.2}  {:5.2}  |           {:5.2} {:5.2} {:4.2} | {}",
            r.site.name(),
            r.fused_vs_reference.mean,
            r.hold_vs_reference.mean,
            r.fused_vs_truth.mean,
            r.hold_vs_truth.mean,
            r.reference_vs_truth.mean,
            paper
        );
    }
    outln!(
        "  average  {:5.2}  {:5.2}  |           {:5.2} {:5.2}      | {:.2}  {:.2}",
        t.fused_mean,
        t.hold_mean,
        t.fused_vs_truth_mean,
        t.hold_vs_truth_mean,
        PAPER_AVERAGE[0],
        PAPER_AVERAGE[1]
    );
    outln!(
        "  ratio hold/fused {:.3} (target 1.05-1.6, paper 1.20): {}; fingers below hold {}/5 (target >= 4): {}",
        t.ratio,
        ok(targets.ratio_in_band),
        t.fingers_below_hold,
        ok(targets.fingers_below_hold)
    );
    outln!(
        "  outputs {} for {} frames: {}; CNN updates {}, {:.2} frames per update (paper: about 7); latency p50 {:.1} ms, p99 {:.1} ms, max {:.1} ms; timeouts {}",
        t.outputs,
        t.frames,
        ok(targets.one_output_per_frame),
        t.cnn_updates,
        t.frames_per_cnn_update,
        t.latency_p50_ms,
        t.latency_p99_ms,
        t.latency_max_ms,
        t.timeouts
    );
    Ok(())
}

fn ok(pass: bool) -> &'static str {
    if pass { "ok" } else { "MISS" }
}

/// Fig. 9 (ii): x and y of the six tracked points over the frames.
fn plot(run: &Run, path: &std::path::Path) -> Result<()> {
    let series = |axis: usize| -> Vec<Series> {
        Site::ALL
            .iter()
            .map(|s| Series {
                name: s.name().to_string(),
                points: run
                    .outputs
                    .iter()
                    .filter(|o| o.has_cnn)
                    .map(|o| {
                        let p = o.points.get(*s);
                        (
                            o.frame_index as f64,
                            f64::from(if axis == 0 { p.x } else { p.y }),
                        )
                    })
                    .collect(),
            })
            .collect()
    };
    let panels = vec![
        Panel {
            title: "x".into(),
            y_desc: "px".into(),
            series: series(0),
        },
        Panel {
            title: "y".into(),
            y_desc: "px".into(),
            series: series(1),
        },
    ];
    let fig = TimeSeries::new(
        "Tracked points over the frames (Fig. 9 ii)",
        "frame",
        panels,
    )?;
    inhand_plot::save(&fig, path)?;
    Ok(())
}
