//! The 1 kHz real-time controller (high-speed hand paper, Sec. 2.2 and 4.3: per-joint PD,
//! Eq. 1, on the dSPACE controller, the reference joint angles of the received grasp type given
//! as step inputs; `docs/teleop/highspeed.md` section 6.2).
//!
//! Each tick it takes the datagrams that arrived (newest wins through [`crate::link::Receiver`];
//! bad length, magic or CRC, older and repeated numbers are dropped), feeds a watchdog (no
//! valid datagram for 50 ms: hold the reference; 500 ms: move slowly to the open posture), sets
//! the reference to the posture of a debounced label, reads the encoders through a glitch filter
//! (a jump of more than 0.5 rad from the prediction is replaced by the prediction, up to three
//! ticks in a row) and computes `tau = kp (theta_d - theta) + kd (0 - theta')`, saturated. A
//! reference given directly ([`Controller::set_reference`]) must be finite and is clamped into
//! the joint limits. A posture commanded from outside the image pipeline
//! ([`Controller::command_posture`], the in-hand grasp trigger's path) becomes the reference
//! until the operator's debounced label next *changes*: the pipeline's label switches the
//! posture on its edges, so an operator who keeps the hand open does not undo a commanded
//! grasp, and an operator who opens after a grasp always releases it.

use inhand_teleop::clock::Time;
use inhand_teleop::transport::watchdog::{Health, Watchdog, WatchdogConfig, WatchdogError};
use serde::{Deserialize, Serialize};
use std::time::Duration;
use thiserror::Error;

use crate::link::{Flags, Receiver, ReceiverStats};
use crate::plant::{HandPlant, JOINTS, Joint, JointParams, PERIOD_S, PlantConfig};
use crate::points::GraspLabel;

/// PD gains of one joint.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gains {
    pub kp: f64,
    pub kd: f64,
}

impl Gains {
    /// The gains that give the closed loop `J theta'' + (b + kd) theta' + kp theta = kp
    /// theta_d` the natural frequency `omega_n` and damping ratio `zeta`: `kp = J omega_n^2`,
    /// `kd = 2 zeta omega_n J - b`.
    pub fn from_poles(omega_n: f64, zeta: f64, joint: &JointParams) -> Gains {
        Gains {
            kp: joint.inertia * omega_n * omega_n,
            kd: 2.0 * zeta * omega_n * joint.inertia - joint.damping,
        }
    }
}

/// The damping ratio of every joint's loop (*assumption*: well damped, a small overshoot).
pub const ZETA: f64 = 0.85;

/// The natural frequency of each joint's loop, rad/s: those of a linear second-order loop with
/// damping ratio 0.85 whose 0.8 rad step stays within +-10 % after the Table 3 time (25 ms:
/// 127, 26 ms: 122, 36 ms: 88, 18 ms: 177 rad/s); the wrist, absent from Table 3, gets the
/// middle root's 25 ms.
pub fn omega_n(joint: Joint) -> f64 {
    match joint {
        Joint::LeftThumbRotation | Joint::RightThumbRotation => 177.0,
        Joint::LeftThumbRoot | Joint::RightThumbRoot => 122.0,
        Joint::LeftThumbTip | Joint::RightThumbTip => 88.0,
        _ => 127.0,
    }
}

/// The reference postures per grasp type, rad, in [`Joint::ALL`] order (*assumption*: the
/// paper gives none; power closes the middle finger and both thumbs by 0.8 rad, precision turns
/// the thumbs toward the middle finger and closes them partly).
pub fn default_postures() -> [[f64; JOINTS]; 3] {
    [
        [0.0; JOINTS],
        [0.8, 0.8, 0.8, 0.8, 0.0, 0.8, 0.8, 0.0, 0.0, 0.0],
        [0.4, 0.3, 0.5, 0.3, 0.5, 0.5, 0.3, 0.5, 0.0, 0.0],
    ]
}

