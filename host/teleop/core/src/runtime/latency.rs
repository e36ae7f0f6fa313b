//! Latency accounting per pipeline stage: each stage's compute time (on the timing clock the
//! runner is given) and the latency the stage itself attaches to its output (a modelled delay,
//! such as a frame's transmission time on a serial line), summarised as median and p99. The
//! MediaPipe-to-uHand paper (Sec. 6) reports an overall delay of the chain under 0.3 s; the
//! breakdown is what shows where that time goes. See `docs/teleop/core.md`, section 6.4.

use std::time::Duration;

use serde::{Deserialize, Serialize};

use crate::clock::nanos_of;

/// Median, 99th percentile and maximum of a set of durations, in milliseconds. Percentiles
/// are nearest-rank: the value at rank ceil(p/100 * n) of the sorted samples.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub count: usize,
    pub median_ms: f64,
    pub p99_ms: f64,
    pub max_ms: f64,
}

/// The nearest-rank `p`-th percentile (0 < p <= 100) of sorted samples; 0 for none.
pub fn nearest_rank(sorted: &[u64], p: f64) -> u64 {
    if sorted.is_empty() {
        return 0;
    }
    let n = sorted.len();
    // ceil(p/100 * n) in integer arithmetic on hundredths of a percent.
    let p_hundredths = (p * 100.0).round().clamp(1.0, 10_000.0) as u128;
    let rank = (p_hundredths * n as u128).div_ceil(10_000) as usize;
    sorted[rank.clamp(1, n) - 1]
}

fn ms(nanos: u64) -> f64 {
    nanos as f64 / 1e6
}

impl Summary {
    pub fn of(samples: &[u64]) -> Summary {
        let mut s = samples.to_vec();
        s.sort_unstable();
        Summary {
            count: s.len(),
            median_ms: ms(nearest_rank(&s, 50.0)),
            p99_ms: ms(nearest_rank(&s, 99.0)),
            max_ms: ms(s.last().copied().unwrap_or(0)),
        }
    }
}

/// One stage's latencies.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StageLatency {
    /// The stage's output topic.
    pub topic: String,
    pub compute: Summary,
    pub attached: Summary,
    /// Compute plus attached, per call.
    pub total: Summary,
}

/// The breakdown of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LatencyReport {
    /// In the order the stages were declared.
    pub stages: Vec<StageLatency>,
    /// Sum over the stages of one tick.
    pub per_tick: Summary,
}

/// Samples of a run, collected by the runner.
#[derive(Debug, Clone, Default)]
pub struct LatencyBook {
    topics: Vec<String>,
    compute: Vec<Vec<u64>>,
    attached: Vec<Vec<u64>>,
    tick_sum: Option<u64>,
    ticks: Vec<u64>,
}

impl LatencyBook {
    /// Adds a stage; returns its index.
    pub fn add_stage(&mut self, topic: &str) -> usize {
        self.topics.push(topic.to_owned());
        self.compute.push(Vec::new());
        self.attached.push(Vec::new());
        self.topics.len() - 1
    }

    /// Closes the current tick's sum and opens a new one.
    pub fn begin_tick(&mut self) {
        if let Some(sum) = self.tick_sum.replace(0) {
            self.ticks.push(sum);
        }
    }

    pub fn record(&mut self, stage: usize, compute: Duration, attached: Duration) {
        let (c, a) = (nanos_of(compute), nanos_of(attached));
        if let (Some(cv), Some(av)) = (self.compute.get_mut(stage), self.attached.get_mut(stage)) {
            cv.push(c);
            av.push(a);
        }
        let sum = self.tick_sum.get_or_insert(0);
        *sum = sum.saturating_add(c).saturating_add(a);
    }

    pub fn report(&self) -> LatencyReport {
        let mut ticks = self.ticks.clone();
        ticks.extend(self.tick_sum);
        let stages = self
            .topics
            .iter()
            .zip(self.compute.iter().zip(&self.attached))
            .map(|(topic, (c, a))| {
                let total: Vec<u64> = c.iter().zip(a).map(|(x, y)| x.saturating_add(*y)).collect();
                StageLatency {
                    topic: topic.clone(),
                    compute: Summary::of(c),
                    attached: Summary::of(a),
                    total: Summary::of(&total),
                }
            })
            .collect();
        LatencyReport {
            stages,
            per_tick: Summary::of(&ticks),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn nearest_rank_by_hand() {
        let s: Vec<u64> = (1..=100).collect();
        assert_eq!(nearest_rank(&s, 50.0), 50);
        assert_eq!(nearest_rank(&s, 99.0), 99);
        assert_eq!(nearest_rank(&s, 100.0), 100);
        assert_eq!(nearest_rank(&[7], 99.0), 7);
        assert_eq!(nearest_rank(&[1, 2, 3, 4], 50.0), 2);
        assert_eq!(nearest_rank(&[], 50.0), 0);
        let sum = Summary::of(&[3_000_000, 1_000_000, 2_000_000]);
        assert_eq!(
            (sum.count, sum.median_ms, sum.p99_ms, sum.max_ms),
            (3, 2.0, 3.0, 3.0)
        );
    }

    #[test]
    fn book_sums_ticks() {
        let mut b = LatencyBook::default();
        let a = b.add_stage("/a");
        let c = b.add_stage("/c");
        for i in 0..4u64 {
            b.begin_tick();
            b.record(a, Duration::from_millis(i), Duration::ZERO);
            b.record(c, Duration::from_millis(1), Duration::from_millis(10));
        }
        let r = b.report();
        assert_eq!(r.stages[0].compute.max_ms, 3.0);
        assert_eq!(r.stages[1].attached.median_ms, 10.0);
        assert_eq!(r.stages[1].total.p99_ms, 11.0);
        assert_eq!(r.per_tick.count, 4);
        assert_eq!(r.per_tick.max_ms, 14.0);
        assert_eq!(r.per_tick.median_ms, 12.0);
    }

    proptest! {
        /// Against the definition: the smallest sample with at least p % of samples at or below it.
        #[test]
        fn nearest_rank_matches_definition(mut v in proptest::collection::vec(0u64..1000, 1..300), p in 1u32..=100) {
            v.sort_unstable();
            let got = nearest_rank(&v, f64::from(p));
            let n = v.len();
            let reference = *v.iter().find(|&&x| v.iter().filter(|&&y| y <= x).count() * 100 >= p as usize * n).unwrap();
            prop_assert_eq!(got, reference);
        }
    }
}
