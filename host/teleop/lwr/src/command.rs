//! The command logic of the camera PC: the flexion codes and the wrist, one camera frame at a
//! time, through a phase-gated state machine with dwell times (arm-and-hand paper, Sec. III:
//! "index finger is associated to the first quadrant, middle finger to the second quadrant and
//! so on"; the pinch, tripod and power codes; `docs/teleop/lwr.md` section 6).
//!
//! `CALIB -> IDLE -> (a quadrant code stable for the dwell, then the open hand) -> REACH(q) ->
//! (a grasp code stable for the dwell while the wrist is still) -> GRASP -> (the closing time)
//! -> HOLD -> (the open hand stable for the release time) -> RELEASE -> (the retreat time) ->
//! IDLE`. Each phase accepts only its own codes: a quadrant code in REACH (the index finger
//! alone is "quadrant 1", the first step of many a flexion towards a fist) is never taken, and a
//! grasp code must outlast the dwell, which the transitional codes on the way to `11111` do not.
//! From the first flexed finger in REACH the wrist sent is frozen at its last open-hand value,
//! so the flexion does not drag the arm.
//!
//! The paper gives the codes only; the phases, dwell times, speed gate, release and the lost-hand
//! rule are assumptions, listed with their reasons in the docs.

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::code::{CameraCommand, FlexBits, GraspType, Phase, Quadrant};

#[derive(Debug, Clone, PartialEq, Error)]
pub enum CommandError {
    #[error("command setting {field} = {value}: {reason}")]
    Setting {
        field: &'static str,
        value: f64,
        reason: &'static str,
    },
}

/// The command logic's settings, as written.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CommandConfig {
    /// Camera frames per second.
    pub frame_rate_hz: f64,
    /// How long a quadrant or grasp code must be seen without a break.
    pub dwell_s: f64,
    /// The wrist must move slower than this (m/s) over the dwell for a grasp to be taken.
    pub grasp_speed_m_s: f64,
    /// How long the robot hand takes to close: GRASP lasts this long, then HOLD.
    pub close_s: f64,
    /// How long the open hand must be seen in HOLD before the release.
    pub release_s: f64,
    /// How long RELEASE (open and retreat) lasts before IDLE.
    pub retreat_s: f64,
    /// With neither flexion bits nor wrist for this long the hand counts as lost.
    pub lost_s: f64,
}

impl Default for CommandConfig {
    /// 30 fps; 0.5 s dwell; 2 cm/s; 1 s to close; 1 s of open hand to release; 1 s to
    /// retreat; lost after 0.5 s.
    fn default() -> Self {
        CommandConfig {
            frame_rate_hz: 30.0,
            dwell_s: 0.5,
            grasp_speed_m_s: 0.02,
            close_s: 1.0,
            release_s: 1.0,
            retreat_s: 1.0,
            lost_s: 0.5,
        }
    }
}

/// [`CommandConfig`] in whole frames, checked.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandSettings {
    dwell: u32,
    close: u32,
    release: u32,
    retreat: u32,
    lost: u32,
    /// The most the wrist may move over the dwell window (m).
    still_m: f64,
}

fn frames(field: &'static str, seconds: f64, rate: f64) -> Result<u32, CommandError> {
    let n = (seconds * rate).round();
    if !(seconds.is_finite() && seconds > 0.0 && (1.0..=1e6).contains(&n)) {
        return Err(CommandError::Setting {
            field,
            value: seconds,
            reason: "must be positive and at least one frame, at most 1e6 frames",
        });
    }
    Ok(n as u32)
}

