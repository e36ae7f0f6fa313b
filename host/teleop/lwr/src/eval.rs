//! The marker accuracy against the reference, as the arm-and-hand paper evaluates it (Sec. IV,
//! Fig. 4: the 3-D error of each marker against the 60 Hz optoelectronic reference; mean +- SD
//! over three repetitions), and the tracking metrics of multi-object tracking (CLEAR MOT: MOTA,
//! MOTP, identity switches); `docs/teleop/lwr.md` section 8.
//!
//! A *visible-marker frame* is a frame in which a marker is truly visible. Its error is the
//! distance between our 3-D estimate and the reference interpolated at the frame's time; a
//! visible marker without an estimate counts against `under_5mm` (it is not under 5 mm) and
//! in `missing`. For CLEAR MOT the reported tracks (markers `Tracked` this frame) are matched to
//! the visible truth in the image within [`MATCH_PX`], keeping last frame's pairs while they
//! hold; an identity switch is a true marker matched to another track than before.

use serde::{Deserialize, Serialize};

use crate::camera::{
    CameraConfig, CameraError, CameraFrameOut, CameraSide, Intrinsics, MARKERS, is_tip,
};
use crate::recording::{Recording, RecordingError, Reference};
use crate::scene::{FPS, GT_HZ, Scene};
use crate::track::MarkerState;

/// Errors of a scored run.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    #[error(transparent)]
    Camera(#[from] CameraError),
    #[error(transparent)]
    Recording(#[from] RecordingError),
    #[error("frame {frame} at t = {t_s} s lies outside the reference")]
    NoReference { frame: u32, t_s: f64 },
}

/// Render the first `frames` frames of `scene`, run the camera side on them and pair each
/// output with the 60 Hz reference at the frame's time.
pub fn run_scene(scene: &Scene, cfg: &CameraConfig, frames: u32) -> Result<Vec<Scored>, EvalError> {
    let n = frames.min(scene.frames());
    let samples = (f64::from(n) / FPS * GT_HZ).ceil() as u32 + 1;
    let reference = Reference::new((0..samples).map(|i| scene.reference(i)).collect());
    let mut camera = CameraSide::new(cfg.clone(), *scene.intrinsics())?;
    let mut out = Vec::with_capacity(n as usize);
    for k in 0..n {
        let (frame, visible) = scene.frame(k);
        let truth_m = reference.at(frame.t_s).ok_or(EvalError::NoReference {
            frame: k,
            t_s: frame.t_s,
        })?;
        out.push(Scored {
            out: camera.process(&frame)?,
            truth_m,
            visible,
        });
    }
    Ok(out)
}

/// Run the camera side over a recording; scored when it carries the reference and the labels
/// (the visibility).
pub fn run_recording(
    rec: &Recording,
    cfg: &CameraConfig,
) -> Result<(Vec<CameraFrameOut>, Option<Vec<Scored>>), EvalError> {
    let mut camera = CameraSide::new(cfg.clone(), *rec.intrinsics())?;
    let mut outs = Vec::with_capacity(rec.frames() as usize);
    for k in 0..rec.frames() {
        outs.push(camera.process(&rec.frame(k)?)?);
    }
    let scored = match (rec.reference(), rec.labels()) {
        (Some(reference), Some(labels)) => {
            let mut s = Vec::with_capacity(outs.len());
            for (o, l) in outs.iter().zip(labels) {
                let truth_m = reference.at(o.t_s).ok_or(EvalError::NoReference {
                    frame: o.index,
                    t_s: o.t_s,
                })?;
                s.push(Scored {
                    out: o.clone(),
                    truth_m,
                    visible: l.visible,
                });
            }
            Some(s)
        }
        _ => None,
    };
    Ok((outs, scored))
}

/// Image distance within which a track matches a true marker, pixels.
pub const MATCH_PX: f64 = 8.0;

/// One frame to score: our output, the truth's positions and visibility.
#[derive(Clone, Debug, PartialEq)]
pub struct Scored {
    pub out: CameraFrameOut,
    pub truth_m: [[f64; 3]; MARKERS],
    pub visible: [bool; MARKERS],
}

/// The 3-D error summary.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MarkerStats {
    /// Share of visible-marker frames with an estimate under 5 mm.
    pub under_5mm: f64,
    pub mean_mm: f64,
    pub sd_mm: f64,
    pub p99_mm: f64,
    pub max_mm: f64,
    pub tip_mean_mm: f64,
    pub mcp_mean_mm: f64,
    pub wrist_mean_mm: f64,
    /// Visible-marker frames, and those without an estimate.
    pub visible: usize,
    pub missing: usize,
    pub id_switches: usize,
}

