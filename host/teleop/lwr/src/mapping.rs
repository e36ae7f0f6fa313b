//! The robot PC's motion mapping (arm-and-hand paper, Sec. III: the wrist movements "are
//! mapped as translations along the 3 unit vectors ... referred to the robot arm base frame",
//! `R_c^k = Rx(180) Rz(-90)`, "a scaling factor is introduced"; `docs/teleop/lwr.md` section
//! 7.2):
//!
//! `p_EE(t) = p0(q) + s Rz(theta_q) R_c^k (P_wrist(t) - P_wrist(t_q))`, with `t_q` the first
//! frame of the reach in quadrant q, `p0(q) = (r0 cos theta_q, r0 sin theta_q, z0)` and the
//! end effector's orientation fixed per phase in the quadrant frame `Rz(theta_q)`.
//!
//! The paper's two statements of the axes disagree: its bullets map x_c, y_c, z_c to x, y, z
//! (the identity), its matrix product is `[[0, 1, 0], [1, 0, 0], [0, 0, -1]]`. Both are
//! offered ([`Axes`]); the product is the default.
//!
//! The joint targets come at the camera's 30 Hz; [`JointInterpolator`] turns them into one
//! setpoint per FRI cycle, second order (bounded acceleration) under per-joint velocity
//! limits.

use nalgebra::{Matrix3, Rotation3, Vector3};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::code::Quadrant;

#[derive(Debug, Clone, PartialEq, Error)]
pub enum MappingError {
    #[error("mapping setting {field} = {value}: {reason}")]
    Setting {
        field: &'static str,
        value: f64,
        reason: &'static str,
    },
}

fn setting(
    field: &'static str,
    value: f64,
    ok: bool,
    reason: &'static str,
) -> Result<(), MappingError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(MappingError::Setting {
            field,
            value,
            reason,
        })
    }
}

/// The camera-to-robot rotation `R_c^k`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Axes {
    /// `Rx(180) Rz(-90)`, the paper's product: x_k = y_c, y_k = x_c, z_k = -z_c.
    Paper,
    /// The paper's bullet list: x_k = x_c, y_k = y_c, z_k = z_c.
    Identity,
}

impl Axes {
    pub fn matrix(self) -> Matrix3<f64> {
        match self {
            Axes::Paper => {
                let rx = Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
                let rz =
                    Rotation3::from_axis_angle(&Vector3::z_axis(), -std::f64::consts::FRAC_PI_2);
                (rx * rz).into_inner()
            }
            Axes::Identity => Matrix3::identity(),
        }
    }
}

/// The mapping's settings, as written.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MappingConfig {
    pub axes: Axes,
    /// Robot metres per wrist metre.
    pub scale: f64,
    /// Distance of each quadrant's start point from the base axis (m).
    pub r0_m: f64,
    /// Height of the start points above the base (m).
    pub z0_m: f64,
    /// The quadrants' centre directions, quadrant 1 first (deg about the base z axis).
    pub centres_deg: [f64; 4],
}

impl Default for MappingConfig {
    /// The paper's product, scale 1.5, r0 0.5 m, z0 0.3 m, centres 45, 135, -135, -45 deg.
    fn default() -> Self {
        MappingConfig {
            axes: Axes::Paper,
            scale: 1.5,
            r0_m: 0.5,
            z0_m: 0.3,
            centres_deg: [45.0, 135.0, -135.0, -45.0],
        }
    }
}

/// A checked [`MappingConfig`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mapping {
    config: MappingConfig,
    r_ck: Matrix3<f64>,
}

/// The first joint's range (deg): a quadrant centre must be inside it.
pub const JOINT1_RANGE_DEG: f64 = 170.0;

