//! The marker tracker: the arm-and-hand paper's robust Bayesian filter (Sec. II, Eqs. 1-3;
//! `docs/teleop/lwr.md` section 4), a Rao-Blackwellized Monte Carlo data-association filter
//! (Sarkka, Vehtari and Lampinen's RBMCDA), and a nearest-neighbour baseline.
//!
//! Each marker's image position is a random walk seen with white noise (Eq. 1). The unknown
//! association of each measurement to a marker or to clutter is sampled by `m` particles
//! (Eq. 2); given a particle's associations the posterior of every marker is Gaussian, one
//! Kalman filter per marker per particle (Eq. 3). Because the process and measurement noises
//! are isotropic, every covariance stays a multiple of the identity, so a filter is a mean and
//! one variance (exact, not an approximation). A particle processes the measurements in turn:
//! for measurement `y` the likelihood of marker `j` is
//! `L_j = TP_j (1 - CP) N(y; x_j, P_j + R)` over the markers not yet taken this frame, inside
//! the chi-square gate and, for a fingertip, within reach of its MCP; clutter has
//! `L_0 = CP CD`. The association is drawn in proportion to `L` (`sample`, RBMCDA's optimal
//! importance distribution) or taken as the largest (`map`, the paper's "most likely
//! hypothesis"); the particle's weight is multiplied by `sum L`. Systematic resampling when the
//! effective sample size falls under half. The output is the best-weighted particle.
//!
//! Every marker's hypothesis also carries the detection probability `P_D`: a measured marker
//! counts `P_D`, a missed one `1 - P_D` (so a pair is taken only when
//! `P_D (1 - CP) TP N > (1 - P_D) CP CD`, and a hypothesis that drops markers pays for it).
//!
//! A marker without a measurement coasts; after [`TrackerConfig::occluded_after`] frames it is
//! `Occluded`, and once the random walk's variance over the missed frames reaches
//! [`TrackerConfig::lost_var_px2`] it is `Lost`. How it coasts depends on the marker (the
//! sources of the identity switches, found frame by frame on the seeded runs): a palm marker
//! (wrist, MCP) moves with the palm markers measured this frame and keeps a gate within half
//! the knuckle spacing, so a distractor crossing the knuckle row cannot hand one MCP's
//! measurement to its neighbour, and one whose measurement slips more than 3 px from the
//! palm's median motion (a distractor in front of it) is not believed; a finger's tip (not the
//! thumb's) that misses a frame is no longer gated around where it was last seen (in a fist it
//! moves far while out of view, past the neighbouring tips) but re-acquired along its own
//! finger ([`TrackerConfig::reacquire_px`]); the thumb's tip keeps a one-frame gate. The
//! initial identities come from the calibration frame's geometry ([`label_open_hand`]).

use inhand_rng::Rng;
use nalgebra::{Matrix3, SymmetricEigen, Vector3};
use serde::{Deserialize, Serialize};

use crate::camera::{MARKERS, WRIST, is_tip};
use crate::detect::Blob;

/// Errors of a tracker configuration.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrackError {
    #[error("tracker.{field} = {value}: {why}")]
    Config {
        field: &'static str,
        value: f64,
        why: &'static str,
    },
}

/// How a particle picks an association: `Map` is the paper's "most likely hypothesis" (each
/// measurement goes to its best hypothesis, clutter included); `Sample` draws it in proportion
/// to the likelihoods (RBMCDA's optimal importance distribution).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Assoc {
    Sample,
    Map,
}

/// Which tracker.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrackerKind {
    /// The Rao-Blackwellized particle filter.
    Rbmcda,
    /// Each marker takes the nearest measurement inside its gate: no clutter hypothesis, no
    /// mutual exclusion, no reach constraint.
    NearestNeighbour,
}

