//! The myCobot's side of a grasp trigger (`docs/teleop/go1.md` section 10): the pencil sweep
//! of Fast Reactive Grasping (Sec. IV-B-3: the hand moves linearly 20 cm over a cup of pencils
//! and pinches one when the fingertip cameras see it between the fingers) on the quadruped's
//! arm. The arming rule is the state machine's ([`crate::state::StateMachine::armed`]:
//! `ARM_TRACK`) and the trigger's close goes through it
//! ([`crate::state::StateMachine::close_from_trigger`]) and out as the pymycobot
//! `SET_GRIPPER_STATE` frame ([`gripper_close`]).
//!
//! - [`JawGeometry`]: the gripper's two jaws and their cameras on the myCobot 280's flange, from
//!   the joint angles (the core's `mycobot280` forward kinematics) and the gripper's opening;
//! - [`PencilSweep`]: the flange's linear sweep over the cup and the pencils standing in it,
//!   and the first instant a pencil lies on the pinch line (the event the comparison measures
//!   from).
//!
//! Frames: the myCobot's base frame, metres (the core's FK); the cameras use the pinhole
//! convention (`z` the optical axis out of the jaw toward the other jaw, `y` image down along
//! the gripper's approach axis, `x` right).

use inhand_rng::{Rng, mix};
use inhand_teleop::kin::Robot;
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::Serialize;
use thiserror::Error;

use crate::mycobot::{Command, GripperState, Speed};

#[derive(Debug, Error)]
pub enum TriggerError {
    #[error("trigger setting `{field}` = {value}: {reason}")]
    Setting {
        field: &'static str,
        value: f64,
        reason: &'static str,
    },
    #[error("kinematics: {0}")]
    Kin(String),
}

fn positive(field: &'static str, value: f64) -> Result<f64, TriggerError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(TriggerError::Setting {
            field,
            value,
            reason: "must be finite and positive",
        })
    }
}

/// The trigger's close as the arm hears it: `SET_GRIPPER_STATE` close at `speed`
/// (`FE FE 04 66 01 speed FA`).
pub fn gripper_close(speed: Speed) -> Command {
    Command::SetGripperState {
        state: GripperState::Close,
        speed,
    }
}

/// The gripper's geometry as written, metres (*assumption*: the myCobot 280's adaptive gripper,
/// jaws about 60 mm beyond the flange, 0-60 mm apart; the vendor gives no drawing in its SDK).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct JawSpec {
    /// From the flange along its `z` axis to the jaws' pads and cameras.
    pub reach_m: f64,
    /// The jaws' distance at the gripper's value 100 (open); 0 at value 0.
    pub open_m: f64,
}

impl Default for JawSpec {
    fn default() -> Self {
        JawSpec {
            reach_m: 0.060,
            open_m: 0.060,
        }
    }
}

/// The jaws on the flange (a checked [`JawSpec`] and the arm's kinematics).
pub struct JawGeometry {
    spec: JawSpec,
    robot: Robot,
}

impl JawGeometry {
    pub fn new(spec: JawSpec) -> Result<Self, TriggerError> {
        positive("reach_m", spec.reach_m)?;
        positive("open_m", spec.open_m)?;
        let robot = Robot::by_name("mycobot280").map_err(|e| TriggerError::Kin(e.to_string()))?;
        Ok(JawGeometry { spec, robot })
    }

    /// The flange's pose at the joint angles `q_rad`.
    pub fn flange(&self, q_rad: &[f64; 6]) -> Result<Isometry3<f64>, TriggerError> {
        let p = self
            .robot
            .fk(q_rad)
            .map_err(|e| TriggerError::Kin(e.to_string()))?;
        let r = Rotation3::from_matrix(&p.rotation);
        Ok(Isometry3::from_parts(
            Translation3::from(p.position),
            UnitQuaternion::from_rotation_matrix(&r),
        ))
    }

