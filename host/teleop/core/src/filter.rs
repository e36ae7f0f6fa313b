//! One-dimensional filters for the joint and servo angles a pipeline commands
//! (`docs/teleop/core.md` section 4). The MediaPipe-to-uHand paper (Sec. 5.1) smooths its
//! measured angles with "a Kalman filter" and gives no model; the models here fill that gap:
//!
//! - [`KalmanRw`]: random walk, `x_k = x_{k-1} + w`, `w ~ N(0, Q dt / dt_nominal)`, with the
//!   defaults Q = 36 deg^2 per nominal frame (1/24 s) and R = 16 deg^2, whose steady-state gain
//!   is 0.75 ([`rw_steady_state`]);
//! - [`KalmanCv`]: constant velocity, `F = [[1, dt], [0, 1]]`,
//!   `Q = sigma_a^2 [[dt^4/4, dt^3/2], [dt^3/2, dt^2]]`, sigma_a = 3000 deg/s^2, R = 16 deg^2;
//! - [`OneEuro`]: the 1-euro filter of Casiez, Roussel and Vogel (CHI 2012), min_cutoff 1 Hz,
//!   beta 0.007, d_cutoff 1 Hz;
//! - [`Filter`]: any of them (or none), picked by [`FilterKind`] from configuration.
//!
//! Both Kalman filters take dt from the timestamps, gate the innovation (|nu| > 5 sqrt(S) is
//! rejected; the third rejection in a row re-initialises at that measurement), predict only
//! on a missing frame (the variance grows) and start again after [`Filter::reset`]. Every
//! filter takes `(t_s, Option<measurement>)` and returns a [`Step`]; counts are kept apart in
//! [`FilterStats`].

use serde::{Deserialize, Serialize};

/// Why a filter configuration or input was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FilterError {
    #[error("filter setting {field} = {value}: {reason}")]
    BadConfig {
        field: &'static str,
        value: f64,
        reason: &'static str,
    },
    #[error("filter input {field} = {value} is not finite")]
    NotFinite { field: &'static str, value: f64 },
    #[error("filter input time {t_s} s is before the previous one, {last_s} s")]
    TimeWentBack { t_s: f64, last_s: f64 },
    #[error("unknown filter {name:?} (known: kalman, kalman-cv, one-euro, none)")]
    UnknownKind { name: String },
}

pub type Result<T, E = FilterError> = std::result::Result<T, E>;

fn positive(field: &'static str, value: f64) -> Result<f64> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(FilterError::BadConfig {
            field,
            value,
            reason: "must be positive and finite",
        })
    }
}

fn non_negative(field: &'static str, value: f64) -> Result<f64> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(FilterError::BadConfig {
            field,
            value,
            reason: "must be non-negative and finite",
        })
    }
}

/// The nominal frame period of the paper's webcam, 24 frames per second.
pub const NOMINAL_DT_S: f64 = 1.0 / 24.0;

/// Innovation gating of the Kalman filters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GateConfig {
    /// Reject a measurement whose innovation exceeds this many standard deviations sqrt(S).
    pub sigmas: f64,
    /// Re-initialise at the measurement on this many rejections in a row.
    pub reinit_after: u32,
}

impl Default for GateConfig {
    /// 5 sigma, re-initialise on the third rejection in a row.
    fn default() -> Self {
        Self {
            sigmas: 5.0,
            reinit_after: 3,
        }
    }
}

impl GateConfig {
    fn check(&self) -> Result<()> {
        positive("gate.sigmas", self.sigmas)?;
        if self.reinit_after == 0 {
            return Err(FilterError::BadConfig {
                field: "gate.reinit_after",
                value: 0.0,
                reason: "must be at least 1",
            });
        }
        Ok(())
    }
}

/// The random-walk Kalman filter's settings (degrees).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct KalmanRwConfig {
    /// Process noise variance per nominal frame, deg^2.
    pub q_deg2: f64,
    /// Measurement noise variance, deg^2.
    pub r_deg2: f64,
    /// The frame period `q_deg2` is given for, s; Q scales with dt / this.
    pub nominal_dt_s: f64,
    pub gate: GateConfig,
}

impl Default for KalmanRwConfig {
    /// Q = 36 deg^2 per 1/24 s, R = 16 deg^2: steady-state gain 0.75.
    fn default() -> Self {
        Self {
            q_deg2: 36.0,
            r_deg2: 16.0,
            nominal_dt_s: NOMINAL_DT_S,
            gate: GateConfig::default(),
        }
    }
}