/// The controller's parameters as written (unchecked).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerSpec {
    pub gains: [Gains; JOINTS],
    /// Torque limit of the output, N m.
    pub torque_max: [f64; JOINTS],
    /// Joint limits the reference is clamped into, rad.
    pub limits: [[f64; 2]; JOINTS],
    /// Postures of non-grasp, power and precision, rad.
    pub postures: [[f64; JOINTS]; 3],
    pub hold_after_ms: u64,
    pub open_after_ms: u64,
    /// Speed of the reference toward the open posture after the watchdog's timeout, rad/s.
    pub open_rate_rad_s: f64,
    /// An encoder reading further than this from the prediction is a glitch, rad.
    pub glitch_rad: f64,
    /// Readings rejected in a row before one is believed (a real jump).
    pub glitch_max_run: u8,
}

impl ControllerSpec {
    /// The gains of [`omega_n`] and [`ZETA`] for `plant`, its torque and joint limits, the
    /// default postures, the watchdog at 50 / 500 ms, opening at 0.5 rad/s, glitches over
    /// 0.5 rad rejected up to 3 ticks in a row.
    pub fn for_plant(plant: &PlantConfig) -> ControllerSpec {
        ControllerSpec {
            gains: Joint::ALL.map(|j| Gains::from_poles(omega_n(j), ZETA, plant.joint(j))),
            torque_max: Joint::ALL.map(|j| plant.joint(j).torque_max),
            limits: Joint::ALL.map(|j| [plant.joint(j).lower, plant.joint(j).upper]),
            postures: default_postures(),
            hold_after_ms: 50,
            open_after_ms: 500,
            open_rate_rad_s: 0.5,
            glitch_rad: 0.5,
            glitch_max_run: 3,
        }
    }
}

#[derive(Debug, Error, Clone, PartialEq)]
pub enum ControllerError {
    #[error("joint {joint}: {field} = {value}: {reason}")]
    Field {
        joint: &'static str,
        field: &'static str,
        value: f64,
        reason: &'static str,
    },
    #[error("{posture} posture, joint {joint}: {value} rad is outside [{lower}, {upper}]")]
    Posture {
        posture: &'static str,
        joint: &'static str,
        value: f64,
        lower: f64,
        upper: f64,
    },
    #[error("plant: {0}")]
    Plant(#[from] crate::plant::PlantError),
    #[error("watchdog: {0}")]
    Watchdog(#[from] WatchdogError),
    #[error("{field} = {value}: must be finite and positive")]
    Positive { field: &'static str, value: f64 },
    #[error("reference for joint {joint} = {value} is not finite: the reference is kept")]
    NonFiniteReference { joint: &'static str, value: f64 },
}

/// A checked [`ControllerSpec`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControllerConfig {
    spec: ControllerSpec,
    watchdog: WatchdogConfig,
}

impl ControllerConfig {
    pub fn new(spec: ControllerSpec) -> Result<Self, ControllerError> {
        for (i, j) in Joint::ALL.iter().enumerate() {
            let field = |field, value: f64, reason| ControllerError::Field {
                joint: j.name(),
                field,
                value,
                reason,
            };
            let g = spec.gains[i];
            if !(g.kp.is_finite() && g.kp > 0.0) {
                return Err(field("kp", g.kp, "must be finite and positive"));
            }
            if !(g.kd.is_finite() && g.kd >= 0.0) {
                return Err(field("kd", g.kd, "must be finite and not negative"));
            }
            let t = spec.torque_max[i];
            if !(t.is_finite() && t > 0.0) {
                return Err(field("torque_max", t, "must be finite and positive"));
            }
            let [lo, hi] = spec.limits[i];
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(field("limits", lo, "must be finite with lower below upper"));
            }
            for (label, posture) in GraspLabel::ALL.iter().zip(&spec.postures) {
                let v = posture[i];
                if !(v >= lo && v <= hi) {
                    return Err(ControllerError::Posture {
                        posture: label.name(),
                        joint: j.name(),
                        value: v,
                        lower: lo,
                        upper: hi,
                    });
                }
            }
        }
        for (field, value) in [
            ("open_rate_rad_s", spec.open_rate_rad_s),
            ("glitch_rad", spec.glitch_rad),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(ControllerError::Positive { field, value });
            }
        }
        let watchdog = WatchdogConfig::new(
            Duration::from_millis(spec.hold_after_ms),
            Duration::from_millis(spec.open_after_ms),
        )?;
        Ok(ControllerConfig { spec, watchdog })
    }

    pub fn spec(&self) -> &ControllerSpec {
        &self.spec
    }
}

/// What the controller did in one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlOutput {
    pub torque: [f64; JOINTS],
    pub reference: [f64; JOINTS],
    pub health: Health,
    /// The grasp whose posture is the reference (`None` before any and while opening after a
    /// timeout).
    pub label: Option<GraspLabel>,
    /// A datagram of this tick switched the posture.
    pub switched: bool,
    /// The operator's newest debounced label (from the datagrams; `None` before any and
    /// after a timeout).
    pub operator: Option<GraspLabel>,
}

