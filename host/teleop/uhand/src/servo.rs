//! A hobby position servo driven by a PCA9685 output: a new pulse width takes effect at the
//! start of the next PWM period; changes smaller than the deadband are ignored; the shaft
//! follows the commanded angle with a first-order lag inside a slew-rate limit that is lower
//! under the tendon load; optional backlash between the motor and the output. Angle =
//! linear in the pulse width (500..2500 us over 0..180 degrees by default).
//!
//! The MediaPipe-to-uHand paper (MDPI *Technologies* 2025, Sec. 3) gives only the 0..180 degree
//! range; every other value is an assumption listed in `docs/teleop/uhand.md`, section 5
//! ("Servos").

use thiserror::Error;

use crate::pca9685::{ChannelOutput, PwmTiming};

/// The servo's parameters as written; [`ServoConfig::new`] checks them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ServoSettings {
    pub pulse_min_us: f64,
    pub pulse_max_us: f64,
    pub range_deg: f64,
    /// Commanded changes smaller than this are ignored, microseconds.
    pub deadband_us: f64,
    /// Seconds per 60 degrees without load.
    pub slew_free_s_per_60: f64,
    /// Seconds per 60 degrees under the tendon load.
    pub slew_loaded_s_per_60: f64,
    /// First-order lag time constant inside the slew limit, seconds.
    pub tau_s: f64,
    /// Total play between motor and output shaft, degrees.
    pub backlash_deg: f64,
}

impl Default for ServoSettings {
    fn default() -> Self {
        ServoSettings {
            pulse_min_us: 500.0,
            pulse_max_us: 2500.0,
            range_deg: 180.0,
            deadband_us: 4.0,
            slew_free_s_per_60: 0.12,
            slew_loaded_s_per_60: 0.2,
            tau_s: 0.030,
            backlash_deg: 0.0,
        }
    }
}

/// Errors of the servo model.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ServoError {
    #[error("servo field `{field}` = {value} is not finite and {rule}")]
    Field {
        field: &'static str,
        value: f64,
        rule: &'static str,
    },
    #[error("servo pulse range {min} .. {max} us is empty")]
    PulseRange { min: f64, max: f64 },
}

/// Checked servo parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ServoConfig(ServoSettings);

impl ServoConfig {
    pub fn new(s: ServoSettings) -> Result<Self, ServoError> {
        let positive: [(&'static str, f64); 5] = [
            ("pulse_max_us", s.pulse_max_us),
            ("range_deg", s.range_deg),
            ("slew_free_s_per_60", s.slew_free_s_per_60),
            ("slew_loaded_s_per_60", s.slew_loaded_s_per_60),
            ("tau_s", s.tau_s),
        ];
        for (field, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(ServoError::Field {
                    field,
                    value,
                    rule: "> 0",
                });
            }
        }
        let non_negative: [(&'static str, f64); 3] = [
            ("pulse_min_us", s.pulse_min_us),
            ("deadband_us", s.deadband_us),
            ("backlash_deg", s.backlash_deg),
        ];
        for (field, value) in non_negative {
            if !(value.is_finite() && value >= 0.0) {
                return Err(ServoError::Field {
                    field,
                    value,
                    rule: ">= 0",
                });
            }
        }
        if s.pulse_min_us >= s.pulse_max_us {
            return Err(ServoError::PulseRange {
                min: s.pulse_min_us,
                max: s.pulse_max_us,
            });
        }
        Ok(ServoConfig(s))
    }

    pub fn settings(&self) -> &ServoSettings {
        &self.0
    }

    /// The angle a pulse commands, degrees, limited to the range.
    pub fn angle_for(&self, width_us: f64) -> f64 {
        let s = &self.0;
        ((width_us - s.pulse_min_us) / (s.pulse_max_us - s.pulse_min_us) * s.range_deg)
            .clamp(0.0, s.range_deg)
    }

    /// Slew-rate limit, degrees per second.
    pub fn slew_deg_s(&self, load: ServoLoad) -> f64 {
        60.0 / match load {
            ServoLoad::Free => self.0.slew_free_s_per_60,
            ServoLoad::Tendon => self.0.slew_loaded_s_per_60,
        }
    }
}

/// Mechanical load on the horn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ServoLoad {
    Free,
    /// Pulling the finger's tendon.
    Tendon,
}

