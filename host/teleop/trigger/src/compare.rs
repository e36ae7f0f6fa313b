//! The trigger against the operator, trial by trial (`docs/teleop/trigger.md` section 4): both
//! grasp times are measured from the event that makes the grasp possible (the drill within
//! reach, the ruler released, the pencil under the pinch line), the trigger's as the arbiter's
//! close command, the operator's as the gesture path's grasp command (the operator model's
//! reaction and recognition times included). Over the trials: who fired first, and the
//! medians and distributions of both (Fast Reactive Grasping, Sec. IV-B reports medians; the
//! teleoperation papers report the gesture path's latency).

use serde::Serialize;

/// Who commanded the grasp first in a trial.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum First {
    Trigger,
    Operator,
    /// Both in the same tick.
    Tie,
    /// Neither grasped (or the event never happened).
    Neither,
}

impl First {
    pub fn name(self) -> &'static str {
        match self {
            First::Trigger => "trigger",
            First::Operator => "operator",
            First::Tie => "tie",
            First::Neither => "neither",
        }
    }
}

/// One trial's times, ms on the run's clock.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Trial {
    pub trial: u32,
    /// The event that makes the grasp possible (`None`: it never happened).
    pub event_ms: Option<f64>,
    /// The arbiter's close command from the trigger.
    pub trigger_ms: Option<f64>,
    /// The operator's gesture path's grasp command.
    pub operator_ms: Option<f64>,
    /// The hand closed on the object (not on air) in the combined run.
    pub grasped: bool,
}

impl Trial {
    /// The trigger's grasp time from the event, ms.
    pub fn trigger_after_event_ms(&self) -> Option<f64> {
        Some(self.trigger_ms? - self.event_ms?)
    }

    /// The operator's grasp time from the event, ms.
    pub fn operator_after_event_ms(&self) -> Option<f64> {
        Some(self.operator_ms? - self.event_ms?)
    }

    pub fn first(&self) -> First {
        match (self.trigger_ms, self.operator_ms) {
            (Some(t), Some(o)) if t < o => First::Trigger,
            (Some(t), Some(o)) if o < t => First::Operator,
            (Some(_), Some(_)) => First::Tie,
            (Some(_), None) => First::Trigger,
            (None, Some(_)) => First::Operator,
            (None, None) => First::Neither,
        }
    }
}

/// A sample's spread: count, min, quartiles, median, max (ms).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Distribution {
    pub n: usize,
    pub min: f64,
    pub q25: f64,
    pub median: f64,
    pub q75: f64,
    pub max: f64,
}

impl Distribution {
    /// Linear-interpolation quantiles of `v` (`None` when empty or not all finite).
    pub fn of(v: &[f64]) -> Option<Self> {
        if v.is_empty() || v.iter().any(|x| !x.is_finite()) {
            return None;
        }
        let mut s = v.to_vec();
        s.sort_by(f64::total_cmp);
        let q = |p: f64| {
            let x = p * (s.len() - 1) as f64;
            let (i, f) = (x.floor() as usize, x.fract());
            if i + 1 < s.len() {
                s[i] + f * (s[i + 1] - s[i])
            } else {
                s[i]
            }
        };
        Some(Self {
            n: s.len(),
            min: s[0],
            q25: q(0.25),
            median: q(0.5),
            q75: q(0.75),
            max: s[s.len() - 1],
        })
    }
}

/// The comparison over a run's trials.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Comparison {
    pub trials: Vec<Trial>,
    /// Trials in which the hand closed on the object.
    pub grasped: u32,
    pub trigger_first: u32,
    pub operator_first: u32,
    pub ties: u32,
    pub neither: u32,
    /// Grasp times from the event, ms.
    pub trigger: Option<Distribution>,
    pub operator: Option<Distribution>,
    /// Median of the per-trial advantage (operator minus trigger) over the trials with both, ms.
    pub median_advantage_ms: Option<f64>,
}

