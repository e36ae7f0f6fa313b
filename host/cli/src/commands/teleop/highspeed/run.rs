//! `inhand teleop highspeed run`: the whole 1 kHz chain end to end (`docs/teleop/highspeed.md`
//! section 9): the rendered 1000 fps camera, the CNN in its own thread, ROI tracking and Eq. 5
//! fusion, polar features, the tree, the debounce, the 80-byte datagram on 127.0.0.1, the 1 kHz
//! controller and the simulated hand; the grasp decisions against the paper's Exp. 1-B frames
//! and the latency budget. `--live` paces the same loop at real 1 kHz wall time.

use std::path::{Path, PathBuf};

use anyhow::{Result, bail};
use inhand_plot::series::{Panel, Series, TimeSeries};
use inhand_teleop_highspeed::controller::{StepResponse, default_postures, settling_samples};
use inhand_teleop_highspeed::link::NetworkSpec;
use inhand_teleop_highspeed::pipeline::{LiveReport, Pipeline, PipelineConfig, RunReport};
use inhand_teleop_highspeed::plant::{Joint, PERIOD_S};
use inhand_teleop_highspeed::points::{GraspLabel, Site};
use inhand_teleop_highspeed::sequence::Sequence;
use inhand_teleop_highspeed::track::Mode;
use inhand_teleop_highspeed::tree::Cart;
use serde::Serialize;

use crate::commands::record::{self, PcapArgs, RecordArgs};

use super::latency::{Fig15, plot_fig15};
use super::synth::parse_sequence;
use super::track::engine;

/// The paper's Exp. 1-B frames: power judged at 82, precision at 72, both released at 440.
pub const PAPER_POWER: u64 = 82;
pub const PAPER_PRECISION: u64 = 72;
pub const PAPER_RELEASE: u64 = 440;

#[derive(clap::Args)]
pub struct Args {
    /// open-close (Exp. 1-A), power or precision (Exp. 1-B).
    #[arg(long, default_value = "power", value_parser = parse_sequence)]
    pub sequence: Sequence,
    /// low-latency or high-accuracy (T = 10, timeout 3T). Default: high-accuracy for power
    /// and precision (as the paper ran Exp. 1-B), low-latency for open-close and --live.
    #[arg(long, value_parser = super::parse_mode)]
    pub mode: Option<Mode>,
    /// trained (weights/highspeed_cnn.safetensors) or oracle (truth + smooth bias + noise).
    #[arg(long, default_value = "trained", value_parser = ["trained", "oracle"])]
    pub cnn: String,
    /// Frames of debounce (0: none).
    #[arg(long, default_value_t = 10)]
    pub debounce: u16,
    /// Seed of the operator, the camera noise, the oracle and the CNN delays.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Frames to run (simulated time).
    #[arg(long, default_value_t = 1000)]
    pub frames: u32,
    /// Injected network faults: the fraction of datagrams lost, reordered, duplicated,
    /// corrupted.
    #[arg(long, default_value_t = 0.0)]
    pub loss: f32,
    #[arg(long, default_value_t = 0.0)]
    pub reorder: f32,
    #[arg(long, default_value_t = 0.0)]
    pub duplicate: f32,
    #[arg(long, default_value_t = 0.0)]
    pub corrupt: f32,
    /// Pace the loop at real 1 kHz wall time and count the frames that miss their 1 ms slot.
    #[arg(long)]
    pub live: bool,
    /// Length of the live run, seconds.
    #[arg(long, default_value_t = 10.0)]
    pub seconds: f64,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
    /// Fig. 9-like plot (x and y of the six points over the frames, the decisions below);
    /// Fig. 14 (the joints' steps) and Fig. 15 (the timeline) go beside it as
    /// `NAME_fig14.EXT` and `NAME_fig15.EXT`. SVG or PNG.
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
    #[command(flatten)]
    pub rec: RecordArgs,
    #[command(flatten)]
    pub pcap: PcapArgs,
}

#[derive(Serialize)]
struct Targets {
    detect_frame: Option<u64>,
    release_frame: u64,
    band_frames: u64,
    detected_in_band: Option<bool>,
    released_in_band: Option<bool>,
    no_cross_class: bool,
    one_result_per_frame: bool,
}

