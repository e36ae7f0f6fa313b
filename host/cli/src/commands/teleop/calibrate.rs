//! `inhand teleop uhand calibrate`: the per-user calibration of the uHand pipeline
//! (MediaPipe-to-uHand paper, Sec. 3.2.3; `docs/teleop/uhand.md` section 6.3) from a landmark
//! recording of a calibration session or from a synthetic subject performing the shipped
//! `calibration` script (2 s open hand, 0.6 s closing, 2 s fist).
//!
//! Which frames are the open hand and which the fist: by default the first 40 % of the
//! recording's time span is the open phase and the last 40 % the fist, so the closing move in
//! the middle (0.6 s of the script's 4.6 s) is left out whatever the recording's length;
//! `--open-s A,B` and `--fist-s C,D` give the phases in seconds from the first frame instead.
//! In each frame the hand is chosen by the pipeline's own hand selection (`select`), locked to
//! the recording's most common handedness label.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use inhand_teleop::landmarks::{
    Frame, Handedness, JsonlReader, LandmarkSource, NoiseConfig, SyntheticSource,
};
use inhand_teleop::operator::Operator;
use inhand_teleop_uhand::calibration::{Calibration, FingerCalibration};
use inhand_teleop_uhand::features::{Features, Finger, to_pixels};
use inhand_teleop_uhand::select::{self, Candidate, HandSelector};
use serde::Serialize;

use super::OperatorArgs;
use crate::commands::print_json;

/// The script a synthetic calibration runs when no `--script` is given.
pub const CALIBRATION_SCRIPT: &str = "calibration";

/// The share of the recording's time span taken as the open phase (from the start) and as the
/// fist phase (up to the end).
pub const PHASE_SHARE: f64 = 0.4;

/// The image size the normalised landmarks are scaled back to (the paper's C920 at 640x480,
/// `docs/teleop/uhand.md` section 6.1).
const IMAGE: (f64, f64) = (640.0, 480.0);

#[derive(clap::Args)]
pub struct Args {
    /// A landmark recording of the calibration session (JSONL).
    #[arg(long, value_name = "FILE.jsonl", conflicts_with_all = ["operator", "script"])]
    landmarks: Option<PathBuf>,
    /// A synthetic subject instead (default adult_m, performing the `calibration` script).
    #[command(flatten)]
    operator: OperatorArgs,
    /// Seed of the synthetic subject and its landmark noise.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// The open-hand phase, seconds from the first frame (default: the first 40 %).
    #[arg(
        long,
        value_name = "A,B",
        value_delimiter = ',',
        allow_hyphen_values = true
    )]
    open_s: Option<Vec<f64>>,
    /// The fist phase, seconds from the first frame (default: the last 40 %).
    #[arg(
        long,
        value_name = "C,D",
        value_delimiter = ',',
        allow_hyphen_values = true
    )]
    fist_s: Option<Vec<f64>>,
    /// The calibration file to write (TOML; replaced atomically).
    #[arg(long, value_name = "calib.toml")]
    out: PathBuf,
    #[arg(long)]
    json: bool,
}

/// What `calibrate` measured and wrote.
#[derive(Debug, Serialize)]
struct Report {
    out: String,
    source: String,
    open_s: [f64; 2],
    fist_s: [f64; 2],
    /// Frames measured in each phase.
    open_frames: usize,
    fist_frames: usize,
    /// Frames of the two phases without a usable hand (none, the other label, a tiny palm).
    skipped_frames: usize,
    fingers: Fingers,
    roll0: f64,
}

#[derive(Debug, Serialize)]
struct Fingers {
    thumb: FingerCalibration,
    index: FingerCalibration,
    middle: FingerCalibration,
    ring: FingerCalibration,
    little: FingerCalibration,
}

fn window(flag: &str, v: Option<Vec<f64>>) -> Result<Option<[f64; 2]>> {
    let Some(v) = v else { return Ok(None) };
    match v[..] {
        [a, b] if a.is_finite() && b.is_finite() && a < b => Ok(Some([a, b])),
        _ => bail!("--{flag} takes two finite seconds A,B with A < B, got {v:?}"),
    }
}

fn selector_label(h: Handedness) -> select::Handedness {
    match h {
        Handedness::Left => select::Handedness::Left,
        Handedness::Right => select::Handedness::Right,
    }
}