    /// The two jaw cameras at the flange pose `flange` with the gripper at `value` (0 closed,
    /// 100 open): each at its jaw's pad, `reach_m` along the flange's `z` and half the opening
    /// along `+y` and `-y`, looking at the other jaw.
    pub fn cameras(&self, flange: &Isometry3<f64>, value: f64) -> [Isometry3<f64>; 2] {
        let half = 0.5 * self.spec.open_m * (value.clamp(0.0, 100.0) / 100.0);
        [1.0, -1.0].map(|side| {
            let centre = flange * nalgebra::Point3::new(0.0, side * half, self.spec.reach_m);
            let z = flange.rotation * Vector3::new(0.0, -side, 0.0);
            let y = flange.rotation * Vector3::z();
            let x = y.cross(&z);
            let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
            Isometry3::from_parts(
                Translation3::from(centre.coords),
                UnitQuaternion::from_rotation_matrix(&r),
            )
        })
    }

    /// The pinch line: the segment between the two jaws' pads.
    pub fn pinch_line(&self, flange: &Isometry3<f64>, value: f64) -> [Vector3<f64>; 2] {
        self.cameras(flange, value).map(|c| c.translation.vector)
    }
}

/// The sweep as written (metres, seconds; the myCobot's base frame).
///
/// The in-hand pencil experiment's sweep: a linear motion of 20 cm over the cup at 40 mm/s
/// (design.md section 8.5); here the operator in `ARM_TRACK` moves the palm so the flange does
/// the same, the gripper pointing down (*assumption*: the cup 0.20 m in front of the base, the
/// pencils' tops 0.10 m above the base, the pinch line 15 mm below them when over the cup).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SweepSpec {
    /// The cup's axis (x, y) and its inner radius.
    pub cup_xy: [f64; 2],
    pub cup_radius_m: f64,
    /// Pencils standing in the cup, their tops' height.
    pub pencils: usize,
    pub pencil_radius_m: f64,
    pub tops_z_m: f64,
    /// The pinch line's height during the sweep.
    pub pinch_z_m: f64,
    /// The sweep along `y` from `start_y_m`, `length_m` long, at `speed_m_s`, from `start_s`.
    pub start_y_m: f64,
    pub length_m: f64,
    pub speed_m_s: f64,
    pub start_s: f64,
}

impl Default for SweepSpec {
    fn default() -> Self {
        SweepSpec {
            cup_xy: [0.20, 0.0],
            cup_radius_m: 0.035,
            pencils: 5,
            pencil_radius_m: 0.0035,
            tops_z_m: 0.10,
            pinch_z_m: 0.085,
            start_y_m: -0.10,
            length_m: 0.20,
            speed_m_s: 0.040,
            start_s: 0.5,
        }
    }
}

/// One sweep: the pencils drawn from the seed, the pinch line's path over time.
#[derive(Clone, Debug, PartialEq)]
pub struct PencilSweep {
    spec: SweepSpec,
    pencils: Vec<[f64; 2]>,
}

impl PencilSweep {
    /// Pencils placed at random in the cup (uniform over its disc, rejected when two would
    /// overlap), from `(seed, trial)`.
    pub fn new(spec: SweepSpec, seed: u64, trial: u64) -> Result<Self, TriggerError> {
        for (f, v) in [
            ("cup_radius_m", spec.cup_radius_m),
            ("pencil_radius_m", spec.pencil_radius_m),
            ("length_m", spec.length_m),
            ("speed_m_s", spec.speed_m_s),
        ] {
            positive(f, v)?;
        }
        if spec.pencils == 0 || spec.pencil_radius_m * 2.0 >= spec.cup_radius_m {
            return Err(TriggerError::Setting {
                field: "pencils",
                value: spec.pencils as f64,
                reason: "needs at least one pencil thinner than the cup",
            });
        }
        let mut rng = Rng::new(mix(mix(seed, trial), 0x9e1c));
        let r_max = spec.cup_radius_m - spec.pencil_radius_m;
        let mut pencils: Vec<[f64; 2]> = Vec::new();
        let mut tries = 0;
        while pencils.len() < spec.pencils && tries < 10_000 {
            tries += 1;
            let r = r_max * (rng.f32() as f64).sqrt();
            let a = std::f64::consts::TAU * rng.f32() as f64;
            let p = [spec.cup_xy[0] + r * a.cos(), spec.cup_xy[1] + r * a.sin()];
            let free = pencils
                .iter()
                .all(|q| (p[0] - q[0]).hypot(p[1] - q[1]) >= 2.0 * spec.pencil_radius_m);
            if free {
                pencils.push(p);
            }
        }
        if pencils.len() < spec.pencils {
            return Err(TriggerError::Setting {
                field: "pencils",
                value: spec.pencils as f64,
                reason: "do not fit into the cup",
            });
        }
        Ok(PencilSweep { spec, pencils })
    }

