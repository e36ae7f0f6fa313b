use nalgebra::{Matrix2, RowVector2, Vector2};
use proptest::prelude::*;

use super::*;

const DT: f64 = NOMINAL_DT_S;

fn rw(q: f64, r: f64) -> KalmanRw {
    KalmanRw::new(
        KalmanRwConfig {
            q_deg2: q,
            r_deg2: r,
            ..KalmanRwConfig::default()
        }
        .validate()
        .unwrap(),
    )
}

fn cv() -> KalmanCv {
    KalmanCv::new(KalmanCvConfig::default().validate().unwrap())
}

#[test]
fn default_random_walk_gain_is_three_quarters() {
    let s = KalmanRwConfig::default().validate().unwrap().steady_state();
    assert_eq!(s.prior_var, 48.0);
    assert_eq!(s.gain, 0.75);
    assert_eq!(s.posterior_var, 12.0);
    assert!((s.lag_frames - 1.0 / 3.0).abs() < 1e-15);
    assert_eq!(s.noise_ratio, 0.6);
    // The filter gets there: P after many updates at the nominal period.
    let mut f = rw(36.0, 16.0);
    let mut last = None;
    for k in 0..100 {
        last = Some(f.process(k as f64 * DT, Some(10.0)).unwrap());
    }
    let last = last.unwrap();
    assert!((last.variance.unwrap() - 12.0).abs() < 1e-12);
}

#[test]
fn gate_rejects_outliers_and_reinitialises_on_the_third() {
    let mut f = rw(36.0, 16.0);
    for k in 0..50 {
        f.process(k as f64 * DT, Some(20.0)).unwrap();
    }
    let t = |k: usize| (50 + k) as f64 * DT;
    // Steady S = 48 + 16 = 64: the gate is 5 * 8 = 40 deg.
    let pass = f.process(t(0), Some(20.0 + 39.0)).unwrap();
    assert_eq!(pass.event, Event::Update);
    let back = f.process(t(1), Some(20.0)).unwrap();
    assert_eq!(back.event, Event::Update);
    for _ in 0..40 {
        f.process(t(2), Some(20.0)).unwrap();
    }
    let before = f.process(t(2), Some(20.0)).unwrap().value.unwrap();
    let one = f.process(t(3), Some(120.0)).unwrap();
    assert_eq!(one.event, Event::Rejected);
    assert_eq!(one.value, Some(before));
    let two = f.process(t(4), Some(121.0)).unwrap();
    assert_eq!(two.event, Event::Rejected);
    assert!(two.variance.unwrap() > one.variance.unwrap());
    let three = f.process(t(5), Some(122.0)).unwrap();
    assert_eq!(three.event, Event::Reinit);
    assert_eq!(three.value, Some(122.0));
    assert_eq!(three.variance, Some(16.0));
    let stats = f.stats();
    assert_eq!((stats.rejected, stats.reinits), (2, 1));
    // A rejection followed by a good measurement starts the count again.
    let mut f = rw(36.0, 16.0);
    for k in 0..50 {
        f.process(k as f64 * DT, Some(0.0)).unwrap();
    }
    let mut k = 50;
    let mut next = |z| {
        k += 1;
        f.process(k as f64 * DT, Some(z)).unwrap().event
    };
    for _ in 0..4 {
        assert_eq!(next(500.0), Event::Rejected);
        assert_eq!(next(500.0), Event::Rejected);
        assert_eq!(next(0.0), Event::Update);
    }
}

#[test]
fn missing_frames_predict_only_and_dt_comes_from_the_timestamps() {
    let mut f = rw(36.0, 16.0);
    for k in 0..100 {
        f.process(k as f64 * DT, Some(5.0)).unwrap();
    }
    let p0 = f.process(100.0 * DT, Some(5.0)).unwrap().variance.unwrap();
    let a = f.process(101.0 * DT, None).unwrap();
    assert_eq!(a.event, Event::Predicted);
    assert_eq!(a.value, Some(5.0));
    assert!((a.variance.unwrap() - (p0 + 36.0)).abs() < 1e-9);
    let b = f.process(103.0 * DT, None).unwrap();
    assert!((b.variance.unwrap() - (p0 + 3.0 * 36.0)).abs() < 1e-9);
    // After the gap the gain is higher than steady: P^- / (P^- + R) with the grown P.
    let p_prior = p0 + 4.0 * 36.0;
    let c = f.process(104.0 * DT, Some(9.0)).unwrap();
    let k = p_prior / (p_prior + 16.0);
    assert!((c.value.unwrap() - (5.0 + k * 4.0)).abs() < 1e-9);
    assert_eq!(f.stats().predicted, 2);
}

