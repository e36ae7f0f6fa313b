//! Error, lag and latency metrics of a teleoperation run (`docs/teleop/core.md` section 7).
//!
//! The error metrics are those of the MediaPipe-to-uHand paper (Sec. 5.2, Table 3) for a
//! predicted series `p` (the robot) against a reference `y` (the human), with `e = p - y`
//! in degrees: MSE = mean(e^2), RMSE = sqrt(MSE), MAE = mean(|e|) and
//! MAPE = 100 mean(|e| / |y|) over the samples with `|y| >= 1 deg` only (the paper reports no
//! MAPE for the wrist and the little finger, "not applicable due to low reference angles"); the
//! skipped samples are counted and MAPE is `None` when every sample is skipped.
//!
//! Lag is the shift that maximises the normalised cross-correlation of the two series
//! within a window, refined below a sample by a parabola through the peak and its two
//! neighbours. Latency statistics give the median, the 99th percentile (linear
//! interpolation between order statistics) and a histogram.

use serde::Serialize;

/// Why a metric could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MetricsError {
    #[error("no samples")]
    Empty,
    #[error("the series differ in length: {predicted} predicted, {reference} reference")]
    LengthMismatch { predicted: usize, reference: usize },
    #[error("{series}[{index}] = {value} is not finite")]
    NotFinite {
        series: &'static str,
        index: usize,
        value: f64,
    },
    #[error("{field} = {value}: {reason}")]
    BadArgument {
        field: &'static str,
        value: f64,
        reason: &'static str,
    },
    #[error("lag window of {max_shift} samples is too wide for {len} samples (at most half)")]
    WindowTooWide { max_shift: usize, len: usize },
    #[error("a series is constant over every shift of the window: no correlation peak")]
    NoCorrelation,
    #[error("histogram of width {width} over [{min}, {max}] needs more than {limit} bins")]
    TooManyBins {
        width: f64,
        min: f64,
        max: f64,
        limit: usize,
    },
}

pub type Result<T, E = MetricsError> = std::result::Result<T, E>;

/// The smallest |reference| (degrees) a sample needs to count in MAPE.
pub const MAPE_MIN_REFERENCE_DEG: f64 = 1.0;

fn check(series: &'static str, v: &[f64]) -> Result<()> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(index) => Err(MetricsError::NotFinite {
            series,
            index,
            value: v[index],
        }),
        None => Ok(()),
    }
}

/// The errors `predicted - reference`, both checked finite, equal in length and non-empty.
fn errors_of(predicted: &[f64], reference: &[f64]) -> Result<Vec<f64>> {
    if predicted.len() != reference.len() {
        return Err(MetricsError::LengthMismatch {
            predicted: predicted.len(),
            reference: reference.len(),
        });
    }
    if predicted.is_empty() {
        return Err(MetricsError::Empty);
    }
    check("predicted", predicted)?;
    check("reference", reference)?;
    Ok(predicted
        .iter()
        .zip(reference)
        .map(|(p, y)| p - y)
        .collect())
}

fn mean(v: impl ExactSizeIterator<Item = f64>) -> f64 {
    let n = v.len() as f64;
    v.sum::<f64>() / n
}

/// Mean squared error, deg^2.
pub fn mse(predicted: &[f64], reference: &[f64]) -> Result<f64> {
    let e = errors_of(predicted, reference)?;
    Ok(mean(e.iter().map(|e| e * e)))
}

/// Root mean squared error, degrees.
pub fn rmse(predicted: &[f64], reference: &[f64]) -> Result<f64> {
    mse(predicted, reference).map(f64::sqrt)
}

/// Mean absolute error, degrees.
pub fn mae(predicted: &[f64], reference: &[f64]) -> Result<f64> {
    let e = errors_of(predicted, reference)?;
    Ok(mean(e.iter().map(|e| e.abs())))
}

/// MAPE and how many samples it skipped.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Mape {
    /// Percent; `None` when every sample was skipped.
    pub value: Option<f64>,
    /// Samples with `|reference| >= min_reference`.
    pub used: usize,
    /// Samples with `|reference| < min_reference`.
    pub skipped: usize,
}