/// Counters.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ControllerStats {
    pub ticks: u64,
    pub switches: u64,
    /// Datagrams with a label that had not passed the debounce, or no label.
    pub unstable_ignored: u64,
    pub references_rejected: u64,
    pub references_clamped: u64,
    pub torque_saturated: u64,
    pub glitches_rejected: u64,
    /// Readings believed after `glitch_max_run` rejections in a row.
    pub glitch_runs_accepted: u64,
    pub hold_ticks: u64,
    pub opening_ticks: u64,
    /// Postures commanded from outside the image pipeline.
    pub commands: u64,
    pub link: ReceiverStats,
}

/// The controller.
#[derive(Debug, Clone)]
pub struct Controller {
    config: ControllerConfig,
    receiver: Receiver,
    watchdog: Watchdog,
    reference: [f64; JOINTS],
    label: Option<GraspLabel>,
    operator: Option<GraspLabel>,
    theta: Option<[f64; JOINTS]>,
    omega: [f64; JOINTS],
    rejected_run: [u8; JOINTS],
    timed_out: bool,
    stats: ControllerStats,
}

impl Controller {
    /// Starts at `now` with the open posture as the reference.
    pub fn new(config: ControllerConfig, now: Time) -> Self {
        Controller {
            receiver: Receiver::new(),
            watchdog: Watchdog::new(config.watchdog, now),
            reference: config.spec.postures[0],
            label: None,
            operator: None,
            theta: None,
            omega: [0.0; JOINTS],
            rejected_run: [0; JOINTS],
            timed_out: false,
            stats: ControllerStats::default(),
            config,
        }
    }

    /// Sets the reference directly (a step input). A non-finite value refuses the whole
    /// reference (the previous one is kept); values beyond a joint's limits are clamped.
    pub fn set_reference(&mut self, reference: [f64; JOINTS]) -> Result<(), ControllerError> {
        if let Some(i) = reference.iter().position(|v| !v.is_finite()) {
            self.stats.references_rejected += 1;
            return Err(ControllerError::NonFiniteReference {
                joint: Joint::ALL[i].name(),
                value: reference[i],
            });
        }
        for (i, v) in reference.iter().enumerate() {
            let [lo, hi] = self.config.spec.limits[i];
            let c = v.clamp(lo, hi);
            if c != *v {
                self.stats.references_clamped += 1;
            }
            self.reference[i] = c;
        }
        Ok(())
    }

    /// Makes `label`'s posture the reference now (a step input), from outside the image
    /// pipeline: it holds until the operator's debounced label next changes (an operator
    /// opening after a grasp releases it) or the watchdog opens the hand. Not during a
    /// timeout: with no operator to release it a commanded grasp would never open, so it is
    /// refused (`false`).
    pub fn command_posture(&mut self, label: GraspLabel) -> bool {
        if self.timed_out {
            return false;
        }
        self.stats.commands += 1;
        self.label = Some(label);
        self.reference = self.config.spec.postures[usize::from(label.number())];
        true
    }

