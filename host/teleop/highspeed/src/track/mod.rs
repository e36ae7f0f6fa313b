//! 1 kHz finger tracking: the CNN's slow results carried forward every frame by ROI centroids
//! (high-speed hand paper, Sec. 3.1.2, Eqs. 4 and 5, Algorithm 1 and Algorithm A1;
//! `docs/teleop/highspeed.md` section 4).
//!
//! With `P_n` the latest CNN result (computed on frame n) and `C` the centroid of the binarised
//! 40x40 ROI centred at `P_n` (the ROI does not follow the finger between CNN updates),
//! `Q_n = P_n` (Eq. 4) and `Q_{n+k} = P_n + C_{n+k} - C_n` (Eq. 5).
//!
//! - Low-latency mode (Algorithm 1, the paper's teleoperation): whenever a new CNN result is
//!   received it is used. The paper's pseudo-code computes `C_n` on the frame the result is
//!   *received* in, Eq. 5 on the frame the CNN *ran* on; both are here ([`CrefAt`]), the first
//!   the default. For the second the tracker keeps the last frames.
//! - High-accuracy mode (Algorithm A1): the CNN runs on every frame with `index mod T = 0` and
//!   that frame waits for its result. The caller asks [`Tracker::waits_for_cnn`], waits at most
//!   the timeout (default 3T) and then pushes the frame anyway; the tracker then carries on as in
//!   low-latency mode and flags the timeout.
//! - The palm: its ROI lies inside the bright palm, so it is saturated, its centroid is the ROI
//!   centre in every frame and `Q = P_n`: the palm moves at the CNN's rate only. This is the
//!   paper's behaviour; it is kept and flagged (`saturated[5]`).
//!
//! Faults (the spec's A4 rows): a CNN result with a non-finite value or a point outside the
//! frame is discarded and counted, the previous `P` kept; a result older than the current one is
//! discarded; an ROI partly outside the frame is clipped and its centroid taken on the valid part
//! (flag `clipped`); an empty ROI (m00 = 0) holds the finger's last output and flags it `lost`
//! (no division); a saturated ROI gives `Q = P_n` and flags it; a centroid within 3 px of its
//! ROI's edge flags `near_border` (the finger may be leaving its ROI); a gap in the frame
//! counter is reported as `gap_frames`; the CNN's age counts frames by index and flags `stale`
//! beyond the limit (default 3T = 30 frames).

pub mod eval;
pub mod roi;

use serde::{Deserialize, Serialize};

use crate::camera::{Frame, PIXELS};
use crate::points::{FRAME_HEIGHT, FRAME_WIDTH, HandPoints, Px};
pub use roi::{Moments, Roi, moments, moments_reference};

/// Which frame `C_n` is taken on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CrefAt {
    /// The frame the CNN result is received in (the paper's Algorithm 1).
    Receive,
    /// The frame the CNN ran on (Eq. 5).
    CnnInput,
}

impl CrefAt {
    pub fn name(self) -> &'static str {
        match self {
            CrefAt::Receive => "receive",
            CrefAt::CnnInput => "cnn-input",
        }
    }
}

/// The tracking mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Mode {
    /// Algorithm 1: use the latest CNN result, never wait.
    LowLatency,
    /// Algorithm A1: the CNN on every `period`-th frame, which waits for it at most
    /// `timeout_frames`.
    HighAccuracy { period: u32, timeout_frames: u32 },
}

impl Mode {
    /// High-accuracy mode with T = 10 and a 3T timeout (*assumption*: the paper gives no T;
    /// 10 matches its "100 Hz" CNN).
    pub fn high_accuracy() -> Mode {
        Mode::HighAccuracy {
            period: 10,
            timeout_frames: 30,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Mode::LowLatency => "low-latency",
            Mode::HighAccuracy { .. } => "high-accuracy",
        }
    }
}

/// Errors of the tracker's configuration.
#[derive(Debug, thiserror::Error)]
#[error("tracker config: {field} = {value}: {reason}")]
pub struct TrackError {
    pub field: &'static str,
    pub value: String,
    pub reason: &'static str,
}