impl CommandConfig {
    pub fn validate(self) -> Result<CommandSettings, CommandError> {
        let rate = self.frame_rate_hz;
        if !(rate.is_finite() && (1.0..=1000.0).contains(&rate)) {
            return Err(CommandError::Setting {
                field: "frame_rate_hz",
                value: rate,
                reason: "must be in [1, 1000]",
            });
        }
        if !(self.grasp_speed_m_s.is_finite() && self.grasp_speed_m_s > 0.0) {
            return Err(CommandError::Setting {
                field: "grasp_speed_m_s",
                value: self.grasp_speed_m_s,
                reason: "must be positive and finite",
            });
        }
        let dwell = frames("dwell_s", self.dwell_s, rate)?;
        Ok(CommandSettings {
            dwell,
            close: frames("close_s", self.close_s, rate)?,
            release: frames("release_s", self.release_s, rate)?,
            retreat: frames("retreat_s", self.retreat_s, rate)?,
            lost: frames("lost_s", self.lost_s, rate)?,
            still_m: self.grasp_speed_m_s * f64::from(dwell) / rate,
        })
    }
}

impl CommandSettings {
    /// The dwell in frames (15 at the defaults).
    pub fn dwell_frames(&self) -> u32 {
        self.dwell
    }
}

/// What the logic did, counted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct CommandStats {
    pub frames: u64,
    pub quadrants_confirmed: u64,
    /// A confirmed quadrant replaced by another one (in IDLE only).
    pub quadrant_switches: u64,
    pub grasps_confirmed: u64,
    /// Frames whose code is a quadrant or grasp code the phase does not accept.
    pub gated_codes: u64,
    /// Grasp codes stable for the dwell but refused because the wrist moved.
    pub grasps_refused_moving: u64,
    pub releases: u64,
    pub hands_lost: u64,
}

/// The logic's state between frames.
#[derive(Debug, Clone)]
struct State {
    phase: Phase,
    quadrant: Option<Quadrant>,
    grasp: Option<GraspType>,
    /// The code seen and for how many frames in a row.
    code: FlexBits,
    run: u32,
    /// Frames spent in the current phase.
    in_phase: u32,
    /// Frames in a row with nothing seen.
    unseen: u32,
    /// The last wrist seen with the open hand (REACH's frozen value).
    open_wrist: Option<[f32; 3]>,
    frozen: bool,
    /// The wrist over the dwell window, newest last (`None` when not seen).
    history: VecDeque<Option<[f32; 3]>>,
}

/// The phase-gated command logic: one [`CommandLogic::tick`] per camera frame.
#[derive(Debug, Clone)]
pub struct CommandLogic {
    settings: CommandSettings,
    state: State,
    stats: CommandStats,
}

impl CommandLogic {
    pub fn new(settings: CommandSettings) -> Self {
        CommandLogic {
            settings,
            state: State {
                phase: Phase::Calib,
                quadrant: None,
                grasp: None,
                code: FlexBits::OPEN,
                run: 0,
                in_phase: 0,
                unseen: 0,
                open_wrist: None,
                frozen: false,
                history: VecDeque::with_capacity(settings.dwell as usize + 1),
            },
            stats: CommandStats::default(),
        }
    }

    pub fn stats(&self) -> CommandStats {
        self.stats
    }

    pub fn phase(&self) -> Phase {
        self.state.phase
    }

    /// Whether the wrist sent is the frozen open-hand value.
    pub fn wrist_frozen(&self) -> bool {
        self.state.frozen
    }

    fn enter(&mut self, phase: Phase) {
        self.state.phase = phase;
        self.state.in_phase = 0;
    }

    /// The wrist moved less than the still distance over the dwell window (all of it seen).
    fn wrist_still(&self) -> bool {
        let h = &self.state.history;
        if h.len() <= self.settings.dwell as usize || h.iter().any(Option::is_none) {
            return false;
        }
        match (h.front().copied().flatten(), h.back().copied().flatten()) {
            (Some(a), Some(b)) => {
                let d: f64 = a
                    .iter()
                    .zip(&b)
                    .map(|(x, y)| f64::from(x - y).powi(2))
                    .sum::<f64>()
                    .sqrt();
                d < self.settings.still_m
            }
            _ => false,
        }
    }

