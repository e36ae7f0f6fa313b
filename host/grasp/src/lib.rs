//! The grasp-trigger controllers on the robot's control PC (Fast Reactive Grasping section IV-B): they see
//! nothing but the decoded 1 kHz process data of the hand ([`inhand_system::ethercat::pdo::Inputs`]).
//!
//! - ruler catch: "positive classified pixels in all finger cameras are counted and an
//!   experimentally determined detection threshold is applied": the first cycle in which the
//!   sum over the fingers reaches the threshold closes the hand ([`Mode::FirstCycle`]);
//! - drill handover: the drill detected in a set number of consecutive camera periods
//!   triggers a power grasp ([`Mode::ConsecutivePeriods`]);
//! - pencil: the count passing the threshold halts the arm's sweep and starts a thumb-index
//!   pinch with the other fingers open (the same rule, with an arm halt).
//!
//! Thresholds, the fingers counted, persistence and the freshness limit are configuration. A
//! controller may also calibrate before the experiment starts ([`Baseline`]): it records the
//! largest sum it sees while the object is known to be out of view (the false positives of the
//! lab background in this class's weights) and then requires `baseline + margin` (at least
//! `threshold`), the paper's "experimentally determined detection threshold" measured per
//! trial.
//! The controllers never act on missing data (a cycle whose frame was lost or failed a
//! check), on the hand's error state (no verified weights, the wrong object class, an unknown
//! class request), or on a finger's value that is flagged (dropped frame, aborted inference),
//! not yet valid, or older than `max_age_ms`. Every refusal is counted, and a trigger records
//! the finger values it acted on ([`Trigger::evidence`]) so that a test can check them.
//!
//! May depend on `inhand-system` for the process-data types only; it knows nothing of the
//! cameras, the FPGA or the time loop, so the teleoperation pipelines can feed it too.

use serde::Serialize;

use inhand_system::ethercat::pdo::{FINGERS, GraspCommand, Inputs, errors, status};

/// How the threshold must be met.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// Any cycle in which the sum of fresh values reaches the threshold.
    FirstCycle,
    /// This many consecutive camera periods, each with its sum at or above the threshold.
    ConsecutivePeriods(u32),
}

/// Calibration before the experiment: until `until_us` the controller only records the
/// largest sum; afterwards the threshold is `max(threshold, largest + margin)`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Baseline {
    pub until_us: f64,
    pub margin: u32,
}

/// Controller configuration.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TriggerConfig {
    /// Positive pixels summed over the counted fingers.
    pub threshold: u32,
    /// Fingers whose counts are summed (thumb, index, middle, ring, little).
    pub fingers: [bool; FINGERS],
    pub mode: Mode,
    /// Values older than this (capture to now) are stale, ms.
    pub max_age_ms: u8,
    /// A period counts only with at least this many usable counted fingers.
    pub min_fingers: usize,
    /// The object class the PC selected; data reporting another class is not used.
    pub class: u8,
    /// What to do when triggered.
    pub command: GraspCommand,
    /// Halt the arm when triggered.
    pub halt_arm: bool,
    pub baseline: Option<Baseline>,
}

/// One finger value a trigger used.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct Evidence {
    pub finger: usize,
    pub seq: u16,
    pub positive: u16,
    pub age_ms: u8,
}

/// A trigger.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Trigger {
    /// When the PC decoded the data that triggered, us.
    pub at_us: f64,
    pub sum: u32,
    /// The threshold in force.
    pub threshold: u32,
    pub evidence: Vec<Evidence>,
}

/// What the controller refused.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct ControlStats {
    pub cycles: u64,
    /// Cycles without decoded data (lost frame or a failed check).
    pub missing: u64,
    /// Cycles with the hand in an error state (no weights, wrong or unknown class).
    pub hand_errors: u64,
    /// Finger values left out: flagged, invalid or stale.
    pub flagged_values: u64,
    pub stale_values: u64,
    /// Camera periods not evaluated for lack of usable fingers.
    pub incomplete_periods: u64,
}

impl std::ops::AddAssign for ControlStats {
    fn add_assign(&mut self, rhs: Self) {
        self.cycles += rhs.cycles;
        self.missing += rhs.missing;
        self.hand_errors += rhs.hand_errors;
        self.flagged_values += rhs.flagged_values;
        self.stale_values += rhs.stale_values;
        self.incomplete_periods += rhs.incomplete_periods;
    }
}

/// The decision of one cycle.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Decision {
    pub command: Option<GraspCommand>,
    pub halt_arm: bool,
}

/// One point of the count trace (for Fig. 8-like plots).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct TracePoint {
    /// Decode time, us.
    pub t_us: f64,
    pub sum: u32,
    /// The camera period the sum belongs to.
    pub seq: u16,
}

/// A grasp-trigger controller.
#[derive(Clone, Debug)]
pub struct Controller {
    config: TriggerConfig,
    stats: ControlStats,
    trigger: Option<Trigger>,
    /// Next camera period to evaluate and the current streak.
    next_period: Option<u16>,
    streak: u32,
    /// Latest usable value of each finger per period: (seq, positive, age).
    latest: [Option<Evidence>; FINGERS],
    trace: Vec<TracePoint>,
    streak_evidence: Vec<Evidence>,
    /// Largest sum seen during the calibration.
    baseline_max: u32,
}