/// The tracker's settings.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrackConfig {
    /// ROI side, pixels [paper: 40].
    pub roi: u32,
    /// Binarisation threshold, DN [paper: 20].
    pub thre: u8,
    pub mode: Mode,
    pub cref: CrefAt,
    /// A CNN result older than this many frames is stale [assumption: 3T = 30].
    pub stale_frames: u32,
    /// A centroid this close to its ROI's edge flags `near_border`, pixels [assumption: 3].
    pub border_px: f32,
    /// Frames kept for `CrefAt::CnnInput` [assumption: 64, beyond the 25 ms worst CNN delay].
    pub history: usize,
}

impl Default for TrackConfig {
    fn default() -> Self {
        TrackConfig {
            roi: 40,
            thre: 20,
            mode: Mode::LowLatency,
            cref: CrefAt::Receive,
            stale_frames: 30,
            border_px: 3.0,
            history: 64,
        }
    }
}

/// A checked configuration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackSettings(TrackConfig);

impl TrackConfig {
    pub fn validate(self) -> Result<TrackSettings, TrackError> {
        let bad = |field, value: String, reason| {
            Err(TrackError {
                field,
                value,
                reason,
            })
        };
        if !(2..=FRAME_HEIGHT).contains(&self.roi) {
            return bad("roi", self.roi.to_string(), "must be in 2..=300 px");
        }
        if self.thre == 0 {
            return bad(
                "thre",
                "0".into(),
                "must be at least 1 (0 lights every pixel)",
            );
        }
        if let Mode::HighAccuracy {
            period,
            timeout_frames,
        } = self.mode
        {
            if period == 0 {
                return bad("mode.period", "0".into(), "must be at least 1 frame");
            }
            if timeout_frames == 0 {
                return bad(
                    "mode.timeout_frames",
                    "0".into(),
                    "must be at least 1 frame",
                );
            }
        }
        if !(self.border_px.is_finite() && self.border_px >= 0.0) {
            return bad(
                "border_px",
                self.border_px.to_string(),
                "must be finite and >= 0",
            );
        }
        if !(1..=1024).contains(&self.history) {
            return bad(
                "history",
                self.history.to_string(),
                "must be in 1..=1024 frames",
            );
        }
        Ok(TrackSettings(self))
    }
}

impl TrackSettings {
    pub fn config(&self) -> &TrackConfig {
        &self.0
    }
}

/// One CNN result: the frame it was computed on and its six points.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CnnResult {
    pub frame_index: u64,
    pub points: HandPoints,
}

/// The tracker's output for one frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrackOut {
    pub frame_index: u64,
    /// Q: the tracked points (never NaN: before the first CNN result they are zero and lost).
    pub points: HandPoints,
    /// The CNN result in use (`P_n`; the hold-last-CNN baseline).
    pub cnn_points: HandPoints,
    /// A CNN result has been received at all.
    pub has_cnn: bool,
    /// This frame took a new CNN result (Eq. 4).
    pub cnn_updated: bool,
    /// Frames since the frame the CNN result in use was computed on.
    pub cnn_age_frames: u32,
    /// The CNN result is older than the stale limit.
    pub cnn_stale: bool,
    /// High-accuracy mode: the frame's CNN result did not come within the timeout.
    pub cnn_timeout: bool,
    /// `C_n` had to be taken on the receive frame because the CNN input frame was no longer
    /// kept (`CrefAt::CnnInput` only).
    pub cref_fallback: bool,
    /// Per site: m00 = 0 (the output held).
    pub lost: [bool; 6],
    /// Per site: the ROI fully lit (the output is `P_n`).
    pub saturated: [bool; 6],
    /// Per site: the ROI was clipped by the frame's border.
    pub clipped: [bool; 6],
    /// Per site: the centroid is within `border_px` of its ROI's edge.
    pub near_border: [bool; 6],
    /// Frames missing before this one (a gap in the camera's counter).
    pub gap_frames: u64,
}

impl TrackOut {
    /// Any site lost (the wire's flag b2).
    pub fn any_lost(&self) -> bool {
        self.lost.iter().any(|&l| l)
    }
}

