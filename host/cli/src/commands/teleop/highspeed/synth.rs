//! `inhand teleop highspeed synth`: the camera's frames of a sequence as binary PGM files with
//! their ground truth (`gt.csv`: frame, end-of-exposure time, the six points in 400x300
//! pixels, which fingertips are over the palm), and the CNN's training dataset (1000 rendered
//! images augmented to 9000, `docs/teleop/highspeed.md` sections 2 and 3.2).

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use inhand_teleop_highspeed::camera::{CameraConfig, HighSpeedCamera};
use inhand_teleop_highspeed::cnn_dataset::{Dataset, DatasetConfig};
use inhand_teleop_highspeed::points::Site;
use inhand_teleop_highspeed::sequence::Sequence;

#[derive(clap::Args)]
pub struct Args {
    /// The sequence: open-close (Exp. 1-A), power or precision (Exp. 1-B).
    #[arg(long, default_value = "open-close", value_parser = parse_sequence)]
    pub sequence: Sequence,
    /// Frames to render (default: the sequence's length, 1000 or 500).
    #[arg(long)]
    pub frames: Option<u32>,
    /// Directory for the frames and gt.csv.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Write the CNN's training dataset (safetensors) here.
    #[arg(long, value_name = "FILE.safetensors")]
    pub dataset: Option<PathBuf>,
    /// Source images of the dataset.
    #[arg(long, default_value_t = DatasetConfig::default().sources)]
    pub sources: usize,
    /// Images per source (the first unchanged, the rest scaled and rotated).
    #[arg(long, default_value_t = DatasetConfig::default().copies)]
    pub copies: usize,
    /// Seed of the operator and the noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

pub fn parse_sequence(s: &str) -> Result<Sequence, String> {
    Sequence::from_name(s)
        .ok_or_else(|| format!("unknown sequence {s:?} (open-close, power, precision)"))
}

pub fn run(a: Args) -> Result<()> {
    if a.out.is_none() && a.dataset.is_none() {
        bail!(
            "nothing to write: give --out DIR (frames and gt.csv) and/or --dataset FILE.safetensors"
        );
    }
    if let Some(dir) = &a.out {
        let frames = a.frames.unwrap_or(a.sequence.frames());
        if !(1..=100_000).contains(&frames) {
            bail!("--frames {frames}: must be in 1..=100000");
        }
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let mut cam = HighSpeedCamera::new(CameraConfig::default(), a.sequence, a.seed)?;
        let mut csv = String::from("frame,t_ns");
        for s in Site::ALL {
            write!(csv, ",{0}_x,{0}_y", s.name())?;
        }
        for s in Site::TIPS {
            write!(csv, ",{}_over_hand", s.name())?;
        }
        csv.push('\n');
        for i in 0..u64::from(frames) {
            let r = cam.render(i);
            let path = dir.join(format!("frame_{i:05}.pgm"));
            std::fs::write(&path, r.frame.to_pgm())
                .with_context(|| format!("writing {}", path.display()))?;
            write!(csv, "{i},{}", r.frame.t_ns())?;
            for p in r.truth.points.0 {
                write!(csv, ",{:.3},{:.3}", p.x, p.y)?;
            }
            for o in r.truth.tip_over_hand {
                write!(csv, ",{}", u8::from(o))?;
            }
            csv.push('\n');
        }
        let gt = dir.join("gt.csv");
        std::fs::write(&gt, csv).with_context(|| format!("writing {}", gt.display()))?;
        outln!(
            "{frames} frames of {} (400x300, 1000 fps) and gt.csv in {}",
            a.sequence,
            dir.display()
        );
    }
    if let Some(path) = &a.dataset {
        let cfg = DatasetConfig {
            sources: a.sources,
            copies: a.copies,
            seed: a.seed,
            ..DatasetConfig::default()
        };
        let d = Dataset::generate(&cfg)?;
        d.save(path)?;
        outln!(
            "dataset: {} images (128x128) from {} sources in {}",
            d.len(),
            a.sources,
            path.display()
        );
    }
    Ok(())
}