/// A checked [`KalmanRwConfig`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KalmanRwParams(KalmanRwConfig);

impl KalmanRwConfig {
    /// Positive, finite variances and period; a valid gate.
    pub fn validate(self) -> Result<KalmanRwParams> {
        positive("kalman.q_deg2", self.q_deg2)?;
        positive("kalman.r_deg2", self.r_deg2)?;
        positive("kalman.nominal_dt_s", self.nominal_dt_s)?;
        self.gate.check()?;
        Ok(KalmanRwParams(self))
    }
}

impl KalmanRwParams {
    pub fn config(&self) -> &KalmanRwConfig {
        &self.0
    }

    /// The steady state at the nominal frame period ([`rw_steady_state`]).
    pub fn steady_state(&self) -> SteadyState {
        rw_steady_state(self.0.q_deg2, self.0.r_deg2)
    }
}

/// The constant-velocity Kalman filter's settings (degrees, seconds).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct KalmanCvConfig {
    /// White-acceleration density: Q = sigma_a^2 [[dt^4/4, dt^3/2], [dt^3/2, dt^2]], deg/s^2.
    pub sigma_a_deg_s2: f64,
    /// Measurement noise variance, deg^2.
    pub r_deg2: f64,
    /// The period the initial velocity variance is set for: 2 R / dt^2, the variance of a
    /// two-point difference of measurements one period apart.
    pub nominal_dt_s: f64,
    pub gate: GateConfig,
}

impl Default for KalmanCvConfig {
    /// sigma_a = 3000 deg/s^2, R = 16 deg^2, 1/24 s.
    fn default() -> Self {
        Self {
            sigma_a_deg_s2: 3000.0,
            r_deg2: 16.0,
            nominal_dt_s: NOMINAL_DT_S,
            gate: GateConfig::default(),
        }
    }
}

/// A checked [`KalmanCvConfig`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KalmanCvParams(KalmanCvConfig);

impl KalmanCvConfig {
    /// Positive, finite sigma_a, variance and period; a valid gate.
    pub fn validate(self) -> Result<KalmanCvParams> {
        positive("kalman_cv.sigma_a_deg_s2", self.sigma_a_deg_s2)?;
        positive("kalman_cv.r_deg2", self.r_deg2)?;
        positive("kalman_cv.nominal_dt_s", self.nominal_dt_s)?;
        self.gate.check()?;
        Ok(KalmanCvParams(self))
    }
}

impl KalmanCvParams {
    pub fn config(&self) -> &KalmanCvConfig {
        &self.0
    }
}

/// The 1-euro filter's settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OneEuroConfig {
    /// Cutoff at rest, Hz.
    pub min_cutoff_hz: f64,
    /// Cutoff increase per unit of speed (Hz per deg/s).
    pub beta: f64,
    /// Cutoff of the derivative's low-pass, Hz.
    pub d_cutoff_hz: f64,
}

impl Default for OneEuroConfig {
    /// 1 Hz, 0.007, 1 Hz.
    fn default() -> Self {
        Self {
            min_cutoff_hz: 1.0,
            beta: 0.007,
            d_cutoff_hz: 1.0,
        }
    }
}

/// A checked [`OneEuroConfig`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OneEuroParams(OneEuroConfig);

impl OneEuroConfig {
    /// Positive, finite cutoffs; a non-negative, finite beta.
    pub fn validate(self) -> Result<OneEuroParams> {
        positive("one_euro.min_cutoff_hz", self.min_cutoff_hz)?;
        non_negative("one_euro.beta", self.beta)?;
        positive("one_euro.d_cutoff_hz", self.d_cutoff_hz)?;
        Ok(OneEuroParams(self))
    }
}

impl OneEuroParams {
    pub fn config(&self) -> &OneEuroConfig {
        &self.0
    }
}

/// What one call did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Event {
    /// The first measurement (or the first after a reset) set the state.
    Init,
    /// The measurement was taken in.
    Update,
    /// The measurement failed the gate; the state was only predicted.
    Rejected,
    /// The gate failed `reinit_after` times in a row: re-initialised at this measurement.
    Reinit,
    /// No measurement: predicted only (Kalman) or held (1-euro).
    Predicted,
    /// No measurement and no state yet: nothing to give.
    Idle,
    /// [`FilterKind::None`]: the measurement passed through.
    Passed,
}

