//! The tracking experiment of the high-speed hand paper (Exp. 1-A, Sec. 4.1.3, Table 2 and
//! Fig. 9; `docs/teleop/highspeed.md` sections 4.3 and 7): 1000 frames of the hand opening and
//! closing, tracked with the CNN results arriving asynchronously; the error of the fused points
//! and of the hold-last-CNN baseline against the paper's reference (the CNN run offline on every
//! frame) and against the true ground truth, which the paper could not measure.
//!
//! The asynchronous CNN is simulated in time (one frame = 1 ms): in low-latency mode the CNN
//! takes the newest frame as soon as it is free and its result arrives after a delay drawn from
//! the delay model (or after a fixed number of frames); in high-accuracy mode it is launched on
//! every T-th frame, which waits for it at most the timeout. The tracker itself is the real
//! one, fed in the order the events happen.

use inhand_rng::{Rng, mix};
use serde::{Deserialize, Serialize};

use crate::camera::{CameraConfig, CameraError, FrameTruth, HighSpeedCamera};
use crate::cnn::CnnEngine;
use crate::delay::DelayModel;
use crate::points::{HandPoints, Site};
use crate::sequence::Sequence;
use crate::track::{CnnResult, Mode, TrackConfig, TrackError, TrackOut, TrackStats, Tracker};

/// When the CNN's results arrive.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CnnTiming {
    /// After delays drawn from the model (the paper's timing).
    Paper(DelayModel),
    /// After exactly this many frames.
    Frames(u32),
}

/// Errors of the experiment.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    #[error(transparent)]
    Camera(#[from] CameraError),
    #[error(transparent)]
    Track(#[from] TrackError),
    #[error("frames = {0}: must be in 1..=100000")]
    Frames(u32),
}

/// One run's settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EvalConfig {
    pub sequence: Sequence,
    pub frames: u32,
    pub track: TrackConfig,
    pub timing: CnnTiming,
    pub camera: CameraConfig,
    /// Seeds the operator, the camera noise and the CNN delays.
    pub seed: u64,
}

impl EvalConfig {
    /// Exp. 1-A (open-close, 1000 frames) in low-latency mode with the paper's delays.
    pub fn table2(seed: u64) -> EvalConfig {
        EvalConfig {
            sequence: Sequence::OpenClose,
            frames: Sequence::OpenClose.frames(),
            track: TrackConfig::default(),
            timing: CnnTiming::Paper(DelayModel::paper()),
            camera: CameraConfig::default(),
            seed,
        }
    }
}

/// Everything a run produced, per frame.
#[derive(Clone, Debug)]
pub struct Run {
    pub outputs: Vec<TrackOut>,
    pub truth: Vec<FrameTruth>,
    /// The CNN on every frame (the paper's reference).
    pub reference: Vec<HandPoints>,
    /// The modelled latency of each output: from the end of its frame to its output, ms (the
    /// waits of high-accuracy mode; compute time is not modelled here).
    pub latency_ms: Vec<f64>,
    /// Frames at which a CNN result was taken.
    pub cnn_frames: Vec<u64>,
    pub stats: TrackStats,
}

/// The CNN's schedule in simulated time (ms = frames).
struct Scheduler {
    timing: CnnTiming,
    rng: Rng,
    /// (frame the CNN runs on, arrival time).
    in_flight: Option<(u64, f64)>,
    free_at: f64,
}

impl Scheduler {
    fn delay(&mut self) -> f64 {
        match self.timing {
            CnnTiming::Paper(m) => m.sample_ms(&mut self.rng),
            CnnTiming::Frames(n) => f64::from(n),
        }
    }
}