impl MappingConfig {
    pub fn validate(self) -> Result<Mapping, MappingError> {
        setting(
            "scale",
            self.scale,
            self.scale > 0.0 && self.scale <= 10.0,
            "must be in (0, 10]",
        )?;
        setting(
            "r0_m",
            self.r0_m,
            self.r0_m > 0.0 && self.r0_m < 0.9,
            "must be in (0, 0.9) m",
        )?;
        setting(
            "z0_m",
            self.z0_m,
            self.z0_m.abs() < 1.2,
            "must be within +-1.2 m",
        )?;
        for (i, c) in self.centres_deg.iter().enumerate() {
            let field = [
                "centres_deg[0]",
                "centres_deg[1]",
                "centres_deg[2]",
                "centres_deg[3]",
            ][i];
            setting(
                field,
                *c,
                c.abs() <= JOINT1_RANGE_DEG,
                "must be within the first joint's +-170 deg",
            )?;
        }
        Ok(Mapping {
            config: self,
            r_ck: self.axes.matrix(),
        })
    }
}

impl Mapping {
    pub fn config(&self) -> &MappingConfig {
        &self.config
    }

    /// `R_c^k`.
    pub fn camera_to_robot(&self) -> &Matrix3<f64> {
        &self.r_ck
    }

    /// `theta_q`, radians.
    pub fn centre(&self, q: Quadrant) -> f64 {
        self.config.centres_deg[usize::from(q.number() - 1)].to_radians()
    }

    /// `Rz(theta_q)`: the quadrant frame in the base frame.
    pub fn frame(&self, q: Quadrant) -> Matrix3<f64> {
        Rotation3::from_axis_angle(&Vector3::z_axis(), self.centre(q)).into_inner()
    }

    /// `p0(q)`.
    pub fn origin(&self, q: Quadrant) -> Vector3<f64> {
        let t = self.centre(q);
        Vector3::new(
            self.config.r0_m * t.cos(),
            self.config.r0_m * t.sin(),
            self.config.z0_m,
        )
    }

    /// The end-effector position for the wrist at `wrist` (camera frame, m) when the reach in
    /// `q` started with the wrist at `wrist_ref`.
    pub fn position(
        &self,
        q: Quadrant,
        wrist: &Vector3<f64>,
        wrist_ref: &Vector3<f64>,
    ) -> Vector3<f64> {
        self.origin(q) + self.frame(q) * (self.r_ck * (wrist - wrist_ref)) * self.config.scale
    }

    /// An orientation given in the quadrant frame, in the base frame.
    pub fn orientation(&self, q: Quadrant, local: &Matrix3<f64>) -> Matrix3<f64> {
        self.frame(q) * local
    }
}

/// The end effector's orientation while reaching, in the quadrant frame: the flange's z axis
/// pointing down, its x axis out along the quadrant's centre line (`Rx(180 deg)`).
pub fn reach_orientation() -> Matrix3<f64> {
    Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI).into_inner()
}

/// The interpolator's settings, as written.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InterpolatorConfig {
    /// The FRI cycle (s).
    pub cycle_s: f64,
    /// The camera period the targets come at (s): a new target is approached over this time.
    pub target_period_s: f64,
    /// Per joint, rad/s (the arm's maximum joint speeds).
    pub velocity_limits: [f64; 7],
    /// The fraction of the velocity limits used.
    pub safety: f64,
    /// Per-joint acceleration bound (rad/s^2).
    pub acceleration: f64,
}

impl Default for InterpolatorConfig {
    /// 5 ms cycle, 1/30 s targets, the LWR 4+'s speeds (110, 110, 128, 128, 204, 184, 184
    /// deg/s) at half, 10 rad/s^2 (*assumption*: a tenth of a second to full speed).
    fn default() -> Self {
        InterpolatorConfig {
            cycle_s: 0.005,
            target_period_s: 1.0 / 30.0,
            velocity_limits: [110.0, 110.0, 128.0, 128.0, 204.0, 184.0, 184.0].map(f64::to_radians),
            safety: 0.5,
            acceleration: 10.0,
        }
    }
}

/// A checked [`InterpolatorConfig`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InterpolatorSettings {
    dt: f64,
    period: f64,
    vmax: [f64; 7],
    amax: f64,
}