/// The tracker's parameters (*assumptions* of the spec's table: the paper gives none).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrackerConfig {
    pub kind: TrackerKind,
    pub particles: usize,
    pub assoc: Assoc,
    /// Process noise variance per frame, px^2 ((5 px)^2).
    pub q_px2: f64,
    /// Measurement noise variance, px^2 ((1 px)^2).
    pub r_px2: f64,
    /// Clutter prior CP.
    pub clutter_prior: f64,
    /// Clutter density CD, per px^2 (one over the image area).
    pub clutter_density: f64,
    /// Detection probability P_D of a marker facing the camera: a marker without a
    /// measurement costs its hypothesis `1 - P_D`, one with a measurement `P_D`.
    pub detection_prob: f64,
    /// Mahalanobis gate (chi-square, 2 degrees of freedom, 99.9 %).
    pub gate_d2: f64,
    /// Frames without a measurement before a marker counts as occluded.
    pub occluded_after: u32,
    /// The variance at which a marker counts as lost, px^2 ((10 px)^2: four frames of process
    /// noise; the gate of a lost marker stays within 37 px, about two marker spacings).
    pub lost_var_px2: f64,
    /// A fingertip is at most this many times its calibrated image length from its MCP.
    pub tip_reach: f64,
    /// A fingertip is at most this many times its calibrated 3-D length from its MCP (spec
    /// A5: `L_f <= 1.2 L_ext`); with the labelling frame's depth
    /// ([`Tracker::set_reach_from_3d`]) the image reach is the image of that sphere.
    pub tip_reach_3d: f64,
    /// An occluded fingertip is re-acquired by a free measurement at most this far from its
    /// finger's line (its MCP and the calibrated MCP-to-tip direction), pixels, and at most
    /// half as far as from any other finger's line.
    pub reacquire_px: f64,
    pub seed: u64,
}

impl Default for TrackerConfig {
    fn default() -> Self {
        TrackerConfig {
            kind: TrackerKind::Rbmcda,
            particles: 100,
            assoc: Assoc::Map,
            q_px2: 25.0,
            r_px2: 1.0,
            clutter_prior: 0.2,
            clutter_density: 1.0 / (640.0 * 480.0),
            detection_prob: 0.9,
            gate_d2: 13.8,
            occluded_after: 3,
            lost_var_px2: 100.0,
            tip_reach: 1.3,
            tip_reach_3d: 1.2,
            reacquire_px: 10.0,
            seed: 1,
        }
    }
}

/// A validated configuration.
#[derive(Clone, Debug, PartialEq)]
pub struct ValidTrackerConfig(TrackerConfig);

impl TrackerConfig {
    pub fn validate(self) -> Result<ValidTrackerConfig, TrackError> {
        let bad = |field, value: f64, why| Err(TrackError::Config { field, value, why });
        if !(1..=10_000).contains(&self.particles) {
            return bad("particles", self.particles as f64, "must be in 1..=10000");
        }
        for (field, v) in [
            ("q_px2", self.q_px2),
            ("r_px2", self.r_px2),
            ("clutter_density", self.clutter_density),
            ("gate_d2", self.gate_d2),
            ("lost_var_px2", self.lost_var_px2),
            ("tip_reach", self.tip_reach),
            ("tip_reach_3d", self.tip_reach_3d),
            ("reacquire_px", self.reacquire_px),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(field, v, "must be finite and positive");
            }
        }
        if !(self.clutter_prior > 0.0 && self.clutter_prior < 1.0) {
            return bad("clutter_prior", self.clutter_prior, "must be in (0, 1)");
        }
        if !(self.detection_prob > 0.0 && self.detection_prob < 1.0) {
            return bad("detection_prob", self.detection_prob, "must be in (0, 1)");
        }
        if self.lost_var_px2 <= self.q_px2 {
            return bad("lost_var_px2", self.lost_var_px2, "must exceed q_px2");
        }
        Ok(ValidTrackerConfig(self))
    }
}

/// A marker's track state.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MarkerState {
    /// Not labelled yet.
    Unknown,
    /// Updated by a measurement this frame.
    Tracked,
    /// Missed for fewer than `occluded_after` frames.
    Coasting,
    Occluded,
    Lost,
}

/// One marker's output.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MarkerTrack {
    pub state: MarkerState,
    pub pixel: [f64; 2],
    pub var_px2: f64,
    /// The measurement (index into this frame's blobs) it took.
    pub measurement: Option<usize>,
}

impl MarkerTrack {
    pub const UNKNOWN: MarkerTrack = MarkerTrack {
        state: MarkerState::Unknown,
        pixel: [0.0; 2],
        var_px2: 0.0,
        measurement: None,
    };
}

#[derive(Clone, Debug, PartialEq)]
struct Particle {
    mean: [[f64; 2]; MARKERS],
    var: [f64; MARKERS],
    missed: [u32; MARKERS],
    taken: [Option<usize>; MARKERS],
    log_w: f64,
}

/// The tracker.
#[derive(Clone, Debug)]
pub struct Tracker {
    cfg: TrackerConfig,
    particles: Vec<Particle>,
    /// The calibration frame's MCP-to-tip image vectors.
    tip_dir_px: [[f64; 2]; 5],
    /// The calibration frame's wrist-to-MCP image vectors: a finger's line now is its
    /// calibrated MCP-to-tip vector turned and scaled as its wrist-to-MCP ray has been
    /// ([`finger_dirs`]).
    ray_px: [[f64; 2]; 5],
    /// How far each finger's tip may be from its MCP in the image, pixels.
    reach_px: [f64; 5],
    /// The largest variance of a coasting palm marker while another palm marker is measured:
    /// its gate stays within half the calibration frame's smallest palm-marker spacing.
    palm_coast_var: f64,
    rng: Rng,
}