/// Run the tracker over a sequence with `engine` as the CNN.
pub fn simulate(config: &EvalConfig, engine: &mut CnnEngine) -> Result<Run, EvalError> {
    if !(1..=100_000).contains(&config.frames) {
        return Err(EvalError::Frames(config.frames));
    }
    let settings = config.track.validate()?;
    let mut camera = HighSpeedCamera::new(config.camera, config.sequence, config.seed)?;
    let n = config.frames as usize;
    let mut frames = Vec::with_capacity(n);
    let mut truth = Vec::with_capacity(n);
    let mut reference = Vec::with_capacity(n);
    for i in 0..n as u64 {
        let r = camera.render(i);
        reference.push(engine.infer(&r));
        frames.push(r.frame);
        truth.push(r.truth);
    }
    let mut tracker = Tracker::new(settings);
    let mut sched = Scheduler {
        timing: config.timing,
        rng: Rng::new(mix(config.seed, 0xde1a)),
        in_flight: None,
        free_at: 0.0,
    };
    let mut outputs = Vec::with_capacity(n);
    let mut latency_ms = Vec::with_capacity(n);
    let mut cnn_frames = Vec::new();
    let mut done = 0.0f64;
    for (i, frame) in frames.iter().enumerate() {
        let ti = i as f64;
        let mut t = ti.max(done);
        match config.track.mode {
            Mode::LowLatency => {
                if sched.in_flight.is_none() {
                    // The CNN is free from the start: it takes the newest frame.
                    let d = sched.delay();
                    sched.in_flight = Some((i as u64, ti + d));
                }
                if let Some((f, arrival)) = sched.in_flight
                    && arrival <= t
                {
                    tracker.push_cnn(CnnResult {
                        frame_index: f,
                        points: reference[f as usize],
                    });
                    // Free at `arrival`, it starts at once on the newest frame then.
                    let next = (arrival.floor() as u64).min(i as u64);
                    let d = sched.delay();
                    sched.in_flight = Some((next, arrival + d));
                }
            }
            Mode::HighAccuracy {
                period,
                timeout_frames,
            } => {
                if (i as u64).is_multiple_of(u64::from(period)) {
                    let start = ti.max(sched.free_at);
                    let arrival = start + sched.delay();
                    sched.free_at = arrival;
                    sched.in_flight = Some((i as u64, arrival));
                    // Algorithm A1: wait for it, at most the timeout.
                    t = t.max(arrival.min(ti + f64::from(timeout_frames)));
                }
                if let Some((f, arrival)) = sched.in_flight
                    && arrival <= t
                {
                    tracker.push_cnn(CnnResult {
                        frame_index: f,
                        points: reference[f as usize],
                    });
                    sched.in_flight = None;
                }
            }
        }
        let out = tracker.push_frame(frame);
        if out.cnn_updated {
            cnn_frames.push(out.frame_index);
        }
        done = t;
        latency_ms.push(t - ti);
        outputs.push(out);
    }
    Ok(Run {
        outputs,
        truth,
        reference,
        latency_ms,
        cnn_frames,
        stats: *tracker.stats(),
    })
}

/// Mean Euclidean error, RMSE and MSE (px^2) of one comparison. The paper's Table 2 is
/// labelled "MSE" in pixels; the mean Euclidean error is what it most likely reports and what
/// the targets are checked on.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Err3 {
    pub mean: f64,
    pub rmse: f64,
    pub mse: f64,
}

fn err3(e: &[f64]) -> Err3 {
    if e.is_empty() {
        return Err3::default();
    }
    let n = e.len() as f64;
    let mse = e.iter().map(|v| v * v).sum::<f64>() / n;
    Err3 {
        mean: e.iter().sum::<f64>() / n,
        rmse: mse.sqrt(),
        mse,
    }
}

/// One site's row of Table 2.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SiteRow {
    pub site: Site,
    /// Fused output against the CNN on every frame (the paper's "with finger tracking").
    pub fused_vs_reference: Err3,
    /// Hold-last-CNN against the reference (the paper's "without finger tracking").
    pub hold_vs_reference: Err3,
    pub fused_vs_truth: Err3,
    pub hold_vs_truth: Err3,
    /// The reference itself against the truth (the CNN's own error).
    pub reference_vs_truth: Err3,
    /// Mean fused error against the reference, tip over the background / over the hand
    /// (`None` when no frame had it).
    pub fused_over_background: Option<f64>,
    pub fused_over_hand: Option<f64>,
    /// Frames this site's ROI was saturated.
    pub saturated_frames: u64,
    pub lost_frames: u64,
}

