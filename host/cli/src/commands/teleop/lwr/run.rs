//! `inhand teleop lwr run`: the whole chain of the arm-and-hand paper on one simulated clock
//! (`docs/teleop/lwr.md` section 10): the synthetic operator performing a scenario, the camera
//! side, the command logic, T2CMD over loopback UDP (optionally with loss, duplicates,
//! reordering and delay), the robot PC with the FRI-like loop, the simulated LWR and hand. Prints
//! the marker error, the grasp and quadrant selected, the end effector's tracking and the
//! hand's torques at the cylinder; `--plot` draws the Fig. 4 and Fig. 5/6 analogues.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use inhand_plot::series::{Panel, Series, TimeSeries};
use inhand_teleop::operator::Profile;
use inhand_teleop_lwr::camera::{MARKER_NAMES, MARKERS};
use inhand_teleop_lwr::ik::Redundancy;
use inhand_teleop_lwr::pipeline::{MarkerSource, Pipeline, PipelineConfig, RunReport};
use inhand_teleop_lwr::scene::{Scenario, SceneConfig};
use inhand_teleop_lwr::track::TrackerKind;
use serde_json::json;

use crate::commands::print_json;
use crate::commands::record::{self, PcapArgs, RecordArgs};

#[derive(clap::Args)]
pub struct Args {
    /// power, pinch or tripod.
    #[arg(long, default_value = "power")]
    scenario: String,
    /// Blue distractors (0-10); with any, a ball crosses the hand twice.
    #[arg(long, default_value_t = 5)]
    clutter: u32,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Particles of the Rao-Blackwellized filter.
    #[arg(long, default_value_t = 100)]
    particles: usize,
    /// Run the nearest-neighbour baseline instead of the particle filter.
    #[arg(long, value_parser = ["nn"])]
    baseline: Option<String>,
    /// How the robot PC's IK resolves the arm's redundancy: q3 = 0 (the paper's) or the arm
    /// angle of `--arm-angle`.
    #[arg(long, default_value = "q3-zero", value_parser = ["q3-zero", "arm-angle"])]
    redundancy: String,
    /// The arm angle (rad, within [-pi, pi]) with `--redundancy arm-angle`.
    #[arg(long, value_name = "PSI", allow_hyphen_values = true)]
    arm_angle: Option<f64>,
    /// Only the first N frames of the task.
    #[arg(long)]
    frames: Option<u32>,
    /// Probability of each of loss, duplication, reordering and delay (up to 30 ms) of a
    /// T2CMD datagram.
    #[arg(long, default_value_t = 0.0, value_name = "P")]
    faults: f32,
    /// Diagnostic: the reference markers (all eleven) into the features instead of the image.
    #[arg(long, conflicts_with = "truth_code")]
    truth_markers: bool,
    /// Diagnostic: the scene's true flexion code and wrist into the command logic.
    #[arg(long)]
    truth_code: bool,
    #[arg(long)]
    json: bool,
    /// The Fig. 4 analogue (3-D error per marker) and the Fig. 5/6 analogue (end effector
    /// commanded and executed, per axis) over time (SVG or PNG by extension).
    #[arg(long, value_name = "FILE.svg|FILE.png")]
    plot: Option<PathBuf>,
    #[command(flatten)]
    rec: RecordArgs,
    #[command(flatten)]
    pcap: PcapArgs,
    #[command(flatten)]
    trigger: super::trigger::TriggerArgs,
}