fn mcp_of_tip(j: usize) -> usize {
    j - 5
}

impl Tracker {
    pub fn new(cfg: ValidTrackerConfig) -> Tracker {
        let cfg = cfg.0;
        let rng = Rng::new(cfg.seed);
        Tracker {
            cfg,
            particles: Vec::new(),
            tip_dir_px: [[0.0; 2]; 5],
            ray_px: [[0.0; 2]; 5],
            reach_px: [0.0; 5],
            palm_coast_var: 0.0,
            rng,
        }
    }

    pub fn config(&self) -> &TrackerConfig {
        &self.cfg
    }

    pub fn is_initialised(&self) -> bool {
        !self.particles.is_empty()
    }

    /// Where the hand can be seen next frame, for the detection window: the best hypothesis's
    /// markers and the far end of each finger's reach (where an occluded tip is looked for);
    /// empty before [`Tracker::initialise`].
    pub fn hand_points(&self) -> Vec<[f64; 2]> {
        let Some(best) = self
            .particles
            .iter()
            .max_by(|a, b| a.log_w.total_cmp(&b.log_w))
        else {
            return Vec::new();
        };
        let reach = self.cfg.tip_reach;
        let dirs = finger_dirs(&best.mean, &self.tip_dir_px, &self.ray_px);
        let ends = (0..5).map(|f| {
            let (m, d) = (best.mean[1 + f], dirs[f]);
            [m[0] + reach * d[0], m[1] + reach * d[1]]
        });
        best.mean.iter().copied().chain(ends).collect()
    }

    /// Forget every track (the hand left the view); the next labelling starts again.
    pub fn reset(&mut self) {
        self.particles.clear();
    }

    /// Start from labelled pixels (all particles alike, variance R).
    pub fn initialise(&mut self, pixels: [[f64; 2]; MARKERS]) {
        let n = match self.cfg.kind {
            TrackerKind::Rbmcda => self.cfg.particles,
            TrackerKind::NearestNeighbour => 1,
        };
        let mut spacing = f64::INFINITY;
        for a in 0..PALM {
            for b in a + 1..PALM {
                let d = (pixels[a][0] - pixels[b][0]).hypot(pixels[a][1] - pixels[b][1]);
                spacing = spacing.min(d);
            }
        }
        self.palm_coast_var = ((0.5 * spacing).powi(2) / self.cfg.gate_d2 - self.cfg.r_px2)
            .clamp(self.cfg.r_px2, self.cfg.lost_var_px2);
        for f in 0..5 {
            let (m, t) = (pixels[1 + f], pixels[6 + f]);
            self.tip_dir_px[f] = [t[0] - m[0], t[1] - m[1]];
            let w = pixels[WRIST];
            self.ray_px[f] = [m[0] - w[0], m[1] - w[1]];
            self.reach_px[f] = (self.cfg.tip_reach * (t[0] - m[0]).hypot(t[1] - m[1])).max(10.0);
        }
        self.particles = vec![
            Particle {
                mean: pixels,
                var: [self.cfg.r_px2; MARKERS],
                missed: [0; MARKERS],
                taken: [None; MARKERS],
                log_w: 0.0,
            };
            n
        ];
    }

    /// The fingertips' image reach from the labelling frame's 3-D markers (camera frame,
    /// metres; `fx` the focal length in pixels): the image of the sphere of
    /// [`TrackerConfig::tip_reach_3d`] times each finger's tip-MCP length around its MCP,
    /// `fx R / sqrt(Z^2 - R^2)`, where it exceeds the image reach of [`Tracker::initialise`].
    ///
    /// Why: in the labelling frame the fingers lean towards the camera and their image is
    /// foreshortened; a curling finger turns across the view and its nail's image moves further
    /// from its MCP than the extended finger's (on the seeded power grasps the little and ring
    /// nails reached 1.29-1.30 image lengths, past the image reach of 1.3, and a nail dropped
    /// there was then taken by the neighbouring finger: the in-grasp identity switches).
    pub fn set_reach_from_3d(&mut self, points_m: &[[f64; 3]; MARKERS], fx: f64) {
        let ratio = self.cfg.tip_reach_3d;
        for (f, reach) in self.reach_px.iter_mut().enumerate() {
            let (m, t) = (points_m[1 + f], points_m[6 + f]);
            let len =
                ((t[0] - m[0]).powi(2) + (t[1] - m[1]).powi(2) + (t[2] - m[2]).powi(2)).sqrt();
            let r = ratio * len;
            let z = m[2];
            if z > r && r.is_finite() && fx.is_finite() && fx > 0.0 {
                *reach = reach.max(fx * r / (z * z - r * r).sqrt());
            }
        }
    }

