//! From measured features to servo angles and pulse widths (MediaPipe-to-uHand paper, Sec. 3.2.3
//! and Fig. 2; `docs/teleop/uhand.md` section 6.4).
//!
//! A finger's flexion is n = (d - d_min) / (d_max - d_min), clamped to [0, 1] (0 fully bent,
//! 1 fully extended), from the base-to-tip distance (the paper's map) or from the middle joint's
//! angle (the alternative the paper describes with the dot product). The servo angle is
//! theta = theta_min + n (theta_max - theta_min); the paper's Fig. 2 puts the extended finger at
//! 180 degrees and the bent one at 0, and a channel whose servo is mounted the other way round is
//! inverted. The wrist servo follows the roll relative to the calibration pose around 90 degrees.
//! The pulse is PWM = m theta + b in whole microseconds; the paper leaves m and b open, and we take
//! the common 500-2500 us over 0-180 degrees (*assumption*).
//!
//! The encoder downstream takes integers only; [`ServoAngle`] holds only finite angles inside the
//! channel's range, so no NaN can reach a pulse.

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::calibration::Calibration;
use crate::features::{Features, Finger, wrap_deg};
use crate::{CHANNEL_NAMES, CHANNELS};

/// Which feature drives a finger's flexion.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MapMode {
    /// Base-to-tip distance (the paper's map).
    #[default]
    Distance,
    /// Angle at the middle joint.
    Angle,
}

/// A configuration value that cannot drive a servo.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum MappingError {
    #[error(
        "channel {channel}: range [{min}, {max}] degrees must be finite, inside [0, 180] and not empty"
    )]
    Range {
        channel: &'static str,
        min: f64,
        max: f64,
    },
    #[error(
        "pulse map {m} us/degree + {b} us must be finite and give pulses in [{lo}, {hi}] us over 0-180 degrees"
    )]
    Pwm { m: f64, b: f64, lo: u16, hi: u16 },
}

/// One servo channel: its angle range and whether it runs the other way round.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChannelConfig {
    pub min_deg: f64,
    pub max_deg: f64,
    /// With `invert`, extension drives the servo towards `min_deg` instead of `max_deg`.
    pub invert: bool,
}

/// The six channels as checked: ranges finite, ordered, inside the servo's 0-180 degrees.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Channels([ChannelConfig; CHANNELS]);

impl Channels {
    /// Check six channel ranges.
    pub fn new(channels: [ChannelConfig; CHANNELS]) -> Result<Self, MappingError> {
        for (c, name) in channels.iter().zip(CHANNEL_NAMES) {
            let ok = c.min_deg.is_finite()
                && c.max_deg.is_finite()
                && 0.0 <= c.min_deg
                && c.min_deg < c.max_deg
                && c.max_deg <= 180.0;
            if !ok {
                return Err(MappingError::Range {
                    channel: name,
                    min: c.min_deg,
                    max: c.max_deg,
                });
            }
        }
        Ok(Self(channels))
    }

    /// The paper's convention (Fig. 2): every channel 0-180 degrees, extended = 180.
    pub fn paper() -> Self {
        let c = ChannelConfig {
            min_deg: 0.0,
            max_deg: 180.0,
            invert: false,
        };
        Self([c; CHANNELS])
    }

    /// The limits of the stock uHand sketches (thumb 0-82, ring 25-180, the rest 0-180), whose
    /// fingers close towards 180: every finger inverted, the wrist not.
    pub fn uhand_stock() -> Self {
        let ranges = [
            (0.0, 82.0),
            (0.0, 180.0),
            (0.0, 180.0),
            (25.0, 180.0),
            (0.0, 180.0),
            (0.0, 180.0),
        ];
        Self(std::array::from_fn(|k| ChannelConfig {
            min_deg: ranges[k].0,
            max_deg: ranges[k].1,
            invert: k < 5,
        }))
    }

    /// One channel's configuration.
    pub fn get(&self, k: usize) -> ChannelConfig {
        self.0[k]
    }

    /// The angle of channel `k` for flexion `n` in [0, 1] (1 = extended).
    pub fn angle(&self, k: usize, n: f64) -> ServoAngle {
        let c = self.0[k];
        let n = if n.is_nan() { 0.0 } else { n.clamp(0.0, 1.0) };
        let n = if c.invert { 1.0 - n } else { n };
        ServoAngle(c.min_deg + n * (c.max_deg - c.min_deg))
    }

