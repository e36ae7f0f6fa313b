//! `inhand teleop go1 latency`: the wall clock of the PC side per frame (keypoints in,
//! `HighCmd` bytes out: lifting, features, the GRU window, the state machine, the joystick or
//! the IK, the encoder), the GRU's share, against the quadruped-with-arm paper's 29.77 ms
//! average delay (`docs/teleop/go1.md`, section 8).

use anyhow::Result;
use inhand_teleop_go1::pipeline::{Pipeline, PipelineConfig};
use serde::Serialize;

use crate::commands::teleop::OperatorArgs;

/// The paper's average delay, ms.
pub const PAPER_MEAN_MS: f64 = 29.77;

#[derive(clap::Args)]
pub struct Args {
    /// Seed of the operator.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

#[derive(Serialize)]
pub struct Latency {
    pub frames: usize,
    pub mean_ms: f64,
    pub p50_ms: f64,
    pub p99_ms: f64,
    pub max_ms: f64,
    pub gru_mean_ms: f64,
    pub gru_share: f64,
    pub paper_mean_ms: f64,
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    let i = ((sorted.len() as f64 - 1.0) * q).round() as usize;
    sorted.get(i).copied().unwrap_or(0.0)
}

pub fn measure(seed: u64) -> Result<Latency> {
    let (profile, script) = super::run::operator_input(&OperatorArgs::default(), seed)?;
    let cfg = PipelineConfig::simulated(profile, script, seed);
    let recs = Pipeline::new(cfg)?.run()?;
    let mut ms: Vec<f64> = recs.iter().map(|r| r.compute_s * 1e3).collect();
    ms.sort_by(f64::total_cmp);
    let n = ms.len().max(1) as f64;
    let mean_ms = ms.iter().sum::<f64>() / n;
    let gru_mean_ms = recs.iter().map(|r| r.gru_s * 1e3).sum::<f64>() / n;
    Ok(Latency {
        frames: ms.len(),
        mean_ms,
        p50_ms: quantile(&ms, 0.5),
        p99_ms: quantile(&ms, 0.99),
        max_ms: ms.last().copied().unwrap_or(0.0),
        gru_mean_ms,
        gru_share: if mean_ms > 0.0 {
            gru_mean_ms / mean_ms
        } else {
            0.0
        },
        paper_mean_ms: PAPER_MEAN_MS,
    })
}

pub fn run(a: Args) -> Result<()> {
    let l = measure(a.seed)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&l)?);
    } else {
        println!(
            "go1 latency over {} frames (PC side, keypoints in to HighCmd bytes out):",
            l.frames
        );
        println!(
            "  mean {:.2} ms (paper {:.2} ms), p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms",
            l.mean_ms, l.paper_mean_ms, l.p50_ms, l.p99_ms, l.max_ms
        );
        println!(
            "  GRU {:.2} ms per frame, {:.0} % of it",
            l.gru_mean_ms,
            l.gru_share * 100.0
        );
    }
    Ok(())
}