    /// One frame's measurements in, the best hypothesis's markers out (all `Unknown` before
    /// [`Tracker::initialise`]).
    pub fn step(&mut self, blobs: &[Blob]) -> [MarkerTrack; MARKERS] {
        if self.particles.is_empty() {
            return [MarkerTrack::UNKNOWN; MARKERS];
        }
        let cfg = self.cfg.clone();
        for p in &mut self.particles {
            for j in 0..MARKERS {
                p.var[j] = (p.var[j] + cfg.q_px2).min(cfg.lost_var_px2);
                p.taken[j] = None;
            }
        }
        match cfg.kind {
            TrackerKind::Rbmcda => {
                let reach = self.reach_px;
                let palm_var = self.palm_coast_var;
                for p in &mut self.particles {
                    let before = p.mean;
                    match cfg.assoc {
                        Assoc::Sample => update_particle(p, blobs, &cfg, &reach, &mut self.rng),
                        Assoc::Map => update_particle_map(p, blobs, &cfg, &reach),
                    }
                    let dirs = finger_dirs(&p.mean, &self.tip_dir_px, &self.ray_px);
                    reacquire_tips(p, blobs, &cfg, &dirs, &reach);
                    coast_with_palm(p, &before, palm_var);
                    for j in 6..MARKERS {
                        if p.taken[j].is_none() {
                            p.var[j] = p.var[j].min(cfg.q_px2 + cfg.r_px2);
                        }
                    }
                    let missed = p.taken.iter().filter(|t| t.is_none()).count();
                    p.log_w += missed as f64 * (1.0 - cfg.detection_prob).ln();
                }
                self.normalise_and_resample();
            }
            TrackerKind::NearestNeighbour => {
                if let Some(p) = self.particles.first_mut() {
                    update_nearest(p, blobs, &cfg);
                }
            }
        }
        for p in &mut self.particles {
            for j in 0..MARKERS {
                p.missed[j] = if p.taken[j].is_some() {
                    0
                } else {
                    p.missed[j].saturating_add(1)
                };
            }
        }
        let best = self
            .particles
            .iter()
            .max_by(|a, b| a.log_w.total_cmp(&b.log_w))
            .unwrap_or(&self.particles[0]);
        std::array::from_fn(|j| MarkerTrack {
            state: if best.taken[j].is_some() {
                MarkerState::Tracked
            } else if best.var[j] >= cfg.lost_var_px2
                || f64::from(best.missed[j]) * cfg.q_px2 + cfg.r_px2 >= cfg.lost_var_px2
            {
                MarkerState::Lost
            } else if best.missed[j] >= cfg.occluded_after {
                MarkerState::Occluded
            } else {
                MarkerState::Coasting
            },
            pixel: best.mean[j],
            var_px2: best.var[j],
            measurement: best.taken[j],
        })
    }

    fn normalise_and_resample(&mut self) {
        let max = self
            .particles
            .iter()
            .map(|p| p.log_w)
            .fold(f64::NEG_INFINITY, f64::max);
        let mut w: Vec<f64> = self
            .particles
            .iter()
            .map(|p| (p.log_w - max).exp())
            .collect();
        let sum: f64 = w.iter().sum();
        for (p, wi) in self.particles.iter_mut().zip(w.iter_mut()) {
            *wi /= sum;
            p.log_w = wi.ln();
        }
        let n = self.particles.len();
        let n_eff = 1.0 / w.iter().map(|x| x * x).sum::<f64>();
        if n > 1 && n_eff < n as f64 / 2.0 {
            let picks = systematic(&w, self.rng.f64());
            let old = std::mem::take(&mut self.particles);
            self.particles = picks
                .into_iter()
                .map(|i| Particle {
                    log_w: -(n as f64).ln(),
                    ..old[i].clone()
                })
                .collect();
        }
    }
}

/// Systematic resampling: `n` indices drawn at `(u + i) / n` through the cumulative weights.
pub fn systematic(weights: &[f64], u: f64) -> Vec<usize> {
    let n = weights.len();
    let mut out = Vec::with_capacity(n);
    let mut cum = 0.0;
    let mut j = 0;
    for i in 0..n {
        let target = (u + i as f64) / n as f64;
        while j + 1 < n && cum + weights[j] < target {
            cum += weights[j];
            j += 1;
        }
        out.push(j);
    }
    out
}

