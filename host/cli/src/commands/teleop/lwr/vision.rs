//! `inhand teleop lwr synth|track|eval`: the camera side of the arm-and-hand pipeline
//! (`docs/teleop/lwr.md` sections 2-5 and 8).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use inhand_plot::series::{Panel, Series, TimeSeries};
use inhand_teleop::operator::Profile;
use inhand_teleop_lwr::camera::{CameraConfig, CameraFrameOut, MARKER_NAMES, MARKERS};
use inhand_teleop_lwr::eval::{Evaluation, Scored, evaluate, mean_sd, run_recording, run_scene};
use inhand_teleop_lwr::recording::{Recording, write_scene};
use inhand_teleop_lwr::scene::{Scenario, Scene, SceneConfig};
use inhand_teleop_lwr::track::{Assoc, TrackerKind};
use serde_json::{Value, json};

fn scenario(name: &str) -> Result<Scenario> {
    Scenario::parse(name)
        .with_context(|| format!("--scenario {name}: expected power, pinch or tripod"))
}

fn scene(name: &str, clutter: u32, seed: u64) -> Result<Scene> {
    Ok(Scene::new(SceneConfig {
        scenario: scenario(name)?,
        clutter,
        seed,
        profile: Profile::builtin("adult_m")?,
    })?)
}

/// The tracker flags shared by `track` and `eval`.
#[derive(clap::Args, Clone, Debug)]
pub struct TrackerArgs {
    /// Particles of the Rao-Blackwellized filter.
    #[arg(long, default_value_t = 100)]
    pub particles: usize,
    /// Run the nearest-neighbour baseline instead of the particle filter.
    #[arg(long, value_parser = ["nn"])]
    pub baseline: Option<String>,
    /// Association inside a particle: `map` (the most likely hypothesis) or `sample`.
    #[arg(long, default_value = "map", value_parser = ["map", "sample"])]
    pub assoc: String,
}

impl TrackerArgs {
    fn config(&self) -> CameraConfig {
        let mut c = CameraConfig::default();
        c.tracker.particles = self.particles;
        if self.baseline.is_some() {
            c.tracker.kind = TrackerKind::NearestNeighbour;
        }
        c.tracker.assoc = if self.assoc == "sample" {
            Assoc::Sample
        } else {
            Assoc::Map
        };
        c
    }

    fn name(&self) -> String {
        match self.baseline {
            Some(_) => "nearest_neighbour".into(),
            None => format!("rbmcda_{}_{}", self.assoc, self.particles),
        }
    }
}

#[derive(clap::Args)]
pub struct SynthArgs {
    /// power, pinch or tripod.
    #[arg(long, default_value = "power")]
    pub scenario: String,
    /// Blue distractors (0-10); with any, a ball also crosses in front of the hand.
    #[arg(long, default_value_t = 5)]
    pub clutter: u32,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Only the first N frames (default: the whole 900-frame task).
    #[arg(long)]
    pub frames: Option<u32>,
    /// The recording folder to write.
    #[arg(long)]
    pub out: PathBuf,
}

pub fn synth(a: SynthArgs) -> Result<()> {
    let s = scene(&a.scenario, a.clutter, a.seed)?;
    let n = write_scene(&a.out, &s, a.frames)?;
    println!(
        "wrote {n} frames of the {} task to {}",
        a.scenario,
        a.out.display()
    );
    Ok(())
}

#[derive(clap::Args)]
pub struct TrackArgs {
    /// The recording folder (frames/NNNN_rgb.png, frames/NNNN_depth.png, intrinsics.json).
    #[arg(long)]
    pub frames: PathBuf,
    #[command(flatten)]
    pub tracker: TrackerArgs,
    #[arg(long)]
    pub json: bool,
    /// Fig. 4-like error per marker over frames (SVG or PNG), when the recording has a
    /// reference.
    #[arg(long)]
    pub plot: Option<PathBuf>,
}

fn flex_changes(outs: &[CameraFrameOut]) -> Vec<Value> {
    let mut last = None;
    let mut out = Vec::new();
    for o in outs {
        let code = o.flex.map(|b| b.code());
        if code != last {
            out.push(json!({"frame": o.index, "flex": code}));
            last = code;
        }
    }
    out
}

fn stats_json(e: &Evaluation) -> Value {
    json!({"markers": e.markers, "mot": e.mot})
}

