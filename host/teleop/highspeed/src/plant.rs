//! The simulated 10-DoF three-finger high-speed hand (high-speed hand paper, Sec. 2.2: a
//! middle finger with root and tip joints, left and right "thumbs" with root, tip and a rotation
//! around the palm, and a two-joint wrist; "closed by 180 degrees in 0.1 s"; Table 3;
//! `docs/teleop/highspeed.md` section 6.3).
//!
//! Each joint is a rigid inertia with viscous damping driven by a saturated torque,
//! `J theta'' = sat(tau, +-tau_max) - b theta'`, integrated in substeps of the 1 kHz period with
//! a velocity limit and hard joint stops. The torque computed at tick k acts during the tick
//! after (one sample of actuation delay). The encoder reads the angle at each tick; a glitch
//! (a jump in one reading) can be injected for the controller's filter to reject.

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// The number of joints.
pub const JOINTS: usize = 10;

/// The control period, seconds.
pub const PERIOD_S: f64 = 0.001;

/// The hand's joints, in array order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Joint {
    MiddleRoot,
    MiddleTip,
    LeftThumbRoot,
    LeftThumbTip,
    LeftThumbRotation,
    RightThumbRoot,
    RightThumbTip,
    RightThumbRotation,
    WristFlexion,
    WristRotation,
}

/// What kind of joint: its limits and its Table 3 row follow from it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    Finger,
    Rotation,
    Wrist,
}

impl Joint {
    pub const ALL: [Joint; JOINTS] = [
        Joint::MiddleRoot,
        Joint::MiddleTip,
        Joint::LeftThumbRoot,
        Joint::LeftThumbTip,
        Joint::LeftThumbRotation,
        Joint::RightThumbRoot,
        Joint::RightThumbTip,
        Joint::RightThumbRotation,
        Joint::WristFlexion,
        Joint::WristRotation,
    ];

    pub fn index(self) -> usize {
        self as usize
    }

    pub fn name(self) -> &'static str {
        match self {
            Joint::MiddleRoot => "middle_root",
            Joint::MiddleTip => "middle_tip",
            Joint::LeftThumbRoot => "left_thumb_root",
            Joint::LeftThumbTip => "left_thumb_tip",
            Joint::LeftThumbRotation => "left_thumb_rotation",
            Joint::RightThumbRoot => "right_thumb_root",
            Joint::RightThumbTip => "right_thumb_tip",
            Joint::RightThumbRotation => "right_thumb_rotation",
            Joint::WristFlexion => "wrist_flexion",
            Joint::WristRotation => "wrist_rotation",
        }
    }

    pub fn from_name(name: &str) -> Option<Joint> {
        Joint::ALL.iter().copied().find(|j| j.name() == name)
    }

    pub fn kind(self) -> JointKind {
        match self {
            Joint::LeftThumbRotation | Joint::RightThumbRotation => JointKind::Rotation,
            Joint::WristFlexion | Joint::WristRotation => JointKind::Wrist,
            _ => JointKind::Finger,
        }
    }

    /// The paper's Table 3 time to stay within +-10 % of the reference, ms (none for the
    /// wrist, which the table does not list).
    pub fn paper_t10_ms(self) -> Option<f64> {
        match self {
            Joint::MiddleRoot | Joint::MiddleTip => Some(25.0),
            Joint::LeftThumbRoot | Joint::RightThumbRoot => Some(26.0),
            Joint::LeftThumbTip | Joint::RightThumbTip => Some(36.0),
            Joint::LeftThumbRotation | Joint::RightThumbRotation => Some(18.0),
            Joint::WristFlexion | Joint::WristRotation => None,
        }
    }
}

/// One joint's physical parameters (SI units: kg m^2, N m s/rad, N m, rad/s, rad).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointParams {
    pub inertia: f64,
    pub damping: f64,
    pub torque_max: f64,
    pub velocity_max: f64,
    pub lower: f64,
    pub upper: f64,
}

