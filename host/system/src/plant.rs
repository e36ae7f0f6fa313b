//! The physical plants of the three experiments (Fast Reactive Grasping sections III-A and IV-B; design.md
//! section 8): the falling ruler, the hand's three motors, the arm's linear motion and the
//! person holding out the drill. Each is a unit with private state and a `tick`.
//!
//! - [`Ruler`]: free fall from rest, `z = g t^2 / 2` (air resistance neglected, as in the
//!   paper's `t = sqrt(2 d / g)`).
//! - [`Motor`]: one DC motor-gear unit of the KIT Finger-Vision Soft Hand (thumb, index, and the
//!   coupled middle/ring/little fingers): a command takes effect after a dead time, the
//!   fingertip speed approaches its maximum with a first-order time constant, and motion stops
//!   at contact with the object or at the end of travel. Closing time = dead time + the time to
//!   cover the gap. The paper gives no motor data; the defaults are configuration.
//! - [`Arm`]: the arm's linear tool-centre-point motion across the cup at constant speed,
//!   braking at a constant deceleration when halted.
//! - [`Person`]: the giver moves the drill toward the hand at a walking-hand speed, then holds
//!   it still until it is taken or they give up.

use serde::Serialize;

/// Gravitational acceleration, m/s^2 (the paper's value).
pub const G: f64 = 9.81;

/// Response time from a fallen distance: `t = sqrt(2 d / g)` (d in mm, t in ms).
pub fn response_ms(fallen_mm: f64) -> f64 {
    (2.0 * fallen_mm / 1000.0 / G).sqrt() * 1000.0
}

/// The falling ruler.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Ruler {
    /// Fallen distance, mm, and speed, mm/s.
    fallen_mm: f64,
    speed_mm_s: f64,
    held: bool,
}

impl Default for Ruler {
    fn default() -> Self {
        Self::new()
    }
}

impl Ruler {
    pub fn new() -> Self {
        Self {
            fallen_mm: 0.0,
            speed_mm_s: 0.0,
            held: false,
        }
    }

    /// Fallen distance at `t_us` after release (the analytic free fall).
    pub fn fallen_at(t_us: f64) -> f64 {
        let t = t_us.max(0.0) / 1e6;
        0.5 * G * t * t * 1000.0
    }

    /// Speed at `t_us` after release, mm/s.
    pub fn speed_at(t_us: f64) -> f64 {
        G * t_us.max(0.0) / 1e6 * 1000.0
    }

    pub fn fallen_mm(&self) -> f64 {
        self.fallen_mm
    }

    pub fn held(&self) -> bool {
        self.held
    }

    /// Advance to `t_us` after release; `grip` stops the fall.
    pub fn tick(&mut self, t_us: f64, grip: bool) -> f64 {
        if grip {
            self.held = true;
        }
        if !self.held {
            self.fallen_mm = Self::fallen_at(t_us);
            self.speed_mm_s = Self::speed_at(t_us);
        } else {
            self.speed_mm_s = 0.0;
        }
        self.fallen_mm
    }
}

/// One motor's parameters (fingertip travel).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct MotorConfig {
    /// Travel from open to fully closed, mm.
    pub travel_mm: f64,
    /// Driver and gear backlash before motion starts, us.
    pub dead_time_us: f64,
    /// Time constant of the speed, us.
    pub tau_us: f64,
    /// Top fingertip speed, mm/s.
    pub max_speed_mm_s: f64,
}

/// The hand's three motors.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct HandConfig {
    pub thumb: MotorConfig,
    pub index: MotorConfig,
    /// Middle, ring and little finger, coupled by the under-actuation mechanism.
    pub mrl: MotorConfig,
}

impl Default for HandConfig {
    fn default() -> Self {
        let finger = MotorConfig {
            travel_mm: 60.0,
            dead_time_us: 4_000.0,
            tau_us: 8_000.0,
            max_speed_mm_s: 1_000.0,
        };
        Self {
            thumb: finger,
            index: finger,
            mrl: MotorConfig {
                travel_mm: 80.0,
                max_speed_mm_s: 800.0,
                ..finger
            },
        }
    }
}

/// What a motor does in one tick.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct MotorOut {
    pub position_mm: f64,
    /// The fingertip touches the object (or the end of travel).
    pub contact: bool,
}

/// Inputs of a motor.
#[derive(Clone, Copy, Debug, Default)]
pub struct MotorIn {
    /// A close (`Some(true)`) or open (`Some(false)`) command arrived at `at_us`.
    pub command: Option<(bool, f64)>,
    /// Where the object stops the fingertip, mm of travel (`None`: nothing in the way).
    pub obstacle_mm: Option<f64>,
}