pub fn track(a: TrackArgs) -> Result<()> {
    let rec = Recording::open(&a.frames)?;
    let (outs, scored) = run_recording(&rec, &a.tracker.config())?;
    let calibrated = outs.iter().find(|o| o.flex.is_some()).map(|o| o.index);
    let eval = scored.as_ref().map(|s| evaluate(s, rec.intrinsics()));
    if let (Some(path), Some(e)) = (&a.plot, &eval) {
        plot(
            e,
            path,
            &format!("{}: 3-D error per marker", a.frames.display()),
        )?;
    } else if a.plot.is_some() {
        bail!(
            "--plot needs gt_markers_60hz.csv and gt_labels.csv in {}",
            a.frames.display()
        );
    }
    if a.json {
        let v = json!({
            "frames": outs.len(),
            "tracker": a.tracker.name(),
            "calibrated_at": calibrated,
            "flex_changes": flex_changes(&outs),
            "last": outs.last(),
            "evaluation": eval.as_ref().map(stats_json),
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "{} frames, tracker {}, calibrated at frame {calibrated:?}",
            outs.len(),
            a.tracker.name()
        );
        for c in flex_changes(&outs) {
            println!("  frame {:>4}: flex {}", c["frame"], c["flex"]);
        }
        if let Some(e) = &eval {
            print_eval(e);
        }
    }
    Ok(())
}

fn print_eval(e: &Evaluation) {
    let m = &e.markers;
    println!(
        "  under 5 mm {:.1} % of {} visible-marker frames ({} without an estimate); mean {:.2} mm, p99 {:.2} mm, max {:.2} mm; tips {:.2} mm, MCPs {:.2} mm, wrist {:.2} mm",
        100.0 * m.under_5mm,
        m.visible,
        m.missing,
        m.mean_mm,
        m.p99_mm,
        m.max_mm,
        m.tip_mean_mm,
        m.mcp_mean_mm,
        m.wrist_mean_mm
    );
    println!(
        "  MOTA {:.3}, MOTP {:.2} mm, identity switches {}, mislabelled {}",
        e.mot.mota, e.mot.motp_mm, e.mot.id_switches, e.mot.mislabelled
    );
}

fn plot(e: &Evaluation, path: &Path, title: &str) -> Result<()> {
    let series = |range: std::ops::Range<usize>| -> Vec<Series> {
        range
            .filter_map(|m| {
                let points: Vec<(f64, f64)> = e
                    .errors
                    .iter()
                    .enumerate()
                    .filter_map(|(k, row)| row[m].map(|v| (k as f64, v)))
                    .collect();
                (!points.is_empty()).then(|| Series {
                    name: MARKER_NAMES[m].into(),
                    points,
                })
            })
            .collect()
    };
    let mut panels = Vec::new();
    for (title, range) in [("MCP joints and wrist", 0..6), ("fingertips", 6..MARKERS)] {
        let s = series(range);
        if !s.is_empty() {
            panels.push(Panel {
                title: title.into(),
                y_desc: "3-D error (mm)".into(),
                series: s,
            });
        }
    }
    if panels.is_empty() {
        bail!("no marker has an estimate to plot");
    }
    inhand_plot::save(&TimeSeries::new(title, "frame", panels)?, path)?;
    Ok(())
}

#[derive(clap::Args)]
pub struct EvalArgs {
    /// power, pinch or tripod.
    #[arg(long, default_value = "power")]
    pub scenario: String,
    #[arg(long, default_value_t = 5)]
    pub clutter: u32,
    /// The first seed; the repetitions use seed, seed + 1, ...
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    #[arg(long, default_value_t = 3)]
    pub repetitions: u32,
    /// Only the first N frames of each repetition (default: the whole task).
    #[arg(long)]
    pub frames: Option<u32>,
    #[command(flatten)]
    pub tracker: TrackerArgs,
    #[arg(long)]
    pub json: bool,
    /// Fig. 4-like error per marker over the first repetition's frames (SVG or PNG).
    #[arg(long)]
    pub plot: Option<PathBuf>,
}

pub fn eval(a: EvalArgs) -> Result<()> {
    if a.repetitions == 0 || a.repetitions > 20 {
        bail!("--repetitions {}: must be in 1..=20", a.repetitions);
    }
    let cfg = a.tracker.config();
    let mut evals = Vec::new();
    for r in 0..a.repetitions {
        let seed = a.seed + u64::from(r);
        let s = scene(&a.scenario, a.clutter, seed)?;
        let scored: Vec<Scored> = run_scene(&s, &cfg, a.frames.unwrap_or(s.frames()))?;
        let e = evaluate(&scored, s.intrinsics());
        if r == 0
            && let Some(path) = &a.plot
        {
            plot(
                &e,
                path,
                &format!("{} task, seed {seed}: 3-D error per marker", a.scenario),
            )?;
        }
        evals.push((seed, e));
    }
    let ms = |f: fn(&Evaluation) -> f64| {
        let (m, sd) = mean_sd(&evals.iter().map(|(_, e)| f(e)).collect::<Vec<_>>());
        json!({"mean": m, "sd": sd})
    };
    let summary = json!({
        "under_5mm": ms(|e| e.markers.under_5mm),
        "mean_mm": ms(|e| e.markers.mean_mm),
        "p99_mm": ms(|e| e.markers.p99_mm),
        "max_mm": ms(|e| e.markers.max_mm),
        "tip_mean_mm": ms(|e| e.markers.tip_mean_mm),
        "mcp_mean_mm": ms(|e| e.markers.mcp_mean_mm),
        "mota": ms(|e| e.mot.mota),
        "motp_mm": ms(|e| e.mot.motp_mm),
        "id_switches": ms(|e| e.mot.id_switches as f64),
    });
    if a.json {
        let runs: Vec<Value> = evals
            .iter()
            .map(|(seed, e)| json!({"seed": seed, "markers": e.markers, "mot": e.mot}))
            .collect();
        let v = json!({
            "scenario": a.scenario,
            "clutter": a.clutter,
            "tracker": a.tracker.name(),
            "runs": runs,
            "summary": summary,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "{} task, clutter {}, tracker {}",
            a.scenario,
            a.clutter,
            a.tracker.name()
        );
        for (seed, e) in &evals {
            println!("seed {seed}:");
            print_eval(e);
        }
        let f = |k: &str| {
            format!(
                "{:.3} +- {:.3}",
                summary[k]["mean"].as_f64().unwrap_or(0.0),
                summary[k]["sd"].as_f64().unwrap_or(0.0)
            )
        };
        println!(
            "mean +- SD over {} runs: under 5 mm {}, mean {} mm, tips {} mm, MCPs {} mm, identity switches {}",
            evals.len(),
            f("under_5mm"),
            f("mean_mm"),
            f("tip_mean_mm"),
            f("mcp_mean_mm"),
            f("id_switches")
        );
    }
    Ok(())
}