/// CLEAR MOT.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MotStats {
    pub mota: f64,
    /// Mean 3-D error of the matched pairs with an estimate, millimetres.
    pub motp_mm: f64,
    pub id_switches: usize,
    pub misses: usize,
    pub false_positives: usize,
    /// Matched pairs whose track carries another marker's label.
    pub mislabelled: usize,
    pub truths: usize,
}

/// The evaluation of one run.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    pub markers: MarkerStats,
    pub mot: MotStats,
    /// Per frame and marker: the 3-D error (mm) of a visible marker with an estimate.
    #[serde(skip)]
    pub errors: Vec<[Option<f64>; MARKERS]>,
    /// Every identity switch: where it happened and between which tracks.
    #[serde(skip)]
    pub switches: Vec<IdSwitch>,
}

/// One identity switch: in frame `frame` (the index into the scored frames) the true marker
/// `truth` was matched to track `to` after track `from`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct IdSwitch {
    pub frame: usize,
    pub truth: usize,
    pub from: usize,
    pub to: usize,
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        0.0
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

/// The mean and sample standard deviation.
pub fn mean_sd(v: &[f64]) -> (f64, f64) {
    let m = mean(v);
    if v.len() < 2 {
        return (m, 0.0);
    }
    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64;
    (m, var.sqrt())
}

/// The `q` quantile (nearest rank) of sorted values.
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    let rank = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[rank - 1]
}