/// The output of one call.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Step {
    /// The estimate after this call (`None` before the first measurement).
    pub value: Option<f64>,
    /// Its variance (Kalman filters only), deg^2.
    pub variance: Option<f64>,
    pub event: Event,
}

/// Counts of what a filter did since it was made.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct FilterStats {
    pub updates: u64,
    pub rejected: u64,
    pub reinits: u64,
    pub predicted: u64,
}

impl FilterStats {
    fn count(&mut self, event: Event) {
        match event {
            Event::Update | Event::Passed => self.updates += 1,
            Event::Rejected => self.rejected += 1,
            Event::Reinit => self.reinits += 1,
            Event::Predicted => self.predicted += 1,
            Event::Init | Event::Idle => {}
        }
    }
}

/// Check one input and the time step since `last` (`None` when there is no state).
fn input(t_s: f64, z: Option<f64>, last: Option<f64>) -> Result<f64> {
    if !t_s.is_finite() {
        return Err(FilterError::NotFinite {
            field: "t_s",
            value: t_s,
        });
    }
    if let Some(v) = z.filter(|v| !v.is_finite()) {
        return Err(FilterError::NotFinite {
            field: "measurement",
            value: v,
        });
    }
    match last {
        Some(last_s) if t_s < last_s => Err(FilterError::TimeWentBack { t_s, last_s }),
        Some(last_s) => Ok(t_s - last_s),
        None => Ok(0.0),
    }
}

/// The steady state of the random-walk filter and what it costs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SteadyState {
    /// P^- = Q/2 + sqrt(Q^2/4 + Q R), the root of the Riccati equation.
    pub prior_var: f64,
    /// K = P^- / (P^- + R).
    pub gain: f64,
    /// P = (1 - K) P^- = K R.
    pub posterior_var: f64,
    /// The lag behind a ramp, in frames: (1 - K) / K.
    pub lag_frames: f64,
    /// Output variance over input variance for white measurement noise on a hold:
    /// K / (2 - K).
    pub noise_ratio: f64,
}

/// The steady state of the random-walk Kalman filter with process variance `q` and
/// measurement variance `r` per frame (both positive): in steady state the filter is the
/// exponential smoother `x += K (z - x)`, so its lag and noise follow from K alone
/// ([`ema_tradeoff`]).
pub fn rw_steady_state(q: f64, r: f64) -> SteadyState {
    let prior_var = q / 2.0 + (q * q / 4.0 + q * r).sqrt();
    let gain = prior_var / (prior_var + r);
    let (lag_frames, noise_ratio) = ema_tradeoff(gain);
    SteadyState {
        prior_var,
        gain,
        posterior_var: (1.0 - gain) * prior_var,
        lag_frames,
        noise_ratio,
    }
}

/// The trade-off of the smoother `y += a (x - y)`, `a` in (0, 1]: lag behind a ramp in
/// samples, `(1 - a) / a`, and the output/input variance ratio for white noise,
/// `a / (2 - a)`. A larger `a` lags less and passes more noise.
pub fn ema_tradeoff(a: f64) -> (f64, f64) {
    ((1.0 - a) / a, a / (2.0 - a))
}

/// The smoothing factor of a first-order low-pass with cutoff `cutoff_hz` sampled every
/// `dt_s`: `1 / (1 + tau / dt)`, `tau = 1 / (2 pi cutoff)`.
pub fn low_pass_alpha(cutoff_hz: f64, dt_s: f64) -> f64 {
    let tau = 1.0 / (std::f64::consts::TAU * cutoff_hz);
    1.0 / (1.0 + tau / dt_s)
}

/// The gate's counter of consecutive rejections.
#[derive(Debug, Clone, Copy, PartialEq)]
struct GateState {
    in_a_row: u32,
}

impl GateState {
    /// Whether the innovation `nu` with variance `s` passes; on the `reinit_after`-th failure
    /// in a row, [`Verdict::Reinit`].
    fn judge(&mut self, gate: &GateConfig, nu: f64, s: f64) -> Verdict {
        if nu.abs() <= gate.sigmas * s.sqrt() {
            self.in_a_row = 0;
            return Verdict::Pass;
        }
        self.in_a_row += 1;
        if self.in_a_row >= gate.reinit_after {
            self.in_a_row = 0;
            Verdict::Reinit
        } else {
            Verdict::Reject
        }
    }
}