/// The fastest joint speed, rad/s: "closed by 180 degrees in 0.1 s" as a smooth
/// (minimum-jerk) stroke peaks at 1.875 times its mean speed, 1.875 pi / 0.1 s (*assumption*).
pub const VELOCITY_MAX: f64 = 1.875 * std::f64::consts::PI / 0.1;

impl JointParams {
    /// The default parameters of a joint (*assumption*: the paper gives none; inertias are
    /// those of small geared motors seen at the joint, the torque limits leave a 0.8 rad step
    /// unsaturated, the limits are ranges for finger, rotation and wrist joints of a hand of this
    /// kind).
    pub fn default_for(joint: Joint) -> JointParams {
        let (inertia, damping, torque_max, lower, upper) = match joint {
            Joint::MiddleRoot | Joint::LeftThumbRoot | Joint::RightThumbRoot => {
                (5.0e-5, 1.0e-4, 1.0, -0.2, 1.8)
            }
            Joint::MiddleTip | Joint::LeftThumbTip | Joint::RightThumbTip => {
                (2.0e-5, 5.0e-5, 0.4, -0.2, 1.8)
            }
            Joint::LeftThumbRotation | Joint::RightThumbRotation => {
                (3.0e-5, 5.0e-5, 1.0, -1.0, 1.0)
            }
            Joint::WristFlexion | Joint::WristRotation => (5.0e-4, 1.0e-3, 8.0, -1.57, 1.57),
        };
        JointParams {
            inertia,
            damping,
            torque_max,
            velocity_max: VELOCITY_MAX,
            lower,
            upper,
        }
    }
}

#[derive(Debug, Error, Clone, PartialEq)]
pub enum PlantError {
    #[error("joint {joint}: {field} = {value}: {reason}")]
    Param {
        joint: &'static str,
        field: &'static str,
        value: f64,
        reason: &'static str,
    },
    #[error("substeps = {value}: must be in 1..=1000")]
    Substeps { value: u32 },
    #[error("joint {joint}: initial angle {value} is outside [{lower}, {upper}]")]
    Initial {
        joint: &'static str,
        value: f64,
        lower: f64,
        upper: f64,
    },
}

/// The plant's parameters as written (unchecked).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantSpec {
    pub joints: [JointParams; JOINTS],
    /// Integration substeps per 1 ms tick.
    pub substeps: u32,
}

impl Default for PlantSpec {
    fn default() -> Self {
        PlantSpec {
            joints: Joint::ALL.map(JointParams::default_for),
            substeps: 20,
        }
    }
}

/// A checked [`PlantSpec`]: every parameter finite and positive where it must be, lower below
/// upper.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlantConfig {
    spec: PlantSpec,
}

impl PlantConfig {
    pub fn new(spec: PlantSpec) -> Result<Self, PlantError> {
        if !(1..=1000).contains(&spec.substeps) {
            return Err(PlantError::Substeps {
                value: spec.substeps,
            });
        }
        for (j, p) in Joint::ALL.iter().zip(&spec.joints) {
            let bad = |field, value, reason| PlantError::Param {
                joint: j.name(),
                field,
                value,
                reason,
            };
            for (field, v) in [
                ("inertia", p.inertia),
                ("torque_max", p.torque_max),
                ("velocity_max", p.velocity_max),
            ] {
                if !(v.is_finite() && v > 0.0) {
                    return Err(bad(field, v, "must be finite and positive"));
                }
            }
            if !(p.damping.is_finite() && p.damping >= 0.0) {
                return Err(bad("damping", p.damping, "must be finite and not negative"));
            }
            if !(p.lower.is_finite() && p.upper.is_finite() && p.lower < p.upper) {
                return Err(bad("lower", p.lower, "must be finite and below upper"));
            }
        }
        Ok(PlantConfig { spec })
    }

    pub fn joint(&self, j: Joint) -> &JointParams {
        &self.spec.joints[j.index()]
    }

