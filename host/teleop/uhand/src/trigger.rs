//! The uHand's side of a grasp trigger (`docs/teleop/uhand.md` section 9): when the pipeline
//! is *armed*, and the servos' *closed posture* commanded from outside the landmark pipeline,
//! sent as the protocol's own SET_PULSES frame; and the operator's own handover grasp through
//! the whole simulated pipeline for the comparison. The trigger itself (the in-hand cameras,
//! Fast Reactive Grasping Sec. IV-B-2: the power drill handed over by a person) lives in the
//! teleop trigger crate; the MediaPipe-to-uHand paper has no trigger (its Sec. 3.2.3 maps
//! every frame's landmarks to the servos).
//!
//! - [`ArmRule`]: armed = every finger extended and still for 0.5 s (the filtered servo angles
//!   read back as flexion, all at least `extended_min`, each finger's peak-to-peak at most
//!   `still_max`, over the last `hold_s` of frames that all saw the hand); [`armed_reference`]
//!   is the plain definition over the whole history;
//! - [`GraspLatch`]: the closed posture (every finger at flexion 0, the wrist the operator's)
//!   from the moment it is commanded until the operator's own command reaches the closed
//!   posture (the operator then owns the grasp, and opening releases it) or the pipeline opens
//!   the hand after losing it; an operator who keeps the hand open does not undo it;
//! - [`operator_handover`]: the operator holds the hand open until the drill is within reach,
//!   reacts and makes a fist; the time until the servos have closed halfway.

use std::collections::VecDeque;

use inhand_rng::{Rng, mix};
use inhand_teleop::filter::FilterKind;
use inhand_teleop::landmarks::NoiseModel;
use inhand_teleop::operator::{Profile, Script};
use serde::Serialize;
use thiserror::Error;

use crate::CHANNELS;
use crate::command::CommandState;
use crate::mapping::{Channels, Pwm};
use crate::pipeline::HostOutput;
use crate::protocol::Command;
use crate::rig::{RigSettings, RunRecord};
use crate::setup::{Session, SessionError};

/// The five fingers' channels (thumb, index, middle, ring, little); channel 5 is the wrist.
pub const FINGERS: usize = 5;

#[derive(Debug, Error, Clone, PartialEq)]
pub enum TriggerError {
    #[error("trigger setting `{field}` = {value}: {reason}")]
    Setting {
        field: &'static str,
        value: f64,
        reason: &'static str,
    },
}

fn in_unit(field: &'static str, value: f64) -> Result<f64, TriggerError> {
    if value.is_finite() && (0.0..=1.0).contains(&value) {
        Ok(value)
    } else {
        Err(TriggerError::Setting {
            field,
            value,
            reason: "must lie in [0, 1]",
        })
    }
}

/// The arming rule as written (*assumption*: "every finger extended and still for 0.5 s" in
/// numbers: extended is within 20 % of a channel's range of its extended end, still is a
/// peak-to-peak of at most 15 % of the range, 27 degrees on the paper's 0-180 channels: the
/// standard noise's filtered open hand wanders by up to 12 % on the thumb over half a second,
/// while a deliberate closure moves every finger by the whole range in 150-600 ms). A frame
/// without the hand (a tracking dropout) starts the half second again.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ArmSpec {
    pub extended_min: f64,
    pub still_max: f64,
    pub hold_s: f64,
}

impl Default for ArmSpec {
    fn default() -> Self {
        ArmSpec {
            extended_min: 0.8,
            still_max: 0.15,
            hold_s: 0.5,
        }
    }
}

/// A checked [`ArmSpec`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmConfig(ArmSpec);

impl ArmConfig {
    pub fn new(spec: ArmSpec) -> Result<Self, TriggerError> {
        in_unit("extended_min", spec.extended_min)?;
        in_unit("still_max", spec.still_max)?;
        if !(spec.hold_s.is_finite() && spec.hold_s > 0.0 && spec.hold_s <= 10.0) {
            return Err(TriggerError::Setting {
                field: "hold_s",
                value: spec.hold_s,
                reason: "must lie in (0, 10] s",
            });
        }
        Ok(ArmConfig(spec))
    }

    pub fn spec(&self) -> &ArmSpec {
        &self.0
    }
}