fn kf_update(mean: &mut [f64; 2], var: &mut f64, y: [f64; 2], r: f64) {
    let k = *var / (*var + r);
    mean[0] += k * (y[0] - mean[0]);
    mean[1] += k * (y[1] - mean[1]);
    *var *= 1.0 - k;
}

/// Whether marker `j` of particle `p` is an occluded fingertip: it is looked for along its
/// finger ([`reacquire_tips`]), not in a gate around where it was last seen (in a fist the tip
/// moves far while it is out of view, and a gate around its stale position would catch the
/// neighbouring finger's tip).
fn occluded_tip(p: &Particle, j: usize, _cfg: &TrackerConfig) -> bool {
    is_tip(j) && j != THUMB_TIP && p.missed[j] >= 1
}

/// The thumb's tip: it leaves its finger's line in a power grasp (it crosses over the index and
/// middle fingers), so it is gated around its last position like the palm markers.
const THUMB_TIP: usize = 6;

/// A palm marker whose measurement moved more than this from the palm's median displacement
/// this frame took something else (a distractor in front of it), pixels.
const PALM_SLIP_PX: f64 = 3.0;

/// The likelihood `P_D / (1 - P_D) (1 - CP) N(y; x_j, P_j + R)` of blob `b` for marker `j`
/// (before the target prior; the detection odds because every marker's missed-detection
/// factor `1 - P_D` is applied once per frame), 0 outside the gate, out of a fingertip's reach
/// or for an occluded fingertip.
fn marker_likelihood(
    p: &Particle,
    j: usize,
    b: &Blob,
    cfg: &TrackerConfig,
    reach: &[f64; 5],
) -> f64 {
    if occluded_tip(p, j, cfg) {
        return 0.0;
    }
    let s = p.var[j] + cfg.r_px2;
    let d2 = ((b.u - p.mean[j][0]).powi(2) + (b.v - p.mean[j][1]).powi(2)) / s;
    if d2 >= cfg.gate_d2 {
        return 0.0;
    }
    if is_tip(j) {
        let base = p.mean[mcp_of_tip(j)];
        if (b.u - base[0]).hypot(b.v - base[1]) > reach[j - 6] {
            return 0.0;
        }
    }
    let odds = cfg.detection_prob / (1.0 - cfg.detection_prob);
    odds * (1.0 - cfg.clutter_prior) * (-0.5 * d2).exp() / (std::f64::consts::TAU * s)
}

/// The palm markers: the wrist and the five MCPs (a rigid set).
const PALM: usize = 6;

/// A palm marker without a measurement moves with the palm: by the mean displacement of the
/// palm markers measured this frame, its variance held at `cap`, so that its gate cannot reach
/// a neighbour's measurement (a distractor crossing the knuckle row hides one or two of them
/// for a few frames). Without any palm marker measured, it coasts as the random walk.
#[allow(clippy::needless_range_loop)] // taken, mean, var and before, per palm marker
fn coast_with_palm(p: &mut Particle, before: &[[f64; 2]; MARKERS], cap: f64) {
    let moved: Vec<usize> = (0..PALM).filter(|&j| p.taken[j].is_some()).collect();
    if moved.is_empty() {
        return;
    }
    let median = |c: usize| {
        let mut d: Vec<f64> = moved.iter().map(|&j| p.mean[j][c] - before[j][c]).collect();
        d.sort_by(f64::total_cmp);
        let n = d.len();
        if n % 2 == 1 {
            d[n / 2]
        } else {
            0.5 * (d[n / 2 - 1] + d[n / 2])
        }
    };
    let shift = [median(0), median(1)];
    // With three or more measured, one that slipped away from the others is not believed.
    if moved.len() >= 3 {
        for &j in &moved {
            let dx = p.mean[j][0] - before[j][0] - shift[0];
            let dy = p.mean[j][1] - before[j][1] - shift[1];
            if dx.hypot(dy) > PALM_SLIP_PX {
                p.taken[j] = None;
            }
        }
    }
    for j in 0..PALM {
        if p.taken[j].is_none() {
            p.mean[j] = [before[j][0] + shift[0], before[j][1] + shift[1]];
            p.var[j] = p.var[j].min(cap);
        }
    }
}

