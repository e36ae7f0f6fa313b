//! `inhand teleop uhand synth`: a landmark recording of the synthetic operator in MediaPipe's
//! JSONL format and its ground-truth sidecar (`docs/teleop/core.md` sections 2.3 and 2.5), for
//! replaying with `--landmarks` or calibrating from.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::ValueEnum;
use inhand_teleop::landmarks::{NoiseConfig, RecordingWriter, SyntheticSource};
use inhand_teleop::operator::Operator;
use serde::Serialize;

use super::OperatorArgs;
use crate::commands::print_json;
use inhand_teleop_uhand::rig::truth_path;

/// `--noise`: the presets of the synthetic stream's models.
#[derive(Clone, Copy, Debug, Default, ValueEnum)]
pub enum NoiseArg {
    /// The ground truth at exactly the frame rate: no noise, jitter, latency or dropouts.
    Clean,
    /// MediaPipe's reported behaviour on a webcam (pixel flicker, occlusion, dropouts, flips).
    #[default]
    Default,
    /// Everything worse, and a second hand.
    Harsh,
}

impl NoiseArg {
    pub fn config(self) -> NoiseConfig {
        match self {
            NoiseArg::Clean => NoiseConfig::clean(),
            NoiseArg::Default => NoiseConfig::standard(),
            NoiseArg::Harsh => NoiseConfig::harsh(),
        }
    }
}

#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    operator: OperatorArgs,
    /// The landmark models' preset.
    #[arg(long, value_enum, default_value_t)]
    noise: NoiseArg,
    /// Length of the recording, seconds (default: the script's duration).
    #[arg(long)]
    seconds: Option<f64>,
    /// Camera frame rate (default: the preset's, 24 fps as in the paper).
    #[arg(long)]
    fps: Option<f64>,
    /// Seed of the operator's timing and tremor and of the landmark noise.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// The landmark JSONL; the ground truth goes beside it as NAME.truth.jsonl.
    #[arg(long, value_name = "FILE.jsonl")]
    out: PathBuf,
    /// Overwrite existing files.
    #[arg(long)]
    force: bool,
    #[arg(long)]
    json: bool,
}

/// What `synth` wrote.
#[derive(Debug, Serialize)]
struct Summary {
    landmarks: String,
    truth: String,
    operator: String,
    script: String,
    seed: u64,
    fps: f64,
    /// Frames written (one line each).
    frames: u64,
    /// Frames with no hand (dropout bursts).
    empty_frames: u64,
    /// Camera frames never delivered (frame gaps).
    gap_frames: u64,
    /// Frames the source refused (invalid; none are expected from the synthetic stream).
    dropped: u64,
    /// Capture time of the last frame minus the first, seconds.
    duration_s: f64,
}

pub fn run(a: Args) -> Result<()> {
    let (profile, script) = a.operator.load()?;
    if let Some(s) = a.seconds
        && !(s.is_finite() && s > 0.0)
    {
        bail!("--seconds {s}: must be a positive number of seconds");
    }
    let mut noise = a.noise.config();
    if let Some(fps) = a.fps {
        noise.fps = fps;
    }
    let model = noise.validate().context("--fps")?;
    let truth = truth_path(&a.out);
    for path in [&a.out, &truth] {
        if path.exists() && !a.force {
            bail!("{}: exists; pass --force to overwrite it", path.display());
        }
    }

    let summary_head = (profile.name().to_string(), script.name().to_string());
    let operator = Operator::new(profile, &script, a.seed);
    let mut source = SyntheticSource::new(operator, model, a.seed, a.seconds);
    let mut writer = RecordingWriter::create(&a.out, Some(&truth))?;
    let (mut frames, mut empty) = (0u64, 0u64);
    let mut span: Option<(f64, f64, u64)> = None;
    while let Some(f) = source.next_frame() {
        writer.frame(&f.frame)?;
        writer.truth(&f.frame, &f.truth)?;
        frames += 1;
        if f.frame.hands().is_empty() {
            empty += 1;
        }
        let (t, k) = (f.frame.t_ms(), f.frame.frame());
        span = Some(span.map_or((t, t, k), |(first, _, _)| (first, t, k)));
    }
    if frames == 0 {
        bail!("the recording would hold no frame (--seconds too short for the frame rate)");
    }
    writer.finish()?;
    let (first, last, last_k) = span.unwrap_or_default();
    let summary = Summary {
        landmarks: a.out.display().to_string(),
        truth: truth.display().to_string(),
        operator: summary_head.0,
        script: summary_head.1,
        seed: a.seed,
        fps: noise.fps,
        frames,
        empty_frames: empty,
        gap_frames: (last_k + 1).saturating_sub(frames),
        dropped: inhand_teleop::landmarks::LandmarkSource::stats(&source)
            .dropped
            .total(),
        duration_s: (last - first) / 1000.0,
    };
    if a.json {
        return print_json(&summary);
    }
    outln!(
        "{}: {} frames over {:.2} s at {} fps ({} {}, seed {})",
        summary.landmarks,
        summary.frames,
        summary.duration_s,
        summary.fps,
        summary.operator,
        summary.script,
        summary.seed
    );
    outln!(
        "  {} empty (no hand), {} lost in gaps, {} dropped as invalid",
        summary.empty_frames,
        summary.gap_frames,
        summary.dropped
    );
    outln!("  ground truth: {}", summary.truth);
    Ok(())
}