/// `100 mean(|e| / |y|)` over the samples with `|y| >= min_reference` (the paper's rule
/// uses [`MAPE_MIN_REFERENCE_DEG`]); `min_reference` must be positive and finite.
pub fn mape(predicted: &[f64], reference: &[f64], min_reference: f64) -> Result<Mape> {
    if !(min_reference.is_finite() && min_reference > 0.0) {
        return Err(MetricsError::BadArgument {
            field: "min_reference",
            value: min_reference,
            reason: "must be positive and finite",
        });
    }
    let e = errors_of(predicted, reference)?;
    let (mut sum, mut used) = (0.0, 0usize);
    for (e, y) in e.iter().zip(reference) {
        if y.abs() >= min_reference {
            sum += e.abs() / y.abs();
            used += 1;
        }
    }
    Ok(Mape {
        value: (used > 0).then(|| 100.0 * sum / used as f64),
        used,
        skipped: e.len() - used,
    })
}

/// The paper's four metrics of one channel, as `inhand teleop ... --json` prints them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ErrorMetrics {
    /// deg^2.
    pub mse: f64,
    pub rmse_deg: f64,
    pub mae_deg: f64,
    /// Percent, `None` when every reference sample is under 1 deg.
    pub mape: Option<f64>,
    /// Samples MAPE skipped (|reference| < 1 deg).
    pub mape_skipped: usize,
    /// Mean error, degrees (RMSE is the standard deviation of the errors only when this is 0).
    pub bias_deg: f64,
    pub samples: usize,
}

/// MSE, RMSE, MAE, MAPE (1 deg skip rule) and the bias of `predicted` against `reference`.
pub fn error_metrics(predicted: &[f64], reference: &[f64]) -> Result<ErrorMetrics> {
    let e = errors_of(predicted, reference)?;
    let m = mape(predicted, reference, MAPE_MIN_REFERENCE_DEG)?;
    let mse = mean(e.iter().map(|e| e * e));
    Ok(ErrorMetrics {
        mse,
        rmse_deg: mse.sqrt(),
        mae_deg: mean(e.iter().map(|e| e.abs())),
        mape: m.value,
        mape_skipped: m.skipped,
        bias_deg: mean(e.iter().copied()),
        samples: e.len(),
    })
}

/// The lag of one series behind another.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Lag {
    /// The integer shift with the highest correlation (positive: the follower is late).
    pub shift: i64,
    /// The shift refined by the parabola through the peak and its neighbours, samples.
    pub samples: f64,
    /// `samples * period_s`.
    pub seconds: f64,
    /// The normalised correlation at `shift`, in [-1, 1].
    pub correlation: f64,
    /// The peak is at the edge of the window (no refinement; the true lag may lie beyond).
    pub at_edge: bool,
}

/// Pearson correlation of `reference[t]` with `follower[t + s]` over their overlap; `None`
/// when either is constant there.
fn correlation_at(reference: &[f64], follower: &[f64], s: i64) -> Option<f64> {
    let n = reference.len() as i64;
    let (t0, t1) = ((-s).max(0), (n - s).min(n));
    let pairs = (t0..t1).map(|t| (reference[t as usize], follower[(t + s) as usize]));
    let m = (t1 - t0) as f64;
    let (mx, my) = pairs
        .clone()
        .fold((0.0, 0.0), |(a, b), (x, y)| (a + x, b + y));
    let (mx, my) = (mx / m, my / m);
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (x, y) in pairs {
        sxy += (x - mx) * (y - my);
        sxx += (x - mx) * (x - mx);
        syy += (y - my) * (y - my);
    }
    (sxx > 0.0 && syy > 0.0).then(|| sxy / (sxx * syy).sqrt())
}