#[derive(Serialize)]
struct Report<'a> {
    #[serde(flatten)]
    run: &'a RunReport,
    mode: &'static str,
    targets: Targets,
}

pub fn run(a: Args) -> Result<()> {
    let mode = a.mode.unwrap_or(match (a.live, a.sequence) {
        (true, _) | (false, Sequence::OpenClose) => Mode::LowLatency,
        (false, _) => Mode::high_accuracy(),
    });
    let config = PipelineConfig {
        mode,
        debounce_frames: a.debounce,
        frames: a.frames,
        network: NetworkSpec {
            loss: a.loss,
            reorder: a.reorder,
            duplicate: a.duplicate,
            corrupt: a.corrupt,
            seed: a.seed,
            ..NetworkSpec::paper()
        },
        ..PipelineConfig::paper(a.sequence, a.seed)
    };
    let tree = Cart::from_json(include_str!(
        "../../../../../../weights/highspeed_tree.json"
    ))?;
    let engine = engine(&a.cnn, a.seed)?;
    if a.live {
        if a.plot.is_some() {
            bail!("--plot: not with --live (the live run keeps no per-frame records)");
        }
        if a.rec.record.is_some() {
            bail!("--record: not with --live (the live run keeps no per-frame records)");
        }
        if a.pcap.pcap.is_some() {
            bail!("--pcap: not with --live (the live run keeps no per-frame records)");
        }
        let r = Pipeline::run_live(config, tree, engine, a.seconds)?;
        return live(&a, mode, &r);
    }
    let cnn = engine.name();
    let mut sinks = a.rec.open(a.pcap.pcap.as_deref())?;
    let mut tap = sinks.tap();
    let r = Pipeline::run_with(config, tree, engine, &mut |t, d| tap.write(t, d))?;
    tap.done()?;
    if let Some(rec) = sinks.mcap.as_mut() {
        record::highspeed::record(rec, &r)?;
    }
    sinks.finish()?;
    let d = r.decisions;
    let detect = match a.sequence {
        Sequence::OpenClose => None,
        Sequence::Power => Some(PAPER_POWER),
        Sequence::Precision => Some(PAPER_PRECISION),
    };
    let near = |v: Option<u64>, t: u64| v.is_some_and(|v| v.abs_diff(t) <= 20);
    let targets = Targets {
        detect_frame: detect,
        release_frame: PAPER_RELEASE,
        band_frames: 20,
        detected_in_band: detect.map(|t| near(d.judged, t)),
        released_in_band: detect.map(|_| near(d.judged_release, PAPER_RELEASE)),
        no_cross_class: d.cross_class == 0,
        one_result_per_frame: r.results == r.stats.received_frames,
    };
    if let Some(p) = &a.plot {
        plot(&r, p)?;
    }
    if a.json {
        let report = Report {
            run: &r,
            mode: mode.name(),
            targets,
        };
        outln!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    let f = |v: Option<u64>| v.map_or("-".to_string(), |v| v.to_string());
    let ms = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.1} ms"));
    outln!(
        "highspeed run: {}, {} mode, CNN {}, debounce {} frames, seed {}",
        a.sequence,
        mode.name(),
        cnn,
        a.debounce,
        a.seed
    );
    outln!(
        "  results {} for {} frames ({} received): {}",
        r.results,
        r.frames,
        r.stats.received_frames,
        ok(targets.one_result_per_frame)
    );
    if let Some(g) = d.grasp {
        outln!(
            "  {}: judged at frame {} (paper {}), released at {} (paper {}); tree first at {} / {}, debounced decision at {} / {}; cross-class frames {} from the tree, {} decided: {}",
            g.name(),
            f(d.judged),
            f(detect),
            f(d.judged_release),
            PAPER_RELEASE,
            f(d.detected_raw),
            f(d.released_raw),
            f(d.detected),
            f(d.released),
            d.cross_class_raw,
            d.cross_class,
            ok(targets.detected_in_band == Some(true)
                && targets.released_in_band == Some(true)
                && targets.no_cross_class)
        );
        let b = r.budget;
        outln!(
            "  budget: exposure {:.1} ms; exposure end -> result {}; -> control output {}; -> slowest joint ({}) in band {}; decision to band {} (paper 1 + 3 + 36 = 40 ms); debounce {}; first recognition to band {}",
            b.exposure_ms,
            ms(b.result_ms),
            ms(b.link_ms),
            b.slowest_joint.map_or("-", Joint::name),
            ms(b.robot_ms),
            ms(b.decision_to_band_ms),
            ms(b.debounce_ms),
            ms(b.total_ms)
        );
    }
    outln!(
        "  compute per frame (tracking, fusion, features, tree, debounce, encode): p50 {:.1} us, p99 {:.1} us, max {:.1} us",
        r.compute.median_ms * 1e3,
        r.compute.p99_ms * 1e3,
        r.compute.max_ms * 1e3
    );
    outln!(
        "  exposure end -> datagram: p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms; UDP send -> controller: p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms",
        r.result.median_ms,
        r.result.p99_ms,
        r.result.max_ms,
        r.link.median_ms,
        r.link.p99_ms,
        r.link.max_ms
    );
    outln!(
        "  CNN: {} updates, {:.2} frames per update (paper: about 7; 10 in high-accuracy mode), {} rejected, {} timeouts; link: {} accepted, {} stale, {} duplicate, {} bad CRC",
        r.cnn_updates,
        r.frames_per_cnn_update,
        r.tracker.cnn_rejected,
        r.tracker.timeouts,
        r.receiver.accepted,
        r.receiver.stale,
        r.receiver.duplicate,
        r.receiver.bad_crc
    );
    Ok(())
}