impl Default for ArmConfig {
    /// [`ArmSpec::default`], valid by construction (a test checks it through [`ArmConfig::new`]).
    fn default() -> Self {
        ArmConfig(ArmSpec::default())
    }
}

/// The five fingers' flexion (0 bent, 1 extended) of a frame's filtered servo angles, `None`
/// when the frame saw no hand or a filter has no state yet.
pub fn finger_flexion(channels: &Channels, out: &HostOutput) -> Option<[f64; FINGERS]> {
    let filtered = out.filtered.filter(|_| out.measured.is_some())?;
    Some(std::array::from_fn(|k| channels.flexion(k, filtered[k])))
}

/// Whether the frames `history` (time in seconds, flexion or no hand), the last one at `t`,
/// arm a trigger: the plain definition. The frames of the last `hold_s` (`t - hold_s` to `t`)
/// all saw the hand with every finger at least `extended_min` and each finger's peak-to-peak
/// at most `still_max`, and the hand was seen so at `t - hold_s` or before (the frame before
/// the window, or the window's first at exactly `t - hold_s`, saw it too).
pub fn armed_reference(config: &ArmConfig, history: &[(f64, Option<[f64; FINGERS]>)]) -> bool {
    let s = config.spec();
    let Some(&(t, _)) = history.last() else {
        return false;
    };
    let from = t - s.hold_s;
    let ok = |f: &Option<[f64; FINGERS]>| f.is_some_and(|f| f.iter().all(|&n| n >= s.extended_min));
    let start = history
        .iter()
        .position(|(ti, _)| *ti >= from)
        .unwrap_or(history.len());
    let window = &history[start..];
    if !window.iter().all(|(_, f)| ok(f)) {
        return false;
    }
    let covered = history[start].0 <= from || (start > 0 && ok(&history[start - 1].1));
    if !covered {
        return false;
    }
    (0..FINGERS).all(|k| {
        let v = window.iter().filter_map(|(_, f)| f.map(|f| f[k]));
        let (lo, hi) = v.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
            (lo.min(x), hi.max(x))
        });
        hi - lo <= s.still_max
    })
}

/// The arming rule frame by frame: the frames of the current window and, for the coverage,
/// whether the frame just before it qualified.
#[derive(Clone, Debug)]
pub struct ArmRule {
    config: ArmConfig,
    window: VecDeque<(f64, [f64; FINGERS])>,
    before_ok: bool,
    armed_frames: u64,
}

impl ArmRule {
    pub fn new(config: ArmConfig) -> Self {
        ArmRule {
            config,
            window: VecDeque::new(),
            before_ok: false,
            armed_frames: 0,
        }
    }

    /// One frame at `t_s` (in time order) with its fingers' flexion, or `None` without a hand.
    pub fn process(&mut self, t_s: f64, flexion: Option<[f64; FINGERS]>) -> bool {
        let s = *self.config.spec();
        let from = t_s - s.hold_s;
        let ok = flexion.filter(|f| f.iter().all(|&n| n >= s.extended_min));
        match ok {
            None => {
                self.window.clear();
                self.before_ok = false;
                return false;
            }
            Some(f) => self.window.push_back((t_s, f)),
        }
        while self.window.front().is_some_and(|(ti, _)| *ti < from) {
            self.window.pop_front();
            self.before_ok = true;
        }
        let covered = self.window.front().is_some_and(|(ti, _)| *ti <= from) || self.before_ok;
        let still = (0..FINGERS).all(|k| {
            let (lo, hi) = self
                .window
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), (_, f)| {
                    (lo.min(f[k]), hi.max(f[k]))
                });
            hi - lo <= s.still_max
        });
        let armed = covered && still;
        if armed {
            self.armed_frames += 1;
        }
        armed
    }

    /// Frames that were armed so far.
    pub fn armed_frames(&self) -> u64 {
        self.armed_frames
    }
}

/// Why a latched grasp ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Release {
    /// The operator's own command reached the closed posture: they hold it now.
    OperatorGrasp,
    /// The pipeline lost the hand for longer than its hold and opens it.
    HandLost,
}