enum Verdict {
    Pass,
    Reject,
    Reinit,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct RwState {
    x: f64,
    p: f64,
    t_s: f64,
}

/// The random-walk Kalman filter.
#[derive(Debug, Clone, PartialEq)]
pub struct KalmanRw {
    params: KalmanRwParams,
    state: Option<RwState>,
    gate: GateState,
    stats: FilterStats,
}

impl KalmanRw {
    pub fn new(params: KalmanRwParams) -> Self {
        Self {
            params,
            state: None,
            gate: GateState { in_a_row: 0 },
            stats: FilterStats::default(),
        }
    }

    /// Take the measurement `z` (degrees, `None` when the frame is missing) at `t_s`.
    pub fn process(&mut self, t_s: f64, z: Option<f64>) -> Result<Step> {
        let c = *self.params.config();
        let dt = input(t_s, z, self.state.map(|s| s.t_s))?;
        let init = |z: f64| RwState {
            x: z,
            p: c.r_deg2,
            t_s,
        };
        let (state, event) = match (self.state, z) {
            (None, None) => (None, Event::Idle),
            (None, Some(z)) => (Some(init(z)), Event::Init),
            (Some(s), z) => {
                let prior = RwState {
                    x: s.x,
                    p: s.p + c.q_deg2 * dt / c.nominal_dt_s,
                    t_s,
                };
                match z {
                    None => (Some(prior), Event::Predicted),
                    Some(z) => {
                        let nu = z - prior.x;
                        let s_var = prior.p + c.r_deg2;
                        match self.gate.judge(&c.gate, nu, s_var) {
                            Verdict::Pass => {
                                let k = prior.p / s_var;
                                let post = RwState {
                                    x: prior.x + k * nu,
                                    p: (1.0 - k) * prior.p,
                                    t_s,
                                };
                                (Some(post), Event::Update)
                            }
                            Verdict::Reject => (Some(prior), Event::Rejected),
                            Verdict::Reinit => (Some(init(z)), Event::Reinit),
                        }
                    }
                }
            }
        };
        self.state = state;
        self.stats.count(event);
        Ok(Step {
            value: state.map(|s| s.x),
            variance: state.map(|s| s.p),
            event,
        })
    }

    /// Forget the state; the next measurement initialises it.
    pub fn reset(&mut self) {
        self.state = None;
        self.gate.in_a_row = 0;
    }