impl Controller {
    pub fn new(config: TriggerConfig) -> Self {
        Self {
            config,
            stats: ControlStats::default(),
            trigger: None,
            next_period: None,
            streak: 0,
            latest: [None; FINGERS],
            trace: Vec::new(),
            streak_evidence: Vec::new(),
            baseline_max: 0,
        }
    }

    pub fn stats(&self) -> ControlStats {
        self.stats
    }

    pub fn trigger(&self) -> Option<&Trigger> {
        self.trigger.as_ref()
    }

    pub fn trace(&self) -> &[TracePoint] {
        &self.trace
    }

    /// The threshold in force at `now_us`.
    pub fn threshold_at(&self, now_us: f64) -> u32 {
        match self.config.baseline {
            Some(b) if now_us >= b.until_us => {
                self.config.threshold.max(self.baseline_max + b.margin)
            }
            _ => self.config.threshold,
        }
    }

    fn calibrating(&self, now_us: f64) -> bool {
        self.config.baseline.is_some_and(|b| now_us < b.until_us)
    }

    /// One PC cycle at `now_us` with the decoded inputs (`None`: missing).
    pub fn cycle(&mut self, now_us: f64, data: Option<&Inputs>) -> Decision {
        self.stats.cycles += 1;
        let Some(inputs) = data else {
            self.stats.missing += 1;
            return Decision::default();
        };
        let hand_ok = inputs.status & status::WEIGHTS_READY != 0
            && inputs.class == self.config.class
            && inputs.errors & errors::UNKNOWN_OBJECT == 0;
        if !hand_ok {
            self.stats.hand_errors += 1;
            return Decision::default();
        }
        // The usable, fresh values of the counted fingers.
        let mut fresh: Vec<Evidence> = Vec::with_capacity(FINGERS);
        for (f, d) in inputs.fingers.iter().enumerate() {
            if !self.config.fingers[f] {
                continue;
            }
            if !d.usable() {
                self.stats.flagged_values += 1;
                continue;
            }
            if d.age_ms > self.config.max_age_ms {
                self.stats.stale_values += 1;
                continue;
            }
            let e = Evidence {
                finger: f,
                seq: d.seq,
                positive: d.positive,
                age_ms: d.age_ms,
            };
            self.latest[f] = Some(e);
            fresh.push(e);
        }
        let fired = match self.config.mode {
            Mode::FirstCycle => {
                let sum: u32 = fresh.iter().map(|e| e.positive as u32).sum();
                if let Some(seq) = fresh.iter().map(|e| e.seq).max()
                    && self
                        .trace
                        .last()
                        .is_none_or(|p| p.sum != sum || p.seq != seq)
                {
                    self.trace.push(TracePoint {
                        t_us: now_us,
                        sum,
                        seq,
                    });
                }
                if self.calibrating(now_us) {
                    self.baseline_max = self.baseline_max.max(sum);
                    None
                } else {
                    (sum >= self.threshold_at(now_us) && !fresh.is_empty()).then_some((sum, fresh))
                }
            }
            Mode::ConsecutivePeriods(n) => self.periods(now_us, inputs, n),
        };
        // After the trigger the trace goes on; the controller acts once.
        match fired.filter(|_| self.trigger.is_none()) {
            Some((sum, evidence)) => {
                self.trigger = Some(Trigger {
                    at_us: now_us,
                    sum,
                    threshold: self.threshold_at(now_us),
                    evidence,
                });
                Decision {
                    command: Some(self.config.command),
                    halt_arm: self.config.halt_arm,
                }
            }
            None => Decision::default(),
        }
    }

