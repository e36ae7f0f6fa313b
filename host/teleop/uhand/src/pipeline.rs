//! The PC side of the webcam-to-uHand pipeline, one landmark frame at a time
//! (`docs/teleop/uhand.md` section 7): hand selection -> features in pixels -> calibrated
//! mapping to servo angles -> one filter per channel -> the command stage -> pulse widths ->
//! the SET_PULSES frame. This is the chain of the MediaPipe-to-uHand paper (Sec. 3.2.3: landmarks
//! to distances and angles, calibration, servo angles, the PWM value computed on the PC), with
//! the filter the paper names and the fault behaviour it leaves open (sections 6.5 and 6.6).
//!
//! Per frame, in this order:
//! 1. [`HandSelector`] picks the hand (or says why there is none);
//! 2. its landmarks go to pixels ([`to_pixels`]) and [`Features::measure`] (a hand whose
//!    features cannot be measured counts as no hand);
//! 3. [`pose`] and [`servo_angles`] give the measured servo angles;
//! 4. if the hand comes back after the hold ([`Commander::reacquiring`]) every filter restarts;
//!    each channel's [`Filter`] takes the measurement at the frame's capture time (its dt comes
//!    from the frame timestamps), or predicts only when there is no hand;
//! 5. [`Commander`] limits the rate, holds, ramps to neutral;
//! 6. [`Pwm`] turns the six angles into integer microseconds and [`Command::SetPulses`] into
//!    bytes. Nothing but `u16` values reaches the encoder.

use inhand_teleop::filter::{Filter, FilterConfig, FilterError};
use inhand_teleop::landmarks::{Frame, Handedness as LabelSide};
use serde::Serialize;
use thiserror::Error;

use crate::CHANNELS;
use crate::calibration::Calibration;
use crate::command::{CommandConfig, CommandError, CommandState, Commander};
use crate::features::{Features, to_pixels};
use crate::mapping::{Channels, MapMode, Pwm, ServoAngle, pose, servo_angles};
use crate::protocol::Command;
use crate::select::{Candidate, HandSelector, Handedness, NoHand};

/// Errors of setting up the PC side.
#[derive(Debug, Error)]
pub enum PipelineError {
    #[error("pipeline filter: {0}")]
    Filter(#[from] FilterError),
    #[error("pipeline command stage: {0}")]
    Command(#[from] CommandError),
    #[error("pipeline image size {width} x {height} px: both must be finite and at least 16")]
    Image { width: f64, height: f64 },
}

/// Everything the PC side is made of.
#[derive(Clone, Debug)]
pub struct HostConfig {
    pub calibration: Calibration,
    pub channels: Channels,
    pub map: MapMode,
    pub filter: FilterConfig,
    pub command: CommandConfig,
    pub pwm: Pwm,
    /// The camera image, pixels (the C920 at 640 x 480).
    pub width: f64,
    pub height: f64,
    /// The hand the pipeline follows (the calibrated one).
    pub handedness: Handedness,
}

/// Why a frame gave no measurement.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Missing {
    /// No hand in the frame.
    Absent,
    /// Only hands of the other label, not yet believed.
    Flipped,
    /// The chosen hand's features could not be measured (a degenerate palm).
    Unmeasurable,
}

/// What one frame did.
#[derive(Clone, Debug, PartialEq)]
pub struct HostOutput {
    /// The frame's capture time, seconds.
    pub t_s: f64,
    /// The measured servo angles (before the filter), degrees.
    pub measured: Option<[f64; CHANNELS]>,
    /// The filtered angles, degrees (`None` while a filter has no state).
    pub filtered: Option<[f64; CHANNELS]>,
    pub missing: Option<Missing>,
    pub command: [ServoAngle; CHANNELS],
    pub state: CommandState,
    pub pulses: [u16; CHANNELS],
    /// The SET_PULSES frame of `pulses`.
    pub bytes: Vec<u8>,
}

/// Counters of the PC side.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct HostStats {
    pub frames: u64,
    pub measured: u64,
    pub absent: u64,
    pub flipped: u64,
    pub unmeasurable: u64,
    /// Hands that came back after the hold: every filter restarted.
    pub reacquired: u64,
    /// Filter inputs refused (a capture time before the previous one): that filter restarted.
    pub filter_restarts: u64,
}