#[test]
fn bad_inputs_are_refused_and_leave_the_state() {
    let mut f = Filter::new(&FilterConfig::default()).unwrap();
    assert_eq!(f.process(0.0, None).unwrap().event, Event::Idle);
    assert_eq!(f.process(1.0, Some(3.0)).unwrap().event, Event::Init);
    let err = f.process(0.5, Some(3.0)).unwrap_err();
    assert_eq!(
        err,
        FilterError::TimeWentBack {
            t_s: 0.5,
            last_s: 1.0
        }
    );
    let err = f.process(2.0, Some(f64::NAN)).unwrap_err().to_string();
    assert!(err.contains("measurement = NaN"), "{err}");
    let err = f.process(f64::INFINITY, Some(1.0)).unwrap_err().to_string();
    assert!(err.contains("t_s = inf"), "{err}");
    let next = f.process(1.0 + DT, Some(3.0)).unwrap();
    assert_eq!(next.event, Event::Update);
    f.reset();
    assert_eq!(f.process(0.0, Some(7.0)).unwrap().event, Event::Init);
}

#[test]
fn configs_are_checked_naming_the_field() {
    let err = KalmanRwConfig {
        q_deg2: 0.0,
        ..Default::default()
    }
    .validate()
    .unwrap_err()
    .to_string();
    assert!(err.contains("kalman.q_deg2 = 0"), "{err}");
    let err = KalmanCvConfig {
        gate: GateConfig {
            sigmas: 5.0,
            reinit_after: 0,
        },
        ..Default::default()
    }
    .validate()
    .unwrap_err()
    .to_string();
    assert!(err.contains("gate.reinit_after"), "{err}");
    let err = OneEuroConfig {
        beta: -1.0,
        ..Default::default()
    }
    .validate()
    .unwrap_err()
    .to_string();
    assert!(err.contains("one_euro.beta = -1"), "{err}");
    let cfg = FilterConfig {
        kind: FilterKind::OneEuro,
        one_euro: OneEuroConfig {
            d_cutoff_hz: f64::NAN,
            ..Default::default()
        },
        ..Default::default()
    };
    assert!(Filter::new(&cfg).is_err());
}

#[test]
fn kinds_by_name_and_from_toml() {
    for k in FilterKind::ALL {
        assert_eq!(k.name().parse::<FilterKind>().unwrap(), k);
        let cfg = FilterConfig {
            kind: k,
            ..Default::default()
        };
        assert_eq!(Filter::new(&cfg).unwrap().kind(), k);
    }
    let err = "kalman-rw".parse::<FilterKind>().unwrap_err().to_string();
    assert!(
        err.contains("\"kalman-rw\"") && err.contains("one-euro"),
        "{err}"
    );
    let cfg: FilterConfig =
        toml::from_str("kind = \"kalman-cv\"\n[kalman_cv]\nsigma_a_deg_s2 = 1000.0\n").unwrap();
    assert_eq!(cfg.kind, FilterKind::KalmanCv);
    assert_eq!(cfg.kalman_cv.sigma_a_deg_s2, 1000.0);
    assert_eq!(cfg.kalman_cv.r_deg2, 16.0);
    assert!(toml::from_str::<FilterConfig>("kind = \"kalman\"\nq = 1\n").is_err());
}