    /// The flexion in [0, 1] (1 = extended) that channel `k`'s angle `deg` stands for: the
    /// inverse of [`Channels::angle`], clamped (NaN reads as the range's middle, 0.5).
    pub fn flexion(&self, k: usize, deg: f64) -> f64 {
        let c = self.0[k];
        if deg.is_nan() {
            return 0.5;
        }
        let n = ((deg - c.min_deg) / (c.max_deg - c.min_deg)).clamp(0.0, 1.0);
        if c.invert { 1.0 - n } else { n }
    }

    /// `deg` clamped into channel `k`'s range (NaN goes to the range's middle).
    pub fn clamp(&self, k: usize, deg: f64) -> ServoAngle {
        let c = self.0[k];
        if deg.is_nan() {
            return ServoAngle(0.5 * (c.min_deg + c.max_deg));
        }
        ServoAngle(deg.clamp(c.min_deg, c.max_deg))
    }
}

/// A servo angle in degrees: finite and inside its channel's range, by construction.
#[derive(Clone, Copy, Debug, PartialEq, PartialOrd, Serialize)]
pub struct ServoAngle(f64);

impl ServoAngle {
    /// The angle in degrees.
    pub fn deg(self) -> f64 {
        self.0
    }
}

/// Flexion of each finger (0 bent, 1 extended) and the wrist roll relative to calibration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    pub flexion: [f64; 5],
    /// Wrist roll relative to the calibration pose, degrees in (-180, 180].
    pub roll: f64,
}

/// The flexion of each finger and the relative wrist roll of a measured hand.
pub fn pose(features: &Features, calibration: &Calibration, mode: MapMode) -> Pose {
    let flexion = std::array::from_fn(|k| {
        let c = calibration.finger(Finger::ALL[k]);
        let (x, lo, hi) = match mode {
            MapMode::Distance => (features.distance[k], c.d_min, c.d_max),
            MapMode::Angle => (features.angle[k], c.angle_min, c.angle_max),
        };
        ((x - lo) / (hi - lo)).clamp(0.0, 1.0)
    });
    Pose {
        flexion,
        roll: wrap_deg(features.roll - calibration.roll0()),
    }
}

/// The six servo angles of a pose: fingers by their flexion, the wrist at 90 degrees plus the
/// relative roll, clamped to its range.
pub fn servo_angles(pose: &Pose, channels: &Channels) -> [ServoAngle; CHANNELS] {
    std::array::from_fn(|k| {
        if k < 5 {
            channels.angle(k, pose.flexion[k])
        } else {
            let c = channels.get(k);
            let roll = if c.invert { -pose.roll } else { pose.roll };
            channels.clamp(k, 90.0 + roll)
        }
    })
}

/// The pulse map PWM = m theta + b, checked to give pulses inside the servo's accepted range over
/// 0-180 degrees.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pwm {
    m: f64,
    b: f64,
}

/// The narrowest and widest pulse a [`Pwm`] may give, microseconds.
pub const PULSE_LIMITS_US: (u16, u16) = (400, 2600);

impl Pwm {
    /// Check a slope (us per degree) and an intercept (us at 0 degrees).
    pub fn new(m: f64, b: f64) -> Result<Self, MappingError> {
        let (lo, hi) = PULSE_LIMITS_US;
        let ends = [b, m * 180.0 + b];
        let ok = m.is_finite()
            && b.is_finite()
            && ends.iter().all(|&p| (lo as f64..=hi as f64).contains(&p));
        if ok {
            Ok(Self { m, b })
        } else {
            Err(MappingError::Pwm { m, b, lo, hi })
        }
    }

    /// 500-2500 us over 0-180 degrees (m = 11.11 us/degree, b = 500 us).
    pub fn standard() -> Self {
        Self {
            m: 2000.0 / 180.0,
            b: 500.0,
        }
    }

    /// The pulse for an angle, rounded to the nearest microsecond.
    pub fn pulse_us(&self, angle: ServoAngle) -> u16 {
        // In range by construction of both `Pwm` and `ServoAngle`.
        (self.m * angle.0 + self.b).round() as u16
    }