    pub fn pencils(&self) -> &[[f64; 2]] {
        &self.pencils
    }

    pub fn spec(&self) -> &SweepSpec {
        &self.spec
    }

    /// The pinch line's middle at `t_s` (at rest before the start and after the end).
    pub fn centre_at(&self, t_s: f64) -> Vector3<f64> {
        let s = &self.spec;
        let d = ((t_s - s.start_s) * s.speed_m_s).clamp(0.0, s.length_m);
        Vector3::new(s.cup_xy[0], s.start_y_m + d, s.pinch_z_m)
    }

    /// The flange's pose at `t_s` with the gripper pointing down (its `z` toward `-z` of the
    /// base) and the jaws' line along `x` of the base, across the sweep, for `jaws`.
    pub fn flange_at(&self, t_s: f64, jaws: &JawSpec) -> Isometry3<f64> {
        let c = self.centre_at(t_s);
        // Flange z down, flange y along the base's x (the pinch line across the sweep).
        let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[
            Vector3::new(0.0, 1.0, 0.0),
            Vector3::new(1.0, 0.0, 0.0),
            Vector3::new(0.0, 0.0, -1.0),
        ]));
        Isometry3::from_parts(
            Translation3::new(c.x, c.y, c.z + jaws.reach_m),
            UnitQuaternion::from_rotation_matrix(&r),
        )
    }

    /// The first instant a pencil's axis lies on the pinch line (within its radius across the
    /// line, between the open jaws along it): the sweep crosses `y` of the nearest pencil; `None`
    /// if no pencil lies within the line's reach.
    pub fn under_pinch_line_s(&self, jaws: &JawSpec) -> Option<f64> {
        let s = &self.spec;
        let half = jaws.open_m / 2.0;
        self.pencils
            .iter()
            .filter(|p| (p[0] - s.cup_xy[0]).abs() <= half)
            .map(|p| p[1] - s.pencil_radius_m)
            .filter(|&y| y >= s.start_y_m && y <= s.start_y_m + s.length_m)
            .map(|y| s.start_s + (y - s.start_y_m) / s.speed_m_s)
            .min_by(f64::total_cmp)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mycobot::sim::{Arm, ArmConfig, ArmFaults, ArmParams};
    use inhand_teleop::clock::Time;

    #[test]
    fn the_close_is_set_gripper_state_and_the_arm_closes_in_half_a_second() {
        let speed = Speed::new(100).unwrap();
        let cmd = gripper_close(speed);
        assert_eq!(cmd.encode(), vec![0xFE, 0xFE, 0x04, 0x66, 0x01, 100, 0xFA]);
        let mut arm = Arm::new(
            ArmConfig::new(ArmParams::default()).unwrap(),
            ArmFaults::default(),
        );
        arm.step(Time::ZERO);
        assert_eq!(arm.gripper(), 100.0);
        assert_eq!(arm.apply(cmd), None);
        let mut closed_at = None;
        for ms in 1..=1000u64 {
            arm.step(Time::from_millis(ms));
            if arm.gripper() <= 0.0 && closed_at.is_none() {
                closed_at = Some(ms);
            }
        }
        // 200 units/s at speed 100: full travel in 0.5 s.
        assert_eq!(closed_at, Some(500));
    }

    #[test]
    fn the_jaws_face_each_other_across_the_opening() {
        let jaws = JawGeometry::new(JawSpec::default()).unwrap();
        let flange = jaws.flange(&[0.0; 6]).unwrap();
        let [a, b] = jaws.cameras(&flange, 100.0);
        let gap = (a.translation.vector - b.translation.vector).norm();
        assert!((gap - 0.060).abs() < 1e-12, "{gap}");
        // Each camera's axis points at the other jaw; both image-down axes along the approach.
        let ab = (b.translation.vector - a.translation.vector).normalize();
        assert!((a.rotation * Vector3::z() - ab).norm() < 1e-12);
        assert!((b.rotation * Vector3::z() + ab).norm() < 1e-12);
        let approach = flange.rotation * Vector3::z();
        assert!((a.rotation * Vector3::y() - approach).norm() < 1e-12);
        for c in [a, b] {
            let m = c.rotation.to_rotation_matrix();
            assert!((m.matrix().determinant() - 1.0).abs() < 1e-12);
        }
        // Closed, the pads meet on the flange's axis, reach_m beyond it.
        let [a, b] = jaws.cameras(&flange, 0.0);
        assert!((a.translation.vector - b.translation.vector).norm() < 1e-12);
        let tip = flange * nalgebra::Point3::new(0.0, 0.0, 0.060);
        assert!((a.translation.vector - tip.coords).norm() < 1e-12);
    }

    #[test]
    fn the_sweep_meets_the_first_pencil_on_the_pinch_line() {
        let spec = SweepSpec::default();
        let jaws = JawSpec::default();
        let sweep = PencilSweep::new(spec, 1, 0).unwrap();
        assert_eq!(sweep.pencils().len(), 5);
        for p in sweep.pencils() {
            let r = (p[0] - spec.cup_xy[0]).hypot(p[1] - spec.cup_xy[1]);
            assert!(r <= spec.cup_radius_m - spec.pencil_radius_m + 1e-12);
        }
        let t = sweep.under_pinch_line_s(&jaws).unwrap();
        // The pinch line at t touches the nearest pencil's edge; the flange is above it.
        let c = sweep.centre_at(t);
        let first = sweep
            .pencils()
            .iter()
            .map(|p| p[1] - spec.pencil_radius_m)
            .fold(f64::INFINITY, f64::min);
        assert!((c.y - first).abs() < 1e-12, "{c} {first}");
        let f = sweep.flange_at(t, &jaws);
        let g = JawGeometry::new(jaws).unwrap();
        let [a, b] = g.pinch_line(&f, 100.0);
        assert!(((a + b) / 2.0 - c).norm() < 1e-12);
        assert!((a.x - b.x).abs() > 0.059 && (a.y - b.y).abs() < 1e-12);
        // Within the sweep's 5 s (0.2 m at 40 mm/s) after its start.
        assert!(t > spec.start_s && t < spec.start_s + 5.0);
        // The same trial again is the same; another one differs.
        assert_eq!(PencilSweep::new(spec, 1, 0).unwrap(), sweep);
        assert_ne!(PencilSweep::new(spec, 1, 1).unwrap(), sweep);
    }

    #[test]
    fn bad_settings_are_named() {
        let bad = SweepSpec {
            pencils: 60,
            ..SweepSpec::default()
        };
        assert!(matches!(
            PencilSweep::new(bad, 1, 0),
            Err(TriggerError::Setting {
                field: "pencils",
                ..
            })
        ));
        assert!(matches!(
            JawGeometry::new(JawSpec {
                reach_m: -1.0,
                ..JawSpec::default()
            }),
            Err(TriggerError::Setting {
                field: "reach_m",
                ..
            })
        ));
    }
}