/// Score a run.
#[allow(clippy::needless_range_loop)] // the per-marker arrays of truth and estimate, side by side
pub fn evaluate(frames: &[Scored], intr: &Intrinsics) -> Evaluation {
    let mut all = Vec::new();
    let (mut tips, mut mcps, mut wrist) = (Vec::new(), Vec::new(), Vec::new());
    let (mut visible, mut missing, mut under) = (0, 0, 0);
    let mut errors = Vec::with_capacity(frames.len());
    let mut mot = MotStats::default();
    let mut motp = Vec::new();
    let mut matched: [Option<usize>; MARKERS] = [None; MARKERS];
    let mut switches = Vec::new();
    for (k, f) in frames.iter().enumerate() {
        let mut row = [None; MARKERS];
        for m in 0..MARKERS {
            if !f.visible[m] {
                continue;
            }
            visible += 1;
            match f.out.markers[m].position_m {
                Some(p) => {
                    let e = dist(p, f.truth_m[m]) * 1000.0;
                    row[m] = Some(e);
                    all.push(e);
                    if e < 5.0 {
                        under += 1;
                    }
                    if is_tip(m) {
                        tips.push(e)
                    } else if m == 0 {
                        wrist.push(e)
                    } else {
                        mcps.push(e)
                    }
                }
                None => missing += 1,
            }
        }
        errors.push(row);
        // CLEAR MOT in the image.
        let truth_px: [[f64; 2]; MARKERS] = f.truth_m.map(|p| intr.project(p));
        let tracks: Vec<usize> = (0..MARKERS)
            .filter(|&h| f.out.markers[h].state == MarkerState::Tracked)
            .collect();
        let d = |g: usize, h: usize| {
            let a = truth_px[g];
            let b = f.out.markers[h].pixel;
            (a[0] - b[0]).hypot(a[1] - b[1])
        };
        let mut used = [false; MARKERS];
        let mut now: [Option<usize>; MARKERS] = [None; MARKERS];
        for g in 0..MARKERS {
            if let Some(h) = matched[g]
                && f.visible[g]
                && tracks.contains(&h)
                && d(g, h) < MATCH_PX
            {
                now[g] = Some(h);
                used[h] = true;
            }
        }
        let mut pairs: Vec<(f64, usize, usize)> = (0..MARKERS)
            .filter(|&g| f.visible[g] && now[g].is_none())
            .flat_map(|g| tracks.iter().filter(|&&h| !used[h]).map(move |&h| (g, h)))
            .map(|(g, h)| (d(g, h), g, h))
            .filter(|p| p.0 < MATCH_PX)
            .collect();
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
        for (_, g, h) in pairs {
            if now[g].is_none() && !used[h] {
                now[g] = Some(h);
                used[h] = true;
                if let Some(old) = matched[g].filter(|&old| old != h) {
                    mot.id_switches += 1;
                    switches.push(IdSwitch {
                        frame: k,
                        truth: g,
                        from: old,
                        to: h,
                    });
                }
            }
        }
        for g in 0..MARKERS {
            if !f.visible[g] {
                continue;
            }
            mot.truths += 1;
            match now[g] {
                Some(h) => {
                    matched[g] = Some(h);
                    if h != g {
                        mot.mislabelled += 1;
                    }
                    if let Some(p) = f.out.markers[h].position_m {
                        motp.push(dist(p, f.truth_m[g]) * 1000.0);
                    }
                }
                None => mot.misses += 1,
            }
        }
        mot.false_positives += tracks.iter().filter(|&&h| !used[h]).count();
    }
    mot.mota = if mot.truths == 0 {
        0.0
    } else {
        1.0 - (mot.misses + mot.false_positives + mot.id_switches) as f64 / mot.truths as f64
    };
    mot.motp_mm = mean(&motp);
    let mut sorted = all.clone();
    sorted.sort_by(f64::total_cmp);
    let (m, sd) = mean_sd(&all);
    Evaluation {
        markers: MarkerStats {
            under_5mm: if visible == 0 {
                0.0
            } else {
                under as f64 / visible as f64
            },
            mean_mm: m,
            sd_mm: sd,
            p99_mm: quantile(&sorted, 0.99),
            max_mm: sorted.last().copied().unwrap_or(0.0),
            tip_mean_mm: mean(&tips),
            mcp_mean_mm: mean(&mcps),
            wrist_mean_mm: mean(&wrist),
            visible,
            missing,
            id_switches: mot.id_switches,
        },
        mot,
        errors,
        switches,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{CameraStatus, MarkerEstimate};

    fn scored(offset_m: [f64; MARKERS], swap: bool) -> Scored {
        let intr = Intrinsics::xtion();
        let truth: [[f64; 3]; MARKERS] = std::array::from_fn(|m| [0.02 * m as f64 - 0.1, 0.0, 0.9]);
        let mut markers: [MarkerEstimate; MARKERS] = std::array::from_fn(|m| {
            let p = [truth[m][0] + offset_m[m], truth[m][1], truth[m][2]];
            MarkerEstimate {
                state: MarkerState::Tracked,
                pixel: intr.project(p),
                position_m: Some(p),
            }
        });
        if swap {
            markers.swap(3, 4);
        }
        Scored {
            out: CameraFrameOut {
                index: 0,
                t_s: 0.0,
                status: CameraStatus::Calibrated,
                markers,
                flex: None,
                wrist_m: None,
                blobs: 11,
                refused: None,
            },
            truth_m: truth,
            visible: [true; MARKERS],
        }
    }

    #[test]
    fn errors_quantiles_and_tips_against_mcps() {
        let mut off = [0.002; MARKERS];
        for o in off.iter_mut().skip(6) {
            *o = 0.004;
        }
        off[10] = 0.009;
        let frames = vec![scored(off, false); 3];
        let e = evaluate(&frames, &Intrinsics::xtion());
        assert_eq!(e.markers.visible, 33);
        assert!((e.markers.under_5mm - 30.0 / 33.0).abs() < 1e-12);
        assert!((e.markers.max_mm - 9.0).abs() < 1e-9);
        assert!((e.markers.p99_mm - 9.0).abs() < 1e-9);
        assert!(e.markers.tip_mean_mm > e.markers.mcp_mean_mm);
        assert_eq!(e.mot.id_switches, 0);
        assert!((e.mot.mota - 1.0).abs() < 1e-12);
    }

    #[test]
    fn a_swap_counts_two_identity_switches_and_mislabels() {
        let frames = vec![
            scored([0.0; MARKERS], false),
            scored([0.0; MARKERS], true),
            scored([0.0; MARKERS], true),
        ];
        let e = evaluate(&frames, &Intrinsics::xtion());
        assert_eq!(e.mot.id_switches, 2);
        let at = |truth, from, to| IdSwitch {
            frame: 1,
            truth,
            from,
            to,
        };
        assert_eq!(e.switches, vec![at(3, 3, 4), at(4, 4, 3)]);
        assert_eq!(e.mot.mislabelled, 4);
        let mut missing = scored([0.0; MARKERS], false);
        missing.out.markers[2].position_m = None;
        missing.out.markers[2].state = MarkerState::Coasting;
        let e = evaluate(&[missing], &Intrinsics::xtion());
        assert_eq!((e.markers.missing, e.mot.misses), (1, 1));
        assert_eq!(mean_sd(&[1.0, 2.0, 3.0]), (2.0, 1.0));
    }
}
