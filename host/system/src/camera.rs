//! The five fingertip cameras (Fast Reactive Grasping section III-A: OV2640 modules, 88x72 RGB888, "all 5
//! cameras are synchronized and new frames are received at equal time intervals", 10.4 Hz;
//! design.md section 8).
//!
//! One [`CameraRig`] drives all five: frame `k` of every camera is exposed from
//! `phase + k * period` for `exposure_us` and read out into the FPGA's camera banks in the
//! following `readout_us` (the sensor's line-by-line transfer of the 88x72 window). The
//! picture of a frame is the scene at mid-exposure with the motion during the exposure as blur
//! (the renderer's `object_motion` / `camera_motion`), so the capture time of a frame is its
//! mid-exposure time. Faults are injected per image: a dropped frame never reaches its bank;
//! a torn frame arrives with some rows shifted, missing or repeated ([`Tear`], which the
//! experiments hand to the renderer; Fast Reactive Grasping Fig. 8 note).
//!
//! The exposure and readout times are not in the paper; the defaults are configuration.

use serde::Serialize;
use thiserror::Error;

use inhand_rng::Rng;
use quant::network::IMAGE_HEIGHT;

use crate::ethercat::pdo::FINGERS;

/// Camera timing and fault injection.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct CameraConfig {
    /// Frame rate of every camera, Hz.
    pub rate_hz: f64,
    pub exposure_us: f64,
    pub readout_us: f64,
    /// Start of the first exposure, us after the start of the run.
    pub phase_us: f64,
    /// Probability an image is dropped (never reaches the FPGA).
    pub drop_rate: f64,
    /// Probability an image is torn.
    pub tear_rate: f64,
}

impl Default for CameraConfig {
    fn default() -> Self {
        Self {
            rate_hz: 10.4,
            exposure_us: 10_000.0,
            readout_us: 8_000.0,
            phase_us: 0.0,
            drop_rate: 0.0,
            tear_rate: 0.0,
        }
    }
}

/// Camera timing that cannot work.
#[derive(Debug, Error, PartialEq)]
pub enum CameraError {
    #[error("camera {field} = {value}: {reason}")]
    Invalid {
        field: &'static str,
        value: f64,
        reason: &'static str,
    },
}

impl CameraConfig {
    pub fn period_us(&self) -> f64 {
        1e6 / self.rate_hz
    }

    /// Refuse rates, times and probabilities out of range.
    pub fn validate(&self) -> Result<(), CameraError> {
        let bad = |field, value, reason| {
            Err(CameraError::Invalid {
                field,
                value,
                reason,
            })
        };
        if !(self.rate_hz > 0.0 && self.rate_hz.is_finite()) {
            return bad("rate_hz", self.rate_hz, "must be positive");
        }
        if !(self.exposure_us.is_finite() && self.exposure_us > 0.0) {
            return bad(
                "exposure_us",
                self.exposure_us,
                "must be positive and finite",
            );
        }
        if !(self.phase_us.is_finite() && self.phase_us >= 0.0) {
            return bad("phase_us", self.phase_us, "must be finite and not negative");
        }
        if !(self.readout_us.is_finite() && self.readout_us >= 0.0) {
            return bad(
                "readout_us",
                self.readout_us,
                "must be finite and not negative",
            );
        }
        if self.exposure_us + self.readout_us >= self.period_us() {
            return bad(
                "exposure_us",
                self.exposure_us,
                "exposure plus readout must fit in one frame period",
            );
        }
        for (field, p) in [("drop_rate", self.drop_rate), ("tear_rate", self.tear_rate)] {
            if !(0.0..=1.0).contains(&p) {
                return bad(field, p, "must be a probability in 0..=1");
            }
        }
        Ok(())
    }
}

/// How a torn image is damaged from `row` on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Tear {
    /// The rows are shifted right by `dx` pixels (wrapping): lost pixel sync.
    Shift { row: u32, dx: i32 },
    /// The rows never arrived (black).
    Missing { row: u32 },
    /// The rows repeat the last good row (stale line buffer).
    Repeat { row: u32 },
}

/// What happens to one image of a frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub enum ImageFault {
    None,
    Dropped,
    Torn(#[serde(skip)] Tear),
}

/// Events of one tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CameraEvent {
    /// Frame `seq` is exposed now; the scene is captured at `mid_us` with these faults.
    Expose {
        seq: u32,
        start_us: f64,
        mid_us: f64,
        faults: [ImageFault; FINGERS],
    },
    /// Frame `seq` is in the camera banks (except dropped images).
    ReadOut { seq: u32, done_us: f64 },
}

/// Counters.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct CameraStats {
    pub frames: u64,
    pub images: u64,
    pub dropped: u64,
    pub torn: u64,
}