impl InterpolatorConfig {
    pub fn validate(self) -> Result<InterpolatorSettings, MappingError> {
        setting(
            "cycle_s",
            self.cycle_s,
            self.cycle_s >= 1e-4 && self.cycle_s <= 0.1,
            "must be in [0.1, 100] ms",
        )?;
        setting(
            "target_period_s",
            self.target_period_s,
            self.target_period_s >= self.cycle_s && self.target_period_s <= 1.0,
            "must be at least one cycle and at most 1 s",
        )?;
        setting(
            "safety",
            self.safety,
            self.safety > 0.0 && self.safety <= 1.0,
            "must be in (0, 1]",
        )?;
        setting(
            "acceleration",
            self.acceleration,
            self.acceleration > 0.0,
            "must be positive",
        )?;
        for &v in &self.velocity_limits {
            setting("velocity_limits", v, v > 0.0, "must be positive")?;
        }
        Ok(InterpolatorSettings {
            dt: self.cycle_s,
            period: self.target_period_s,
            vmax: self.velocity_limits.map(|v| v * self.safety),
            amax: self.acceleration,
        })
    }
}

impl InterpolatorSettings {
    pub fn cycle_s(&self) -> f64 {
        self.dt
    }

    /// The velocity limits in force (rad/s, safety applied).
    pub fn velocity_limits(&self) -> &[f64; 7] {
        &self.vmax
    }

    pub fn acceleration(&self) -> f64 {
        self.amax
    }
}

/// Per-joint second-order interpolation from camera-rate targets to cycle-rate setpoints:
/// each cycle the wanted velocity is the remaining error over the target period, bounded by
/// the velocity limit and by the speed from which the joint can still stop at the target
/// (`sqrt(2 a e)`), and the velocity moves towards it by at most `a dt`.
#[derive(Debug, Clone, PartialEq)]
pub struct JointInterpolator {
    settings: InterpolatorSettings,
    q: [f64; 7],
    v: [f64; 7],
    target: [f64; 7],
}

impl JointInterpolator {
    /// At rest at `q`.
    pub fn new(settings: InterpolatorSettings, q: [f64; 7]) -> Self {
        JointInterpolator {
            settings,
            q,
            v: [0.0; 7],
            target: q,
        }
    }

    /// A new target (finite values only; a non-finite target is ignored and `false` returned).
    pub fn set_target(&mut self, target: [f64; 7]) -> bool {
        if target.iter().all(|v| v.is_finite()) {
            self.target = target;
            true
        } else {
            false
        }
    }

    /// Stop: the target becomes where the joints are now (they brake at the bound).
    pub fn hold(&mut self) {
        self.target = self.q;
    }

    /// Restart from measured joints at rest (after the robot left command mode).
    pub fn reset(&mut self, q: [f64; 7]) {
        *self = JointInterpolator::new(self.settings, q);
    }

    /// One cycle: the next setpoint.
    pub fn tick(&mut self) -> [f64; 7] {
        let s = &self.settings;
        for j in 0..7 {
            let e = self.target[j] - self.q[j];
            let stop_speed = (2.0 * s.amax * e.abs()).sqrt();
            let wanted = (e / s.period)
                .clamp(-s.vmax[j], s.vmax[j])
                .clamp(-stop_speed, stop_speed);
            let dv = (wanted - self.v[j]).clamp(-s.amax * s.dt, s.amax * s.dt);
            let mut v = self.v[j] + dv;
            let mut step = v * s.dt;
            // Never step past the target.
            if (e >= 0.0 && step > e) || (e <= 0.0 && step < e) {
                step = e;
                v = e / s.dt;
                v = v.clamp(-s.vmax[j], s.vmax[j]);
            }
            self.q[j] += step;
            self.v[j] = v;
        }
        self.q
    }

    pub fn setpoint(&self) -> &[f64; 7] {
        &self.q
    }

    pub fn velocity(&self) -> &[f64; 7] {
        &self.v
    }