/// The distance of `y` from the segment from `a` along `d` (`a + t d`, `t` in `[0, reach]`).
fn segment_distance(y: [f64; 2], a: [f64; 2], d: [f64; 2], reach: f64) -> f64 {
    let dd = d[0] * d[0] + d[1] * d[1];
    let t = if dd > 0.0 {
        (((y[0] - a[0]) * d[0] + (y[1] - a[1]) * d[1]) / dd).clamp(0.0, reach)
    } else {
        0.0
    };
    (y[0] - a[0] - t * d[0]).hypot(y[1] - a[1] - t * d[1])
}

/// Each finger's MCP-to-tip image vector now: the calibrated vector `tip_dir[f]` turned and
/// scaled as the finger's wrist-to-MCP ray has been since the calibration (`ray[f]` then,
/// `mean[MCP] - mean[WRIST]` now). The palm markers are tracked to about a millimetre, and the
/// hand turning at the wrist (a release ends with the fingers some 18 deg away from their
/// calibrated directions) turns the wrist-to-MCP rays with the fingers; the calibrated
/// directions alone then point a nail at its neighbour's line. A degenerate ray keeps the
/// calibrated vector.
fn finger_dirs(
    mean: &[[f64; 2]; MARKERS],
    tip_dir: &[[f64; 2]; 5],
    ray: &[[f64; 2]; 5],
) -> [[f64; 2]; 5] {
    std::array::from_fn(|f| {
        let (a, d) = (ray[f], tip_dir[f]);
        let (w, m) = (mean[WRIST], mean[1 + f]);
        let b = [m[0] - w[0], m[1] - w[1]];
        let aa = a[0] * a[0] + a[1] * a[1];
        if !aa.is_finite() || aa <= 1.0 {
            return d;
        }
        // b / a as a complex number: the rotation and scale taking the ray then to now.
        let c = (a[0] * b[0] + a[1] * b[1]) / aa;
        let s = (a[0] * b[1] - a[1] * b[0]) / aa;
        [d[0] * c - d[1] * s, d[0] * s + d[1] * c]
    })
}

/// The joint assignment of lost fingertips to measurements: `cands[i]` lists the measurements
/// tip `i` may take with their costs; the result takes as many pairs as possible, each
/// measurement at most once, and among those the least total cost (exhaustive over the
/// candidate lists: at most four tips with a few candidates each).
fn assign_jointly(cands: &[Vec<(usize, f64)>]) -> Vec<Option<usize>> {
    fn search(
        i: usize,
        cands: &[Vec<(usize, f64)>],
        cur: &mut Vec<Option<usize>>,
        score: (usize, f64),
        best: &mut (usize, f64, Vec<Option<usize>>),
    ) {
        if i == cands.len() {
            if score.0 > best.0 || (score.0 == best.0 && score.1 < best.1) {
                *best = (score.0, score.1, cur.clone());
            }
            return;
        }
        for &(m, c) in &cands[i] {
            if cur.contains(&Some(m)) {
                continue;
            }
            cur.push(Some(m));
            search(i + 1, cands, cur, (score.0 + 1, score.1 + c), best);
            cur.pop();
        }
        cur.push(None);
        search(i + 1, cands, cur, score, best);
        cur.pop();
    }
    let mut best = (0, 0.0, vec![None; cands.len()]);
    search(
        0,
        cands,
        &mut Vec::with_capacity(cands.len()),
        (0, 0.0),
        &mut best,
    );
    best.2
}