/// Table 2 of one run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Table2 {
    /// The five fingertips (the paper's rows) and the palm (flagged: held at the CNN's rate).
    pub rows: Vec<SiteRow>,
    /// Averages over the five fingertips, mean Euclidean error against the reference.
    pub fused_mean: f64,
    pub hold_mean: f64,
    /// hold / fused.
    pub ratio: f64,
    /// Fingertips whose fused error is below their hold error.
    pub fingers_below_hold: usize,
    /// The same two averages against the truth.
    pub fused_vs_truth_mean: f64,
    pub hold_vs_truth_mean: f64,
    pub frames: usize,
    pub outputs: usize,
    pub scored_frames: usize,
    pub cnn_updates: usize,
    /// Mean frames between CNN updates (the paper's "seven hand-tracking runs").
    pub frames_per_cnn_update: f64,
    pub latency_p50_ms: f64,
    pub latency_p99_ms: f64,
    pub latency_max_ms: f64,
    pub timeouts: u64,
}

fn quantile(v: &[f64], q: f64) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    s[((s.len() - 1) as f64 * q).round() as usize]
}

impl Run {
    /// Table 2 over the frames after the first CNN result.
    pub fn table2(&self) -> Table2 {
        let scored: Vec<usize> = (0..self.outputs.len())
            .filter(|&i| self.outputs[i].has_cnn)
            .collect();
        let mut rows = Vec::new();
        for site in Site::ALL {
            let k = site.index();
            let e = |f: &dyn Fn(usize) -> f64| scored.iter().map(|&i| f(i)).collect::<Vec<_>>();
            let out = |i: usize| self.outputs[i].points.0[k];
            let hold = |i: usize| self.outputs[i].cnn_points.0[k];
            let refp = |i: usize| self.reference[i].0[k];
            let gt = |i: usize| self.truth[i].points.0[k];
            let d = |a: crate::points::Px, b: crate::points::Px| f64::from(a.dist(b));
            let split = |over: bool| {
                let v: Vec<f64> = scored
                    .iter()
                    .filter(|&&i| k < 5 && self.truth[i].tip_over_hand[k] == over)
                    .map(|&i| d(out(i), refp(i)))
                    .collect();
                (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
            };
            rows.push(SiteRow {
                site,
                fused_vs_reference: err3(&e(&|i| d(out(i), refp(i)))),
                hold_vs_reference: err3(&e(&|i| d(hold(i), refp(i)))),
                fused_vs_truth: err3(&e(&|i| d(out(i), gt(i)))),
                hold_vs_truth: err3(&e(&|i| d(hold(i), gt(i)))),
                reference_vs_truth: err3(&e(&|i| d(refp(i), gt(i)))),
                fused_over_background: split(false),
                fused_over_hand: split(true),
                saturated_frames: self.stats.saturated[k],
                lost_frames: self.stats.lost[k],
            });
        }
        let tips = &rows[..5];
        let avg = |f: &dyn Fn(&SiteRow) -> f64| tips.iter().map(f).sum::<f64>() / 5.0;
        let fused_mean = avg(&|r| r.fused_vs_reference.mean);
        let hold_mean = avg(&|r| r.hold_vs_reference.mean);
        let gaps: Vec<f64> = self
            .cnn_frames
            .windows(2)
            .map(|w| (w[1] - w[0]) as f64)
            .collect();
        Table2 {
            fused_mean,
            hold_mean,
            ratio: if fused_mean > 0.0 {
                hold_mean / fused_mean
            } else {
                f64::INFINITY
            },
            fingers_below_hold: tips
                .iter()
                .filter(|r| r.fused_vs_reference.mean < r.hold_vs_reference.mean)
                .count(),
            fused_vs_truth_mean: avg(&|r| r.fused_vs_truth.mean),
            hold_vs_truth_mean: avg(&|r| r.hold_vs_truth.mean),
            frames: self.truth.len(),
            outputs: self.outputs.len(),
            scored_frames: scored.len(),
            cnn_updates: self.cnn_frames.len(),
            frames_per_cnn_update: if gaps.is_empty() {
                0.0
            } else {
                gaps.iter().sum::<f64>() / gaps.len() as f64
            },
            latency_p50_ms: quantile(&self.latency_ms, 0.5),
            latency_p99_ms: quantile(&self.latency_ms, 0.99),
            latency_max_ms: self.latency_ms.iter().copied().fold(0.0, f64::max),
            timeouts: self.stats.timeouts,
            rows,
        }
    }
}