/// How late `follower` is behind `reference` (equal lengths, sampled every `period_s`):
/// the shift s in `[-max_shift, max_shift]` maximising the Pearson correlation of
/// `reference[t]` and `follower[t + s]` over their overlap, refined by
/// `delta = (c(s-1) - c(s+1)) / (2 (c(s-1) - 2 c(s) + c(s+1)))`. `max_shift` may be at most
/// half the length, so every overlap holds half the samples.
pub fn lag(reference: &[f64], follower: &[f64], period_s: f64, max_shift: usize) -> Result<Lag> {
    errors_of(follower, reference)?;
    if !(period_s.is_finite() && period_s > 0.0) {
        return Err(MetricsError::BadArgument {
            field: "period_s",
            value: period_s,
            reason: "must be positive and finite",
        });
    }
    let len = reference.len();
    if max_shift > len / 2 {
        return Err(MetricsError::WindowTooWide { max_shift, len });
    }
    let w = max_shift as i64;
    let c: Vec<Option<f64>> = (-w..=w)
        .map(|s| correlation_at(reference, follower, s))
        .collect();
    let (best, peak) = c
        .iter()
        .enumerate()
        .filter_map(|(i, v)| v.map(|v| (i, v)))
        .fold(None, |acc: Option<(usize, f64)>, (i, v)| match acc {
            Some((_, b)) if b >= v => acc,
            _ => Some((i, v)),
        })
        .ok_or(MetricsError::NoCorrelation)?;
    let shift = best as i64 - w;
    let neighbours = (best > 0)
        .then(|| c.get(best - 1).copied().flatten())
        .flatten()
        .zip(c.get(best + 1).copied().flatten());
    let (delta, at_edge) = match neighbours {
        Some((lo, hi)) => {
            let curve = lo - 2.0 * peak + hi;
            let d = if curve < 0.0 {
                0.5 * (lo - hi) / curve
            } else {
                0.0
            };
            (d, false)
        }
        None => (0.0, true),
    };
    let samples = shift as f64 + delta;
    Ok(Lag {
        shift,
        samples,
        seconds: samples * period_s,
        correlation: peak,
        at_edge,
    })
}

/// The `p`-quantile (`p` in [0, 1]) of ascending `sorted` values by linear interpolation
/// between the order statistics at `(n - 1) p` (the "type 7" definition).
pub fn quantile(sorted: &[f64], p: f64) -> Result<f64> {
    if sorted.is_empty() {
        return Err(MetricsError::Empty);
    }
    if !(0.0..=1.0).contains(&p) {
        return Err(MetricsError::BadArgument {
            field: "p",
            value: p,
            reason: "must lie in [0, 1]",
        });
    }
    let h = (sorted.len() - 1) as f64 * p;
    let i = h.floor() as usize;
    let frac = h - i as f64;
    Ok(match sorted.get(i + 1) {
        Some(next) => sorted[i] + frac * (next - sorted[i]),
        None => sorted[i],
    })
}

/// Counts in equal bins `[start + k width, start + (k + 1) width)`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Histogram {
    pub start: f64,
    pub width: f64,
    pub counts: Vec<u64>,
}

/// The most bins [`histogram`] makes.
pub const MAX_BINS: usize = 100_000;

/// A histogram of `values` (finite, non-empty) in bins of `width` (positive), the first
/// starting at the multiple of `width` at or below the smallest value.
pub fn histogram(values: &[f64], width: f64) -> Result<Histogram> {
    if values.is_empty() {
        return Err(MetricsError::Empty);
    }
    check("values", values)?;
    if !(width.is_finite() && width > 0.0) {
        return Err(MetricsError::BadArgument {
            field: "width",
            value: width,
            reason: "must be positive and finite",
        });
    }
    let min = values.iter().copied().fold(f64::INFINITY, f64::min);
    let max = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let start = (min / width).floor() * width;
    let bins = ((max - start) / width).floor() + 1.0;
    if !(bins.is_finite() && bins <= MAX_BINS as f64) {
        return Err(MetricsError::TooManyBins {
            width,
            min,
            max,
            limit: MAX_BINS,
        });
    }
    let mut counts = vec![0u64; bins as usize];
    for v in values {
        let k = (((v - start) / width).floor() as usize).min(counts.len() - 1);
        counts[k] += 1;
    }
    Ok(Histogram {
        start,
        width,
        counts,
    })
}

/// Latency statistics (the unit of the input, e.g. milliseconds).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LatencyStats {
    pub samples: usize,
    pub min: f64,
    pub median: f64,
    pub mean: f64,
    pub p99: f64,
    pub max: f64,
    pub histogram: Histogram,
}