impl std::ops::AddAssign for CameraStats {
    fn add_assign(&mut self, rhs: Self) {
        self.frames += rhs.frames;
        self.images += rhs.images;
        self.dropped += rhs.dropped;
        self.torn += rhs.torn;
    }
}

/// The five synchronised cameras.
#[derive(Clone, Debug)]
pub struct CameraRig {
    config: CameraConfig,
    rng: Rng,
    next_expose: u32,
    /// The frame being read out and when its readout ends.
    reading: Option<(u32, f64)>,
    stats: CameraStats,
}

impl CameraRig {
    pub fn new(config: CameraConfig, seed: u64) -> Result<Self, CameraError> {
        config.validate()?;
        Ok(Self {
            config,
            rng: Rng::new(seed),
            next_expose: 0,
            reading: None,
            stats: CameraStats::default(),
        })
    }

    pub fn stats(&self) -> CameraStats {
        self.stats
    }

    /// Exposure start of frame `seq`, us.
    pub fn exposure_start(&self, seq: u32) -> f64 {
        self.config.phase_us + seq as f64 * self.config.period_us()
    }

    fn fault(&mut self) -> ImageFault {
        if self.rng.chance(self.config.drop_rate as f32) {
            self.stats.dropped += 1;
            return ImageFault::Dropped;
        }
        if self.rng.chance(self.config.tear_rate as f32) {
            self.stats.torn += 1;
            let row = self.rng.int(8, IMAGE_HEIGHT as i32 - 4) as u32;
            return ImageFault::Torn(match self.rng.below(3) {
                0 => Tear::Shift {
                    row,
                    dx: self.rng.int(4, 60),
                },
                1 => Tear::Missing { row },
                _ => Tear::Repeat { row },
            });
        }
        ImageFault::None
    }

    /// Advance to time `now_us` (the end of this tick); returns the events that fall in it,
    /// readouts before exposures.
    pub fn tick(&mut self, now_us: f64) -> Vec<CameraEvent> {
        let mut events = Vec::new();
        if let Some((seq, done)) = self.reading
            && done <= now_us
        {
            events.push(CameraEvent::ReadOut { seq, done_us: done });
            self.reading = None;
        }
        let start = self.exposure_start(self.next_expose);
        if start <= now_us {
            let seq = self.next_expose;
            self.next_expose += 1;
            self.stats.frames += 1;
            self.stats.images += FINGERS as u64;
            let faults = std::array::from_fn(|_| self.fault());
            let c = self.config;
            events.push(CameraEvent::Expose {
                seq,
                start_us: start,
                mid_us: start + c.exposure_us / 2.0,
                faults,
            });
            self.reading = Some((seq, start + c.exposure_us + c.readout_us));
        }
        events
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_come_at_10_4_hz_with_exposure_then_readout() {
        let mut rig = CameraRig::new(CameraConfig::default(), 1).unwrap();
        let mut events = Vec::new();
        let mut t = 0.0;
        while t < 300_000.0 {
            events.extend(rig.tick(t));
            t += 10.0;
        }
        let starts: Vec<f64> = events
            .iter()
            .filter_map(|e| match e {
                CameraEvent::Expose { start_us, .. } => Some(*start_us),
                _ => None,
            })
            .collect();
        assert_eq!(starts.len(), 4);
        assert!((starts[3] - 3.0 * 96_153.846).abs() < 0.01);
        let done: Vec<f64> = events
            .iter()
            .filter_map(|e| match e {
                CameraEvent::ReadOut { done_us, .. } => Some(*done_us),
                _ => None,
            })
            .collect();
        assert_eq!(done[0], 18_000.0);
    }

    #[test]
    fn injected_faults_are_counted_and_bad_timing_refused() {
        let config = CameraConfig {
            drop_rate: 0.05,
            tear_rate: 0.05,
            ..Default::default()
        };
        let mut rig = CameraRig::new(config, 3).unwrap();
        let (mut dropped, mut torn) = (0, 0);
        for k in 0..400 {
            for e in rig.tick(k as f64 * 96_153.846_2 + 1.0) {
                if let CameraEvent::Expose { faults, .. } = e {
                    dropped += faults.iter().filter(|f| **f == ImageFault::Dropped).count();
                    torn += faults
                        .iter()
                        .filter(|f| matches!(f, ImageFault::Torn(_)))
                        .count();
                }
            }
        }
        let s = rig.stats();
        assert_eq!((s.dropped as usize, s.torn as usize), (dropped, torn));
        // 2,000 images at 5 %: 100 expected each.
        assert!(
            (60..150).contains(&dropped) && (60..150).contains(&torn),
            "{dropped} {torn}"
        );
        let slow = CameraConfig {
            exposure_us: 90_000.0,
            ..Default::default()
        };
        assert!(CameraRig::new(slow, 1).is_err());
    }
}