    /// One camera frame: the flexion bits (`None` before calibration or when unknown: the
    /// dwell counters neither advance nor reset, and the last bits are sent) and the wrist in
    /// the camera frame (`None` when not seen).
    pub fn tick(&mut self, flex: Option<FlexBits>, wrist: Option<[f32; 3]>) -> CameraCommand {
        self.stats.frames += 1;
        let wrist = wrist.filter(|w| w.iter().all(|v| v.is_finite()));
        let st = &mut self.state;
        st.in_phase = st.in_phase.saturating_add(1);
        st.history.push_back(wrist);
        while st.history.len() > self.settings.dwell as usize + 1 {
            st.history.pop_front();
        }
        if flex.is_none() && wrist.is_none() {
            st.unseen = st.unseen.saturating_add(1);
        } else {
            st.unseen = 0;
        }
        if let Some(bits) = flex {
            if bits == st.code {
                st.run = st.run.saturating_add(1);
            } else {
                st.code = bits;
                st.run = 1;
            }
        }
        if self.state.unseen == self.settings.lost {
            self.hand_lost();
        }
        if flex.is_some() {
            self.step();
        }
        self.output(wrist)
    }

    /// The hand lost for the lost time: a phase before the grasp falls back to IDLE (CALIB
    /// stays, a held object stays held, a release runs on).
    fn hand_lost(&mut self) {
        self.stats.hands_lost += 1;
        if matches!(self.state.phase, Phase::Idle | Phase::Reach | Phase::Grasp) {
            self.state.quadrant = None;
            self.state.grasp = None;
            self.state.frozen = false;
            self.state.open_wrist = None;
            self.enter(Phase::Idle);
        }
    }

    fn step(&mut self) {
        let s = self.settings;
        let code = self.state.code;
        let stable = self.state.run >= s.dwell;
        let just_stable = self.state.run == s.dwell;
        match self.state.phase {
            Phase::Calib => {
                if code == FlexBits::OPEN {
                    self.enter(Phase::Idle);
                }
            }
            Phase::Idle => {
                if GraspType::from_code(code).is_some() {
                    self.stats.gated_codes += 1;
                }
                if let Some(q) = Quadrant::from_code(code)
                    && just_stable
                {
                    match self.state.quadrant {
                        Some(old) if old != q => self.stats.quadrant_switches += 1,
                        Some(_) => {}
                        None => self.stats.quadrants_confirmed += 1,
                    }
                    self.state.quadrant = Some(q);
                }
                if code == FlexBits::OPEN && self.state.quadrant.is_some() {
                    self.state.open_wrist = None;
                    self.state.frozen = false;
                    self.enter(Phase::Reach);
                }
            }
            Phase::Reach => {
                if Quadrant::from_code(code).is_some() {
                    self.stats.gated_codes += 1;
                }
                if let Some(g) = GraspType::from_code(code)
                    && stable
                {
                    if self.wrist_still() {
                        self.stats.grasps_confirmed += 1;
                        self.state.grasp = Some(g);
                        self.enter(Phase::Grasp);
                    } else if just_stable {
                        self.stats.grasps_refused_moving += 1;
                    }
                }
            }
            Phase::Grasp => {
                if self.state.in_phase >= s.close {
                    self.enter(Phase::Hold);
                }
            }
            Phase::Hold => {
                if code == FlexBits::OPEN && self.state.run >= s.release {
                    self.stats.releases += 1;
                    self.enter(Phase::Release);
                }
            }
            Phase::Release => {
                if self.state.in_phase >= s.retreat {
                    self.state.quadrant = None;
                    self.state.grasp = None;
                    self.state.frozen = false;
                    self.state.open_wrist = None;
                    self.enter(Phase::Idle);
                }
            }
        }
    }