/// The signal on the servo's wire.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ServoSignal {
    /// No pulses: the servo does not drive (holds where it is).
    None,
    Pulses {
        width_us: f64,
        timing: PwmTiming,
    },
}

impl ServoSignal {
    /// The signal of one PCA9685 output.
    pub fn from_output(timing: Option<PwmTiming>, out: ChannelOutput) -> Self {
        match (timing, out) {
            (Some(timing), ChannelOutput::Pulse { width_us }) => {
                ServoSignal::Pulses { width_us, timing }
            }
            _ => ServoSignal::None,
        }
    }
}

/// Input of one step: the signal has been on the wire since the previous step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ServoInput {
    pub now_us: u64,
    pub signal: ServoSignal,
    pub load: ServoLoad,
}

/// State after a step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ServoOutput {
    /// Output shaft, degrees.
    pub angle_deg: f64,
    /// Motor side (before the backlash), degrees.
    pub motor_deg: f64,
    /// The pulse width in use, when the servo drives.
    pub reference_us: Option<f64>,
}

/// One servo.
#[derive(Clone, Debug)]
pub struct ServoSim {
    config: ServoConfig,
    t_us: u64,
    motor_deg: f64,
    shaft_deg: f64,
    reference_us: Option<f64>,
    last_signal: ServoSignal,
    /// A width seen on the wire, latched at this time (a period start).
    pending: Option<(f64, f64)>,
}

impl ServoSim {
    /// A servo at rest at `angle_deg` at time 0, not driven.
    pub fn new(config: ServoConfig, angle_deg: f64) -> Self {
        let a = if angle_deg.is_finite() {
            angle_deg.clamp(0.0, config.0.range_deg)
        } else {
            0.0
        };
        ServoSim {
            config,
            t_us: 0,
            motor_deg: a,
            shaft_deg: a,
            reference_us: None,
            last_signal: ServoSignal::None,
            pending: None,
        }
    }

    pub fn config(&self) -> &ServoConfig {
        &self.config
    }

    fn output(&self) -> ServoOutput {
        ServoOutput {
            angle_deg: self.shaft_deg,
            motor_deg: self.motor_deg,
            reference_us: self.reference_us,
        }
    }

    /// Advances to `input.now_us` (a step back in time is taken as zero length).
    pub fn tick(&mut self, input: ServoInput) -> ServoOutput {
        if input.signal != self.last_signal {
            self.last_signal = input.signal;
            match input.signal {
                ServoSignal::None => {
                    self.reference_us = None;
                    self.pending = None;
                }
                ServoSignal::Pulses { width_us, timing } => {
                    let at = next_period_start(self.t_us as f64, timing);
                    self.pending = Some((at, width_us));
                }
            }
        }
        let end = input.now_us.max(self.t_us) as f64;
        let mut t = self.t_us as f64;
        if let Some((at, width)) = self.pending
            && at <= end
        {
            self.advance((at - t).max(0.0), input.load);
            t = at.max(t);
            self.latch(width);
            self.pending = None;
        }
        self.advance(end - t, input.load);
        self.t_us = input.now_us.max(self.t_us);
        self.output()
    }

    fn latch(&mut self, width_us: f64) {
        match self.reference_us {
            Some(r) if (width_us - r).abs() < self.config.0.deadband_us => {}
            _ => self.reference_us = Some(width_us),
        }
    }

    /// Exact motion over `dt_us` towards the reference: slew-limited while the error exceeds
    /// slew * tau, exponential below.
    fn advance(&mut self, dt_us: f64, load: ServoLoad) {
        let Some(r) = self.reference_us else { return };
        if dt_us <= 0.0 {
            return;
        }
        let target = self.config.angle_for(r);
        self.motor_deg = step(
            self.motor_deg,
            target,
            dt_us * 1e-6,
            self.config.slew_deg_s(load),
            self.config.0.tau_s,
        );
        let half = self.config.0.backlash_deg / 2.0;
        self.shaft_deg = self
            .shaft_deg
            .clamp(self.motor_deg - half, self.motor_deg + half);
    }
}

