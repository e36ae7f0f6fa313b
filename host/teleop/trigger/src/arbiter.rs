//! The arbitration between the operator's grasp command and the in-hand grasp trigger, as
//! configuration (`docs/teleop/trigger.md` section 3). The in-hand controller (Fast Reactive
//! Grasping, Sec. IV-B) fires on the fingertip cameras' pixel counts; the teleoperation pipeline
//! carries the operator's own command. The arbiter sits on the robot's side between both and
//! the robot hand, one [`Arbiter::tick`] per pipeline step, with plain values in and out:
//!
//! - the trigger may close the hand only while the pipeline is armed (what armed means is the
//!   pipeline's: the LWR's REACH phase, the go1's ARM_TRACK, the uHand's open and still hand,
//!   the high-speed hand's stable non-grasp label);
//! - the operator's open/release always wins, also over a trigger that fires in the same tick;
//! - the trigger never acts on data older than the staleness bound (the in-hand controller's
//!   own `max_age_ms`, Fast Reactive Grasping Sec. IV-B's freshness rule) or on flagged data;
//! - every decision is logged with its typed [`Reason`] and time.
//!
//! The grasp type `G` is the pipeline's own (the LWR's grasp database entry, a gripper state).

use serde::Serialize;
use thiserror::Error;

use inhand_system::ethercat::pdo::FINGERS;

/// The operator's command in one tick, as the pipeline's command logic holds it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Operator<G> {
    /// No grasp or release commanded.
    None,
    /// The operator commands this grasp.
    Grasp(G),
    /// The operator commands the hand open (release).
    Release,
}

/// What the in-hand controller reported in one tick.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct InHandTrigger {
    /// The PC decoded the process data that fired, us (the pipeline's clock).
    pub decoded_us: f64,
    /// The oldest finger value the trigger used (capture to decode), ms.
    pub evidence_age_ms: u8,
    /// A finger value it used, or the hand's status in that frame, was flagged (dropped,
    /// aborted, the hand in error).
    pub flagged: bool,
}

/// The inputs of one tick.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Inputs<G> {
    pub now_us: f64,
    /// The pipeline's armed state.
    pub armed: bool,
    pub operator: Operator<G>,
    /// The in-hand controller fired in this tick.
    pub trigger: Option<InHandTrigger>,
}

/// The command to the robot hand.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum HandCommand<G> {
    Close(G),
    Open,
}

/// Why the arbiter did what it did.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Reason {
    /// The trigger closed the hand.
    TriggerFired,
    /// The trigger fired while the pipeline was not armed.
    RefusedNotArmed,
    /// The trigger's data was older than the bound when it reached the arbiter.
    RefusedStale,
    /// The trigger's data was flagged.
    RefusedFlagged,
    /// The trigger fired while the operator commanded open.
    RefusedOperatorRelease,
    /// The trigger fired with the hand already closed.
    RefusedAlreadyClosed,
    /// The operator's grasp command.
    OperatorGrasp,
    /// The operator's release command.
    OperatorRelease,
}

impl Reason {
    /// Every reason, in the order of the stats.
    pub const ALL: [Reason; 8] = [
        Reason::TriggerFired,
        Reason::RefusedNotArmed,
        Reason::RefusedStale,
        Reason::RefusedFlagged,
        Reason::RefusedOperatorRelease,
        Reason::RefusedAlreadyClosed,
        Reason::OperatorGrasp,
        Reason::OperatorRelease,
    ];
}

/// One logged decision.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Decision<G> {
    pub t_us: f64,
    pub reason: Reason,
    /// What went to the hand (`None`: a refusal).
    pub command: Option<HandCommand<G>>,
    /// The trigger's data age at the arbiter, ms (trigger decisions only).
    pub age_ms: Option<f64>,
}

/// The arbitration's configuration.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Config<G> {
    /// The grasp the trigger commands.
    pub grasp: G,
    /// Data older than this at the arbiter is stale, ms: at most the in-hand controller's own
    /// bound.
    pub max_age_ms: f64,
    /// The fingers that carry a camera (unused process-data slots are never counted).
    pub fingers: [bool; FINGERS],
}

/// A configuration that cannot work.
#[derive(Debug, Error, PartialEq)]
pub enum ConfigError {
    #[error(
        "arbiter max_age_ms = {value}: must be positive, finite and at most the in-hand controller's bound of {bound} ms"
    )]
    MaxAge { value: f64, bound: u8 },
    #[error("arbiter fingers: no finger carries a camera")]
    NoFingers,
}

/// A checked [`Config`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Valid<G> {
    config: Config<G>,
}