/// The PC side: private state, one [`HostChain::process`] per landmark frame.
#[derive(Clone, Debug)]
pub struct HostChain {
    selector: HandSelector,
    calibration: Calibration,
    channels: Channels,
    map: MapMode,
    filters: [Filter; CHANNELS],
    commander: Commander,
    pwm: Pwm,
    width: f64,
    height: f64,
    stats: HostStats,
}

/// The selection stage's handedness of a MediaPipe label.
pub fn from_label(h: LabelSide) -> Handedness {
    match h {
        LabelSide::Left => Handedness::Left,
        LabelSide::Right => Handedness::Right,
    }
}

impl HostChain {
    pub fn new(config: &HostConfig) -> Result<Self, PipelineError> {
        let ok = |v: f64| v.is_finite() && v >= 16.0;
        if !ok(config.width) || !ok(config.height) {
            return Err(PipelineError::Image {
                width: config.width,
                height: config.height,
            });
        }
        let filter = Filter::new(&config.filter)?;
        Ok(Self {
            selector: HandSelector::new(config.handedness),
            calibration: config.calibration,
            channels: config.channels,
            map: config.map,
            filters: std::array::from_fn(|_| filter.clone()),
            commander: Commander::new(config.command, config.channels)?,
            pwm: config.pwm,
            width: config.width,
            height: config.height,
            stats: HostStats::default(),
        })
    }

    pub fn stats(&self) -> HostStats {
        self.stats
    }

    /// The measured servo angles of a frame, or why there are none.
    fn measure(&mut self, frame: &Frame) -> Result<[f64; CHANNELS], Missing> {
        let hands = frame.hands();
        let candidates: Vec<Candidate> = hands
            .iter()
            .map(|h| {
                let [x, y, _] = h.landmarks()[0];
                Candidate {
                    handedness: from_label(h.handedness()),
                    wrist: [x * self.width, y * self.height],
                }
            })
            .collect();
        let pick = self.selector.process(&candidates).map_err(|e| match e {
            NoHand::Absent => Missing::Absent,
            NoHand::Flipped => Missing::Flipped,
        })?;
        let points = to_pixels(hands[pick].landmarks(), self.width, self.height);
        let features = Features::measure(&points).map_err(|_| Missing::Unmeasurable)?;
        let angles = servo_angles(
            &pose(&features, &self.calibration, self.map),
            &self.channels,
        );
        Ok(angles.map(ServoAngle::deg))
    }

    fn filter(&mut self, k: usize, t_s: f64, z: Option<f64>) -> Option<f64> {
        match self.filters[k].process(t_s, z) {
            Ok(step) => step.value,
            Err(_) => {
                // Only a capture time before the previous one gets here (z is finite): start
                // again from this frame.
                self.stats.filter_restarts += 1;
                self.filters[k].reset();
                self.filters[k].process(t_s, z).ok().and_then(|s| s.value)
            }
        }
    }

    /// One landmark frame.
    pub fn process(&mut self, frame: &Frame) -> HostOutput {
        self.stats.frames += 1;
        let t_s = frame.t_ms() / 1000.0;
        let t_us = (frame.t_ms() * 1000.0).round().max(0.0) as u64;
        let measured = self.measure(frame);
        let missing = measured.err();
        match missing {
            None => self.stats.measured += 1,
            Some(Missing::Absent) => self.stats.absent += 1,
            Some(Missing::Flipped) => self.stats.flipped += 1,
            Some(Missing::Unmeasurable) => self.stats.unmeasurable += 1,
        }
        let measured = measured.ok();
        if measured.is_some() && self.commander.reacquiring(t_us) {
            self.stats.reacquired += 1;
            for f in &mut self.filters {
                f.reset();
            }
        }
        let mut filtered = [0.0; CHANNELS];
        let mut all = true;
        for (k, out) in filtered.iter_mut().enumerate() {
            match self.filter(k, t_s, measured.map(|m| m[k])) {
                Some(v) => *out = v,
                None => all = false,
            }
        }
        let filtered = all.then_some(filtered);
        let target = match (measured, filtered) {
            (Some(_), Some(f)) => Some(std::array::from_fn(|k| self.channels.clamp(k, f[k]))),
            _ => None,
        };
        let cmd = self.commander.process(t_us, target.as_ref());
        let pulses = cmd.angles.map(|a| self.pwm.pulse_us(a));
        HostOutput {
            t_s,
            measured,
            filtered,
            missing,
            command: cmd.angles,
            state: cmd.state,
            pulses,
            bytes: Command::SetPulses(pulses).encode(),
        }
    }
}