    pub fn spec(&self) -> &PlantSpec {
        &self.spec
    }
}

impl Default for PlantConfig {
    fn default() -> Self {
        PlantConfig::new(PlantSpec::default()).expect("the default plant is valid")
    }
}

/// Counters.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct PlantStats {
    pub ticks: u64,
    /// Joint-ticks whose applied torque was clipped by the actuator.
    pub torque_saturated: u64,
    /// Joint-substeps at the velocity limit.
    pub velocity_limited: u64,
    /// Joint-substeps against a joint stop.
    pub at_stop: u64,
    pub glitches_injected: u64,
}

/// The hand: ten independent joints.
#[derive(Debug, Clone)]
pub struct HandPlant {
    config: PlantConfig,
    theta: [f64; JOINTS],
    omega: [f64; JOINTS],
    pending: [f64; JOINTS],
    glitch: [f64; JOINTS],
    stats: PlantStats,
}

impl HandPlant {
    /// The hand at rest at `initial` (inside the limits).
    pub fn new(config: PlantConfig, initial: [f64; JOINTS]) -> Result<Self, PlantError> {
        for (j, v) in Joint::ALL.iter().zip(initial) {
            let p = config.joint(*j);
            if !(v >= p.lower && v <= p.upper) {
                return Err(PlantError::Initial {
                    joint: j.name(),
                    value: v,
                    lower: p.lower,
                    upper: p.upper,
                });
            }
        }
        Ok(HandPlant {
            config,
            theta: initial,
            omega: [0.0; JOINTS],
            pending: [0.0; JOINTS],
            glitch: [0.0; JOINTS],
            stats: PlantStats::default(),
        })
    }

    /// The encoder readings at the start of this tick (with an injected glitch, once).
    pub fn read(&mut self) -> [f64; JOINTS] {
        let mut out = self.theta;
        for (o, g) in out.iter_mut().zip(self.glitch.iter_mut()) {
            *o += *g;
            *g = 0.0;
        }
        out
    }

    /// Adds `offset_rad` to the next reading of `joint` only.
    pub fn inject_glitch(&mut self, joint: Joint, offset_rad: f64) {
        self.glitch[joint.index()] += offset_rad;
        self.stats.glitches_injected += 1;
    }

    /// Advances one 1 ms tick: the torque commanded on the previous tick acts now; `torque`
    /// is kept for the next tick. A non-finite command acts as zero torque.
    pub fn step(&mut self, torque: [f64; JOINTS]) {
        let applied = std::mem::replace(&mut self.pending, torque);
        let n = self.config.spec.substeps;
        let dt = PERIOD_S / f64::from(n);
        for (i, j) in Joint::ALL.iter().enumerate() {
            let p = self.config.joint(*j);
            let raw = if applied[i].is_finite() {
                applied[i]
            } else {
                0.0
            };
            let tau = raw.clamp(-p.torque_max, p.torque_max);
            if tau != raw {
                self.stats.torque_saturated += 1;
            }
            let (mut th, mut om) = (self.theta[i], self.omega[i]);
            for _ in 0..n {
                om += dt * (tau - p.damping * om) / p.inertia;
                if om.abs() > p.velocity_max {
                    om = om.clamp(-p.velocity_max, p.velocity_max);
                    self.stats.velocity_limited += 1;
                }
                th += dt * om;
                if th < p.lower || th > p.upper {
                    th = th.clamp(p.lower, p.upper);
                    om = 0.0;
                    self.stats.at_stop += 1;
                }
            }
            self.theta[i] = th;
            self.omega[i] = om;
        }
        self.stats.ticks += 1;
    }

    /// The true angles, rad.
    pub fn angles(&self) -> [f64; JOINTS] {
        self.theta
    }

    /// The true velocities, rad/s.
    pub fn velocities(&self) -> [f64; JOINTS] {
        self.omega
    }

    pub fn config(&self) -> &PlantConfig {
        &self.config
    }