impl<G> Valid<G> {
    pub fn config(&self) -> &Config<G> {
        &self.config
    }
}

impl<G: Copy> Config<G> {
    /// Check against the in-hand controller's staleness bound `controller_max_age_ms`.
    pub fn validate(&self, controller_max_age_ms: u8) -> Result<Valid<G>, ConfigError> {
        let a = self.max_age_ms;
        if !(a.is_finite() && a > 0.0 && a <= controller_max_age_ms as f64) {
            return Err(ConfigError::MaxAge {
                value: a,
                bound: controller_max_age_ms,
            });
        }
        if !self.fingers.iter().any(|&f| f) {
            return Err(ConfigError::NoFingers);
        }
        Ok(Valid { config: *self })
    }
}

/// The arbiter's state between ticks.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct State<G> {
    /// The last command sent to the hand.
    pub commanded: Option<HandCommand<G>>,
    /// The operator's command of the previous tick (commands go out on change).
    pub operator: Option<Operator<G>>,
}

/// Decisions counted by reason.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Stats {
    pub trigger_fired: u64,
    pub refused_not_armed: u64,
    pub refused_stale: u64,
    pub refused_flagged: u64,
    pub refused_operator_release: u64,
    pub refused_already_closed: u64,
    pub operator_grasp: u64,
    pub operator_release: u64,
}

impl Stats {
    fn count(&mut self, r: Reason) {
        *match r {
            Reason::TriggerFired => &mut self.trigger_fired,
            Reason::RefusedNotArmed => &mut self.refused_not_armed,
            Reason::RefusedStale => &mut self.refused_stale,
            Reason::RefusedFlagged => &mut self.refused_flagged,
            Reason::RefusedOperatorRelease => &mut self.refused_operator_release,
            Reason::RefusedAlreadyClosed => &mut self.refused_already_closed,
            Reason::OperatorGrasp => &mut self.operator_grasp,
            Reason::OperatorRelease => &mut self.operator_release,
        } += 1;
    }
}

impl std::ops::AddAssign for Stats {
    fn add_assign(&mut self, o: Self) {
        self.trigger_fired += o.trigger_fired;
        self.refused_not_armed += o.refused_not_armed;
        self.refused_stale += o.refused_stale;
        self.refused_flagged += o.refused_flagged;
        self.refused_operator_release += o.refused_operator_release;
        self.refused_already_closed += o.refused_already_closed;
        self.operator_grasp += o.operator_grasp;
        self.operator_release += o.operator_release;
    }
}

/// What one tick decided.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Outputs<G> {
    /// The command to the hand in this tick (`None`: nothing new).
    pub command: Option<HandCommand<G>>,
    /// Every decision of the tick (at most two: the operator's and the trigger's).
    pub decisions: Vec<Decision<G>>,
}

/// The arbiter.
#[derive(Clone, Debug)]
pub struct Arbiter<G> {
    config: Valid<G>,
    state: State<G>,
    stats: Stats,
}

impl<G: Copy + PartialEq> Arbiter<G> {
    pub fn new(config: Valid<G>) -> Self {
        Self {
            config,
            state: State {
                commanded: None,
                operator: None,
            },
            stats: Stats::default(),
        }
    }

    pub fn config(&self) -> &Config<G> {
        &self.config.config
    }

    pub fn state(&self) -> &State<G> {
        &self.state
    }

    pub fn stats(&self) -> Stats {
        self.stats
    }