/// What the latch sends for one frame.
#[derive(Clone, Debug, PartialEq)]
pub struct LatchOutput {
    pub pulses: [u16; CHANNELS],
    /// The SET_PULSES frame of `pulses`.
    pub bytes: Vec<u8>,
    pub latched: bool,
    pub released: Option<Release>,
}

/// Counters.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct LatchStats {
    pub commands: u64,
    pub refused: u64,
    pub frames_latched: u64,
    pub released_by_operator: u64,
    pub released_hand_lost: u64,
}

/// The closed posture commanded from outside, over the operator's commands (see the module
/// docs for when it holds and when it ends).
#[derive(Clone, Debug)]
pub struct GraspLatch {
    channels: Channels,
    pwm: Pwm,
    /// The operator's command counts as closed at or below this flexion on every finger.
    release_flexion: f64,
    latched: bool,
    last_state: Option<CommandState>,
    stats: LatchStats,
}

impl GraspLatch {
    /// `release_flexion` in [0, 1] (0.15 by default: the operator's fist within 15 % of the
    /// closed end on every finger).
    pub fn new(channels: Channels, pwm: Pwm, release_flexion: f64) -> Result<Self, TriggerError> {
        in_unit("release_flexion", release_flexion)?;
        Ok(GraspLatch {
            channels,
            pwm,
            release_flexion,
            latched: false,
            last_state: None,
            stats: LatchStats::default(),
        })
    }

    /// The closed posture's pulses: every finger at flexion 0, the wrist's pulse kept.
    pub fn closed_pulses(&self, wrist_us: u16) -> [u16; CHANNELS] {
        std::array::from_fn(|k| {
            if k < FINGERS {
                self.pwm.pulse_us(self.channels.angle(k, 0.0))
            } else {
                wrist_us
            }
        })
    }

    /// Commands the closed posture from the next frame on. Refused (`false`) before the
    /// pipeline has followed a hand and while it is holding or opening after losing it (no
    /// operator to release it).
    pub fn command_closed(&mut self) -> bool {
        let tracking = matches!(
            self.last_state,
            Some(CommandState::Tracking | CommandState::Reacquired)
        );
        if !tracking {
            self.stats.refused += 1;
            return false;
        }
        self.stats.commands += 1;
        self.latched = true;
        true
    }

    pub fn latched(&self) -> bool {
        self.latched
    }

    pub fn stats(&self) -> LatchStats {
        self.stats
    }

    /// One frame of the PC side: its output passed through, or the closed posture while
    /// latched.
    pub fn process(&mut self, out: &HostOutput) -> LatchOutput {
        self.last_state = Some(out.state);
        let mut released = None;
        if self.latched {
            if out.state == CommandState::Neutral {
                released = Some(Release::HandLost);
                self.stats.released_hand_lost += 1;
            } else if (0..FINGERS)
                .all(|k| self.channels.flexion(k, out.command[k].deg()) <= self.release_flexion)
            {
                released = Some(Release::OperatorGrasp);
                self.stats.released_by_operator += 1;
            }
            if released.is_some() {
                self.latched = false;
            }
        }
        if self.latched {
            self.stats.frames_latched += 1;
            let pulses = self.closed_pulses(out.pulses[FINGERS]);
            LatchOutput {
                pulses,
                bytes: Command::SetPulses(pulses).encode(),
                latched: true,
                released,
            }
        } else {
            LatchOutput {
                pulses: out.pulses,
                bytes: out.bytes.clone(),
                latched: false,
                released,
            }
        }
    }
}

/// The handover's operator model as written (s).
///
/// The person brings the drill from 550 mm to 110 mm at 300 mm/s (the in-hand handover's
/// person, design.md section 8.5), so it is within the hand's 180 mm reach
/// `(550 - 180) / 300` = 1.233 s after the approach starts. The operator sees that and makes
/// a fist after a reaction drawn uniformly from 168-180 ms (the Fast Reactive Grasping
/// paper's persons on the falling ruler, Sec. IV-B-1: the fastest visual reaction of that
/// paper; a handover's decision is slower, so this favours the operator), closing in 150 ms
/// (the high-speed hand paper's human closure, Sec. 4.3).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct HandoverSpec {
    /// From the script's start (the link ready) to the drill within reach.
    pub reach_s: f64,
    pub reaction_min_s: f64,
    pub reaction_max_s: f64,
    pub closure_s: f64,
    /// The servos have closed on the drill when every finger's servo is at or below this
    /// flexion (*assumption*: the handle is met halfway through the closure).
    pub contact_flexion: f64,
    /// How long the fist is held, s.
    pub hold_s: f64,
}