    fn output(&mut self, wrist: Option<[f32; 3]>) -> CameraCommand {
        let st = &mut self.state;
        let open = st.code == FlexBits::OPEN;
        let sent = match st.phase {
            Phase::Reach if open => {
                st.frozen = false;
                if wrist.is_some() {
                    st.open_wrist = wrist;
                }
                wrist
            }
            Phase::Reach => {
                st.frozen = st.open_wrist.is_some();
                st.open_wrist.or(wrist)
            }
            // From the grasp on the arm stays where the reach left it.
            Phase::Grasp | Phase::Hold | Phase::Release => st.open_wrist.or(wrist),
            Phase::Calib | Phase::Idle => wrist,
        };
        CameraCommand {
            phase: st.phase,
            quadrant: st.quadrant,
            grasp: st.grasp,
            flex: st.code,
            wrist_m: sent,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bits(s: &str) -> FlexBits {
        let f: Vec<bool> = s.chars().map(|c| c == '1').collect();
        FlexBits::from_flags(f.try_into().unwrap())
    }

    fn logic() -> CommandLogic {
        CommandLogic::new(CommandConfig::default().validate().unwrap())
    }

    const STILL: [f32; 3] = [0.0, 0.0, 0.9];

    /// Feeds `n` frames of `code` with the wrist at `w`; returns the last command.
    fn feed(l: &mut CommandLogic, code: &str, n: u32, w: [f32; 3]) -> CameraCommand {
        let mut last = None;
        for _ in 0..n {
            last = Some(l.tick(Some(bits(code)), Some(w)));
        }
        last.unwrap()
    }

    /// Calibrated, quadrant `q`'s finger held for the dwell, then the open hand: REACH.
    fn reaching(code: &str) -> CommandLogic {
        let mut l = logic();
        assert_eq!(feed(&mut l, "00000", 3, STILL).phase, Phase::Idle);
        let c = feed(&mut l, code, 15, STILL);
        assert_eq!(c.phase, Phase::Idle);
        assert!(c.quadrant.is_some());
        assert_eq!(feed(&mut l, "00000", 1, STILL).phase, Phase::Reach);
        l
    }

    #[test]
    fn settings_in_frames_and_refusals() {
        let s = CommandConfig::default().validate().unwrap();
        assert_eq!(s.dwell_frames(), 15);
        assert_eq!(s.release, 30);
        assert!((s.still_m - 0.01).abs() < 1e-12);
        let bad = CommandConfig {
            dwell_s: f64::NAN,
            ..CommandConfig::default()
        };
        assert!(matches!(
            bad.validate(),
            Err(CommandError::Setting {
                field: "dwell_s",
                ..
            })
        ));
        let bad = CommandConfig {
            frame_rate_hz: 0.0,
            ..CommandConfig::default()
        };
        assert!(bad.validate().is_err());
    }

    #[test]
    fn calibration_waits_for_bits_and_the_open_hand() {
        let mut l = logic();
        assert_eq!(l.tick(None, Some(STILL)).phase, Phase::Calib);
        assert_eq!(feed(&mut l, "01000", 20, STILL).phase, Phase::Calib);
        assert_eq!(feed(&mut l, "00000", 1, STILL).phase, Phase::Idle);
    }

    #[test]
    fn a_quadrant_needs_the_whole_dwell_and_then_the_open_hand() {
        for (code, n) in [("01000", 1), ("00100", 2), ("00010", 3), ("00001", 4)] {
            let mut l = logic();
            feed(&mut l, "00000", 2, STILL);
            // 14 frames are not enough.
            feed(&mut l, code, 14, STILL);
            let c = feed(&mut l, "00000", 5, STILL);
            assert_eq!((c.phase, c.quadrant), (Phase::Idle, None));
            let c = feed(&mut l, code, 15, STILL);
            assert_eq!(c.quadrant.map(Quadrant::number), Some(n));
            assert_eq!(c.phase, Phase::Idle);
            // Still flexed: no reach yet.
            assert_eq!(feed(&mut l, code, 10, STILL).phase, Phase::Idle);
            let c = feed(&mut l, "00000", 1, STILL);
            assert_eq!(
                (c.phase, c.quadrant.map(Quadrant::number)),
                (Phase::Reach, Some(n))
            );
        }
    }

    /// The flexion towards `target` adding one finger every `per` frames in `order` (finger
    /// indices, thumb 0), then holding it.
    fn flex_in_order(
        l: &mut CommandLogic,
        order: &[usize],
        per: u32,
        hold: u32,
    ) -> Vec<CameraCommand> {
        let mut flags = [false; 5];
        let mut out = Vec::new();
        for &f in order {
            flags[f] = true;
            for _ in 0..per {
                out.push(l.tick(Some(FlexBits::from_flags(flags)), Some(STILL)));
            }
        }
        for _ in 0..hold {
            out.push(l.tick(Some(FlexBits::from_flags(flags)), Some(STILL)));
        }
        out
    }

    #[test]
    fn transitional_codes_on_the_way_to_a_fist_never_switch_the_quadrant() {
        // Orders people close a fist in: index first (passes the quadrant-1 code), little first
        // (quadrant 4), thumb first, then index (passes pinch and tripod), middle-ring first.
        let orders: [&[usize]; 5] = [
            &[1, 2, 3, 4, 0],
            &[4, 3, 2, 1, 0],
            &[0, 1, 2, 3, 4],
            &[2, 3, 1, 4, 0],
            &[3, 4, 2, 1, 0],
        ];
        for start in ["01000", "00100", "00010", "00001"] {
            for order in orders {
                // Each transitional code lasts 4-12 frames (0.13-0.4 s), under the dwell.
                for per in [4, 8, 12] {
                    let mut l = reaching(start);
                    let q = l.state.quadrant;
                    let out = flex_in_order(&mut l, order, per, 20);
                    assert!(
                        out.iter().all(|c| c.quadrant == q),
                        "{start} {order:?} {per}"
                    );
                    let last = out.last().unwrap();
                    assert_eq!(
                        last.grasp,
                        Some(GraspType::Power),
                        "{start} {order:?} {per}"
                    );
                    assert_eq!(l.stats().quadrant_switches, 0);
                    assert_eq!(l.stats().grasps_confirmed, 1);
                    // No other grasp before power.
                    assert!(
                        out.iter()
                            .all(|c| c.grasp.is_none_or(|g| g == GraspType::Power))
                    );
                }
            }
        }
    }

    #[test]
    fn pinch_and_tripod_are_taken_after_the_dwell_with_a_still_wrist() {
        for (order, grasp) in [
            (&[1usize, 0][..], GraspType::Pinch),
            (&[0, 1, 2][..], GraspType::Tripod),
        ] {
            let mut l = reaching("01000");
            let out = flex_in_order(&mut l, order, 5, 20);
            assert_eq!(out.last().unwrap().grasp, Some(grasp));
            assert_eq!(out.last().unwrap().phase, Phase::Grasp);
        }
    }

    #[test]
    fn a_moving_wrist_delays_the_grasp_until_it_is_still() {
        let mut l = reaching("01000");
        // 3 cm/s along x while the fist is held.
        let mut out = Vec::new();
        for k in 0..30 {
            let w = [0.001 * k as f32, 0.0, 0.9];
            out.push(l.tick(Some(bits("11111")), Some(w)));
        }
        assert!(out.iter().all(|c| c.grasp.is_none()));
        assert_eq!(l.stats().grasps_refused_moving, 1);
        let c = feed(&mut l, "11111", 16, [0.03, 0.0, 0.9]);
        assert_eq!(c.grasp, Some(GraspType::Power));
    }

    #[test]
    fn the_wrist_is_frozen_at_its_last_open_hand_value_during_the_flexion() {
        let mut l = reaching("01000");
        for k in 0..10 {
            let c = l.tick(Some(bits("00000")), Some([0.01 * k as f32, 0.0, 0.9]));
            assert_eq!(c.wrist_m, Some([0.01 * k as f32, 0.0, 0.9]));
        }
        let last_open = [0.01 * 9.0f32, 0.0, 0.9];
        // The flexion drags the wrist marker by a few mm; the sent wrist does not move.
        for k in 0..40 {
            let code = if k < 5 { "01000" } else { "11111" };
            let c = l.tick(
                Some(bits(code)),
                Some([0.09 + 0.0002 * k as f32, 0.001, 0.9]),
            );
            assert_eq!(c.wrist_m, Some(last_open), "frame {k}");
            assert!(l.wrist_frozen());
        }
        assert_eq!(l.phase(), Phase::Grasp);
    }

    #[test]
    fn reopening_without_a_grasp_unfreezes_the_wrist() {
        let mut l = reaching("00100");
        feed(&mut l, "00000", 3, STILL);
        feed(&mut l, "01100", 5, [0.05, 0.0, 0.9]);
        let c = feed(&mut l, "00000", 1, [0.06, 0.0, 0.9]);
        assert_eq!(c.wrist_m, Some([0.06, 0.0, 0.9]));
        assert!(!l.wrist_frozen());
        assert_eq!(c.phase, Phase::Reach);
    }

    #[test]
    fn hold_then_release_on_a_second_of_open_hand_then_idle() {
        let mut l = reaching("01000");
        flex_in_order(&mut l, &[0, 1, 2, 3, 4], 3, 15);
        assert_eq!(l.phase(), Phase::Grasp);
        assert_eq!(feed(&mut l, "11111", 30, STILL).phase, Phase::Hold);
        // Other codes in HOLD change nothing; a short open hand neither.
        assert_eq!(feed(&mut l, "01000", 20, STILL).phase, Phase::Hold);
        assert_eq!(feed(&mut l, "00000", 29, STILL).phase, Phase::Hold);
        let c = feed(&mut l, "00000", 1, STILL);
        assert_eq!(c.phase, Phase::Release);
        assert_eq!(c.grasp, Some(GraspType::Power));
        let c = feed(&mut l, "00000", 30, STILL);
        assert_eq!((c.phase, c.quadrant, c.grasp), (Phase::Idle, None, None));
        assert_eq!(l.stats().releases, 1);
        // A new quadrant can be chosen.
        assert_eq!(
            feed(&mut l, "00010", 15, STILL)
                .quadrant
                .map(Quadrant::number),
            Some(3)
        );
    }

    #[test]
    fn quadrant_codes_in_reach_and_grasp_codes_in_idle_are_gated() {
        let mut l = logic();
        feed(&mut l, "00000", 1, STILL);
        let c = feed(&mut l, "11111", 40, STILL);
        assert_eq!((c.phase, c.grasp), (Phase::Idle, None));
        assert!(l.stats().gated_codes >= 40);
        let mut l = reaching("01000");
        let c = feed(&mut l, "00100", 40, STILL);
        assert_eq!(c.quadrant.map(Quadrant::number), Some(1));
        assert_eq!(c.phase, Phase::Reach);
        assert_eq!(l.stats().quadrant_switches, 0);
    }

    #[test]
    fn a_lost_hand_falls_back_to_idle_before_the_grasp_and_keeps_a_held_object() {
        let mut l = reaching("01000");
        for _ in 0..14 {
            assert_eq!(l.tick(None, None).phase, Phase::Reach);
        }
        let c = l.tick(None, None);
        assert_eq!((c.phase, c.quadrant, c.wrist_m), (Phase::Idle, None, None));
        assert_eq!(l.stats().hands_lost, 1);

        let mut l = reaching("01000");
        flex_in_order(&mut l, &[0, 1, 2, 3, 4], 3, 50);
        assert_eq!(l.phase(), Phase::Hold);
        for _ in 0..60 {
            assert_eq!(l.tick(None, None).phase, Phase::Hold);
        }
        // Unknown bits with a seen wrist: the last bits are sent, nothing advances.
        let c = l.tick(None, Some(STILL));
        assert_eq!((c.phase, c.flex), (Phase::Hold, bits("11111")));
    }

    #[test]
    fn a_non_finite_wrist_is_never_passed_on() {
        let mut l = logic();
        feed(&mut l, "00000", 1, STILL);
        let c = l.tick(Some(bits("00000")), Some([f32::NAN, 0.0, 1.0]));
        assert_eq!(c.wrist_m, None);
    }
}