/// The first period start at or after `t_us`.
fn next_period_start(t_us: f64, timing: PwmTiming) -> f64 {
    let k = ((t_us - timing.origin_us) / timing.period_us)
        .ceil()
        .max(0.0);
    timing.origin_us + k * timing.period_us
}

/// Closed form of `d(theta)/dt = clamp((target - theta) / tau, -slew, slew)` over `dt` seconds.
pub fn step(theta: f64, target: f64, dt: f64, slew: f64, tau: f64) -> f64 {
    let e = target - theta;
    let knee = slew * tau;
    let mut dt_left = dt;
    let mut e_mag = e.abs();
    if e_mag > knee {
        let t1 = (e_mag - knee) / slew;
        if dt_left <= t1 {
            return theta + e.signum() * slew * dt_left;
        }
        dt_left -= t1;
        e_mag = knee;
    }
    target - e.signum() * e_mag * (-dt_left / tau).exp()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Plain reference of [`step`]: explicit Euler with 1 us steps.
    fn euler(mut theta: f64, target: f64, dt: f64, slew: f64, tau: f64) -> f64 {
        let h = 1e-6;
        let n = (dt / h).round() as usize;
        for _ in 0..n {
            theta += ((target - theta) / tau).clamp(-slew, slew) * h;
        }
        theta
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

        #[test]
        fn step_is_the_ode_solution(
            theta in 0.0f64..180.0, target in 0.0f64..180.0, ms in 0u32..300,
            slew in 200.0f64..800.0, tau in 0.01f64..0.1,
        ) {
            let dt = f64::from(ms) * 1e-3;
            let exact = step(theta, target, dt, slew, tau);
            prop_assert!((exact - euler(theta, target, dt, slew, tau)).abs() < 2e-3);
            // never past the target
            prop_assert!((exact - theta) * (target - theta) >= 0.0);
            prop_assert!((target - exact).abs() <= (target - theta).abs() + 1e-12);
        }

        #[test]
        fn steps_compose(
            theta in 0.0f64..180.0, target in 0.0f64..180.0, a in 0.0f64..0.2, b in 0.0f64..0.2,
        ) {
            let two = step(step(theta, target, a, 500.0, 0.03), target, b, 500.0, 0.03);
            prop_assert!((two - step(theta, target, a + b, 500.0, 0.03)).abs() < 1e-9);
        }
    }

    fn timing() -> PwmTiming {
        PwmTiming {
            period_us: 20_000.0,
            origin_us: 0.0,
        }
    }

    fn pulses(width_us: f64) -> ServoSignal {
        ServoSignal::Pulses {
            width_us,
            timing: timing(),
        }
    }

    fn servo() -> ServoSim {
        ServoSim::new(ServoConfig::new(ServoSettings::default()).unwrap(), 90.0)
    }

    fn run(
        s: &mut ServoSim,
        signal: ServoSignal,
        from_us: u64,
        to_us: u64,
        load: ServoLoad,
    ) -> Vec<(u64, f64)> {
        (from_us..=to_us)
            .step_by(100)
            .map(|t| {
                let o = s.tick(ServoInput {
                    now_us: t,
                    signal,
                    load,
                });
                (t, o.angle_deg)
            })
            .collect()
    }

    #[test]
    fn a_new_pulse_waits_for_the_next_period() {
        let mut s = servo();
        run(&mut s, pulses(1500.0), 0, 41_000, ServoLoad::Free);
        // changed after 41 ms: the next period starts at 60 ms
        let trace = run(&mut s, pulses(2166.7), 41_100, 60_000, ServoLoad::Free);
        for (t, a) in &trace {
            assert!((a - 90.0).abs() < 1e-9, "moved at {t}: {a}");
        }
        let moved = s.tick(ServoInput {
            now_us: 61_000,
            signal: pulses(2166.7),
            load: ServoLoad::Free,
        });
        assert!(moved.angle_deg > 90.0);
    }

    #[test]
    fn sixty_degrees_take_the_slew_time() {
        for (load, per60) in [(ServoLoad::Free, 0.12), (ServoLoad::Tendon, 0.2)] {
            let mut s = servo();
            run(&mut s, pulses(1500.0), 0, 20_100, load);
            // 60 degrees up from 90: 2166.67 us, changed after 20.1 ms, latched at 40 ms.
            let w = 500.0 + 150.0 / 180.0 * 2000.0;
            let trace = run(&mut s, pulses(w), 20_200, 400_000, load);
            let cross = |level: f64| {
                trace.iter().find(|(_, a)| *a >= level).unwrap().0 as f64 * 1e-6 - 0.04
            };
            let slew = 60.0 / per60;
            // half-way (30 degrees) lies in the slew-limited phase: 30 / slew exactly
            assert!(
                (cross(120.0) - 30.0 / slew).abs() <= 1.0e-4,
                "{load:?}: {}",
                cross(120.0)
            );
            // the knee at slew * tau below the target, then exponential with tau
            let knee = slew * 0.03;
            let t_knee = (60.0 - knee) / slew;
            let t_90 = t_knee + 0.03 * (knee / 6.0).ln();
            assert!(
                (cross(144.0) - t_90).abs() <= 1.0e-4,
                "{load:?}: {} vs {t_90}",
                cross(144.0)
            );
            // 60 degrees within 10 % of the datasheet's time
            assert!(cross(150.0 - 6.0) < per60 * 1.1);
        }
    }

    #[test]
    fn changes_below_the_deadband_are_ignored() {
        let mut s = servo();
        run(&mut s, pulses(1500.0), 0, 100_000, ServoLoad::Free);
        let held = run(&mut s, pulses(1503.0), 100_100, 200_000, ServoLoad::Free);
        assert!(held.iter().all(|(_, a)| (a - 90.0).abs() < 1e-9));
        let o = s.tick(ServoInput {
            now_us: 300_000,
            signal: pulses(1504.0),
            load: ServoLoad::Free,
        });
        assert_eq!(o.reference_us, Some(1504.0));
        assert!(o.angle_deg > 90.3);
    }

    #[test]
    fn small_steps_follow_the_first_order_lag() {
        let mut s = servo();
        run(&mut s, pulses(1500.0), 0, 20_100, ServoLoad::Free);
        // 5 degrees (< slew * tau = 15): pure exponential from the latch at 40 ms
        let w = 1500.0 + 5.0 / 180.0 * 2000.0;
        s.tick(ServoInput {
            now_us: 40_000,
            signal: pulses(w),
            load: ServoLoad::Free,
        });
        let o = s.tick(ServoInput {
            now_us: 70_000,
            signal: pulses(w),
            load: ServoLoad::Free,
        });
        let expect = 95.0 - 5.0 * (-1.0f64).exp();
        assert!(
            (o.angle_deg - expect).abs() < 1e-9,
            "{} vs {expect}",
            o.angle_deg
        );
    }

    #[test]
    fn backlash_leaves_the_shaft_behind_on_reversal() {
        let cfg = ServoConfig::new(ServoSettings {
            backlash_deg: 2.0,
            ..ServoSettings::default()
        })
        .unwrap();
        let mut s = ServoSim::new(cfg, 90.0);
        run(
            &mut s,
            pulses(1500.0 + 10.0 / 0.09),
            0,
            400_000,
            ServoLoad::Free,
        );
        let o = s.tick(ServoInput {
            now_us: 400_100,
            signal: pulses(1500.0 + 10.0 / 0.09),
            load: ServoLoad::Free,
        });
        assert!((o.motor_deg - 100.0).abs() < 1e-3);
        assert!(
            (o.angle_deg - 99.0).abs() < 1e-3,
            "shaft trails by half the play"
        );
    }

    #[test]
    fn settings_are_checked() {
        let bad = ServoSettings {
            tau_s: f64::NAN,
            ..ServoSettings::default()
        };
        assert!(matches!(
            ServoConfig::new(bad),
            Err(ServoError::Field { field: "tau_s", .. })
        ));
        let empty = ServoSettings {
            pulse_min_us: 2500.0,
            ..ServoSettings::default()
        };
        assert!(matches!(
            ServoConfig::new(empty),
            Err(ServoError::PulseRange { .. })
        ));
    }
}