fn live(a: &Args, mode: Mode, r: &LiveReport) -> Result<()> {
    if a.json {
        #[derive(Serialize)]
        struct Live<'a> {
            sequence: Sequence,
            mode: &'static str,
            cnn: &'a str,
            #[serde(flatten)]
            report: &'a LiveReport,
        }
        let v = Live {
            sequence: a.sequence,
            mode: mode.name(),
            cnn: &a.cnn,
            report: r,
        };
        outln!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    outln!(
        "highspeed run --live: {} s of {}, {} mode, CNN {}: {} slots, {} processed, {} skipped, {} late: {} frames dropped ({:.2} %)",
        r.seconds,
        a.sequence,
        mode.name(),
        a.cnn,
        r.slots,
        r.processed,
        r.skipped,
        r.late,
        r.dropped,
        100.0 * r.dropped as f64 / r.slots.max(1) as f64
    );
    outln!(
        "  render p50 {:.1} us, p99 {:.1} us; compute p50 {:.1} us, p99 {:.1} us; exposure end -> datagram p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms; UDP -> controller p50 {:.2} ms, p99 {:.2} ms; {} CNN updates",
        r.render.median_ms * 1e3,
        r.render.p99_ms * 1e3,
        r.compute.median_ms * 1e3,
        r.compute.p99_ms * 1e3,
        r.result.median_ms,
        r.result.p99_ms,
        r.result.max_ms,
        r.link.median_ms,
        r.link.p99_ms,
        r.cnn_updates
    );
    Ok(())
}

fn ok(pass: bool) -> &'static str {
    if pass { "ok" } else { "MISS" }
}

fn label(l: Option<GraspLabel>) -> f64 {
    l.map_or(-1.0, |l| f64::from(l.number()))
}

fn label_byte(l: Option<GraspLabel>) -> u8 {
    l.map_or(255, GraspLabel::number)
}

fn beside(path: &Path, tag: &str) -> PathBuf {
    let stem = path
        .file_stem()
        .map_or("run".into(), |s| s.to_string_lossy());
    let ext = path
        .extension()
        .map_or("svg".into(), |s| s.to_string_lossy());
    path.with_file_name(format!("{stem}_{tag}.{ext}"))
}