    /// One tick.
    pub fn tick(&mut self, i: Inputs<G>) -> Outputs<G> {
        let mut decisions = Vec::new();
        let mut command = None;
        let mut log = |stats: &mut Stats, reason, cmd, age_ms| {
            stats.count(reason);
            decisions.push(Decision {
                t_us: i.now_us,
                reason,
                command: cmd,
                age_ms,
            });
        };
        // The operator first: a changed command goes out as it is.
        let changed = self.state.operator != Some(i.operator);
        self.state.operator = Some(i.operator);
        match i.operator {
            Operator::Release if changed => {
                command = Some(HandCommand::Open);
                log(&mut self.stats, Reason::OperatorRelease, command, None);
            }
            Operator::Grasp(g) if changed => {
                command = Some(HandCommand::Close(g));
                log(&mut self.stats, Reason::OperatorGrasp, command, None);
            }
            _ => {}
        }
        if let Some(c) = command {
            self.state.commanded = Some(c);
        }
        if let Some(t) = i.trigger {
            let age_ms = t.evidence_age_ms as f64 + (i.now_us - t.decoded_us).max(0.0) / 1e3;
            let reason = if i.operator == Operator::Release {
                Reason::RefusedOperatorRelease
            } else if t.flagged {
                Reason::RefusedFlagged
            } else if !(age_ms <= self.config.config.max_age_ms) {
                Reason::RefusedStale
            } else if !i.armed {
                Reason::RefusedNotArmed
            } else if matches!(self.state.commanded, Some(HandCommand::Close(_))) {
                Reason::RefusedAlreadyClosed
            } else {
                Reason::TriggerFired
            };
            let cmd = (reason == Reason::TriggerFired)
                .then_some(HandCommand::Close(self.config.config.grasp));
            if let Some(c) = cmd {
                command = Some(c);
                self.state.commanded = Some(c);
            }
            log(&mut self.stats, reason, cmd, Some(age_ms));
        }
        Outputs { command, decisions }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn arbiter() -> Arbiter<u8> {
        Arbiter::new(
            Config {
                grasp: 7,
                max_age_ms: 150.0,
                fingers: [true; FINGERS],
            }
            .validate(150)
            .unwrap(),
        )
    }

    fn fired(decoded_us: f64, age: u8, flagged: bool) -> Option<InHandTrigger> {
        Some(InHandTrigger {
            decoded_us,
            evidence_age_ms: age,
            flagged,
        })
    }

    #[test]
    fn the_table_of_the_docs() {
        let mut a = arbiter();
        let tick = |a: &mut Arbiter<u8>, now, armed, op, trig| {
            a.tick(Inputs {
                now_us: now,
                armed,
                operator: op,
                trigger: trig,
            })
        };
        let o = tick(&mut a, 0.0, false, Operator::None, fired(0.0, 20, false));
        assert_eq!(o.command, None);
        assert_eq!(o.decisions[0].reason, Reason::RefusedNotArmed);
        let o = tick(&mut a, 1e3, true, Operator::None, fired(0.0, 20, true));
        assert_eq!(o.decisions[0].reason, Reason::RefusedFlagged);
        // 145 ms old at decode, 6 ms more on the way: 151 ms > 150 ms.
        let o = tick(&mut a, 7e3, true, Operator::None, fired(1e3, 145, false));
        assert_eq!(o.decisions[0].reason, Reason::RefusedStale);
        assert_eq!(o.decisions[0].age_ms, Some(151.0));
        let o = tick(&mut a, 8e3, true, Operator::Release, fired(8e3, 20, false));
        assert_eq!(o.command, Some(HandCommand::Open));
        assert_eq!(
            o.decisions.iter().map(|d| d.reason).collect::<Vec<_>>(),
            [Reason::OperatorRelease, Reason::RefusedOperatorRelease]
        );
        let o = tick(&mut a, 9e3, true, Operator::None, fired(9e3, 20, false));
        assert_eq!(o.command, Some(HandCommand::Close(7)));
        assert_eq!(o.decisions[0].reason, Reason::TriggerFired);
        let o = tick(&mut a, 10e3, true, Operator::None, fired(10e3, 20, false));
        assert_eq!(o.decisions[0].reason, Reason::RefusedAlreadyClosed);
        // The operator's own grasp goes out on change only.
        let o = tick(&mut a, 11e3, true, Operator::Grasp(3), None);
        assert_eq!(o.command, Some(HandCommand::Close(3)));
        let o = tick(&mut a, 12e3, true, Operator::Grasp(3), None);
        assert_eq!(o.command, None);
        let s = a.stats();
        assert_eq!(
            (
                s.trigger_fired,
                s.refused_not_armed,
                s.refused_flagged,
                s.refused_stale,
                s.refused_operator_release,
                s.refused_already_closed,
                s.operator_grasp,
                s.operator_release
            ),
            (1, 1, 1, 1, 1, 1, 1, 1)
        );
    }

    #[test]
    fn configurations_that_cannot_work_are_refused() {
        let c = Config {
            grasp: 0u8,
            max_age_ms: 200.0,
            fingers: [true; FINGERS],
        };
        assert_eq!(
            c.validate(150).unwrap_err(),
            ConfigError::MaxAge {
                value: 200.0,
                bound: 150
            }
        );
        for bad in [0.0, f64::NAN, -1.0] {
            assert!(
                Config {
                    max_age_ms: bad,
                    ..c
                }
                .validate(150)
                .is_err()
            );
        }
        assert_eq!(
            Config {
                max_age_ms: 100.0,
                fingers: [false; FINGERS],
                ..c
            }
            .validate(150)
            .unwrap_err(),
            ConfigError::NoFingers
        );
    }
}