    pub fn stats(&self) -> FilterStats {
        self.stats
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct CvState {
    /// Angle (deg) and rate (deg/s).
    x: [f64; 2],
    /// Covariance, symmetric.
    p: [[f64; 2]; 2],
    t_s: f64,
}

/// The constant-velocity Kalman filter.
#[derive(Debug, Clone, PartialEq)]
pub struct KalmanCv {
    params: KalmanCvParams,
    state: Option<CvState>,
    gate: GateState,
    stats: FilterStats,
}

impl KalmanCv {
    pub fn new(params: KalmanCvParams) -> Self {
        Self {
            params,
            state: None,
            gate: GateState { in_a_row: 0 },
            stats: FilterStats::default(),
        }
    }

    fn init(&self, z: f64, t_s: f64) -> CvState {
        let c = self.params.config();
        let v0 = 2.0 * c.r_deg2 / (c.nominal_dt_s * c.nominal_dt_s);
        CvState {
            x: [z, 0.0],
            p: [[c.r_deg2, 0.0], [0.0, v0]],
            t_s,
        }
    }

    /// `F x`, `F P F^T + Q(dt)`.
    fn predict(&self, s: &CvState, dt: f64, t_s: f64) -> CvState {
        let q = self.params.config().sigma_a_deg_s2.powi(2);
        let [[p00, p01], [_, p11]] = s.p;
        let (dt2, dt3, dt4) = (dt * dt, dt * dt * dt, dt * dt * dt * dt);
        let n00 = p00 + 2.0 * dt * p01 + dt2 * p11 + q * dt4 / 4.0;
        let n01 = p01 + dt * p11 + q * dt3 / 2.0;
        let n11 = p11 + q * dt2;
        CvState {
            x: [s.x[0] + dt * s.x[1], s.x[1]],
            p: [[n00, n01], [n01, n11]],
            t_s,
        }
    }

    /// Take the measurement `z` (degrees, `None` when the frame is missing) at `t_s`.
    pub fn process(&mut self, t_s: f64, z: Option<f64>) -> Result<Step> {
        let dt = input(t_s, z, self.state.map(|s| s.t_s))?;
        let (state, event) = match (self.state, z) {
            (None, None) => (None, Event::Idle),
            (None, Some(z)) => (Some(self.init(z, t_s)), Event::Init),
            (Some(s), z) => {
                let prior = self.predict(&s, dt, t_s);
                match z {
                    None => (Some(prior), Event::Predicted),
                    Some(z) => {
                        let c = *self.params.config();
                        let nu = z - prior.x[0];
                        let [[p00, p01], [_, p11]] = prior.p;
                        let s_var = p00 + c.r_deg2;
                        match self.gate.judge(&c.gate, nu, s_var) {
                            Verdict::Pass => {
                                let (k0, k1) = (p00 / s_var, p01 / s_var);
                                let post = CvState {
                                    x: [prior.x[0] + k0 * nu, prior.x[1] + k1 * nu],
                                    // (I - K H) P, written out symmetric.
                                    p: [
                                        [(1.0 - k0) * p00, (1.0 - k0) * p01],
                                        [(1.0 - k0) * p01, p11 - k1 * p01],
                                    ],
                                    t_s,
                                };
                                (Some(post), Event::Update)
                            }
                            Verdict::Reject => (Some(prior), Event::Rejected),
                            Verdict::Reinit => (Some(self.init(z, t_s)), Event::Reinit),
                        }
                    }
                }
            }
        };
        self.state = state;
        self.stats.count(event);
        Ok(Step {
            value: state.map(|s| s.x[0]),
            variance: state.map(|s| s.p[0][0]),
            event,
        })
    }

    /// The rate estimate, deg/s.
    pub fn rate(&self) -> Option<f64> {
        self.state.map(|s| s.x[1])
    }

    /// Forget the state; the next measurement initialises it.
    pub fn reset(&mut self) {
        self.state = None;
        self.gate.in_a_row = 0;
    }

    pub fn stats(&self) -> FilterStats {
        self.stats
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct EuroState {
    /// Filtered value.
    x: f64,
    /// Filtered derivative, per second.
    dx: f64,
    /// The last raw measurement and its time.
    raw: f64,
    t_s: f64,
}

/// The 1-euro filter: a first-order low-pass whose cutoff rises with the filtered speed,
/// `min_cutoff + beta |dx|`; the speed is the raw samples' difference quotient, itself
/// low-passed at `d_cutoff` (as in the authors' reference code).
#[derive(Debug, Clone, PartialEq)]
pub struct OneEuro {
    params: OneEuroParams,
    state: Option<EuroState>,
    stats: FilterStats,
}

impl OneEuro {
    pub fn new(params: OneEuroParams) -> Self {
        Self {
            params,
            state: None,
            stats: FilterStats::default(),
        }
    }

    /// Take the measurement `z` (`None` when the frame is missing: the output holds) at
    /// `t_s`. A measurement at the same time as the previous one changes nothing.
    pub fn process(&mut self, t_s: f64, z: Option<f64>) -> Result<Step> {
        let c = *self.params.config();
        let dt = input(t_s, z, self.state.map(|s| s.t_s))?;
        let (state, event) = match (self.state, z) {
            (None, None) => (None, Event::Idle),
            (None, Some(z)) => (
                Some(EuroState {
                    x: z,
                    dx: 0.0,
                    raw: z,
                    t_s,
                }),
                Event::Init,
            ),
            // Holding: the time of the last measurement stays, so the next derivative spans
            // the gap.
            (Some(s), None) => (Some(s), Event::Predicted),
            (Some(s), Some(_)) if dt == 0.0 => (Some(s), Event::Update),
            (Some(s), Some(z)) => {
                let d = (z - s.raw) / dt;
                let dx = s.dx + low_pass_alpha(c.d_cutoff_hz, dt) * (d - s.dx);
                let cutoff = c.min_cutoff_hz + c.beta * dx.abs();
                let x = s.x + low_pass_alpha(cutoff, dt) * (z - s.x);
                (Some(EuroState { x, dx, raw: z, t_s }), Event::Update)
            }
        };
        self.state = state;
        self.stats.count(event);
        Ok(Step {
            value: state.map(|s| s.x),
            variance: None,
            event,
        })
    }

    /// Forget the state; the next measurement initialises it.
    pub fn reset(&mut self) {
        self.state = None;
    }

    pub fn stats(&self) -> FilterStats {
        self.stats
    }
}

/// No filtering: each measurement is the output; a missing one holds the last.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Passthrough {
    last: Option<(f64, f64)>,
    stats: FilterStats,
}

impl Passthrough {
    /// Pass `z` through (holding the last on `None`), checking the input like the others.
    pub fn process(&mut self, t_s: f64, z: Option<f64>) -> Result<Step> {
        input(t_s, z, self.last.map(|l| l.0))?;
        let event = match z {
            Some(v) => {
                self.last = Some((t_s, v));
                Event::Passed
            }
            None if self.last.is_some() => Event::Predicted,
            None => Event::Idle,
        };
        self.stats.count(event);
        Ok(Step {
            value: self.last.map(|l| l.1),
            variance: None,
            event,
        })
    }

    pub fn reset(&mut self) {
        self.last = None;
    }

    pub fn stats(&self) -> FilterStats {
        self.stats
    }
}

/// Which filter a pipeline runs (`--filter kalman|kalman-cv|one-euro|none`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FilterKind {
    /// Random-walk Kalman.
    #[default]
    Kalman,
    /// Constant-velocity Kalman.
    KalmanCv,
    OneEuro,
    None,
}

impl FilterKind {
    /// Every kind, in the order of the CLI's help.
    pub const ALL: [FilterKind; 4] = [Self::Kalman, Self::KalmanCv, Self::OneEuro, Self::None];

    /// The name used on the command line and in configuration files.
    pub fn name(self) -> &'static str {
        match self {
            Self::Kalman => "kalman",
            Self::KalmanCv => "kalman-cv",
            Self::OneEuro => "one-euro",
            Self::None => "none",
        }
    }
}

impl std::str::FromStr for FilterKind {
    type Err = FilterError;