/// The frames of the session, with a name for the report.
fn frames(a: &Args) -> Result<(Vec<Frame>, String)> {
    if let Some(path) = &a.landmarks {
        let mut reader = JsonlReader::open(path)?;
        let mut out = Vec::new();
        while let Some(f) = reader.poll() {
            out.push(f);
        }
        if reader.stats().io_errors > 0
            && let Some(e) = reader.last_error()
        {
            bail!("reading {}: {e}", path.display());
        }
        return Ok((out, path.display().to_string()));
    }
    let (profile, script) = a.operator.load_with_script(CALIBRATION_SCRIPT)?;
    let name = format!("{} performing {}", profile.name(), script.name());
    let model = NoiseConfig::standard().validate()?;
    let mut source =
        SyntheticSource::new(Operator::new(profile, &script, a.seed), model, a.seed, None);
    let mut out = Vec::new();
    while let Some(f) = source.poll() {
        out.push(f);
    }
    Ok((out, name))
}

pub fn run(a: Args) -> Result<()> {
    let open_flag = window("open-s", a.open_s.clone())?;
    let fist_flag = window("fist-s", a.fist_s.clone())?;
    let (frames, source) = frames(&a)?;
    let (Some(first), Some(last)) = (frames.first(), frames.last()) else {
        bail!("{source}: no landmark frames to calibrate from");
    };
    let t0 = first.t_ms() / 1000.0;
    let span = last.t_ms() / 1000.0 - t0;
    let open_s = open_flag.unwrap_or([0.0, PHASE_SHARE * span]);
    let fist_s = fist_flag.unwrap_or([(1.0 - PHASE_SHARE) * span, span]);

    // The hand to follow: the most common label of the recording.
    let (left, right) =
        frames
            .iter()
            .flat_map(|f| f.hands())
            .fold((0usize, 0usize), |(l, r), h| match h.handedness() {
                Handedness::Left => (l + 1, r),
                Handedness::Right => (l, r + 1),
            });
    let label = if left > right {
        Handedness::Left
    } else {
        Handedness::Right
    };
    let mut selector = HandSelector::new(selector_label(label));
    let (mut open, mut fist, mut skipped) = (Vec::new(), Vec::new(), 0usize);
    for f in &frames {
        let t = f.t_ms() / 1000.0 - t0;
        let pixels: Vec<_> = f
            .hands()
            .iter()
            .map(|h| to_pixels(h.landmarks(), IMAGE.0, IMAGE.1))
            .collect();
        let candidates: Vec<Candidate> = f
            .hands()
            .iter()
            .zip(&pixels)
            .map(|(h, p)| Candidate {
                handedness: selector_label(h.handedness()),
                wrist: [p[0][0], p[0][1]],
            })
            .collect();
        let chosen = selector.process(&candidates);
        let phase = if (open_s[0]..=open_s[1]).contains(&t) {
            &mut open
        } else if (fist_s[0]..=fist_s[1]).contains(&t) {
            &mut fist
        } else {
            continue;
        };
        match chosen.ok().map(|i| Features::measure(&pixels[i])) {
            Some(Ok(features)) => phase.push(features),
            _ => skipped += 1,
        }
    }
    let calibration = Calibration::from_frames(&open, &fist).with_context(|| {
        format!(
            "{source}: calibration refused (open phase {:.2}-{:.2} s, fist phase {:.2}-{:.2} s); \
             {} not written",
            open_s[0],
            open_s[1],
            fist_s[0],
            fist_s[1],
            a.out.display()
        )
    })?;
    calibration.save(&a.out)?;

    let f = |finger| calibration.finger(finger);
    let report = Report {
        out: a.out.display().to_string(),
        source,
        open_s,
        fist_s,
        open_frames: open.len(),
        fist_frames: fist.len(),
        skipped_frames: skipped,
        fingers: Fingers {
            thumb: f(Finger::Thumb),
            index: f(Finger::Index),
            middle: f(Finger::Middle),
            ring: f(Finger::Ring),
            little: f(Finger::Little),
        },
        roll0: calibration.roll0(),
    };
    if a.json {
        return print_json(&report);
    }
    outln!(
        "{}: calibration from {} ({} open-hand frames in {:.2}-{:.2} s, {} fist frames in \
         {:.2}-{:.2} s, {} skipped)",
        report.out,
        report.source,
        report.open_frames,
        open_s[0],
        open_s[1],
        report.fist_frames,
        fist_s[0],
        fist_s[1],
        report.skipped_frames
    );
    for finger in Finger::ALL {
        let c = calibration.finger(finger);
        outln!(
            "  {:<6}  d_min {:.4}  d_max {:.4}  angle {:6.1} .. {:6.1} deg",
            finger.name(),
            c.d_min,
            c.d_max,
            c.angle_min,
            c.angle_max
        );
    }
    outln!("  wrist   roll0 {:.2} deg", report.roll0);
    Ok(())
}