    /// The filtered angles, and which joints were re-initialised (a jump believed: their
    /// velocity starts again from zero).
    fn filter_encoders(&mut self, raw: &[f64; JOINTS]) -> ([f64; JOINTS], [bool; JOINTS]) {
        let mut reinit = [false; JOINTS];
        let Some(prev) = self.theta else {
            return (*raw, reinit);
        };
        let mut out = *raw;
        for i in 0..JOINTS {
            let predicted = prev[i] + self.omega[i] * PERIOD_S;
            let jump =
                !raw[i].is_finite() || (raw[i] - predicted).abs() > self.config.spec.glitch_rad;
            // A non-finite reading is never believed.
            if !raw[i].is_finite()
                || (jump && self.rejected_run[i] < self.config.spec.glitch_max_run)
            {
                self.rejected_run[i] = self.rejected_run[i].saturating_add(1);
                self.stats.glitches_rejected += 1;
                out[i] = predicted;
            } else {
                if jump {
                    self.stats.glitch_runs_accepted += 1;
                    reinit[i] = true;
                }
                self.rejected_run[i] = 0;
            }
        }
        (out, reinit)
    }

    /// One 1 kHz tick at `now`: the datagrams that arrived since the last tick, in arrival
    /// order, and the encoder readings.
    pub fn tick(
        &mut self,
        now: Time,
        datagrams: &[Vec<u8>],
        encoders: &[f64; JOINTS],
    ) -> ControlOutput {
        self.stats.ticks += 1;
        let mut switched = false;
        for bytes in datagrams {
            let Some(d) = self.receiver.process(bytes) else {
                continue;
            };
            self.watchdog.feed(now);
            if self.timed_out {
                self.timed_out = false;
            }
            match d.label {
                Some(label) if d.flags.contains(Flags::STABLE) => {
                    if self.operator != Some(label) {
                        self.operator = Some(label);
                        self.label = Some(label);
                        self.reference = self.config.spec.postures[usize::from(label.number())];
                        self.stats.switches += 1;
                        switched = true;
                    }
                }
                _ => self.stats.unstable_ignored += 1,
            }
        }
        let health = self.watchdog.poll(now);
        match health {
            Health::Hold => self.stats.hold_ticks += 1,
            Health::TimedOut => {
                if !self.timed_out {
                    self.timed_out = true;
                    self.receiver.restart();
                    self.label = None;
                    self.operator = None;
                }
                self.stats.opening_ticks += 1;
                let step = self.config.spec.open_rate_rad_s * PERIOD_S;
                let open = self.config.spec.postures[0];
                for (r, o) in self.reference.iter_mut().zip(open) {
                    *r += (o - *r).clamp(-step, step);
                }
            }
            Health::Waiting | Health::Fresh => {}
        }
        let (theta, reinit) = self.filter_encoders(encoders);
        if let Some(prev) = self.theta {
            for i in 0..JOINTS {
                self.omega[i] = if reinit[i] {
                    0.0
                } else {
                    (theta[i] - prev[i]) / PERIOD_S
                };
            }
        }
        self.theta = Some(theta);
        let mut torque = [0.0; JOINTS];
        for i in 0..JOINTS {
            let g = self.config.spec.gains[i];
            let tau = g.kp * (self.reference[i] - theta[i]) - g.kd * self.omega[i];
            let max = self.config.spec.torque_max[i];
            torque[i] = tau.clamp(-max, max);
            if torque[i] != tau {
                self.stats.torque_saturated += 1;
            }
        }
        ControlOutput {
            torque,
            reference: self.reference,
            health,
            label: self.label,
            switched,
            operator: self.operator,
        }
    }

    pub fn reference(&self) -> [f64; JOINTS] {
        self.reference
    }

