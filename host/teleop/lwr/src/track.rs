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
//! A marker without a measurement coasts (its variance grows); after
//! [`TrackerConfig::occluded_after`] frames it is `Occluded`, and when its variance reaches
//! [`TrackerConfig::lost_var_px2`] it is `Lost` (the variance stays there, so that it can be
//! re-acquired inside a bounded gate). The initial identities come from the calibration
//! frame's geometry ([`label_open_hand`]).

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
    /// Mahalanobis gate (chi-square, 2 degrees of freedom, 99.9 %).
    pub gate_d2: f64,
    /// Frames without a measurement before a marker counts as occluded.
    pub occluded_after: u32,
    /// The variance at which a marker counts as lost, px^2 ((10 px)^2: four frames of process
    /// noise; the gate of a lost marker stays within 37 px, about two marker spacings).
    pub lost_var_px2: f64,
    /// A fingertip is at most this many times its calibrated image length from its MCP.
    pub tip_reach: f64,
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
            gate_d2: 13.8,
            occluded_after: 3,
            lost_var_px2: 100.0,
            tip_reach: 1.3,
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
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(field, v, "must be finite and positive");
            }
        }
        if !(self.clutter_prior > 0.0 && self.clutter_prior < 1.0) {
            return bad("clutter_prior", self.clutter_prior, "must be in (0, 1)");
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
    tip_len_px: [f64; 5],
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
            tip_len_px: [0.0; 5],
            rng,
        }
    }

    pub fn config(&self) -> &TrackerConfig {
        &self.cfg
    }

    pub fn is_initialised(&self) -> bool {
        !self.particles.is_empty()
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
        for f in 0..5 {
            let (m, t) = (pixels[1 + f], pixels[6 + f]);
            self.tip_len_px[f] = (m[0] - t[0]).hypot(m[1] - t[1]);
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
                let reach = self.tip_len_px.map(|l| (cfg.tip_reach * l).max(10.0));
                for p in &mut self.particles {
                    match cfg.assoc {
                        Assoc::Sample => update_particle(p, blobs, &cfg, &reach, &mut self.rng),
                        Assoc::Map => update_particle_map(p, blobs, &cfg, &reach),
                    }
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
            } else if best.var[j] >= cfg.lost_var_px2 {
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

/// The likelihood `(1 - CP) N(y; x_j, P_j + R)` of blob `b` for marker `j` (before the target
/// prior), 0 outside the gate or out of a fingertip's reach.
fn marker_likelihood(
    p: &Particle,
    j: usize,
    b: &Blob,
    cfg: &TrackerConfig,
    reach: &[f64; 5],
) -> f64 {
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
    (1.0 - cfg.clutter_prior) * (-0.5 * d2).exp() / (std::f64::consts::TAU * s)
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