/// Re-acquisition of the occluded fingertips of one particle: every measurement no marker took
/// is scored against each finger's line (its MCP's filtered position and its MCP-to-tip
/// direction now, [`finger_dirs`], up to the reach); it is a candidate for the occluded tip of a
/// finger when it lies within [`TrackerConfig::reacquire_px`] of that finger's line, within
/// reach of the MCP and at most half as far from it as from any other finger's line. The
/// occluded tips and the candidates are then assigned jointly ([`assign_jointly`]: the most
/// pairs, then the least summed distance to the lines), not one finger at a time. A tip
/// restarts at its measurement with the variance of one frame's process noise; the particle's
/// weight takes the measurement's likelihood against clutter as a uniform density over the
/// reach disc.
fn reacquire_tips(
    p: &mut Particle,
    blobs: &[Blob],
    cfg: &TrackerConfig,
    dirs: &[[f64; 2]; 5],
    reach: &[f64; 5],
) {
    let lost: Vec<usize> = (6..MARKERS)
        .filter(|&j| occluded_tip(p, j, cfg) && p.taken[j].is_none())
        .collect();
    if lost.is_empty() {
        return;
    }
    // A tracked long-finger tip beside a lost one joins the assignment with its measurement, so
    // that a nail taken one finger over hands itself back when its own finger's nail returns.
    let held: Vec<usize> = (7..MARKERS)
        .filter(|&j| p.taken[j].is_some() && (lost.contains(&(j - 1)) || lost.contains(&(j + 1))))
        .collect();
    let tips: Vec<usize> = lost.iter().chain(held.iter()).copied().collect();
    let mut used = vec![false; blobs.len()];
    for (j, m) in p.taken.iter().enumerate() {
        if let Some(m) = m {
            used[*m] = !held.contains(&j);
        }
    }
    let mut cands: Vec<Vec<(usize, f64)>> = vec![Vec::new(); tips.len()];
    for (m, b) in blobs.iter().enumerate() {
        if used[m] {
            continue;
        }
        let y = [b.u, b.v];
        let d: [f64; 5] =
            std::array::from_fn(|f| segment_distance(y, p.mean[1 + f], dirs[f], cfg.tip_reach));
        for (i, &j) in tips.iter().enumerate() {
            let f = j - 6;
            let base = p.mean[1 + f];
            let other = (0..5)
                .filter(|&g| g != f)
                .map(|g| d[g])
                .fold(f64::INFINITY, f64::min);
            let own = p.taken[j] == Some(m);
            if own
                || (d[f] <= cfg.reacquire_px
                    && 2.0 * d[f] <= other
                    && (y[0] - base[0]).hypot(y[1] - base[1]) <= reach[f])
            {
                cands[i].push((m, d[f]));
            }
        }
    }
    for (&j, pick) in tips.iter().zip(assign_jointly(&cands)) {
        let was = p.taken[j];
        if pick == was {
            continue;
        }
        p.taken[j] = pick;
        let Some(m) = pick else {
            continue;
        };
        p.mean[j] = [blobs[m].u, blobs[m].v];
        p.var[j] = cfg.q_px2;
        if was.is_none() {
            let area = std::f64::consts::PI * reach[j - 6] * reach[j - 6];
            let odds = cfg.detection_prob / (1.0 - cfg.detection_prob);
            let l = odds * (1.0 - cfg.clutter_prior) / (MARKERS as f64 * area);
            p.log_w += (l / (cfg.clutter_prior * cfg.clutter_density)).ln();
        }
    }
}

/// The most likely hypothesis: every gated (measurement, marker) pair by likelihood, best
/// first; a pair is taken when both are still free and it beats clutter (the uniform target
/// prior cancels between the pairs of one frame, so it is left out of the ranking).
fn update_particle_map(p: &mut Particle, blobs: &[Blob], cfg: &TrackerConfig, reach: &[f64; 5]) {
    let clutter = cfg.clutter_prior * cfg.clutter_density;
    let mut pairs: Vec<(f64, usize, usize)> = Vec::with_capacity(blobs.len() * 3);
    for (m, b) in blobs.iter().enumerate() {
        for j in 0..MARKERS {
            let l = marker_likelihood(p, j, b, cfg, reach) / MARKERS as f64;
            if l > clutter {
                pairs.push((l, m, j));
            }
        }
    }
    pairs.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mut used = vec![false; blobs.len()];
    let mut score = 0.0;
    for (l, m, j) in pairs {
        if used[m] || p.taken[j].is_some() {
            continue;
        }
        used[m] = true;
        p.taken[j] = Some(m);
        kf_update(
            &mut p.mean[j],
            &mut p.var[j],
            [blobs[m].u, blobs[m].v],
            cfg.r_px2,
        );
        score += l.ln();
    }
    score += used.iter().filter(|&&u| !u).count() as f64 * clutter.ln();
    p.log_w += score;
}

fn update_particle(
    p: &mut Particle,
    blobs: &[Blob],
    cfg: &TrackerConfig,
    reach: &[f64; 5],
    rng: &mut Rng,
) {
    let clutter = cfg.clutter_prior * cfg.clutter_density;
    let mut like = [0.0f64; MARKERS];
    for (m, b) in blobs.iter().enumerate() {
        let free = p.taken.iter().filter(|t| t.is_none()).count().max(1) as f64;
        let tp = 1.0 / free;
        let mut total = clutter;
        for (j, l) in like.iter_mut().enumerate() {
            *l = if p.taken[j].is_some() {
                0.0
            } else {
                tp * marker_likelihood(p, j, b, cfg, reach)
            };
            total += *l;
        }
        let pick = {
            let mut x = rng.f64() * total - clutter;
            let mut pick = None;
            if x >= 0.0 {
                for (j, l) in like.iter().enumerate() {
                    if *l > 0.0 {
                        pick = Some(j);
                        x -= l;
                        if x < 0.0 {
                            break;
                        }
                    }
                }
            }
            pick
        };
        p.log_w += total.ln();
        if let Some(j) = pick {
            kf_update(&mut p.mean[j], &mut p.var[j], [b.u, b.v], cfg.r_px2);
            p.taken[j] = Some(m);
        }
    }
}