    pub fn target(&self) -> &[f64; 7] {
        &self.target
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn the_papers_product_multiplied_out() {
        let m = Axes::Paper.matrix();
        let want = Matrix3::new(0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, -1.0);
        assert!((m - want).amax() < 1e-15, "{m}");
        assert_eq!(Axes::Identity.matrix(), Matrix3::identity());
        // A wrist move along the camera's x is a robot move along the base y (in the first
        // quadrant's frame, before its rotation).
        let map = MappingConfig::default().validate().unwrap();
        let v = map.camera_to_robot() * Vector3::new(0.1, 0.0, 0.0);
        assert!((v - Vector3::new(0.0, 0.1, 0.0)).norm() < 1e-15);
    }

    #[test]
    fn quadrant_origins_and_frames() {
        let map = MappingConfig::default().validate().unwrap();
        let q1 = Quadrant::new(1).unwrap();
        let o = map.origin(q1);
        let h = 0.5 / 2f64.sqrt();
        assert!((o - Vector3::new(h, h, 0.3)).norm() < 1e-12);
        let q3 = Quadrant::new(3).unwrap();
        assert!((map.origin(q3) - Vector3::new(-h, -h, 0.3)).norm() < 1e-12);
        // At the reference wrist the end effector is at the origin; the move is scaled 1.5.
        let w0 = Vector3::new(0.1, -0.2, 0.9);
        assert!((map.position(q1, &w0, &w0) - o).norm() < 1e-15);
        let p = map.position(q1, &(w0 + Vector3::new(0.0, 0.0, 0.1)), &w0);
        assert!((p - o - Vector3::new(0.0, 0.0, -0.15)).norm() < 1e-12);
        // The reach orientation points the flange down, its x out along the centre line.
        let r = map.orientation(q1, &reach_orientation());
        assert!((r.column(2) - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-12);
        assert!((r.column(0) - Vector3::new(h, h, 0.0) / 0.5).norm() < 1e-12);
    }

    #[test]
    fn settings_are_checked() {
        let bad = MappingConfig {
            scale: 0.0,
            ..MappingConfig::default()
        };
        assert!(matches!(
            bad.validate(),
            Err(MappingError::Setting { field: "scale", .. })
        ));
        let bad = MappingConfig {
            centres_deg: [45.0, 135.0, 180.0, -45.0],
            ..MappingConfig::default()
        };
        assert!(matches!(
            bad.validate(),
            Err(MappingError::Setting {
                field: "centres_deg[2]",
                ..
            })
        ));
        let bad = InterpolatorConfig {
            cycle_s: 0.0,
            ..InterpolatorConfig::default()
        };
        assert!(bad.validate().is_err());
    }

    #[test]
    fn a_step_target_is_reached_without_overshoot_within_the_limits() {
        let s = InterpolatorConfig::default().validate().unwrap();
        let mut ip = JointInterpolator::new(s, [0.0; 7]);
        ip.set_target([1.0, -0.5, 0.0, 0.2, 2.0, -1.0, 0.01]);
        for _ in 0..2000 {
            ip.tick();
        }
        for (a, b) in ip.setpoint().iter().zip(ip.target()) {
            assert!((a - b).abs() < 1e-9, "{:?}", ip.setpoint());
        }
        assert!(!ip.set_target([f64::NAN; 7]));
    }

    proptest! {
        #[test]
        fn steps_and_accelerations_stay_bounded(
            targets in proptest::collection::vec(proptest::array::uniform7(-3.0f64..3.0), 1..8),
            per in 1usize..40,
        ) {
            let s = InterpolatorConfig::default().validate().unwrap();
            let mut ip = JointInterpolator::new(s, [0.0; 7]);
            let mut prev_q = [0.0; 7];
            let mut prev_v = [0.0; 7];
            for t in &targets {
                ip.set_target(*t);
                for _ in 0..per {
                    let q = ip.tick();
                    for j in 0..7 {
                        let v = (q[j] - prev_q[j]) / s.cycle_s();
                        prop_assert!(v.abs() <= s.velocity_limits()[j] * (1.0 + 1e-9));
                        // The target may be reached mid-cycle: then the velocity drops to the
                        // remainder, a braking the bound allows only while approaching.
                        let dv = (ip.velocity()[j] - prev_v[j]).abs();
                        let snapped = (q[j] - t[j]).abs() < 1e-12;
                        prop_assert!(snapped || dv <= s.acceleration() * s.cycle_s() * (1.0 + 1e-9));
                        prev_q[j] = q[j];
                        prev_v[j] = ip.velocity()[j];
                    }
                }
            }
        }
    }
}