/// Counters over a run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct TrackStats {
    pub frames: u64,
    pub cnn_updates: u64,
    /// CNN results discarded: non-finite or outside the frame.
    pub cnn_rejected: u64,
    /// CNN results discarded: not newer than the one in use.
    pub cnn_outdated: u64,
    pub timeouts: u64,
    pub dropped_frames: u64,
    pub lost: [u64; 6],
    pub saturated: [u64; 6],
}

/// The per-finger state of one site.
#[derive(Clone, Copy, Debug, Default)]
struct SiteState {
    /// C_n, `None` when its ROI was empty.
    cref: Option<Px>,
}

/// The 1 kHz tracker.
pub struct Tracker {
    settings: TrackConfig,
    p: Option<CnnResult>,
    pending: Option<CnnResult>,
    sites: [SiteState; 6],
    last_q: HandPoints,
    last_index: Option<u64>,
    /// Recent frames by index, for `CrefAt::CnnInput` (a ring of preallocated images).
    history: Vec<(Option<u64>, Vec<u8>)>,
    stats: TrackStats,
}

fn in_frame(p: Px) -> bool {
    p.is_finite()
        && (0.0..FRAME_WIDTH as f32).contains(&p.x)
        && (0.0..FRAME_HEIGHT as f32).contains(&p.y)
}

/// One site's measurement in one frame.
struct Measure {
    centroid: Option<Px>,
    saturated: bool,
    clipped: bool,
    near_border: bool,
}

fn measure(frame: &Frame, at: Px, cfg: &TrackConfig) -> Measure {
    let roi = Roi::centred(at, cfg.roi);
    let m = moments(frame, &roi, cfg.thre);
    let centroid = m.centroid();
    Measure {
        centroid,
        saturated: m.m00 > 0 && m.m00 == roi.area(),
        clipped: roi.clipped,
        near_border: centroid.is_some_and(|c| roi.inset(c) < cfg.border_px),
    }
}

impl Tracker {
    pub fn new(settings: TrackSettings) -> Tracker {
        let cfg = settings.0;
        let history = if cfg.cref == CrefAt::CnnInput {
            (0..cfg.history).map(|_| (None, vec![0; PIXELS])).collect()
        } else {
            Vec::new()
        };
        Tracker {
            settings: cfg,
            p: None,
            pending: None,
            sites: [SiteState::default(); 6],
            last_q: HandPoints::default(),
            last_index: None,
            history,
            stats: TrackStats::default(),
        }
    }

    pub fn config(&self) -> &TrackConfig {
        &self.settings
    }

    pub fn stats(&self) -> &TrackStats {
        &self.stats
    }

    /// The CNN result in use.
    pub fn cnn(&self) -> Option<&CnnResult> {
        self.p.as_ref()
    }

    /// High-accuracy mode: frame `index` is a CNN frame and must wait for its result (unless it
    /// has already been pushed).
    pub fn waits_for_cnn(&self, index: u64) -> bool {
        match self.settings.mode {
            Mode::LowLatency => false,
            Mode::HighAccuracy { period, .. } => {
                index.is_multiple_of(u64::from(period))
                    && self.pending.is_none_or(|r| r.frame_index != index)
            }
        }
    }

    /// A CNN result has arrived. Returns false (and counts it) when it is discarded: a
    /// non-finite value or a point outside the frame, or not newer than the result in use.
    pub fn push_cnn(&mut self, r: CnnResult) -> bool {
        if !r.points.0.iter().all(|&p| in_frame(p)) {
            self.stats.cnn_rejected += 1;
            return false;
        }
        let newest = [self.p, self.pending]
            .iter()
            .flatten()
            .map(|c| c.frame_index)
            .max();
        if newest.is_some_and(|n| r.frame_index <= n) {
            self.stats.cnn_outdated += 1;
            return false;
        }
        self.pending = Some(r);
        true
    }

    /// The stored frame with `index`, if it is still kept.
    fn stored(&self, index: u64) -> Option<Frame> {
        let slot = &self.history[(index % self.history.len() as u64) as usize];
        (slot.0 == Some(index))
            .then(|| Frame::new(index, 0, slot.1.clone()).expect("history frames are 400x300"))
    }