    fn from_str(s: &str) -> Result<Self> {
        Self::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| FilterError::UnknownKind { name: s.into() })
    }
}

/// A filter configuration: the kind and the settings of each (defaults for those not given).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FilterConfig {
    pub kind: FilterKind,
    pub kalman: KalmanRwConfig,
    pub kalman_cv: KalmanCvConfig,
    pub one_euro: OneEuroConfig,
}

/// One of the filters, chosen by configuration.
#[derive(Debug, Clone, PartialEq)]
pub enum Filter {
    Kalman(KalmanRw),
    KalmanCv(KalmanCv),
    OneEuro(OneEuro),
    None(Passthrough),
}

impl Filter {
    /// The filter `config.kind` names, its settings validated.
    pub fn new(config: &FilterConfig) -> Result<Self> {
        Ok(match config.kind {
            FilterKind::Kalman => Self::Kalman(KalmanRw::new(config.kalman.validate()?)),
            FilterKind::KalmanCv => Self::KalmanCv(KalmanCv::new(config.kalman_cv.validate()?)),
            FilterKind::OneEuro => Self::OneEuro(OneEuro::new(config.one_euro.validate()?)),
            FilterKind::None => Self::None(Passthrough::default()),
        })
    }

    pub fn kind(&self) -> FilterKind {
        match self {
            Self::Kalman(_) => FilterKind::Kalman,
            Self::KalmanCv(_) => FilterKind::KalmanCv,
            Self::OneEuro(_) => FilterKind::OneEuro,
            Self::None(_) => FilterKind::None,
        }
    }

    /// Take the measurement `z` (`None` for a missing frame) at `t_s` seconds.
    pub fn process(&mut self, t_s: f64, z: Option<f64>) -> Result<Step> {
        match self {
            Self::Kalman(f) => f.process(t_s, z),
            Self::KalmanCv(f) => f.process(t_s, z),
            Self::OneEuro(f) => f.process(t_s, z),
            Self::None(f) => f.process(t_s, z),
        }
    }

    /// Forget the state (e.g. when the hand comes back).
    pub fn reset(&mut self) {
        match self {
            Self::Kalman(f) => f.reset(),
            Self::KalmanCv(f) => f.reset(),
            Self::OneEuro(f) => f.reset(),
            Self::None(f) => f.reset(),
        }
    }

    pub fn stats(&self) -> FilterStats {
        match self {
            Self::Kalman(f) => f.stats(),
            Self::KalmanCv(f) => f.stats(),
            Self::OneEuro(f) => f.stats(),
            Self::None(f) => f.stats(),
        }
    }
}

#[cfg(test)]
mod tests;