/// One DC motor-gear unit.
#[derive(Clone, Copy, Debug)]
pub struct Motor {
    config: MotorConfig,
    position_mm: f64,
    speed_mm_s: f64,
    /// Direction (+1 close, -1 open, 0 hold) and when it takes effect.
    drive: Option<(f64, f64)>,
    now_us: f64,
}

impl Motor {
    pub fn new(config: MotorConfig) -> Self {
        Self {
            config,
            position_mm: 0.0,
            speed_mm_s: 0.0,
            drive: None,
            now_us: 0.0,
        }
    }

    /// Advance to `t_us`.
    pub fn tick(&mut self, t_us: f64, input: MotorIn) -> MotorOut {
        if let Some((close, at)) = input.command {
            let dir = if close { 1.0 } else { -1.0 };
            self.drive = Some((dir, at + self.config.dead_time_us));
        }
        let limit = input
            .obstacle_mm
            .unwrap_or(self.config.travel_mm)
            .min(self.config.travel_mm);
        let dt = (t_us - self.now_us).max(0.0) / 1e6;
        self.now_us = t_us;
        let target_speed = match self.drive {
            Some((dir, from)) if t_us >= from => dir * self.config.max_speed_mm_s,
            _ => 0.0,
        };
        let k = 1.0 - (-dt * 1e6 / self.config.tau_us).exp();
        self.speed_mm_s += (target_speed - self.speed_mm_s) * k;
        self.position_mm += self.speed_mm_s * dt;
        let mut contact = false;
        if self.position_mm >= limit {
            self.position_mm = limit;
            self.speed_mm_s = 0.0;
            contact = true;
        }
        if self.position_mm <= 0.0 {
            self.position_mm = 0.0;
            self.speed_mm_s = self.speed_mm_s.max(0.0);
        }
        MotorOut {
            position_mm: self.position_mm,
            contact,
        }
    }
}

/// The arm's linear motion.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ArmConfig {
    pub speed_mm_s: f64,
    pub decel_mm_s2: f64,
    /// Length of the sweep, mm (the paper's 20 cm).
    pub sweep_mm: f64,
    /// From the PC's halt decision to the arm's braking, us.
    pub halt_latency_us: f64,
}

impl Default for ArmConfig {
    fn default() -> Self {
        Self {
            speed_mm_s: 40.0,
            decel_mm_s2: 400.0,
            sweep_mm: 200.0,
            halt_latency_us: 1_000.0,
        }
    }
}

/// Arm state along the sweep.
#[derive(Clone, Copy, Debug)]
pub struct Arm {
    config: ArmConfig,
    position_mm: f64,
    speed_mm_s: f64,
    halt_at_us: Option<f64>,
    now_us: f64,
}

/// What the arm does in one tick.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct ArmOut {
    pub position_mm: f64,
    pub speed_mm_s: f64,
    /// Stopped after a halt, or at the end of the sweep.
    pub stopped: bool,
}

impl Arm {
    pub fn new(config: ArmConfig) -> Self {
        Self {
            config,
            position_mm: 0.0,
            speed_mm_s: config.speed_mm_s,
            halt_at_us: None,
            now_us: 0.0,
        }
    }

    /// Advance to `t_us`; `halt` is the PC's halt decision time, if any.
    pub fn tick(&mut self, t_us: f64, halt: Option<f64>) -> ArmOut {
        if let Some(h) = halt
            && self.halt_at_us.is_none()
        {
            self.halt_at_us = Some(h + self.config.halt_latency_us);
        }
        let dt = (t_us - self.now_us).max(0.0) / 1e6;
        self.now_us = t_us;
        let braking = self.halt_at_us.is_some_and(|h| t_us >= h);
        if braking {
            let v = (self.speed_mm_s - self.config.decel_mm_s2 * dt).max(0.0);
            self.position_mm += (self.speed_mm_s + v) / 2.0 * dt;
            self.speed_mm_s = v;
        } else {
            self.position_mm += self.speed_mm_s * dt;
        }
        if self.position_mm >= self.config.sweep_mm {
            self.position_mm = self.config.sweep_mm;
            self.speed_mm_s = 0.0;
        }
        ArmOut {
            position_mm: self.position_mm,
            speed_mm_s: self.speed_mm_s,
            stopped: self.speed_mm_s == 0.0,
        }
    }
}