    /// Evaluate every camera period whose counted fingers have all reported it.
    fn periods(&mut self, now_us: f64, inputs: &Inputs, n: u32) -> Option<(u32, Vec<Evidence>)> {
        let counted: Vec<usize> = (0..FINGERS).filter(|&f| self.config.fingers[f]).collect();
        let oldest = counted.iter().map(|&f| inputs.fingers[f].seq).min()?;
        let all_valid = counted
            .iter()
            .all(|&f| inputs.fingers[f].flags & inhand_system::ethercat::pdo::finger::VALID != 0);
        if !all_valid {
            return None;
        }
        let next = *self.next_period.get_or_insert(oldest);
        if oldest < next {
            return None;
        }
        // Period `oldest` is complete for every counted finger.
        let usable: Vec<Evidence> = counted
            .iter()
            .filter_map(|&f| self.latest[f].filter(|e| e.seq == oldest))
            .collect();
        self.next_period = Some(oldest.wrapping_add(1));
        if oldest != next {
            // Periods skipped (e.g. every frame of a period lost on the bus): no streak across.
            self.streak = 0;
            self.streak_evidence.clear();
        }
        if usable.len() < self.config.min_fingers {
            self.stats.incomplete_periods += 1;
            self.streak = 0;
            self.streak_evidence.clear();
            return None;
        }
        let sum: u32 = usable.iter().map(|e| e.positive as u32).sum();
        self.trace.push(TracePoint {
            t_us: now_us,
            sum,
            seq: oldest,
        });
        if self.calibrating(now_us) {
            self.baseline_max = self.baseline_max.max(sum);
            return None;
        }
        if sum >= self.threshold_at(now_us) {
            self.streak += 1;
            self.streak_evidence.extend(&usable);
        } else {
            self.streak = 0;
            self.streak_evidence.clear();
        }
        (self.streak >= n).then(|| (sum, std::mem::take(&mut self.streak_evidence)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use inhand_system::ethercat::pdo::{FingerData, finger};

    fn config(mode: Mode) -> TriggerConfig {
        TriggerConfig {
            threshold: 500,
            fingers: [true; FINGERS],
            mode,
            max_age_ms: 150,
            min_fingers: 3,
            class: 0,
            command: GraspCommand::Catch,
            halt_arm: false,
            baseline: None,
        }
    }

    fn inputs(counts: [u16; FINGERS], seq: u16, age: u8) -> Inputs {
        let mut i = Inputs {
            status: status::WEIGHTS_READY,
            ..Default::default()
        };
        for (f, d) in i.fingers.iter_mut().enumerate() {
            *d = FingerData {
                positive: counts[f],
                flags: finger::VALID,
                age_ms: age,
                seq,
                ..Default::default()
            };
        }
        i
    }

    #[test]
    fn catch_fires_once_on_fresh_valid_data_only() {
        let mut c = Controller::new(config(Mode::FirstCycle));
        assert_eq!(c.cycle(0.0, None), Decision::default());
        let mut stale = inputs([400, 400, 0, 0, 0], 3, 200);
        assert_eq!(c.cycle(1.0, Some(&stale)).command, None);
        stale.fingers[0].age_ms = 20;
        stale.fingers[1].flags |= finger::DROPPED;
        assert_eq!(c.cycle(2.0, Some(&stale)).command, None);
        let mut wrong_class = inputs([400, 400, 0, 0, 0], 3, 20);
        wrong_class.class = 2;
        assert_eq!(c.cycle(3.0, Some(&wrong_class)).command, None);
        let mut flagged = inputs([400, 400, 0, 0, 0], 3, 20);
        flagged.errors = errors::UNKNOWN_OBJECT;
        assert_eq!(c.cycle(4.0, Some(&flagged)).command, None);
        let ok = inputs([400, 400, 0, 0, 0], 3, 20);
        assert_eq!(c.cycle(5.0, Some(&ok)).command, Some(GraspCommand::Catch));
        assert_eq!(c.cycle(6.0, Some(&ok)).command, None);
        let t = c.trigger().unwrap();
        assert_eq!((t.at_us, t.sum, t.evidence.len()), (5.0, 800, 5));
        let s = c.stats();
        // Stale: all five values of the first input, the three zero ones of the second.
        assert_eq!(
            (s.missing, s.hand_errors, s.stale_values, s.flagged_values),
            (1, 2, 8, 1)
        );
    }

    #[test]
    fn handover_needs_consecutive_periods() {
        let mut c = Controller::new(config(Mode::ConsecutivePeriods(3)));
        let mut t = 0.0;
        let mut fire = |c: &mut Controller, counts, seq| {
            t += 1.0;
            c.cycle(t, Some(&inputs(counts, seq, 30))).command
        };
        assert_eq!(fire(&mut c, [200; 5], 0), None);
        assert_eq!(fire(&mut c, [200; 5], 1), None);
        // Period 2 below the threshold resets the streak.
        assert_eq!(fire(&mut c, [10; 5], 2), None);
        assert_eq!(fire(&mut c, [200; 5], 3), None);
        assert_eq!(fire(&mut c, [200; 5], 3), None);
        assert_eq!(fire(&mut c, [200; 5], 4), None);
        assert_eq!(fire(&mut c, [200; 5], 5), Some(GraspCommand::Catch));
        let tr = c.trigger().unwrap();
        assert_eq!(tr.evidence.len(), 15);
        assert_eq!(c.trace().len(), 6);
    }

    #[test]
    fn a_calibrated_baseline_raises_the_threshold_after_the_calibration() {
        let mut c = Controller::new(TriggerConfig {
            baseline: Some(Baseline {
                until_us: 100.0,
                margin: 300,
            }),
            ..config(Mode::FirstCycle)
        });
        // 600 during the calibration: no trigger, it becomes the baseline.
        assert_eq!(
            c.cycle(50.0, Some(&inputs([600, 0, 0, 0, 0], 0, 20)))
                .command,
            None
        );
        assert_eq!(c.threshold_at(50.0), 500);
        assert_eq!(c.threshold_at(150.0), 900);
        assert_eq!(
            c.cycle(150.0, Some(&inputs([800, 0, 0, 0, 0], 1, 20)))
                .command,
            None
        );
        assert_eq!(
            c.cycle(160.0, Some(&inputs([950, 0, 0, 0, 0], 2, 20)))
                .command,
            Some(GraspCommand::Catch)
        );
    }
}