#[test]
fn constant_velocity_follows_a_ramp_without_lag_and_random_walk_lags_by_its_formula() {
    let slope = 2.0; // deg per frame, 48 deg/s
    let mut c = cv();
    let mut r = rw(36.0, 16.0);
    let (mut ec, mut er) = (0.0, 0.0);
    for k in 0..400 {
        let t = k as f64 * DT;
        let z = slope * k as f64;
        ec = z - c.process(t, Some(z)).unwrap().value.unwrap();
        er = z - r.process(t, Some(z)).unwrap().value.unwrap();
    }
    assert!(ec.abs() < 1e-6, "{ec}");
    assert!((c.rate().unwrap() - slope / DT).abs() < 1e-6);
    // The random walk trails by lag_frames * slope.
    let lag = rw_steady_state(36.0, 16.0).lag_frames;
    assert!((er - lag * slope).abs() < 1e-9, "{er}");
}

/// Lag against jitter for the random walk across Q (R = 16): a ramp gives the lag, a noisy
/// hold the jitter; both follow the steady-state formulas, and one trades for the other.
#[test]
fn lag_against_jitter_across_q() {
    let qs = [1.0, 4.0, 16.0, 36.0, 144.0, 576.0];
    let mut rows = Vec::new();
    for &q in &qs {
        let ss = rw_steady_state(q, 16.0);
        let mut f = rw(q, 16.0);
        let mut err = 0.0;
        for k in 0..2000 {
            let z = 0.5 * k as f64;
            err = z - f.process(k as f64 * DT, Some(z)).unwrap().value.unwrap();
        }
        let lag_frames = err / 0.5;
        let mut f = rw(q, 16.0);
        let mut rng = inhand_rng::Rng::new(7);
        let n = 40_000;
        let (mut s_in, mut s_out) = (0.0, 0.0);
        for k in 0..n {
            let z = 4.0 * f64::from(rng.normal());
            let y = f.process(k as f64 * DT, Some(z)).unwrap().value.unwrap();
            if k >= 200 {
                s_in += z * z;
                s_out += y * y;
            }
        }
        let ratio = s_out / s_in;
        assert!(
            (lag_frames - ss.lag_frames).abs() < 1e-6,
            "q {q}: {lag_frames}"
        );
        assert!(
            (ratio - ss.noise_ratio).abs() < 0.05 * ss.noise_ratio,
            "q {q}: {ratio} vs {}",
            ss.noise_ratio
        );
        rows.push((lag_frames, ratio));
    }
    for w in rows.windows(2) {
        assert!(w[1].0 < w[0].0, "lag falls as Q grows: {rows:?}");
        assert!(w[1].1 > w[0].1, "jitter rises as Q grows: {rows:?}");
    }
}

#[test]
fn one_euro_speeds_up_on_fast_motion() {
    let fast = |beta| {
        let mut f = OneEuro::new(
            OneEuroConfig {
                beta,
                ..Default::default()
            }
            .validate()
            .unwrap(),
        );
        let mut e = 0.0;
        for k in 0..48 {
            let z = 10.0 * k as f64; // 240 deg/s
            e = z - f.process(k as f64 * DT, Some(z)).unwrap().value.unwrap();
        }
        e
    };
    assert!(
        fast(0.007) < 0.5 * fast(0.0),
        "{} {}",
        fast(0.007),
        fast(0.0)
    );
    // Missing frames hold the value.
    let mut f = OneEuro::new(OneEuroConfig::default().validate().unwrap());
    f.process(0.0, Some(1.0)).unwrap();
    let held = f.process(DT, None).unwrap();
    assert_eq!((held.value, held.event), (Some(1.0), Event::Predicted));
}

#[test]
fn passthrough_passes_and_holds() {
    let mut f = Filter::new(&FilterConfig {
        kind: FilterKind::None,
        ..Default::default()
    })
    .unwrap();
    assert_eq!(f.process(0.0, None).unwrap().value, None);
    assert_eq!(f.process(0.1, Some(4.0)).unwrap().value, Some(4.0));
    let held = f.process(0.2, None).unwrap();
    assert_eq!((held.value, held.event), (Some(4.0), Event::Predicted));
}

/// The constant-velocity filter written with nalgebra matrices, the plain reference.
struct CvReference {
    x: Vector2<f64>,
    p: Matrix2<f64>,
    t: f64,
}

