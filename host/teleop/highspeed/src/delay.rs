//! The CNN's inference time as a random delay (`docs/teleop/highspeed.md` section 3.4): the
//! high-speed hand paper measured 5 x 100 inferences on its i7-8550U at a mean of 7.03 ms, a
//! standard deviation of 1.46 ms, a maximum of 24.6 ms and a minimum of 3.75 ms (Sec. 4.1.2).
//! The paper gives no distribution; the fitted model (*assumption*) is a mixture: with
//! probability 0.998 a gamma of shape 14.06 and scale 0.356 ms shifted by 2.0 ms, otherwise an
//! outlier uniform in 15-25 ms (the 24.6 ms maximum). Its mean is 7.03 ms and its standard
//! deviation 1.46 ms; the median of the minimum of 500 draws is about 3.9 ms.

use inhand_rng::Rng;
use serde::{Deserialize, Serialize};

/// Errors of the delay model's parameters.
#[derive(Debug, thiserror::Error)]
#[error("CNN delay model: {field} = {value}: {reason}")]
pub struct DelayError {
    pub field: &'static str,
    pub value: f64,
    pub reason: &'static str,
}

/// The parameters of the mixture.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct DelayConfig {
    /// Probability of the gamma component.
    pub p_main: f64,
    pub shift_ms: f64,
    pub shape: f64,
    pub scale_ms: f64,
    /// Range of the outlier component, milliseconds.
    pub outlier_ms: [f64; 2],
}

impl DelayConfig {
    /// The fit to the paper's measurements.
    pub fn paper() -> DelayConfig {
        DelayConfig {
            p_main: 0.998,
            shift_ms: 2.0,
            shape: 14.06,
            scale_ms: 0.356,
            outlier_ms: [15.0, 25.0],
        }
    }

    /// Check into a model.
    pub fn validate(self) -> Result<DelayModel, DelayError> {
        let bad = |field, value, reason| {
            Err(DelayError {
                field,
                value,
                reason,
            })
        };
        if !(self.p_main.is_finite() && (0.0..=1.0).contains(&self.p_main)) {
            return bad("p_main", self.p_main, "must be in [0, 1]");
        }
        if !(self.shift_ms.is_finite() && self.shift_ms >= 0.0) {
            return bad("shift_ms", self.shift_ms, "must be finite and >= 0");
        }
        if !(self.shape.is_finite() && self.shape >= 1.0) {
            return bad("shape", self.shape, "must be finite and >= 1");
        }
        if !(self.scale_ms.is_finite() && self.scale_ms > 0.0) {
            return bad("scale_ms", self.scale_ms, "must be finite and > 0");
        }
        let [lo, hi] = self.outlier_ms;
        if !(lo.is_finite() && hi.is_finite() && 0.0 <= lo && lo <= hi) {
            return bad("outlier_ms", lo, "must be finite with 0 <= lo <= hi");
        }
        Ok(DelayModel { config: self })
    }
}

/// A checked delay model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DelayModel {
    config: DelayConfig,
}

impl DelayModel {
    /// The paper's fit.
    pub fn paper() -> DelayModel {
        DelayModel {
            config: DelayConfig::paper(),
        }
    }

    pub fn config(&self) -> &DelayConfig {
        &self.config
    }

    /// The mixture's mean, milliseconds (closed form).
    pub fn mean_ms(&self) -> f64 {
        let c = &self.config;
        let [lo, hi] = c.outlier_ms;
        c.p_main * (c.shift_ms + c.shape * c.scale_ms) + (1.0 - c.p_main) * (lo + hi) / 2.0
    }

    /// The mixture's standard deviation, milliseconds (closed form).
    pub fn sd_ms(&self) -> f64 {
        let c = &self.config;
        let [lo, hi] = c.outlier_ms;
        let m1 = c.shift_ms + c.shape * c.scale_ms;
        let v1 = c.shape * c.scale_ms * c.scale_ms;
        let m2 = (lo + hi) / 2.0;
        let v2 = (hi - lo).powi(2) / 12.0;
        let second = c.p_main * (v1 + m1 * m1) + (1.0 - c.p_main) * (v2 + m2 * m2);
        (second - self.mean_ms().powi(2)).max(0.0).sqrt()
    }

    /// One delay, milliseconds.
    pub fn sample_ms(&self, rng: &mut Rng) -> f64 {
        let c = &self.config;
        if rng.f64() < c.p_main {
            c.shift_ms + c.scale_ms * gamma(c.shape, rng)
        } else {
            let [lo, hi] = c.outlier_ms;
            lo + (hi - lo) * rng.f64()
        }
    }
}

/// A standard normal deviate (Box-Muller).
fn normal(rng: &mut Rng) -> f64 {
    let u1 = 1.0 - rng.f64();
    let u2 = rng.f64();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// A gamma deviate of shape `k >= 1` and unit scale (Marsaglia and Tsang, 2000).
fn gamma(k: f64, rng: &mut Rng) -> f64 {
    let d = k - 1.0 / 3.0;
    let c = 1.0 / (9.0 * d).sqrt();
    loop {
        let x = normal(rng);
        let v = (1.0 + c * x).powi(3);
        if v <= 0.0 {
            continue;
        }
        let u = 1.0 - rng.f64();
        if u.ln() < 0.5 * x * x + d - d * v + d * v.ln() {
            return d * v;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fit_reproduces_the_papers_mean_and_spread() {
        let m = DelayModel::paper();
        assert!((m.mean_ms() - 7.03).abs() < 0.01, "{}", m.mean_ms());
        assert!((m.sd_ms() - 1.46).abs() < 0.01, "{}", m.sd_ms());
        let mut rng = Rng::new(11);
        let n = 1_000_000;
        let (mut s, mut s2, mut max) = (0.0, 0.0, 0.0f64);
        for _ in 0..n {
            let d = m.sample_ms(&mut rng);
            s += d;
            s2 += d * d;
            max = max.max(d);
        }
        let mean = s / n as f64;
        let sd = (s2 / n as f64 - mean * mean).sqrt();
        assert!((mean - 7.03).abs() < 0.05, "{mean}");
        assert!((sd - 1.46).abs() < 0.05, "{sd}");
        assert!(max > 15.0 && max <= 25.0, "{max}");
        // The minimum of 500 draws (the paper's 5 x 100): median about 3.9 ms.
        let mut mins: Vec<f64> = (0..201)
            .map(|_| {
                (0..500)
                    .map(|_| m.sample_ms(&mut rng))
                    .fold(f64::INFINITY, f64::min)
            })
            .collect();
        mins.sort_by(f64::total_cmp);
        assert!((mins[100] - 3.9).abs() < 0.3, "{}", mins[100]);
    }

    #[test]
    fn bad_parameters_are_refused() {
        let mut c = DelayConfig::paper();
        c.shape = 0.5;
        assert!(
            c.validate()
                .unwrap_err()
                .to_string()
                .contains("shape = 0.5")
        );
        let mut c = DelayConfig::paper();
        c.p_main = f64::NAN;
        assert!(c.validate().is_err());
        let mut c = DelayConfig::paper();
        c.outlier_ms = [30.0, 20.0];
        assert!(c.validate().is_err());
        assert_eq!(
            DelayConfig::paper().validate().unwrap(),
            DelayModel::paper()
        );
    }
}