/// Median, p99 ([`quantile`]), mean, extremes and a histogram of bin `bin_width` of
/// `values` (finite, non-empty).
pub fn latency_stats(values: &[f64], bin_width: f64) -> Result<LatencyStats> {
    let histogram = histogram(values, bin_width)?;
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    Ok(LatencyStats {
        samples: sorted.len(),
        min: sorted[0],
        median: quantile(&sorted, 0.5)?,
        mean: mean(sorted.iter().copied()),
        p99: quantile(&sorted, 0.99)?,
        max: sorted[sorted.len() - 1],
        histogram,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn error_metrics_on_a_hand_computed_vector() {
        // e = [1, -2, 9.5, 2]; e^2 = [1, 4, 90.25, 4] -> MSE = 99.25 / 4 = 24.8125.
        let y = [2.0, 4.0, 0.5, -8.0];
        let p = [3.0, 2.0, 10.0, -6.0];
        let m = error_metrics(&p, &y).unwrap();
        assert_eq!(m.mse, 24.8125);
        assert_eq!(m.rmse_deg, 24.8125f64.sqrt());
        assert_eq!(m.mae_deg, 14.5 / 4.0);
        assert_eq!(m.bias_deg, 10.5 / 4.0);
        // |e|/|y| = 0.5, 0.5, (skipped: |y| = 0.5 < 1), 0.25 -> 100 * 1.25 / 3.
        assert_eq!(m.mape, Some(100.0 * 1.25 / 3.0));
        assert_eq!(m.mape_skipped, 1);
        assert_eq!(m.samples, 4);
        assert_eq!(mse(&p, &y).unwrap(), 24.8125);
        assert_eq!(rmse(&p, &y).unwrap(), 24.8125f64.sqrt());
        assert_eq!(mae(&p, &y).unwrap(), 3.625);
        // Exactly 1 deg counts.
        let m = mape(&[2.0], &[1.0], MAPE_MIN_REFERENCE_DEG).unwrap();
        assert_eq!((m.value, m.used, m.skipped), (Some(100.0), 1, 0));
        let json = serde_json::to_value(error_metrics(&p, &y).unwrap()).unwrap();
        for key in ["mse", "rmse_deg", "mae_deg", "mape"] {
            assert!(json.get(key).is_some(), "{key}");
        }
    }

    #[test]
    fn mape_is_none_when_every_reference_is_small() {
        let m = error_metrics(&[1.0, 2.0, 3.0], &[0.0, -0.5, 0.999]).unwrap();
        assert_eq!(m.mape, None);
        assert_eq!(m.mape_skipped, 3);
        let json = serde_json::to_value(m).unwrap();
        assert!(json["mape"].is_null());
    }

    #[test]
    fn bad_series_are_refused() {
        assert_eq!(mse(&[], &[]).unwrap_err(), MetricsError::Empty);
        assert_eq!(
            mae(&[1.0], &[1.0, 2.0]).unwrap_err(),
            MetricsError::LengthMismatch {
                predicted: 1,
                reference: 2
            }
        );
        let err = rmse(&[1.0, f64::NAN], &[1.0, 2.0]).unwrap_err().to_string();
        assert_eq!(err, "predicted[1] = NaN is not finite");
        let err = mape(&[1.0], &[1.0], 0.0).unwrap_err().to_string();
        assert!(err.contains("min_reference = 0"), "{err}");
    }

    #[test]
    fn lag_finds_an_integer_shift() {
        // A deterministic irregular signal, delayed by 3 samples.
        let x: Vec<f64> = (0..200)
            .map(|t| ((t * 37 % 101) as f64).sin() + 0.01 * t as f64)
            .collect();
        let y: Vec<f64> = (0..200)
            .map(|t| if t >= 3 { x[t - 3] } else { x[0] })
            .collect();
        let l = lag(&x, &y, 0.01, 20).unwrap();
        assert_eq!(l.shift, 3);
        assert!((l.samples - 3.0).abs() < 0.1, "{l:?}");
        assert!((l.seconds - 0.03).abs() < 1e-3);
        assert!(l.correlation > 0.99);
        assert!(!l.at_edge);
        // And ahead.
        let l = lag(&y, &x, 0.01, 20).unwrap();
        assert_eq!(l.shift, -3);
    }

    #[test]
    fn lag_refines_below_a_sample() {
        let pulse = |t: f64| (-(t - 100.0).powi(2) / (2.0 * 8.0f64.powi(2))).exp();
        let x: Vec<f64> = (0..200).map(|t| pulse(t as f64)).collect();
        let y: Vec<f64> = (0..200).map(|t| pulse(t as f64 - 2.3)).collect();
        let l = lag(&x, &y, 1.0 / 24.0, 30).unwrap();
        assert_eq!(l.shift, 2);
        assert!((l.samples - 2.3).abs() < 0.02, "{l:?}");
    }

    #[test]
    fn lag_refusals() {
        let x = [1.0, 2.0, 3.0, 4.0];
        assert!(matches!(
            lag(&x, &x, 0.1, 3),
            Err(MetricsError::WindowTooWide { .. })
        ));
        assert!(matches!(
            lag(&x, &x, 0.0, 1),
            Err(MetricsError::BadArgument {
                field: "period_s",
                ..
            })
        ));
        assert_eq!(
            lag(&[1.0; 6], &x.repeat(2)[..6], 0.1, 2).unwrap_err(),
            MetricsError::NoCorrelation
        );
    }

    #[test]
    fn latency_statistics_by_hand() {
        let v: Vec<f64> = (1..=100).rev().map(f64::from).collect();
        let s = latency_stats(&v, 10.0).unwrap();
        assert_eq!(s.median, 50.5);
        assert!((s.p99 - 99.01).abs() < 1e-12, "{}", s.p99);
        assert_eq!((s.min, s.max, s.mean), (1.0, 100.0, 50.5));
        assert_eq!(s.histogram.start, 0.0);
        // [0,10) holds 1..9, [10,20) 10..19, ..., [100,110) holds 100.
        let mut want = vec![9u64];
        want.extend([10u64; 9]);
        want.push(1);
        assert_eq!(s.histogram.counts, want);
        let h = histogram(&[3.0, 27.0, 15.0, 10.0], 10.0).unwrap();
        assert_eq!((h.start, h.counts.clone()), (0.0, vec![1, 2, 1]));
        let h = histogram(&[-3.0, 2.0], 2.5).unwrap();
        assert_eq!((h.start, h.counts), (-5.0, vec![1, 0, 1]));
        assert_eq!(quantile(&[4.0], 0.99).unwrap(), 4.0);
        assert!(matches!(
            histogram(&[0.0, 1e9], 1e-3),
            Err(MetricsError::TooManyBins { .. })
        ));
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 256, rng_seed: proptest::test_runner::RngSeed::Fixed(13), ..ProptestConfig::default() })]

        /// RMSE^2 = MSE, MAE <= RMSE, and MSE = bias^2 + variance of the errors.
        #[test]
        fn metric_identities(pairs in prop::collection::vec((-180.0f64..180.0, -180.0f64..180.0), 1..100)) {
            let (p, y): (Vec<f64>, Vec<f64>) = pairs.into_iter().unzip();
            let m = error_metrics(&p, &y).unwrap();
            prop_assert!((m.rmse_deg * m.rmse_deg - m.mse).abs() <= 1e-9 * (1.0 + m.mse));
            prop_assert!(m.mae_deg <= m.rmse_deg + 1e-12);
            let var = p.iter().zip(&y).map(|(a, b)| (a - b - m.bias_deg).powi(2)).sum::<f64>() / p.len() as f64;
            prop_assert!((m.bias_deg.powi(2) + var - m.mse).abs() <= 1e-9 * (1.0 + m.mse));
            prop_assert_eq!(m.mape.is_some(), y.iter().any(|v| v.abs() >= 1.0));
        }

        /// Every value is counted once, in the bin that contains it.
        #[test]
        fn histogram_counts_every_value(v in prop::collection::vec(-500.0f64..500.0, 1..200), w in 0.5f64..50.0) {
            let h = histogram(&v, w).unwrap();
            prop_assert_eq!(h.counts.iter().sum::<u64>(), v.len() as u64);
            for x in &v {
                let k = ((x - h.start) / w).floor() as usize;
                prop_assert!(k < h.counts.len() && h.counts[k] > 0);
            }
        }
    }
}