impl Comparison {
    pub fn of(trials: Vec<Trial>) -> Self {
        let count = |f: First| trials.iter().filter(|t| t.first() == f).count() as u32;
        let collect =
            |f: fn(&Trial) -> Option<f64>| trials.iter().filter_map(f).collect::<Vec<_>>();
        let advantage: Vec<f64> = trials
            .iter()
            .filter_map(|t| Some(t.operator_ms? - t.trigger_ms?))
            .collect();
        Self {
            grasped: trials.iter().filter(|t| t.grasped).count() as u32,
            trigger_first: count(First::Trigger),
            operator_first: count(First::Operator),
            ties: count(First::Tie),
            neither: count(First::Neither),
            trigger: Distribution::of(&collect(Trial::trigger_after_event_ms)),
            operator: Distribution::of(&collect(Trial::operator_after_event_ms)),
            median_advantage_ms: Distribution::of(&advantage).map(|d| d.median),
            trials,
        }
    }

    /// The text table: one line per trial, then the medians and distributions.
    pub fn table(&self) -> String {
        let ms = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.1}"));
        let mut out = format!(
            "{:>5} {:>10} {:>12} {:>13} {:>9} {:>8}\n",
            "trial", "event ms", "trigger +ms", "operator +ms", "first", "grasped"
        );
        for t in &self.trials {
            out += &format!(
                "{:>5} {:>10} {:>12} {:>13} {:>9} {:>8}\n",
                t.trial,
                ms(t.event_ms),
                ms(t.trigger_after_event_ms()),
                ms(t.operator_after_event_ms()),
                t.first().name(),
                if t.grasped { "yes" } else { "no" }
            );
        }
        let dist = |d: &Option<Distribution>| match d {
            Some(d) => format!(
                "median {:.1} ms (n {}, min {:.1}, q25 {:.1}, q75 {:.1}, max {:.1})",
                d.median, d.n, d.min, d.q25, d.q75, d.max
            ),
            None => "none".into(),
        };
        out += &format!("trigger from the event:  {}\n", dist(&self.trigger));
        out += &format!("operator from the event: {}\n", dist(&self.operator));
        out += &format!(
            "first: trigger {}, operator {}, ties {}, neither {}; grasped {} of {}; median advantage {}\n",
            self.trigger_first,
            self.operator_first,
            self.ties,
            self.neither,
            self.grasped,
            self.trials.len(),
            self.median_advantage_ms
                .map_or("-".into(), |v| format!("{v:.1} ms"))
        );
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn who_fired_first_and_the_medians() {
        let t = |trial, event, trig, op| Trial {
            trial,
            event_ms: event,
            trigger_ms: trig,
            operator_ms: op,
            grasped: trig.is_some(),
        };
        let c = Comparison::of(vec![
            t(0, Some(100.0), Some(150.0), Some(500.0)),
            t(1, Some(100.0), Some(180.0), Some(400.0)),
            t(2, Some(100.0), None, Some(450.0)),
            t(3, Some(100.0), Some(300.0), Some(300.0)),
            t(4, None, None, None),
        ]);
        assert_eq!(
            (
                c.trigger_first,
                c.operator_first,
                c.ties,
                c.neither,
                c.grasped
            ),
            (2, 1, 1, 1, 3)
        );
        assert_eq!(c.trigger.unwrap().median, 80.0);
        assert_eq!(c.operator.unwrap().median, 325.0);
        assert_eq!(c.median_advantage_ms, Some(220.0));
        let table = c.table();
        assert!(table.contains("median 80.0 ms (n 3"), "{table}");
        assert_eq!(table.lines().count(), 9);
    }

    proptest! {
        /// The quantiles are ordered and the median is the sorted sample's middle.
        #[test]
        fn quantiles_are_ordered(v in proptest::collection::vec(-1e4f64..1e4, 1..40)) {
            let d = Distribution::of(&v).unwrap();
            prop_assert!(d.min <= d.q25 && d.q25 <= d.median && d.median <= d.q75 && d.q75 <= d.max);
            let mut s = v.clone();
            s.sort_by(f64::total_cmp);
            let n = s.len();
            let mid = if n % 2 == 1 { s[n / 2] } else { (s[n / 2 - 1] + s[n / 2]) / 2.0 };
            prop_assert!((d.median - mid).abs() < 1e-9);
        }
    }
}