fn update_nearest(p: &mut Particle, blobs: &[Blob], cfg: &TrackerConfig) {
    for j in 0..MARKERS {
        let s = p.var[j] + cfg.r_px2;
        let best = blobs
            .iter()
            .enumerate()
            .map(|(m, b)| {
                (
                    m,
                    ((b.u - p.mean[j][0]).powi(2) + (b.v - p.mean[j][1]).powi(2)) / s,
                )
            })
            .filter(|(_, d2)| *d2 < cfg.gate_d2)
            .min_by(|a, b| a.1.total_cmp(&b.1));
        if let Some((m, _)) = best {
            kf_update(
                &mut p.mean[j],
                &mut p.var[j],
                [blobs[m].u, blobs[m].v],
                cfg.r_px2,
            );
            p.taken[j] = Some(m);
        }
    }
}

/// Why the calibration frame's geometry gave no labelling.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LabelError {
    #[error("{0} marker candidates at hand depth, need exactly 11")]
    Count(usize),
    #[error("the {finger}th finger's tip is {mm:.0} mm from its MCP, outside 35-130 mm")]
    Geometry { finger: usize, mm: f64 },
}

fn pca(points: &[Vector3<f64>]) -> (Vector3<f64>, [Vector3<f64>; 3]) {
    let c = points.iter().sum::<Vector3<f64>>() / points.len() as f64;
    let mut cov = Matrix3::zeros();
    for p in points {
        let d = p - c;
        cov += d * d.transpose();
    }
    let eig = SymmetricEigen::new(cov);
    let mut idx = [0, 1, 2];
    idx.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    (c, idx.map(|i| eig.eigenvectors.column(i).into_owned()))
}

/// The initial identities from an open hand's 3-D marker positions (the calibration frame's
/// geometry; camera frame, metres): the wrist is the lone end of the principal axis, the five
/// markers nearest it are the MCPs, ordered along the knuckle row from the thumb's (the one
/// nearest the wrist); the tips pair with the MCPs in the same order along the row. Returns the
/// index into `points` of each marker.
pub fn label_open_hand(points: &[[f64; 3]]) -> Result<[usize; MARKERS], LabelError> {
    if points.len() != MARKERS {
        return Err(LabelError::Count(points.len()));
    }
    let p: Vec<Vector3<f64>> = points.iter().map(|&x| Vector3::from(x)).collect();
    let (c, axes) = pca(&p);
    let mut order: Vec<usize> = (0..MARKERS).collect();
    let s = |i: usize| (p[i] - c).dot(&axes[0]);
    order.sort_by(|&a, &b| s(a).total_cmp(&s(b)));
    let low_gap = s(order[1]) - s(order[0]);
    let high_gap = s(order[MARKERS - 1]) - s(order[MARKERS - 2]);
    let wrist = if low_gap > high_gap {
        order[0]
    } else {
        order[MARKERS - 1]
    };
    let mut rest: Vec<usize> = (0..MARKERS).filter(|&i| i != wrist).collect();
    rest.sort_by(|&a, &b| {
        (p[a] - p[wrist])
            .norm()
            .total_cmp(&(p[b] - p[wrist]).norm())
    });
    let (mcps, tips) = rest.split_at(5);
    let mcp_pts: Vec<Vector3<f64>> = mcps.iter().map(|&i| p[i]).collect();
    let (mc, row) = pca(&mcp_pts);
    let along = |i: usize| (p[i] - mc).dot(&row[0]);
    let mut mcps = mcps.to_vec();
    mcps.sort_by(|&a, &b| along(a).total_cmp(&along(b)));
    let near = |i: usize| (p[i] - p[wrist]).norm();
    if near(mcps[4]) < near(mcps[0]) {
        mcps.reverse();
    }
    let dir = p[mcps[4]] - p[mcps[0]];
    let mut tips = tips.to_vec();
    tips.sort_by(|&a, &b| (p[a] - mc).dot(&dir).total_cmp(&(p[b] - mc).dot(&dir)));
    let mut out = [0; MARKERS];
    out[WRIST] = wrist;
    for f in 0..5 {
        out[1 + f] = mcps[f];
        out[6 + f] = tips[f];
        let mm = (p[tips[f]] - p[mcps[f]]).norm() * 1000.0;
        if !(35.0..=130.0).contains(&mm) {
            return Err(LabelError::Geometry { finger: f, mm });
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests;