    fn remember(&mut self, frame: &Frame) {
        if self.history.is_empty() {
            return;
        }
        let n = self.history.len() as u64;
        let slot = &mut self.history[(frame.index() % n) as usize];
        slot.0 = Some(frame.index());
        slot.1.copy_from_slice(frame.pixels());
    }

    /// Process one camera frame: exactly one output per frame pushed.
    pub fn push_frame(&mut self, frame: &Frame) -> TrackOut {
        let cfg = self.settings;
        let index = frame.index();
        let gap = self
            .last_index
            .map_or(0, |l| index.saturating_sub(l).saturating_sub(1));
        self.last_index = Some(index);
        self.stats.frames += 1;
        self.stats.dropped_frames += gap;
        self.remember(frame);

        let mut out = TrackOut {
            frame_index: index,
            points: self.last_q,
            cnn_points: self.p.map_or(HandPoints::default(), |p| p.points),
            has_cnn: self.p.is_some(),
            cnn_updated: false,
            cnn_age_frames: 0,
            cnn_stale: false,
            cnn_timeout: false,
            cref_fallback: false,
            lost: [false; 6],
            saturated: [false; 6],
            clipped: [false; 6],
            near_border: [false; 6],
            gap_frames: gap,
        };

        // Which pending result this frame takes.
        let take = match cfg.mode {
            Mode::LowLatency => self.pending.take(),
            Mode::HighAccuracy { period, .. } => {
                if index.is_multiple_of(u64::from(period)) {
                    let own = self.pending.is_some_and(|r| r.frame_index == index);
                    if !own {
                        out.cnn_timeout = true;
                        self.stats.timeouts += 1;
                    }
                }
                self.pending.take()
            }
        };

        if let Some(r) = take {
            self.stats.cnn_updates += 1;
            out.cnn_updated = true;
            let reference = match cfg.cref {
                CrefAt::Receive => None,
                CrefAt::CnnInput if r.frame_index == index => None,
                CrefAt::CnnInput => {
                    let stored = self.stored(r.frame_index);
                    out.cref_fallback = stored.is_none();
                    stored
                }
            };
            let ref_frame = reference.as_ref().unwrap_or(frame);
            for i in 0..6 {
                let m = measure(ref_frame, r.points.0[i], &cfg);
                self.sites[i].cref = m.centroid;
                out.lost[i] = m.centroid.is_none();
                out.saturated[i] = m.saturated;
                out.clipped[i] = m.clipped;
            }
            self.p = Some(r);
            self.last_q = r.points;
            out.points = r.points;
            out.cnn_points = r.points;
            out.has_cnn = true;
        } else if let Some(p) = self.p {
            for i in 0..6 {
                let m = measure(frame, p.points.0[i], &cfg);
                out.clipped[i] = m.clipped;
                out.saturated[i] = m.saturated;
                out.near_border[i] = m.near_border;
                let q = match (m.centroid, self.sites[i].cref) {
                    (None, _) => {
                        out.lost[i] = true;
                        self.last_q.0[i]
                    }
                    (Some(_), _) if m.saturated => p.points.0[i],
                    (Some(c), Some(c0)) => {
                        Px::new(p.points.0[i].x + c.x - c0.x, p.points.0[i].y + c.y - c0.y)
                    }
                    // C_n was empty: nothing to difference against, Eq. 4 holds.
                    (Some(_), None) => p.points.0[i],
                };
                self.last_q.0[i] = q;
            }
            out.points = self.last_q;
        } else {
            out.lost = [true; 6];
        }

        if let Some(p) = self.p {
            let age = index.saturating_sub(p.frame_index);
            out.cnn_age_frames = u32::try_from(age).unwrap_or(u32::MAX);
            out.cnn_stale = age > u64::from(cfg.stale_frames);
        }
        for i in 0..6 {
            self.stats.lost[i] += u64::from(out.lost[i]);
            self.stats.saturated[i] += u64::from(out.saturated[i]);
        }
        out
    }
}

#[cfg(test)]
mod tests;