/// The person handing over the drill.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PersonConfig {
    /// Distance of the drill from the fingertip cameras at the start and where the person
    /// stops and holds it, mm.
    pub start_mm: f64,
    pub hold_mm: f64,
    pub speed_mm_s: f64,
    /// The person gives up this long after reaching the hold position, us.
    pub patience_us: f64,
    /// Side-to-side sway while holding, mm (amplitude) at `sway_hz`.
    pub sway_mm: f64,
    pub sway_hz: f64,
}

impl Default for PersonConfig {
    fn default() -> Self {
        Self {
            start_mm: 550.0,
            hold_mm: 110.0,
            speed_mm_s: 300.0,
            patience_us: 3e6,
            sway_mm: 6.0,
            sway_hz: 0.7,
        }
    }
}

/// The person's hand with the drill.
#[derive(Clone, Copy, Debug)]
pub struct Person {
    config: PersonConfig,
    phase: f64,
    released: bool,
}

/// Where the drill is.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct PersonOut {
    pub distance_mm: f64,
    /// Lateral offset, mm.
    pub sway_mm: f64,
    pub gave_up: bool,
}

impl Person {
    pub fn new(config: PersonConfig, phase: f64) -> Self {
        Self {
            config,
            phase,
            released: false,
        }
    }

    /// Time at which the drill reaches the hold position, us.
    pub fn arrival_us(&self) -> f64 {
        (self.config.start_mm - self.config.hold_mm) / self.config.speed_mm_s * 1e6
    }

    /// Advance to `t_us`; `grasped` is true once the hand holds the drill.
    pub fn tick(&mut self, t_us: f64, grasped: bool) -> PersonOut {
        let c = self.config;
        if grasped {
            self.released = true;
        }
        let travelled = c.speed_mm_s * t_us / 1e6;
        let distance_mm = (c.start_mm - travelled).max(c.hold_mm);
        let sway_mm =
            c.sway_mm * (std::f64::consts::TAU * c.sway_hz * t_us / 1e6 + self.phase).sin();
        PersonOut {
            distance_mm,
            sway_mm,
            gave_up: !self.released && t_us > self.arrival_us() + c.patience_us,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn free_fall_and_the_papers_formula_agree() {
        let d = Ruler::fallen_at(154_000.0);
        assert!((response_ms(d) - 154.0).abs() < 1e-9);
        assert!((d - 116.33).abs() < 0.01);
        let mut r = Ruler::new();
        r.tick(100_000.0, false);
        r.tick(120_000.0, true);
        assert!((r.tick(200_000.0, false) - Ruler::fallen_at(100_000.0)).abs() < 1e-9);
        assert!(r.held());
    }

    #[test]
    fn a_motor_closes_after_its_dead_time_and_stops_at_contact() {
        let mut m = Motor::new(HandConfig::default().thumb);
        let mut t = 0.0;
        let mut closed = None;
        let mut first_motion = None;
        let mut input = MotorIn {
            command: Some((true, 0.0)),
            obstacle_mm: Some(38.0),
        };
        while t < 200_000.0 && closed.is_none() {
            t += 10.0;
            let out = m.tick(t, input);
            input.command = None;
            if out.position_mm > 0.0 && first_motion.is_none() {
                first_motion = Some(t);
            }
            if out.contact {
                closed = Some(t);
            }
        }
        assert_eq!(first_motion, Some(4_000.0));
        // 38 mm at up to 1 m/s with an 8 ms lag: 4 + 8 + 38 = 50 ms.
        let c = closed.unwrap();
        assert!((49_000.0..51_500.0).contains(&c), "{c}");
    }

    #[test]
    fn the_arm_brakes_after_a_halt_and_the_person_gives_up() {
        let mut arm = Arm::new(ArmConfig::default());
        let mut t = 0.0;
        while t < 1e6 {
            t += 10.0;
            arm.tick(t, None);
        }
        let out = arm.tick(1e6, Some(1e6));
        assert!((out.position_mm - 40.0).abs() < 1e-6);
        let mut last = out;
        while t < 1.2e6 {
            t += 10.0;
            last = arm.tick(t, None);
        }
        // 40 mm/s braking at 400 mm/s^2 after 1 ms: 0.04 + 2 mm more.
        assert!(last.stopped);
        assert!(
            (last.position_mm - 42.04).abs() < 0.01,
            "{}",
            last.position_mm
        );
        let mut p = Person::new(PersonConfig::default(), 0.0);
        assert!(!p.tick(1e6, false).gave_up);
        assert_eq!(p.tick(1e6, false).distance_mm, 250.0);
        assert!(p.tick(p.arrival_us() + 3.1e6, false).gave_up);
        assert!(!p.tick(p.arrival_us() + 3.1e6, true).gave_up);
    }
}