    /// The angle a pulse stands for (the inverse map), degrees.
    pub fn angle_deg(&self, pulse_us: u16) -> f64 {
        (pulse_us as f64 - self.b) / self.m
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calibration::FingerCalibration;
    use proptest::prelude::*;

    fn calibration() -> Calibration {
        let f = FingerCalibration {
            d_min: 0.5,
            d_max: 1.5,
            angle_min: 60.0,
            angle_max: 180.0,
        };
        Calibration::new([f; 5], 10.0).unwrap()
    }

    #[test]
    fn paper_endpoints_and_pulses() {
        let pwm = Pwm::standard();
        let ch = Channels::paper();
        assert_eq!(pwm.pulse_us(ch.angle(1, 0.0)), 500);
        assert_eq!(pwm.pulse_us(ch.angle(1, 1.0)), 2500);
        assert_eq!(pwm.pulse_us(ch.angle(1, 0.5)), 1500);
        let stock = Channels::uhand_stock();
        assert_eq!(stock.angle(0, 1.0).deg(), 0.0);
        assert_eq!(stock.angle(0, 0.0).deg(), 82.0);
        assert_eq!(stock.angle(3, 1.0).deg(), 25.0);
    }

    #[test]
    fn flexion_is_clamped_and_wrist_follows_relative_roll() {
        let features = Features {
            distance: [0.0, 0.5, 1.0, 1.5, 9.0],
            angle: [120.0; 5],
            roll: 40.0,
            palm: 60.0,
        };
        let p = pose(&features, &calibration(), MapMode::Distance);
        assert_eq!(p.flexion, [0.0, 0.0, 0.5, 1.0, 1.0]);
        assert_eq!(p.roll, 30.0);
        let a = servo_angles(&p, &Channels::paper());
        assert_eq!(a[2].deg(), 90.0);
        assert_eq!(a[5].deg(), 120.0);
        let q = pose(&features, &calibration(), MapMode::Angle);
        assert_eq!(q.flexion, [0.5; 5]);
    }

    #[test]
    fn bad_ranges_and_pulse_maps_are_refused() {
        let mut c = [Channels::paper().get(0); CHANNELS];
        c[3].max_deg = 200.0;
        let err = Channels::new(c).unwrap_err().to_string();
        assert!(err.starts_with("channel ring: range [0, 200]"), "{err}");
        c[3] = ChannelConfig {
            min_deg: 90.0,
            max_deg: 90.0,
            invert: false,
        };
        assert!(Channels::new(c).is_err());
        c[3].max_deg = f64::NAN;
        assert!(Channels::new(c).is_err());
        assert!(Pwm::new(20.0, 500.0).is_err());
        assert!(Pwm::new(f64::NAN, 500.0).is_err());
        assert!(Pwm::new(1000.0 / 180.0, 1000.0).is_ok());
    }

    proptest! {
        /// `flexion` inverts `angle` on every channel of both conventions.
        #[test]
        fn flexion_inverts_angle(n in 0.0f64..=1.0, k in 0usize..CHANNELS, stock in proptest::bool::ANY) {
            let ch = if stock { Channels::uhand_stock() } else { Channels::paper() };
            let back = ch.flexion(k, ch.angle(k, n).deg());
            prop_assert!((back - n).abs() < 1e-9, "{} {}", back, n);
        }

        /// Whatever reaches the mapping (NaN included), every pulse lies inside the channel's
        /// range mapped through the pulse map, and the inverse map gives the angle back to
        /// within half a microsecond.
        #[test]
        fn pulses_stay_in_range(n in proptest::num::f64::ANY, k in 0usize..CHANNELS) {
            let ch = Channels::uhand_stock();
            let pwm = Pwm::standard();
            let a = ch.angle(k, n);
            let c = ch.get(k);
            prop_assert!(a.deg() >= c.min_deg && a.deg() <= c.max_deg);
            let p = pwm.pulse_us(a);
            prop_assert!((pwm.angle_deg(p) - a.deg()).abs() <= 0.5 / (2000.0 / 180.0) + 1e-9);
            let clamped = ch.clamp(k, n * 1e3);
            prop_assert!(clamped.deg() >= c.min_deg && clamped.deg() <= c.max_deg);
        }
    }
}