    pub fn stats(&self) -> ControllerStats {
        ControllerStats {
            link: self.receiver.stats(),
            ..self.stats
        }
    }
}

/// The time after which a trace stays within `band` (a fraction) of the step from `start` to
/// `target`: one sample period past the last sample outside, in samples; 0 when every sample
/// is inside, `None` when the last one is outside or the step is zero.
pub fn settling_samples(trace: &[f64], start: f64, target: f64, band: f64) -> Option<usize> {
    let tol = band * (target - start).abs();
    if tol == 0.0 {
        return None;
    }
    match trace.iter().rposition(|v| (v - target).abs() > tol) {
        None => Some(0),
        Some(k) if k + 1 == trace.len() => None,
        Some(k) => Some(k + 1),
    }
}

/// A step response of one joint through the controller and the plant.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StepResponse {
    pub joint: Joint,
    pub start_rad: f64,
    pub target_rad: f64,
    /// Angle at each tick from the step (tick 0 = the tick the reference changes), rad.
    pub theta: Vec<f64>,
    /// Time to stay within +-10 %, ms.
    pub t10_ms: Option<f64>,
    pub peak_rad: f64,
    pub torque_saturated: u64,
}

/// Steps `joint` from rest at `start` (every other joint at rest at 0) to `target`, both
/// inside its limits, and runs `ticks` 1 kHz ticks.
pub fn step_response(
    plant: &PlantConfig,
    spec: &ControllerSpec,
    joint: Joint,
    start: f64,
    target: f64,
    ticks: usize,
) -> Result<StepResponse, ControllerError> {
    let mut initial = [0.0; JOINTS];
    initial[joint.index()] = start;
    let mut hand = HandPlant::new(*plant, initial)?;
    let mut ctrl = Controller::new(ControllerConfig::new(*spec)?, Time::ZERO);
    let mut reference = initial;
    reference[joint.index()] = target;
    ctrl.set_reference(reference)?;
    let target = ctrl.reference()[joint.index()];
    let mut theta = Vec::with_capacity(ticks);
    for k in 0..ticks {
        let enc = hand.read();
        theta.push(enc[joint.index()]);
        let out = ctrl.tick(Time::from_millis(k as u64), &[], &enc);
        hand.step(out.torque);
    }
    let t10 = settling_samples(&theta, start, target, 0.1).map(|k| k as f64 * PERIOD_S * 1e3);
    Ok(StepResponse {
        joint,
        start_rad: start,
        target_rad: target,
        peak_rad: theta.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        theta,
        t10_ms: t10,
        torque_saturated: ctrl.stats().torque_saturated,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::{Datagram, encode};
    use crate::points::HandPoints;
    use proptest::prelude::*;

    fn setup() -> (PlantConfig, ControllerSpec) {
        let plant = PlantConfig::default();
        let spec = ControllerSpec::for_plant(&plant);
        (plant, spec)
    }

    #[test]
    fn table3_times_within_two_ms() {
        let (plant, spec) = setup();
        for j in Joint::ALL {
            let r = step_response(&plant, &spec, j, 0.0, 0.8, 150).unwrap();
            let t = r.t10_ms.unwrap();
            if let Some(paper) = j.paper_t10_ms() {
                assert!(
                    (t - paper).abs() <= 2.0,
                    "{}: {t} ms vs {paper} ms",
                    j.name()
                );
            }
            assert_eq!(
                r.torque_saturated,
                0,
                "{}: a 0.8 rad step is unsaturated",
                j.name()
            );
        }
    }

    #[test]
    fn half_turn_and_full_stroke_within_100_ms_under_saturation() {
        // 180 deg in 0.1 s: the wrist's full range and the finger's full stroke.
        let (plant, spec) = setup();
        let r = step_response(&plant, &spec, Joint::WristRotation, -1.57, 1.57, 200).unwrap();
        assert!(r.t10_ms.unwrap() <= 100.0, "{:?}", r.t10_ms);
        assert!(r.torque_saturated > 0);
        let r = step_response(&plant, &spec, Joint::LeftThumbTip, -0.2, 1.8, 200).unwrap();
        assert!(r.t10_ms.unwrap() <= 100.0, "{:?}", r.t10_ms);
        assert!(r.peak_rad <= 1.8);
    }

    #[test]
    fn references_nan_refused_and_beyond_limits_clamped() {
        let (_, spec) = setup();
        let mut c = Controller::new(ControllerConfig::new(spec).unwrap(), Time::ZERO);
        let mut r = [0.3; JOINTS];
        r[2] = f64::NAN;
        assert!(matches!(
            c.set_reference(r),
            Err(ControllerError::NonFiniteReference {
                joint: "left_thumb_root",
                ..
            })
        ));
        assert_eq!(c.reference(), [0.0; JOINTS]);
        r[2] = 5.0;
        c.set_reference(r).unwrap();
        assert_eq!(c.reference()[2], 1.8);
        assert_eq!(c.stats().references_clamped, 1);
        assert_eq!(c.stats().references_rejected, 1);
        let mut bad = spec;
        bad.postures[1][4] = 1.5;
        assert!(matches!(
            ControllerConfig::new(bad),
            Err(ControllerError::Posture {
                posture: "power",
                joint: "left_thumb_rotation",
                ..
            })
        ));
        let mut bad = spec;
        bad.gains[0].kp = f64::NAN;
        assert!(ControllerConfig::new(bad).is_err());
    }

    fn datagram(seq: u32, label: Option<GraspLabel>, stable: bool) -> Vec<u8> {
        encode(&Datagram {
            seq,
            t_exposure_end_ns: 0,
            t_send_ns: 0,
            label,
            flags: Flags::CALIBRATED.with(Flags::STABLE, stable),
            cnn_age_frames: 0,
            points: HandPoints::default(),
        })
        .unwrap()
        .to_vec()
    }

    #[test]
    fn newest_stable_label_wins_and_bad_datagrams_are_dropped() {
        let (_, spec) = setup();
        let mut c = Controller::new(ControllerConfig::new(spec).unwrap(), Time::ZERO);
        let enc = [0.0; JOINTS];
        let power = spec.postures[1];
        let out = c.tick(
            Time::ZERO,
            &[datagram(5, Some(GraspLabel::Power), false)],
            &enc,
        );
        assert_eq!(
            (out.label, out.switched),
            (None, false),
            "not debounced yet"
        );
        let out = c.tick(
            Time::from_millis(1),
            &[datagram(6, Some(GraspLabel::Power), true)],
            &enc,
        );
        assert!(out.switched);
        assert_eq!(out.reference, power);
        // Older, duplicate, corrupted, short and bad-magic datagrams change nothing.
        let mut corrupt = datagram(9, Some(GraspLabel::Precision), true);
        corrupt[30] ^= 4;
        let mut magic = datagram(10, Some(GraspLabel::Precision), true);
        magic[1] = b'X';
        let junk = vec![
            datagram(4, Some(GraspLabel::Precision), true),
            datagram(6, Some(GraspLabel::Precision), true),
            corrupt,
            magic,
            vec![0u8; 79],
        ];
        let out = c.tick(Time::from_millis(2), &junk, &enc);
        assert_eq!(out.reference, power);
        let s = c.stats().link;
        assert_eq!(
            (s.stale, s.duplicate, s.bad_crc, s.bad_magic, s.bad_length),
            (1, 1, 1, 1, 1)
        );
        // Of two fresh datagrams in one tick, the newer one's label is the last applied.
        let two = [
            datagram(7, Some(GraspLabel::NonGrasp), true),
            datagram(8, Some(GraspLabel::Precision), true),
        ];
        let out = c.tick(Time::from_millis(3), &two, &enc);
        assert_eq!(out.label, Some(GraspLabel::Precision));
    }

    #[test]
    fn watchdog_holds_at_50_ms_and_opens_slowly_at_500_ms() {
        let (_, spec) = setup();
        let mut c = Controller::new(ControllerConfig::new(spec).unwrap(), Time::ZERO);
        let enc = [0.0; JOINTS];
        c.tick(
            Time::ZERO,
            &[datagram(0, Some(GraspLabel::Power), true)],
            &enc,
        );
        let at = |c: &mut Controller, ms| c.tick(Time::from_millis(ms), &[], &enc);
        assert_eq!(at(&mut c, 49).health, Health::Fresh);
        let hold = at(&mut c, 50);
        assert_eq!(hold.health, Health::Hold);
        assert_eq!(hold.reference, spec.postures[1]);
        assert_eq!(at(&mut c, 499).reference, spec.postures[1]);
        let first = at(&mut c, 500);
        assert_eq!(first.health, Health::TimedOut);
        assert!(
            (first.reference[0] - (0.8 - 0.0005)).abs() < 1e-12,
            "{:?}",
            first.reference
        );
        let mut last = first;
        for ms in 501..=1000 {
            last = at(&mut c, ms);
        }
        // 0.5 rad/s for 501 ticks: 0.2505 rad opened, slowly.
        assert!(
            (last.reference[0] - (0.8 - 0.2505)).abs() < 1e-9,
            "{:?}",
            last.reference
        );
        assert_eq!(last.label, None);
        // A restarted sender (sequence from 0 again) is accepted after the timeout.
        let back = c.tick(
            Time::from_millis(1001),
            &[datagram(0, Some(GraspLabel::Precision), true)],
            &enc,
        );
        assert_eq!(back.reference, spec.postures[2]);
        assert_eq!(
            c.tick(Time::from_millis(1002), &[], &enc).health,
            Health::Fresh
        );
    }

    #[test]
    fn encoder_glitch_is_rejected_and_a_real_jump_believed() {
        let (plant, spec) = setup();
        let run = |glitch: Option<(usize, f64)>| {
            let mut hand = HandPlant::new(plant, [0.0; JOINTS]).unwrap();
            let mut c = Controller::new(ControllerConfig::new(spec).unwrap(), Time::ZERO);
            c.set_reference(spec.postures[1]).unwrap();
            let mut trace = Vec::new();
            for k in 0..60 {
                if let Some((at, jump)) = glitch
                    && k == at
                {
                    hand.inject_glitch(Joint::MiddleRoot, jump);
                }
                let enc = hand.read();
                let out = c.tick(Time::from_millis(k as u64), &[], &enc);
                hand.step(out.torque);
                trace.push(hand.angles()[0]);
            }
            (trace, c.stats())
        };
        let (clean, _) = run(None);
        let (glitched, stats) = run(Some((10, 0.9)));
        assert_eq!(stats.glitches_rejected, 1);
        let worst = clean
            .iter()
            .zip(&glitched)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(worst < 0.02, "{worst}");
        // Without the filter the same glitch kicks the joint.
        let (plant2, mut unfiltered) = (plant, spec);
        unfiltered.glitch_rad = 100.0;
        let mut hand = HandPlant::new(plant2, [0.0; JOINTS]).unwrap();
        let mut c = Controller::new(ControllerConfig::new(unfiltered).unwrap(), Time::ZERO);
        c.set_reference(spec.postures[1]).unwrap();
        let mut worst_raw: f64 = 0.0;
        for (k, want) in clean.iter().enumerate() {
            if k == 10 {
                hand.inject_glitch(Joint::MiddleRoot, 0.9);
            }
            let enc = hand.read();
            let out = c.tick(Time::from_millis(k as u64), &[], &enc);
            hand.step(out.torque);
            worst_raw = worst_raw.max((hand.angles()[0] - want).abs());
        }
        assert!(worst_raw > 5.0 * worst, "{worst_raw} vs {worst}");
        // A jump that persists is believed after three rejections.
        let mut c = Controller::new(ControllerConfig::new(spec).unwrap(), Time::ZERO);
        for k in 0..3 {
            c.tick(Time::from_millis(k), &[], &[0.0; JOINTS]);
        }
        for k in 3..8 {
            c.tick(Time::from_millis(k), &[], &[1.0; JOINTS]);
        }
        let s = c.stats();
        assert_eq!((s.glitches_rejected, s.glitch_runs_accepted), (30, 10));
        let out = c.tick(Time::from_millis(8), &[], &[f64::NAN; JOINTS]);
        assert!(out.torque.iter().all(|t| t.is_finite()));
    }

    #[test]
    fn a_commanded_posture_holds_until_the_operator_label_changes() {
        let (_, spec) = setup();
        let mut c = Controller::new(ControllerConfig::new(spec).unwrap(), Time::ZERO);
        let enc = [0.0; JOINTS];
        let open = |seq| datagram(seq, Some(GraspLabel::NonGrasp), true);
        let out = c.tick(Time::ZERO, &[open(0)], &enc);
        assert_eq!(
            (out.label, out.operator),
            (Some(GraspLabel::NonGrasp), out.label)
        );
        assert!(c.command_posture(GraspLabel::Power));
        assert_eq!(c.reference(), spec.postures[1]);
        // The operator keeps the hand open: the commanded grasp holds.
        for seq in 1..20 {
            let out = c.tick(Time::from_millis(u64::from(seq)), &[open(seq)], &enc);
            assert_eq!(out.reference, spec.postures[1]);
            assert_eq!(out.label, Some(GraspLabel::Power));
            assert_eq!(out.operator, Some(GraspLabel::NonGrasp));
            assert!(!out.switched);
        }
        // The operator grasps (no change of posture), then opens: the release wins.
        let out = c.tick(
            Time::from_millis(20),
            &[datagram(20, Some(GraspLabel::Power), true)],
            &enc,
        );
        assert_eq!(out.reference, spec.postures[1]);
        let out = c.tick(Time::from_millis(21), &[open(21)], &enc);
        assert!(out.switched);
        assert_eq!(out.reference, spec.postures[0]);
        assert_eq!(c.stats().commands, 1);
        // A direct open datagram edge after a command also releases it.
        assert!(c.command_posture(GraspLabel::Precision));
        let out = c.tick(
            Time::from_millis(22),
            &[datagram(22, Some(GraspLabel::Power), true)],
            &enc,
        );
        assert_eq!(out.reference, spec.postures[1], "the operator's edge wins");
    }

    #[test]
    fn no_command_is_taken_while_the_link_is_timed_out() {
        let (_, spec) = setup();
        let mut c = Controller::new(ControllerConfig::new(spec).unwrap(), Time::ZERO);
        let enc = [0.0; JOINTS];
        c.tick(
            Time::ZERO,
            &[datagram(0, Some(GraspLabel::NonGrasp), true)],
            &enc,
        );
        let out = c.tick(Time::from_millis(600), &[], &enc);
        assert_eq!((out.health, out.operator), (Health::TimedOut, None));
        assert!(!c.command_posture(GraspLabel::Power));
        assert_eq!(c.reference(), spec.postures[0]);
        assert_eq!(c.stats().commands, 0);
    }

    proptest! {
        /// Closed form: a first-order decay from 1 toward 0, exp(-k/tau) per sample, leaves
        /// the 10 % band after ceil(tau ln 10) samples.
        #[test]
        fn settling_of_an_exponential(tau in 1.5f64..40.0) {
            let trace: Vec<f64> = (0..400).map(|k| (-(k as f64) / tau).exp()).collect();
            let k = settling_samples(&trace, 1.0, 0.0, 0.1).unwrap();
            let want = (tau * 10f64.ln()).ceil() as usize;
            prop_assert!(k == want || k + 1 == want, "{} {}", k, want);
        }
    }
}