impl Default for HandoverSpec {
    fn default() -> Self {
        HandoverSpec {
            reach_s: (550.0 - 180.0) / 300.0,
            reaction_min_s: 0.168,
            reaction_max_s: 0.180,
            closure_s: 0.150,
            contact_flexion: 0.5,
            hold_s: 1.0,
        }
    }
}

/// One operator handover, s after the drill came within reach.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct HandoverResult {
    pub reaction_s: f64,
    /// The PC side first commanded every finger at or below the contact flexion.
    pub commanded_s: Option<f64>,
    /// The servos reached it (the operator's grasp time).
    pub closed_s: Option<f64>,
    /// The arming rule held in the frame before the drill came within reach.
    pub armed_at_reach: bool,
}

/// The operator script of one handover: the open hand until the onset, the fist.
pub fn handover_script(spec: &HandoverSpec, onset_s: f64) -> Result<Script, SessionError> {
    let text = format!(
        "name = \"handover\"\n[[step]]\npose = \"open\"\nhold_s = {onset_s}\n\
         [[step]]\npose = \"fist\"\nmove_s = {}\nhold_s = {}\n",
        spec.closure_s, spec.hold_s
    );
    Ok(Script::from_toml(&text, "handover")?)
}

/// Runs trial `trial` of `seed` of the operator's own handover grasp through the whole
/// simulated pipeline (landmarks, PC side, serial over a pseudo-terminal, the firmware,
/// PCA9685 and servos) with the given noise and filter, and measures it; the run record too.
pub fn operator_handover(
    spec: &HandoverSpec,
    profile: &Profile,
    noise: NoiseModel,
    filter: FilterKind,
    seed: u64,
    trial: u64,
) -> Result<(HandoverResult, RunRecord), SessionError> {
    let trial_seed = mix(seed, trial);
    let mut rng = Rng::new(mix(trial_seed, 0x4a0d));
    let reaction_s =
        spec.reaction_min_s + (spec.reaction_max_s - spec.reaction_min_s) * rng.f32() as f64;
    let onset = spec.reach_s + reaction_s;
    let session = Session {
        profile: profile.clone(),
        script: handover_script(spec, onset)?,
        noise,
        filter,
        seconds: Some(onset + spec.closure_s + spec.hold_s),
        seed: trial_seed,
        calibration: None,
        rig: RigSettings::default(),
    };
    let (rec, _) = session.run(&mut |_| {})?;
    let channels = session.spec()?.host.channels;
    let closed_at = |samples: &mut dyn Iterator<Item = (f64, [f64; CHANNELS])>| {
        samples
            .filter(|(t, _)| *t >= spec.reach_s)
            .find(|(_, a)| (0..FINGERS).all(|k| channels.flexion(k, a[k]) <= spec.contact_flexion))
            .map(|(t, _)| t - spec.reach_s)
    };
    let commanded = closed_at(&mut rec.frames.iter().map(|f| (f.arrival_s, f.command)));
    let closed = closed_at(&mut rec.robot.iter().copied());
    let mut rule = ArmRule::new(ArmConfig::default());
    let mut armed_at_reach = false;
    for f in rec.frames.iter().take_while(|f| f.arrival_s < spec.reach_s) {
        let flex = f
            .filtered
            .filter(|_| f.measured.is_some())
            .map(|a| std::array::from_fn(|k| channels.flexion(k, a[k])));
        armed_at_reach = rule.process(f.arrival_s, flex);
    }
    Ok((
        HandoverResult {
            reaction_s,
            commanded_s: commanded,
            closed_s: closed,
            armed_at_reach,
        },
        rec,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hand_sim::{HandInput, HandSim};
    use crate::mapping::ServoAngle;
    use crate::servo::ServoLoad;
    use crate::setup::hand_config;
    use inhand_teleop::landmarks::NoiseConfig;
    use proptest::prelude::*;

    fn output(state: CommandState, command_deg: f64, wrist_us: u16) -> HostOutput {
        let ch = Channels::paper();
        let pwm = Pwm::standard();
        let command: [ServoAngle; CHANNELS] = std::array::from_fn(|k| ch.clamp(k, command_deg));
        let mut pulses = command.map(|a| pwm.pulse_us(a));
        pulses[FINGERS] = wrist_us;
        HostOutput {
            t_s: 0.0,
            measured: Some([command_deg; CHANNELS]),
            filtered: Some([command_deg; CHANNELS]),
            missing: None,
            command,
            state,
            pulses,
            bytes: Command::SetPulses(pulses).encode(),
        }
    }

    #[test]
    fn the_default_rule_is_valid_and_bad_settings_are_named() {
        assert_eq!(
            ArmConfig::new(ArmSpec::default()).unwrap(),
            ArmConfig::default()
        );
        let bad = ArmSpec {
            hold_s: 0.0,
            ..ArmSpec::default()
        };
        assert!(matches!(
            ArmConfig::new(bad),
            Err(TriggerError::Setting {
                field: "hold_s",
                ..
            })
        ));
        let bad = ArmSpec {
            extended_min: f64::NAN,
            ..ArmSpec::default()
        };
        assert!(matches!(
            ArmConfig::new(bad),
            Err(TriggerError::Setting {
                field: "extended_min",
                ..
            })
        ));
        assert!(GraspLatch::new(Channels::paper(), Pwm::standard(), 1.5).is_err());
    }

    #[test]
    fn armed_after_half_a_second_of_still_extended_fingers() {
        let mut rule = ArmRule::new(ArmConfig::default());
        let frame = 1.0 / 24.0;
        let open = Some([0.95; FINGERS]);
        let mut first = None;
        for i in 0..24 {
            let t = i as f64 * frame;
            if rule.process(t, open) && first.is_none() {
                first = Some(i);
            }
        }
        // 0.5 s at 24 fps: frame 12 is the first whose window starts at or after frame 0.
        assert_eq!(first, Some(12));
        // A bent finger, a lost hand, a moving finger each disarm it.
        let mut bent = [0.95; FINGERS];
        bent[2] = 0.7;
        assert!(!rule.process(1.0, Some(bent)));
        assert!(!rule.process(1.0 + frame, open));
        let mut rule = ArmRule::new(ArmConfig::default());
        for i in 0..30 {
            let t = i as f64 * frame;
            let wobble = if i % 2 == 0 { 0.82 } else { 0.99 };
            let mut f = [0.95; FINGERS];
            f[4] = wobble;
            assert!(!rule.process(t, Some(f)), "frame {i}");
        }
        assert!(!rule.process(10.0, None));
    }

    proptest! {
        /// The frame-by-frame rule against the plain definition over the whole history, on
        /// random frame times, lost hands and flexions near the thresholds.
        #[test]
        fn the_rule_matches_its_definition(
            frames in proptest::collection::vec(
                (1u32..80, proptest::option::weighted(0.9, proptest::collection::vec(0.75f64..1.0, FINGERS))),
                1..120,
            ),
        ) {
            let config = ArmConfig::default();
            let mut rule = ArmRule::new(config);
            let mut history = Vec::new();
            let mut t = 0.0;
            for (dt_ms, f) in frames {
                t += f64::from(dt_ms) / 1000.0;
                let f = f.map(|v| std::array::from_fn(|k| v[k]));
                history.push((t, f));
                let fast = rule.process(t, f);
                prop_assert_eq!(fast, armed_reference(&config, &history), "at {}", t);
            }
        }
    }

    #[test]
    fn the_latch_holds_the_closed_posture_until_the_operator_grasps_or_is_lost() {
        let pwm = Pwm::standard();
        let mut latch = GraspLatch::new(Channels::paper(), pwm, 0.15).unwrap();
        // Nothing to latch onto before the pipeline follows a hand.
        assert!(!latch.command_closed());
        let open = output(CommandState::Tracking, 175.0, 1400);
        let out = latch.process(&open);
        assert_eq!(
            (out.latched, out.bytes.clone()),
            (false, open.bytes.clone())
        );
        assert!(latch.command_closed());
        let closed_us = pwm.pulse_us(Channels::paper().angle(0, 0.0));
        for _ in 0..10 {
            let out = latch.process(&open);
            assert!(out.latched);
            assert_eq!(
                out.pulses,
                [closed_us, closed_us, closed_us, closed_us, closed_us, 1400]
            );
            assert_eq!(out.bytes, Command::SetPulses(out.pulses).encode());
        }
        // Half closed by the operator: still latched; at the fist, the operator holds it.
        assert!(
            latch
                .process(&output(CommandState::Tracking, 90.0, 1400))
                .latched
        );
        let fist = output(CommandState::Tracking, 10.0, 1400);
        assert!(Channels::paper().flexion(0, 10.0) <= 0.15);
        let out = latch.process(&fist);
        assert_eq!(
            (out.latched, out.released),
            (false, Some(Release::OperatorGrasp))
        );
        assert_eq!(out.bytes, fist.bytes);
        // ... and opening releases it.
        assert!(!latch.process(&open).latched);
        // A hand lost for longer than the hold opens a latched grasp; no command meanwhile.
        assert!(latch.command_closed());
        assert!(
            latch
                .process(&output(CommandState::Holding, 175.0, 1400))
                .latched
        );
        assert!(!latch.command_closed(), "refused while holding");
        let out = latch.process(&output(CommandState::Neutral, 175.0, 1400));
        assert_eq!(
            (out.latched, out.released),
            (false, Some(Release::HandLost))
        );
        let s = latch.stats();
        assert_eq!(
            (
                s.commands,
                s.refused,
                s.released_by_operator,
                s.released_hand_lost
            ),
            (2, 2, 1, 1)
        );
    }

    /// The closed posture's frame through the firmware's own parser, its PCA9685 driver and the
    /// simulated servos: the fingers end at the closed angles, the wrist where it was told.
    #[test]
    fn the_closed_posture_reaches_the_servos_over_the_serial_protocol() {
        let ch = Channels::paper();
        let latch = GraspLatch::new(ch, Pwm::standard(), 0.15).unwrap();
        let pulses = latch.closed_pulses(1500);
        let bytes = Command::SetPulses(pulses).encode();
        assert_eq!(bytes.len(), 17);
        let mut hand = HandSim::new(&hand_config(&ch, 3).unwrap()).unwrap();
        let load = [ServoLoad::Free; CHANNELS];
        let mut angles = [0.0; CHANNELS];
        for ms in 0..1500 {
            let rx: &[u8] = if ms == 10 { &bytes } else { &[] };
            angles = hand
                .tick(HandInput {
                    rx,
                    dt_us: 1000,
                    load,
                })
                .angles_deg;
        }
        for (k, a) in angles.iter().enumerate().take(FINGERS) {
            assert!((a - ch.angle(k, 0.0).deg()).abs() < 2.0, "finger {k}: {a}");
        }
        assert!((angles[FINGERS] - 90.0).abs() < 2.0, "{angles:?}");
    }

    /// The operator's own handover through the whole pipeline: armed while holding the hand
    /// open, then reaction, the fist, the 24 fps landmarks, the filter, the command stage's
    /// rate limit, the serial link and the servos (clean landmarks: the standard noise's
    /// tracking dropouts restart the arming rule's half second, section 9 of the docs).
    #[test]
    fn the_operator_grasps_after_reaction_and_the_pipeline() {
        let profile = Profile::load("adult_m").unwrap();
        let noise = NoiseConfig::clean().validate().unwrap();
        let (r, rec) = operator_handover(
            &HandoverSpec::default(),
            &profile,
            noise,
            FilterKind::Kalman,
            1,
            0,
        )
        .unwrap();
        assert!(r.armed_at_reach, "{r:?}");
        assert!((0.168..=0.180).contains(&r.reaction_s));
        let commanded = r.commanded_s.unwrap();
        let closed = r.closed_s.unwrap();
        assert!(commanded > r.reaction_s + 0.05, "{r:?}");
        assert!(closed > commanded && closed < 1.5, "{r:?}");
        assert!(!rec.frames.is_empty() && !rec.robot.is_empty());
    }
}