impl CvReference {
    fn step(&mut self, t: f64, z: Option<f64>, sigma_a: f64, r: f64) -> f64 {
        let dt = t - self.t;
        self.t = t;
        let f = Matrix2::new(1.0, dt, 0.0, 1.0);
        let g = Vector2::new(dt * dt / 2.0, dt);
        let q = g * g.transpose() * sigma_a * sigma_a;
        self.x = f * self.x;
        self.p = f * self.p * f.transpose() + q;
        if let Some(z) = z {
            let h = RowVector2::new(1.0, 0.0);
            let s = (h * self.p * h.transpose())[0] + r;
            let k = self.p * h.transpose() / s;
            self.x += k * (z - (h * self.x)[0]);
            self.p = (Matrix2::identity() - k * h) * self.p;
        }
        self.x[0]
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, rng_seed: proptest::test_runner::RngSeed::Fixed(12), ..ProptestConfig::default() })]

    /// The closed form solves the Riccati equation P^- = (1 - K) P^- + Q, and the filter's
    /// variance converges to it.
    #[test]
    fn random_walk_steady_state_is_the_riccati_root(q in 0.01f64..1000.0, r in 0.01f64..1000.0) {
        let s = rw_steady_state(q, r);
        let riccati = s.prior_var * r / (s.prior_var + r) + q;
        prop_assert!((riccati - s.prior_var).abs() <= 1e-9 * s.prior_var);
        prop_assert!((s.posterior_var - s.gain * r).abs() <= 1e-9 * s.posterior_var);
        let mut f = rw(q, r);
        let mut p = 0.0;
        for k in 0..2000 {
            p = f.process(k as f64 * DT, Some(1.0)).unwrap().variance.unwrap();
        }
        prop_assert!((p - s.posterior_var).abs() <= 1e-6 * s.posterior_var, "{p} vs {}", s.posterior_var);
    }

    /// The constant-velocity filter against the matrix form, with random gaps and
    /// measurements (inside the gate).
    #[test]
    fn constant_velocity_matches_the_matrix_form(
        steps in prop::collection::vec((0.001f64..0.2, -5.0f64..5.0, any::<bool>()), 1..60),
    ) {
        let c = KalmanCvConfig::default();
        let mut f = cv();
        f.process(0.0, Some(0.0)).unwrap();
        let v0 = 2.0 * c.r_deg2 / (c.nominal_dt_s * c.nominal_dt_s);
        let mut reference = CvReference {
            x: Vector2::zeros(),
            p: Matrix2::new(c.r_deg2, 0.0, 0.0, v0),
            t: 0.0,
        };
        let mut t = 0.0;
        for (dt, z, present) in steps {
            t += dt;
            let z = present.then_some(z);
            let got = f.process(t, z).unwrap();
            prop_assert_ne!(got.event, Event::Rejected);
            let want = reference.step(t, z, c.sigma_a_deg_s2, c.r_deg2);
            prop_assert!((got.value.unwrap() - want).abs() < 1e-9 * (1.0 + want.abs()));
            prop_assert!((got.variance.unwrap() - reference.p[(0, 0)]).abs() < 1e-9 * reference.p[(0, 0)]);
        }
    }

    /// With beta = 0 the 1-euro filter is the first-order low-pass y += a (x - y),
    /// a = 1 / (1 + tau / dt), tau = 1 / (2 pi min_cutoff), for any time steps.
    #[test]
    fn one_euro_without_beta_is_a_first_order_low_pass(
        cutoff in 0.1f64..20.0,
        steps in prop::collection::vec((0.001f64..0.2, -90.0f64..90.0), 1..80),
    ) {
        let mut f = OneEuro::new(
            OneEuroConfig { min_cutoff_hz: cutoff, beta: 0.0, d_cutoff_hz: 1.0 }.validate().unwrap(),
        );
        let mut y = f.process(0.0, Some(0.0)).unwrap().value.unwrap();
        let mut t = 0.0;
        for (dt, x) in steps {
            t += dt;
            let tau = 1.0 / (2.0 * std::f64::consts::PI * cutoff);
            let a = 1.0 / (1.0 + tau / dt);
            let got = f.process(t, Some(x)).unwrap().value.unwrap();
            y += a * (x - y);
            prop_assert!((got - y).abs() < 1e-9, "{got} vs {y}");
        }
    }
}