    pub fn stats(&self) -> PlantStats {
        self.stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn torque_acts_one_tick_late_and_saturates() {
        let mut plant = HandPlant::new(PlantConfig::default(), [0.0; JOINTS]).unwrap();
        let mut tau = [0.0; JOINTS];
        tau[0] = 100.0;
        plant.step(tau);
        assert_eq!(plant.angles()[0], 0.0, "the first command waits a tick");
        plant.step([0.0; JOINTS]);
        assert!(plant.angles()[0] > 0.0);
        assert_eq!(plant.stats().torque_saturated, 1);
        // The clipped torque gives the motion of tau_max, not of 100 N m.
        let p = PlantConfig::default().joint(Joint::MiddleRoot).to_owned();
        let bound = 0.5 * p.torque_max / p.inertia * PERIOD_S * PERIOD_S * 1.06;
        assert!(
            plant.angles()[0] <= bound,
            "{} vs {bound}",
            plant.angles()[0]
        );
    }

    #[test]
    fn velocity_limit_and_stops_hold() {
        let mut plant = HandPlant::new(PlantConfig::default(), [0.0; JOINTS]).unwrap();
        for _ in 0..200 {
            plant.step([8.0; JOINTS]);
            for (i, j) in Joint::ALL.iter().enumerate() {
                let p = plant.config().joint(*j);
                assert!(plant.velocities()[i].abs() <= p.velocity_max);
                assert!(plant.angles()[i] <= p.upper && plant.angles()[i] >= p.lower);
            }
        }
        assert!(plant.stats().velocity_limited > 0 && plant.stats().at_stop > 0);
        assert_eq!(plant.angles()[Joint::MiddleTip.index()], 1.8);
    }

    #[test]
    fn glitch_shows_in_one_reading_only() {
        let mut plant = HandPlant::new(PlantConfig::default(), [0.1; JOINTS]).unwrap();
        plant.inject_glitch(Joint::WristFlexion, 0.9);
        assert!((plant.read()[8] - 1.0).abs() < 1e-12);
        assert_eq!(plant.read()[8], 0.1);
        assert_eq!(plant.angles()[8], 0.1);
    }

    #[test]
    fn bad_parameters_are_named() {
        let mut spec = PlantSpec::default();
        spec.joints[3].inertia = 0.0;
        assert!(matches!(
            PlantConfig::new(spec),
            Err(PlantError::Param {
                joint: "left_thumb_tip",
                field: "inertia",
                ..
            })
        ));
        let mut spec = PlantSpec::default();
        spec.joints[4].lower = 2.0;
        assert!(PlantConfig::new(spec).is_err());
        spec = PlantSpec {
            substeps: 0,
            ..PlantSpec::default()
        };
        assert!(PlantConfig::new(spec).is_err());
        assert!(HandPlant::new(PlantConfig::default(), [3.0; JOINTS]).is_err());
        for j in Joint::ALL {
            assert_eq!(Joint::from_name(j.name()), Some(j));
        }
    }

    proptest! {
        /// Closed form: with constant torque below saturation and no limit reached,
        /// omega(t) = tau/b (1 - exp(-b t / J)); the substep integration stays within 1 %.
        #[test]
        fn constant_torque_matches_the_closed_form(tau in 0.01f64..0.2, ticks in 1usize..5) {
            let mut plant = HandPlant::new(PlantConfig::default(), [0.0; JOINTS]).unwrap();
            let mut cmd = [0.0; JOINTS];
            cmd[Joint::WristRotation.index()] = tau;
            plant.step(cmd);
            for _ in 0..ticks {
                plant.step(cmd);
            }
            let p = plant.config().joint(Joint::WristRotation).to_owned();
            let t = ticks as f64 * PERIOD_S;
            let want = tau / p.damping * (1.0 - (-p.damping * t / p.inertia).exp());
            let got = plant.velocities()[Joint::WristRotation.index()];
            prop_assert!((got - want).abs() <= 0.01 * want, "{} {}", got, want);
        }
    }
}