pub fn run(a: Args) -> Result<()> {
    let scenario = Scenario::parse(&a.scenario)
        .with_context(|| format!("--scenario {}: expected power, pinch or tripod", a.scenario))?;
    anyhow::ensure!(
        (0.0..=0.5).contains(&a.faults),
        "--faults {}: must be in [0, 0.5]",
        a.faults
    );
    let mut c = PipelineConfig::new(SceneConfig {
        scenario,
        clutter: a.clutter,
        seed: a.seed,
        profile: Profile::builtin("adult_m")?,
    });
    c.camera.tracker.particles = a.particles;
    if a.baseline.is_some() {
        c.camera.tracker.kind = TrackerKind::NearestNeighbour;
    }
    c.robot.redundancy = match (a.redundancy.as_str(), a.arm_angle) {
        ("arm-angle", Some(psi)) => Redundancy::ArmAngle(psi),
        ("arm-angle", None) => anyhow::bail!("--redundancy arm-angle needs --arm-angle PSI"),
        (_, Some(_)) => anyhow::bail!("--arm-angle needs --redundancy arm-angle"),
        _ => Redundancy::Q3Zero,
    };
    c.frames = a.frames;
    c.markers = if a.truth_code {
        MarkerSource::TrueCode
    } else if a.truth_markers {
        MarkerSource::Truth
    } else {
        MarkerSource::Camera
    };
    c.faults.t2 = super::t2_faults(a.seed, a.faults);
    if a.trigger.grasp_trigger.is_some() {
        if let Some(p) = &a.pcap.pcap {
            anyhow::bail!(
                "--pcap {}: not with --grasp-trigger (capture the pipeline's datagrams in a run without it, the in-hand EtherCAT frames with `inhand scenario handover --pcap`)",
                p.display()
            );
        }
        return super::trigger::run(&a.trigger, c, a.seed, a.json, &a.rec, a.plot.as_deref());
    }
    let mut sinks = a.rec.open(a.pcap.pcap.as_deref())?;
    let mut tap = sinks.tap();
    let c_redundancy = c.robot.redundancy;
    let r = Pipeline::new(c)?.run_with(&mut |t, d| tap.write(t, d))?;
    tap.done()?;
    if let Some(rec) = sinks.mcap.as_mut() {
        record::lwr::record(rec, &r)?;
    }
    sinks.finish()?;
    if let Some(p) = &a.plot {
        plot(&r, p).with_context(|| format!("--plot {}", p.display()))?;
    }
    let grasp = r.selection.grasp().map(|g| g.name());
    if a.json {
        let t = r.tracking;
        return print_json(&json!({
            "markers": r.markers.as_ref().map(|m| json!({
                "under_5mm": m.under_5mm,
                "mean_mm": m.mean_mm,
                "p99_mm": m.p99_mm,
                "max_mm": m.max_mm,
                "tip_mean_mm": m.tip_mean_mm,
                "mcp_mean_mm": m.mcp_mean_mm,
                "id_switches": r.evaluation.as_ref().map_or(0, |e| e.mot.id_switches),
                "wrist_mean_mm": m.wrist_mean_mm,
                "visible": m.visible,
                "missing": m.missing,
            })),
            "grasp": grasp,
            "grasp_right": r.grasp_right(),
            "expected_grasp": r.expected_grasp.name(),
            "grasps": r.selection.grasps.iter().map(|g| g.name()).collect::<Vec<_>>(),
            "ee_rms_mm": t.map(|t| t.rms_m * 1e3),
            "ee_max_mm": t.map(|t| t.max_m * 1e3),
            "lag_ms": t.map(|t| t.lag_s * 1e3),
            "quadrant": r.selection.quadrants.first().map(|q| q.number()),
            "quadrants": r.selection.quadrants.iter().map(|q| q.number()).collect::<Vec<_>>(),
            "false_quadrant_switches": r.selection.quadrant_switches,
            "quadrant_changes_past_idle": r.selection.switches_in_grasp,
            "hand_at_hold": r.hand,
            "camera_pc_ms": r.camera_pc_ms,
            "scenario": r.scenario,
            "markers_source": r.markers_source,
            "seed": a.seed,
            "clutter": a.clutter,
            "particles": a.particles,
            "tracker": if a.baseline.is_some() { "nearest_neighbour" } else { "rbmcda" },
            "redundancy": c_redundancy,
            "frames": r.frames,
            "calibrated_at": r.calibrated_at,
            "refused_calibrations": r.refused_calibrations,
            "hand_lost_frames": r.hand_lost_frames,
            "command": r.command,
            "robot": r.robot,
            "fri": r.fri,
            "t2": r.t2,
        }));
    }
    outln!(
        "{} task, seed {}, clutter {}, markers from {}",
        r.scenario,
        a.seed,
        a.clutter,
        match r.markers_source {
            MarkerSource::Camera => "the camera",
            MarkerSource::Truth => "the reference (diagnostic)",
            MarkerSource::TrueCode => "the true code (diagnostic)",
        }
    );
    if let Some(m) = &r.markers {
        outln!(
            "markers: {:.1} % of visible-marker frames under 5 mm; mean {:.2} mm, p99 {:.1} mm, max {:.1} mm; tips {:.2} mm, MCPs {:.2} mm; {} identity switches",
            m.under_5mm * 100.0,
            m.mean_mm,
            m.p99_mm,
            m.max_mm,
            m.tip_mean_mm,
            m.mcp_mean_mm,
            r.evaluation.as_ref().map_or(0, |e| e.mot.id_switches)
        );
    }
    outln!(
        "grasp: {} (expected {}: {}); quadrants {:?}, {} false switches",
        grasp.unwrap_or("none"),
        r.expected_grasp.name(),
        if r.grasp_right() { "right" } else { "WRONG" },
        r.selection
            .quadrants
            .iter()
            .map(|q| q.number())
            .collect::<Vec<_>>(),
        r.selection.quadrant_switches
    );
    match r.tracking {
        Some(t) => outln!(
            "end effector: RMS {:.2} mm, max {:.2} mm after removing a {:.0} ms lag",
            t.rms_m * 1e3,
            t.max_m * 1e3,
            t.lag_s * 1e3
        ),
        None => outln!("end effector: no reach to score (no quadrant confirmed)"),
    }
    if let Some(h) = &r.hand {
        let f = |v: &[f64; 5]| {
            v.iter()
                .map(|x| format!("{x:.1}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        outln!(
            "hand at the end of the hold (mNm, thumb..little): F/E MCP {}; F/E PIP {}; A/A MCP {}",
            f(&h.fe_mcp_mnm),
            f(&h.fe_pip_mnm),
            f(&h.aa_mcp_mnm)
        );
    }
    outln!(
        "camera PC per frame: p50 {:.2} ms, p99 {:.2} ms; FRI {} cycles, {} missed; T2CMD {} accepted, {} stale, {} duplicate",
        r.camera_pc_ms.p50,
        r.camera_pc_ms.p99,
        r.fri.cycles,
        r.fri.misses,
        r.t2.accepted,
        r.t2.stale,
        r.t2.duplicate
    );
    if let Some(p) = &a.plot {
        outln!("plot: {}", p.display());
    }
    Ok(())
}

fn plot(r: &RunReport, path: &Path) -> Result<()> {
    let mut panels = Vec::new();
    if let Some(e) = &r.evaluation {
        for (title, range) in [
            ("Fig. 4: MCP joints and wrist", 0..6),
            ("Fig. 4: fingertips", 6..MARKERS),
        ] {
            let series: Vec<Series> = range
                .filter_map(|m| {
                    let points: Vec<(f64, f64)> = e
                        .errors
                        .iter()
                        .enumerate()
                        .filter_map(|(k, row)| row[m].map(|v| (k as f64 / 30.0, v)))
                        .collect();
                    (!points.is_empty()).then(|| Series {
                        name: MARKER_NAMES[m].into(),
                        points,
                    })
                })
                .collect();
            if !series.is_empty() {
                panels.push(Panel {
                    title: title.into(),
                    y_desc: "3-D error (mm)".into(),
                    series,
                });
            }
        }
    }
    for (k, name) in ["x", "y", "z"].iter().enumerate() {
        panels.push(Panel {
            title: format!("Fig. 5/6: end effector {name} (base frame)"),
            y_desc: "m".into(),
            series: vec![
                Series {
                    name: "commanded (mapped wrist)".into(),
                    points: r
                        .ticks
                        .iter()
                        .filter_map(|t| t.robot.target_m.map(|p| (t.robot.t_s, p[k])))
                        .collect(),
                },
                Series {
                    name: "executed (flange)".into(),
                    points: r
                        .ticks
                        .iter()
                        .map(|t| (t.robot.t_s, t.robot.flange_m[k]))
                        .collect(),
                },
            ],
        });
    }
    let fig = TimeSeries::new(
        &format!("{} task: marker error and end effector", r.scenario),
        "time (s); frame = 30 x time",
        panels,
    )?;
    inhand_plot::save(&fig, path)?;
    Ok(())
}