/// Fig. 9 (ii) with the decisions; Fig. 14 and Fig. 15 beside it.
fn plot(r: &RunReport, path: &Path) -> Result<()> {
    let recs: Vec<_> = r.records.iter().filter(|x| x.received).collect();
    let series = |axis: usize| -> Vec<Series> {
        Site::ALL
            .iter()
            .map(|s| Series {
                name: s.name().to_string(),
                points: recs
                    .iter()
                    .filter(|x| {
                        x.flags
                            .contains(inhand_teleop_highspeed::link::Flags::CALIBRATED)
                    })
                    .map(|x| {
                        let p = x.points.get(*s);
                        (x.frame as f64, f64::from(if axis == 0 { p.x } else { p.y }))
                    })
                    .collect(),
            })
            .collect()
    };
    let labels = |f: &dyn Fn(&&&inhand_teleop_highspeed::pipeline::FrameRecord) -> f64| {
        recs.iter().map(|x| (x.frame as f64, f(&x))).collect()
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
        Panel {
            title: "grasp (0 non-grasp, 1 power, 2 precision, -1 none)".into(),
            y_desc: "label".into(),
            series: vec![
                Series {
                    name: "tree".into(),
                    points: labels(&|x| label(x.raw)),
                },
                Series {
                    name: "decided".into(),
                    points: labels(&|x| label(x.decided)),
                },
            ],
        },
    ];
    let fig = TimeSeries::new(
        &format!(
            "{}: tracked points and grasp decisions over the frames (Fig. 9 ii, Figs. 10-11)",
            r.config.sequence
        ),
        "frame",
        panels,
    )?;
    inhand_plot::save(&fig, path)?;

    let postures = default_postures();
    let Some(g) = r.decisions.grasp else {
        return Ok(());
    };
    let Some(c) = r
        .records
        .iter()
        .position(|x| x.control.switched && x.control.label == Some(g))
    else {
        return Ok(());
    };
    let (start, posture) = (postures[0], postures[usize::from(g.number())]);
    let window = &r.records[c.saturating_sub(1)..(c + 150).min(r.records.len())];
    let steps: Vec<StepResponse> = Joint::ALL
        .iter()
        .filter(|j| posture[j.index()] != start[j.index()])
        .map(|j| {
            let i = j.index();
            let theta: Vec<f64> = window.iter().map(|x| x.theta[i]).collect();
            StepResponse {
                joint: *j,
                start_rad: start[i],
                target_rad: posture[i],
                t10_ms: settling_samples(&theta, start[i], posture[i], 0.1)
                    .map(|k| k as f64 * PERIOD_S * 1e3),
                peak_rad: theta.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                theta,
                torque_saturated: r.controller.torque_saturated,
            }
        })
        .collect();
    super::step::plot(&steps, &beside(path, "fig14"))?;

    // The human's closure: the fingertips' mean displacement from the first frame,
    // normalised to its largest value; the robot: the slowest joint's progress.
    let tip_shift: Vec<f64> = r
        .records
        .iter()
        .map(|x| {
            Site::TIPS
                .iter()
                .map(|s| f64::from(x.truth.get(*s).dist(r.records[0].truth.get(*s))))
                .sum::<f64>()
                / 5.0
        })
        .collect();
    let top = tip_shift.iter().copied().fold(0.0, f64::max).max(1e-9);
    let human: Vec<f64> = tip_shift.iter().map(|v| v / top).collect();
    let slow = r
        .budget
        .slowest_joint
        .unwrap_or(Joint::LeftThumbTip)
        .index();
    let robot: Vec<f64> = r
        .records
        .iter()
        .map(|x| (x.theta[slow] - start[slow]) / (posture[slow] - start[slow]))
        .collect();
    let raw: Vec<u8> = r.records.iter().map(|x| label_byte(x.raw)).collect();
    let decided: Vec<u8> = r.records.iter().map(|x| label_byte(x.decided)).collect();
    let controller: Vec<u8> = r
        .records
        .iter()
        .map(|x| label_byte(x.control.label))
        .collect();
    plot_fig15(
        &Fig15 {
            debounce_frames: r.config.debounce_frames,
            human: &human,
            robot: &robot,
            raw: &raw,
            decided: &decided,
            controller: &controller,
        },
        &beside(path, "fig15"),
    )
}
