//! The geometric inverse kinematics of the KUKA LWR 4+ with its redundancy fixed by q3 = 0
//! (arm-and-hand paper, Sec. I: "a geometric inverse kinematics method"; `docs/teleop/lwr.md`
//! section 7.3). With the third joint at zero the arm is a 6R chain with a spherical shoulder
//! (joints 1-2, centre S on the base axis at `d_bs`) and a spherical wrist (joints 5-7, centre
//! W at `d_wf` behind the flange), so the pose splits:
//!
//! - W = p - d_wf R z: the wrist centre;
//! - the elbow: `cos q4 = (|W - S|^2 - d_se^2 - d_ew^2) / (2 d_se d_ew)`, two signs (the elbow
//!   branch);
//! - the shoulder: q1 = atan2(W_y, W_x) or that plus pi (the shoulder branch, with the reach
//!   in the arm's plane negative), q2 from the planar triangle;
//! - the wrist: `R_4^7 = (R_0^4)^T R = Rz(q5) Rx(90) Rz(q6) Rx(-90) Rz(q7)`, cos q6 its (3,3)
//!   entry with two signs (the wrist branch), q5 from its third column and q7 from what is
//!   left once q5 and q6 are applied, so the rotation is met exactly even near q6 = 0.
//!
//! Of the up to eight candidates those inside the joint limits are kept and the one nearest to
//! a reference configuration (the previous command) is returned. Singular configurations
//! (elbow stretched, q4 = 0; wrist, q6 = 0; shoulder, W on the base axis) keep the reference's
//! free angle, and are flagged when near. A wrist centre out of reach is refused by
//! [`LwrIk::solve`] and projected onto the reachable shell, flagged `saturated`, by
//! [`LwrIk::solve_projected`].

use inhand_teleop::kin::{Convention, Robot};
use nalgebra::{Matrix3, Rotation3, Vector3};
use serde::Serialize;
use thiserror::Error;

/// How the arm's redundancy (its seventh degree of freedom) is resolved.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Redundancy {
    /// The third joint held at zero (the paper's geometric solution).
    #[default]
    Q3Zero,
    /// The elbow turned by this arm angle (rad) about the shoulder-wrist axis from the q3 = 0
    /// solution's plane ([`LwrIk::solve_arm_angle`]).
    ArmAngle(f64),
}

impl Redundancy {
    /// A finite arm angle within [-pi, pi], or q3 = 0; otherwise the value is refused by name.
    pub fn validate(self) -> Result<Redundancy, IkError> {
        match self {
            Redundancy::ArmAngle(psi)
                if !(psi.is_finite() && psi.abs() <= std::f64::consts::PI) =>
            {
                Err(IkError::BadSetting {
                    field: "arm_angle",
                    value: psi,
                    reason: "must be finite and within [-pi, pi] rad",
                })
            }
            r => Ok(r),
        }
    }
}

/// Why a robot is not an LWR, a setting is refused or a pose has no solution.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum IkError {
    #[error("robot {robot} is not a 7-row LWR-like arm: {reason}")]
    NotAnLwr { robot: String, reason: String },
    #[error("joint {joint} limits [{lo}, {hi}] rad must be finite with lo < hi")]
    BadLimits { joint: usize, lo: f64, hi: f64 },
    #[error("IK setting {field} = {value}: {reason}")]
    BadSetting {
        field: &'static str,
        value: f64,
        reason: &'static str,
    },
    #[error("target {field} = {value} is not finite")]
    NotFinite { field: &'static str, value: f64 },
    #[error("target rotation is not a rotation matrix (|R^T R - I| = {deviation:e})")]
    NotARotation { deviation: f64 },
    #[error(
        "wrist centre {distance_m:.4} m from the shoulder is outside the reachable shell [{min_m:.4}, {max_m:.4}] m"
    )]
    Unreachable {
        distance_m: f64,
        min_m: f64,
        max_m: f64,
    },
    #[error(
        "no IK branch lies inside the joint limits (the nearest leaves joint {joint} at {value:.4} rad, limits [{lo:.4}, {hi:.4}])"
    )]
    OutsideLimits {
        joint: usize,
        value: f64,
        lo: f64,
        hi: f64,
    },
}

/// The four lengths of the LWR's DH table (metres): base to shoulder, shoulder to elbow, elbow
/// to wrist, wrist to flange.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LwrGeometry {
    pub d_bs: f64,
    pub d_se: f64,
    pub d_ew: f64,
    pub d_wf: f64,
}

const ALPHAS_DEG: [f64; 7] = [90.0, -90.0, -90.0, 90.0, 90.0, -90.0, 0.0];

impl LwrGeometry {
    /// The lengths of `robot` if its DH table has the LWR's structure: standard convention,
    /// seven rows, every `a` and offset zero, alphas (90, -90, -90, 90, 90, -90, 0) deg,
    /// `d` zero on rows 2, 4 and 6 and positive on rows 1, 3, 5 and 7, with `d_se != d_ew`.
    pub fn of(robot: &Robot) -> Result<Self, IkError> {
        let not = |reason: String| IkError::NotAnLwr {
            robot: robot.name().into(),
            reason,
        };
        if robot.convention() != Convention::Standard {
            return Err(not("modified DH convention".into()));
        }
        let rows = robot.rows();
        if rows.len() != 7 {
            return Err(not(format!("{} rows", rows.len())));
        }
        for (i, (row, alpha)) in rows.iter().zip(ALPHAS_DEG).enumerate() {
            if row.a != 0.0 || row.offset != 0.0 {
                return Err(not(format!("row {} has a or offset not zero", i + 1)));
            }
            if (row.alpha - alpha.to_radians()).abs() > 1e-12 {
                return Err(not(format!("row {} alpha is not {alpha} deg", i + 1)));
            }
            let offset_row = i % 2 == 1;
            if offset_row && row.d != 0.0 {
                return Err(not(format!("row {} d is not zero", i + 1)));
            }
            if !offset_row && row.d <= 0.0 {
                return Err(not(format!("row {} d is not positive", i + 1)));
            }
        }
        let g = LwrGeometry {
            d_bs: rows[0].d,
            d_se: rows[2].d,
            d_ew: rows[4].d,
            d_wf: rows[6].d,
        };
        if g.d_se == g.d_ew {
            return Err(not(
                "equal upper and lower arm: the folded elbow is singular".into(),
            ));
        }
        Ok(g)
    }

    /// The longest shoulder-to-wrist distance.
    pub fn max_reach(&self) -> f64 {
        self.d_se + self.d_ew
    }

    /// The shortest shoulder-to-wrist distance (the elbow folded).
    pub fn min_reach(&self) -> f64 {
        (self.d_se - self.d_ew).abs()
    }
}

/// Joint limits for the solver: seven finite `[lo, hi]` with `lo < hi`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct JointLimits([[f64; 2]; 7]);

impl JointLimits {
    pub fn new(limits: [[f64; 2]; 7]) -> Result<Self, IkError> {
        for (joint, &[lo, hi]) in limits.iter().enumerate() {
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(IkError::BadLimits { joint, lo, hi });
            }
        }
        Ok(JointLimits(limits))
    }

    /// The limits of `robot`'s first seven joints.
    pub fn of(robot: &Robot) -> Result<Self, IkError> {
        let l = robot.limits();
        let limits: [[f64; 2]; 7] = l.try_into().map_err(|_| IkError::NotAnLwr {
            robot: robot.name().into(),
            reason: format!("{} joint limits", l.len()),
        })?;
        JointLimits::new(limits)
    }

    /// The LWR's soft limits (+-160 deg on the odd joints, +-110 deg on the even ones: the
    /// safety controller's margins inside the hard +-170/+-120 deg).
    pub fn lwr_soft() -> Self {
        let odd = 160f64.to_radians();
        let even = 110f64.to_radians();
        JointLimits(std::array::from_fn(|j| {
            let m = if j % 2 == 0 { odd } else { even };
            [-m, m]
        }))
    }

    pub fn get(&self) -> &[[f64; 2]; 7] {
        &self.0
    }

    /// Whether every joint of `q` lies within its limits.
    pub fn contains(&self, q: &[f64; 7]) -> bool {
        q.iter()
            .zip(&self.0)
            .all(|(v, [lo, hi])| (lo..=hi).contains(&v))
    }

    fn worst(&self, q: &[f64; 7]) -> (usize, f64) {
        (0..7)
            .map(|j| {
                let [lo, hi] = self.0[j];
                (j, (lo - q[j]).max(q[j] - hi))
            })
            .fold((0, f64::NEG_INFINITY), |a, b| if b.1 > a.1 { b } else { a })
    }
}

/// How near a singular configuration counts as near (reported, not refused).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SingularityMargins {
    /// |q4| below this: the elbow is stretched (radians).
    pub elbow_rad: f64,
    /// |q6| below this: joints 5 and 7 align (radians).
    pub wrist_rad: f64,
    /// The wrist centre closer than this to the base axis (metres).
    pub shoulder_m: f64,
}

impl Default for SingularityMargins {
    /// 0.05 rad (about 3 deg) at the elbow and wrist, 20 mm at the shoulder (*assumption*: the
    /// sizes at which the joint rates of a 5 mm step exceed the LWR's joint speeds at 30 Hz).
    fn default() -> Self {
        SingularityMargins {
            elbow_rad: 0.05,
            wrist_rad: 0.05,
            shoulder_m: 0.02,
        }
    }
}

/// Which singular configurations a solution is near.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct Singularities {
    pub elbow: bool,
    pub wrist: bool,
    pub shoulder: bool,
}

impl Singularities {
    pub fn any(&self) -> bool {
        self.elbow || self.wrist || self.shoulder
    }
}

/// The three binary choices of the closed form.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Branch {
    /// q1 points at the wrist centre (true) or away from it (false).
    pub shoulder_front: bool,
    /// q4 >= 0.
    pub elbow_positive: bool,
    /// q6 >= 0.
    pub wrist_positive: bool,
}

/// An answer of the geometric IK.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LwrSolution {
    /// Radians, q3 = 0, inside the limits.
    pub joints: [f64; 7],
    pub branch: Branch,
    /// The target was out of reach and moved onto the reachable shell.
    pub saturated: bool,
    pub singular: Singularities,
}

/// The solver: the arm's lengths, the limits it must keep, the singularity margins.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LwrIk {
    geometry: LwrGeometry,
    limits: JointLimits,
    margins: SingularityMargins,
}

/// Below these, an angle is exactly singular and the reference's free angle is kept.
const EXACT_SINGULAR: f64 = 1e-12;

/// How far outside the reachable shell a wrist centre still counts as on it (metres).
pub const REACH_TOLERANCE_M: f64 = 1e-12;

/// How far inside the reachable shell a projected wrist centre is put (metres).
pub const PROJECTION_MARGIN_M: f64 = 1e-6;

fn rz(t: f64) -> Matrix3<f64> {
    Rotation3::from_axis_angle(&Vector3::z_axis(), t).into_inner()
}

fn ry(t: f64) -> Matrix3<f64> {
    Rotation3::from_axis_angle(&Vector3::y_axis(), t).into_inner()
}

fn rx(t: f64) -> Matrix3<f64> {
    Rotation3::from_axis_angle(&Vector3::x_axis(), t).into_inner()
}

/// `Rz(a) Rx(90) Rz(b) Rx(-90)`: the rotation of a shoulder (a = q1, b = q2) or of joints 5-6.
fn pair(a: f64, b: f64) -> Matrix3<f64> {
    let h = std::f64::consts::FRAC_PI_2;
    rz(a) * rx(h) * rz(b) * rx(-h)
}

fn wrap(a: f64) -> f64 {
    let w = a.rem_euclid(std::f64::consts::TAU);
    if w > std::f64::consts::PI {
        w - std::f64::consts::TAU
    } else {
        w
    }
}

/// The wrist's two branches for the forearm frame `r4`: `R_4^7 = r4^T R = Rz(q5) Rx(90) Rz(q6)
/// Rx(-90) Rz(q7)`, cos q6 its (3,3) entry, q5 from its third column, q7 from what is left.
fn wrist_joints(
    r4: &Matrix3<f64>,
    rotation: &Matrix3<f64>,
    reference: &[f64; 7],
) -> [(bool, [f64; 3]); 2] {
    let m = r4.transpose() * rotation;
    let q6_abs = m[(2, 2)].clamp(-1.0, 1.0).acos();
    [true, false].map(|wrist_positive| {
        let q6 = if wrist_positive { q6_abs } else { -q6_abs };
        let s6 = q6.sin();
        let q5 = if s6.abs() <= EXACT_SINGULAR {
            // Joints 5 and 7 aligned: keep the reference's q5, q7 takes the rest.
            reference[4]
        } else {
            (-m[(1, 2)] * s6.signum()).atan2(-m[(0, 2)] * s6.signum())
        };
        let rest = pair(q5, q6).transpose() * m;
        (wrist_positive, [q5, q6, rest[(1, 0)].atan2(rest[(0, 0)])])
    })
}

impl LwrIk {
    pub fn new(
        geometry: LwrGeometry,
        limits: JointLimits,
        margins: SingularityMargins,
    ) -> Result<Self, IkError> {
        for (field, value) in [
            ("margins.elbow_rad", margins.elbow_rad),
            ("margins.wrist_rad", margins.wrist_rad),
            ("margins.shoulder_m", margins.shoulder_m),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(IkError::BadSetting {
                    field,
                    value,
                    reason: "must be finite and not negative",
                });
            }
        }
        Ok(LwrIk {
            geometry,
            limits,
            margins,
        })
    }

    /// The solver for `robot` (its lengths and hard limits, default margins).
    pub fn for_robot(robot: &Robot) -> Result<Self, IkError> {
        LwrIk::new(
            LwrGeometry::of(robot)?,
            JointLimits::of(robot)?,
            SingularityMargins::default(),
        )
    }

    /// The same solver with other limits.
    pub fn with_limits(self, limits: JointLimits) -> Self {
        LwrIk { limits, ..self }
    }

    pub fn geometry(&self) -> &LwrGeometry {
        &self.geometry
    }

    pub fn limits(&self) -> &JointLimits {
        &self.limits
    }

    /// The flange pose at `q` (the same product as the DH table, written for this arm): the
    /// fast path the proptests compare with the core's FK.
    pub fn fk(&self, q: &[f64; 7]) -> (Vector3<f64>, Matrix3<f64>) {
        let g = &self.geometry;
        let h = std::f64::consts::FRAC_PI_2;
        let r2 = pair(q[0], q[1]);
        let r4 = r2 * rz(q[2]) * rx(-h) * rz(q[3]) * rx(h);
        let r7 = r4 * pair(q[4], q[5]) * rz(q[6]);
        let s = Vector3::new(0.0, 0.0, g.d_bs);
        let elbow = s + r2.column(2) * g.d_se;
        let wrist = elbow + r4.column(2) * g.d_ew;
        (wrist + r7.column(2) * g.d_wf, r7)
    }

    fn check_target(position: &Vector3<f64>, rotation: &Matrix3<f64>) -> Result<(), IkError> {
        for (field, v) in [
            ("position.x", position.x),
            ("position.y", position.y),
            ("position.z", position.z),
        ] {
            if !v.is_finite() {
                return Err(IkError::NotFinite { field, value: v });
            }
        }
        if let Some(v) = rotation.iter().find(|v| !v.is_finite()) {
            return Err(IkError::NotFinite {
                field: "rotation",
                value: *v,
            });
        }
        let deviation = (rotation.transpose() * rotation - Matrix3::identity()).amax();
        if deviation > 1e-6 || rotation.determinant() <= 0.0 {
            return Err(IkError::NotARotation { deviation });
        }
        Ok(())
    }

    /// The flange pose `position`, `rotation` (base frame) with q3 = 0: the inside-limits
    /// branch nearest to `reference` (squared joint distance). Refuses a wrist centre out of
    /// reach and a pose no branch reaches inside the limits.
    pub fn solve(
        &self,
        position: &Vector3<f64>,
        rotation: &Matrix3<f64>,
        reference: &[f64; 7],
    ) -> Result<LwrSolution, IkError> {
        Self::check_target(position, rotation)?;
        let w = position - rotation.column(2) * self.geometry.d_wf;
        self.solve_wrist(&w, rotation, reference, false)
    }

    /// Like [`LwrIk::solve`], but a wrist centre out of reach is moved along the line from the
    /// shoulder onto the reachable shell (just inside it) and the answer flagged `saturated`.
    pub fn solve_projected(
        &self,
        position: &Vector3<f64>,
        rotation: &Matrix3<f64>,
        reference: &[f64; 7],
    ) -> Result<LwrSolution, IkError> {
        self.solve_projected_with(position, rotation, Redundancy::Q3Zero, reference)
    }

    /// [`LwrIk::solve_projected`] with the redundancy resolved by `redundancy`: q3 = 0 (the
    /// same answer), or the arm angle (the projected wrist centre through
    /// [`LwrIk::candidates_arm_angle`], the inside-limits candidate nearest to `reference`).
    pub fn solve_projected_with(
        &self,
        position: &Vector3<f64>,
        rotation: &Matrix3<f64>,
        redundancy: Redundancy,
        reference: &[f64; 7],
    ) -> Result<LwrSolution, IkError> {
        Self::check_target(position, rotation)?;
        let (w, saturated) = self.projected_wrist(position, rotation, reference);
        match redundancy {
            Redundancy::Q3Zero => self.solve_wrist(&w, rotation, reference, saturated),
            Redundancy::ArmAngle(psi) => {
                let candidates = self.candidates_arm_angle(&w, rotation, psi, reference)?;
                self.pick(&w, candidates, reference, saturated)
            }
        }
    }

    /// The wrist centre of the flange pose, moved along the line from the shoulder just
    /// inside the reachable shell when it lies outside (flagged).
    fn projected_wrist(
        &self,
        position: &Vector3<f64>,
        rotation: &Matrix3<f64>,
        reference: &[f64; 7],
    ) -> (Vector3<f64>, bool) {
        let g = &self.geometry;
        let s = Vector3::new(0.0, 0.0, g.d_bs);
        let mut w = position - rotation.column(2) * g.d_wf;
        let v = w - s;
        let n = v.norm();
        let (lo, hi) = (
            g.min_reach() + PROJECTION_MARGIN_M,
            g.max_reach() - PROJECTION_MARGIN_M,
        );
        let saturated = n > hi || n < lo;
        if saturated {
            // A wrist centre on the shoulder itself has no direction: take the reference's.
            let dir = if n > 0.0 {
                v / n
            } else {
                let (p, r) = self.fk(reference);
                let wr = p - r.column(2) * g.d_wf - s;
                if wr.norm() > 0.0 {
                    wr.normalize()
                } else {
                    Vector3::z()
                }
            };
            w = s + dir * n.clamp(lo, hi);
        }
        (w, saturated)
    }

    /// Every candidate for the wrist centre `w`, inside the limits or not.
    pub fn candidates(
        &self,
        w: &Vector3<f64>,
        rotation: &Matrix3<f64>,
        reference: &[f64; 7],
    ) -> Result<Vec<([f64; 7], Branch)>, IkError> {
        let g = &self.geometry;
        let (v, q4_abs) = self.elbow(w)?;
        let horizontal = v.x.hypot(v.y);
        let h = std::f64::consts::FRAC_PI_2;
        let mut out = Vec::with_capacity(8);
        for shoulder_front in [true, false] {
            let (q1, rho) = if horizontal <= EXACT_SINGULAR {
                // On the base axis: q1 is free; keep the reference's.
                (reference[0], 0.0)
            } else if shoulder_front {
                (v.y.atan2(v.x), horizontal)
            } else {
                (wrap(v.y.atan2(v.x) + std::f64::consts::PI), -horizontal)
            };
            for elbow_positive in [true, false] {
                let q4 = if elbow_positive { q4_abs } else { -q4_abs };
                let (a, b) = (g.d_ew * q4.sin(), g.d_se + g.d_ew * q4.cos());
                let q2 = wrap(v.z.atan2(rho) - b.atan2(a));
                let r4 = pair(q1, q2) * rx(-h) * rz(q4) * rx(h);
                for (wrist_positive, [q5, q6, q7]) in wrist_joints(&r4, rotation, reference) {
                    out.push((
                        [q1, q2, 0.0, q4, q5, q6, q7],
                        Branch {
                            shoulder_front,
                            elbow_positive,
                            wrist_positive,
                        },
                    ));
                }
            }
        }
        Ok(out)
    }

    /// The shoulder-to-wrist vector of the wrist centre `w` and the elbow's unsigned angle
    /// |q4| (law of cosines in the shoulder-elbow-wrist triangle); refuses W out of reach.
    fn elbow(&self, w: &Vector3<f64>) -> Result<(Vector3<f64>, f64), IkError> {
        let g = &self.geometry;
        let v = w - Vector3::new(0.0, 0.0, g.d_bs);
        let n2 = v.norm_squared();
        let n = n2.sqrt();
        // Rounding may put a stretched or folded arm's wrist an ulp outside the shell.
        if n > g.max_reach() + REACH_TOLERANCE_M || n < g.min_reach() - REACH_TOLERANCE_M {
            return Err(IkError::Unreachable {
                distance_m: n,
                min_m: g.min_reach(),
                max_m: g.max_reach(),
            });
        }
        let c4 =
            ((n2 - g.d_se * g.d_se - g.d_ew * g.d_ew) / (2.0 * g.d_se * g.d_ew)).clamp(-1.0, 1.0);
        Ok((v, c4.acos()))
    }

    /// The elbow angle for the wrist centre `w` and the shoulder angles of the reference
    /// plane (q3 = 0, the shoulder pointing at W) for the elbow's sign; refuses W out of reach.
    fn reference_plane(
        &self,
        w: &Vector3<f64>,
        elbow_positive: bool,
        q1_free: f64,
    ) -> Result<(f64, f64, f64), IkError> {
        let g = &self.geometry;
        let (v, q4_abs) = self.elbow(w)?;
        let q4 = if elbow_positive { q4_abs } else { -q4_abs };
        let horizontal = v.x.hypot(v.y);
        let q1 = if horizontal <= EXACT_SINGULAR {
            q1_free
        } else {
            v.y.atan2(v.x)
        };
        let (a, b) = (g.d_ew * q4.sin(), g.d_se + g.d_ew * q4.cos());
        Ok((q1, wrap(v.z.atan2(horizontal) - b.atan2(a)), q4))
    }

    /// The arm angle of `q` (radians): the angle about the shoulder-wrist axis (from S to W,
    /// right-handed) from the reference plane's elbow (q3 = 0, the same elbow sign) to the
    /// elbow of `q`. `None` with the elbow on the axis (stretched or folded) or W at S.
    pub fn arm_angle(&self, q: &[f64; 7]) -> Option<f64> {
        let g = &self.geometry;
        let (p, r) = self.fk(q);
        let w = p - r.column(2) * g.d_wf;
        let v = w - Vector3::new(0.0, 0.0, g.d_bs);
        let u = v.try_normalize(1e-12)?;
        let (q1, q2, _) = self.reference_plane(&w, q[3] >= 0.0, q[0]).ok()?;
        let perp = |e: Vector3<f64>| e - u * u.dot(&e);
        let e0 = perp(pair(q1, q2).column(2).into_owned());
        let e = perp(pair(q[0], q[1]).column(2).into_owned());
        if e0.norm() < 1e-9 || e.norm() < 1e-9 {
            return None;
        }
        Some(u.dot(&e0.cross(&e)).atan2(e0.dot(&e)))
    }

    /// Every candidate for the flange pose with the redundancy given by the arm angle `psi`
    /// (the standard geometric solution of a 7-DoF S-R-S arm): the reference plane's shoulder
    /// rotated by `psi` about the shoulder-wrist axis, `R_0^3 = Rot(u, psi) Rz(q1') Ry(-q2')`,
    /// split into `Rz(q1) Ry(-q2) Rz(q3)` with two signs of q2 (the shoulder branch:
    /// `shoulder_front` is the one that is the q3 = 0 solution at `psi = 0`), the elbow's two
    /// signs and the wrist's two branches.
    pub fn candidates_arm_angle(
        &self,
        w: &Vector3<f64>,
        rotation: &Matrix3<f64>,
        psi: f64,
        reference: &[f64; 7],
    ) -> Result<Vec<([f64; 7], Branch)>, IkError> {
        if !psi.is_finite() {
            return Err(IkError::NotFinite {
                field: "arm_angle",
                value: psi,
            });
        }
        let g = &self.geometry;
        let v = w - Vector3::new(0.0, 0.0, g.d_bs);
        let h = std::f64::consts::FRAC_PI_2;
        let mut out = Vec::with_capacity(8);
        for elbow_positive in [true, false] {
            let (q1r, q2r, q4) = self.reference_plane(w, elbow_positive, reference[0])?;
            let turn = match v.try_normalize(1e-12) {
                Some(u) => {
                    Rotation3::from_axis_angle(&nalgebra::Unit::new_unchecked(u), psi).into_inner()
                }
                None => Matrix3::identity(),
            };
            let m = turn * pair(q1r, q2r);
            // Rz(q1) Ry(b) Rz(q3) with b = -q2.
            let sb_abs = (1.0 - m[(2, 2)] * m[(2, 2)]).max(0.0).sqrt();
            let front_sign = if q2r > 0.0 { -1.0 } else { 1.0 };
            for shoulder_front in [true, false] {
                let s = if shoulder_front {
                    front_sign
                } else {
                    -front_sign
                };
                let sb = s * sb_abs;
                let b = sb.atan2(m[(2, 2)]);
                let (q1, q3) = if sb_abs <= EXACT_SINGULAR {
                    // Joints 1 and 3 aligned: keep the reference's q1, q3 takes the rest.
                    let q1 = reference[0];
                    let rest = (rz(q1) * ry(b)).transpose() * m;
                    (q1, rest[(1, 0)].atan2(rest[(0, 0)]))
                } else {
                    (
                        (m[(1, 2)] * s).atan2(m[(0, 2)] * s),
                        (m[(2, 1)] * s).atan2(-m[(2, 0)] * s),
                    )
                };
                let q2 = -b;
                let r4 = pair(q1, q2) * rz(q3) * rx(-h) * rz(q4) * rx(h);
                for (wrist_positive, [q5, q6, q7]) in wrist_joints(&r4, rotation, reference) {
                    out.push((
                        [q1, q2, q3, q4, q5, q6, q7],
                        Branch {
                            shoulder_front,
                            elbow_positive,
                            wrist_positive,
                        },
                    ));
                }
            }
        }
        Ok(out)
    }

    /// The flange pose with the arm angle `psi` ([`LwrIk::arm_angle`]): the inside-limits
    /// branch nearest to `reference`; refuses a wrist centre out of reach and a pose no branch
    /// reaches inside the limits (`OutsideLimits`, naming the joint).
    pub fn solve_arm_angle(
        &self,
        position: &Vector3<f64>,
        rotation: &Matrix3<f64>,
        psi: f64,
        reference: &[f64; 7],
    ) -> Result<LwrSolution, IkError> {
        Self::check_target(position, rotation)?;
        let w = position - rotation.column(2) * self.geometry.d_wf;
        let candidates = self.candidates_arm_angle(&w, rotation, psi, reference)?;
        self.pick(&w, candidates, reference, false)
    }

    fn solve_wrist(
        &self,
        w: &Vector3<f64>,
        rotation: &Matrix3<f64>,
        reference: &[f64; 7],
        saturated: bool,
    ) -> Result<LwrSolution, IkError> {
        let candidates = self.candidates(w, rotation, reference)?;
        self.pick(w, candidates, reference, saturated)
    }

    /// The inside-limits candidate nearest to `reference`, or the refusal naming the joint.
    fn pick(
        &self,
        w: &Vector3<f64>,
        candidates: Vec<([f64; 7], Branch)>,
        reference: &[f64; 7],
        saturated: bool,
    ) -> Result<LwrSolution, IkError> {
        let distance = |q: &[f64; 7]| -> f64 {
            q.iter()
                .zip(reference)
                .map(|(a, b)| (a - b) * (a - b))
                .sum()
        };
        let inside = candidates
            .iter()
            .filter(|(q, _)| self.limits.contains(q))
            .min_by(|a, b| distance(&a.0).total_cmp(&distance(&b.0)));
        let Some(&(joints, branch)) = inside else {
            // No branch inside: name the joint of the candidate that leaves its limits least.
            let (joint, value) = candidates
                .iter()
                .map(|(q, _)| {
                    let (j, excess) = self.limits.worst(q);
                    (j, q[j], excess)
                })
                .min_by(|a, b| a.2.total_cmp(&b.2))
                .map_or((0, f64::NAN), |(j, v, _)| (j, v));
            let [lo, hi] = self.limits.get()[joint];
            return Err(IkError::OutsideLimits {
                joint,
                value,
                lo,
                hi,
            });
        };
        let singular = Singularities {
            elbow: joints[3].abs() < self.margins.elbow_rad,
            wrist: joints[5].abs() < self.margins.wrist_rad,
            shoulder: w.x.hypot(w.y) < self.margins.shoulder_m,
        };
        Ok(LwrSolution {
            joints,
            branch,
            saturated,
            singular,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn lwr() -> Robot {
        Robot::by_name("kuka-lwr4").unwrap()
    }

    fn solver() -> LwrIk {
        LwrIk::for_robot(&lwr()).unwrap()
    }

    fn rotation_angle(a: &Matrix3<f64>, b: &Matrix3<f64>) -> f64 {
        inhand_teleop::kin::ik::rotation_log(&(a * b.transpose())).norm()
    }

    #[test]
    fn geometry_is_read_from_the_dh_table() {
        let g = LwrGeometry::of(&lwr()).unwrap();
        assert_eq!(
            g,
            LwrGeometry {
                d_bs: 0.3105,
                d_se: 0.4,
                d_ew: 0.39,
                d_wf: 0.078
            }
        );
        let err = LwrGeometry::of(&Robot::by_name("mycobot280").unwrap()).unwrap_err();
        assert!(err.to_string().contains("mycobot280"), "{err}");
        assert!(matches!(
            LwrGeometry::of(&Robot::by_name("dlr-hit-finger").unwrap()),
            Err(IkError::NotAnLwr { .. })
        ));
    }

    #[test]
    fn own_fk_is_the_core_fk() {
        let r = lwr();
        let ik = solver();
        let q = [0.3, -0.7, 0.4, 1.1, -0.9, 0.5, 2.0];
        let (p, rot) = ik.fk(&q);
        let core = r.fk(&q).unwrap();
        assert!((p - core.position).norm() < 1e-14);
        assert!((rot - core.rotation).amax() < 1e-14);
    }

    #[test]
    fn every_candidate_reaches_the_pose() {
        let ik = solver();
        let q = [0.4, 0.6, 0.0, -1.0, 0.7, -0.8, 0.3];
        let (p, r) = ik.fk(&q);
        let w = p - r.column(2) * ik.geometry().d_wf;
        let all = ik.candidates(&w, &r, &q).unwrap();
        assert_eq!(all.len(), 8);
        for (c, b) in &all {
            let (pc, rc) = ik.fk(c);
            assert!((pc - p).norm() < 1e-12, "{b:?}");
            assert!(rotation_angle(&rc, &r) < 1e-12, "{b:?}");
        }
        // The generating configuration is one of them and nearest to itself.
        let s = ik.solve(&p, &r, &q).unwrap();
        for (a, b) in s.joints.iter().zip(q) {
            assert!((a - b).abs() < 1e-12, "{:?}", s.joints);
        }
        assert!(!s.saturated && !s.singular.any());
    }

    #[test]
    fn out_of_reach_is_refused_or_projected_and_flagged() {
        let ik = solver();
        let r = Matrix3::identity();
        let far = Vector3::new(1.2, 0.0, 0.4);
        let reference = [0.0, 0.5, 0.0, 0.5, 0.0, 0.5, 0.0];
        assert!(matches!(
            ik.solve(&far, &r, &reference),
            Err(IkError::Unreachable { .. })
        ));
        let s = ik.solve_projected(&far, &r, &reference).unwrap();
        assert!(s.saturated);
        assert!(ik.limits().contains(&s.joints));
        // Stretched towards the target: the elbow is (almost) straight and flagged.
        assert!(s.joints[3].abs() < 0.01 && s.singular.elbow, "{s:?}");
        let (p, _) = ik.fk(&s.joints);
        let s0 = Vector3::new(0.0, 0.0, 0.3105);
        let w = p - r.column(2) * ik.geometry().d_wf - s0;
        let wanted = far - r.column(2) * ik.geometry().d_wf - s0;
        assert!((w.normalize() - wanted.normalize()).norm() < 1e-9);
        assert!((w.norm() - (0.79 - PROJECTION_MARGIN_M)).abs() < 1e-9);
    }

    #[test]
    fn singular_configurations_keep_the_reference_free_angle() {
        let ik = solver();
        // Wrist singular (q6 = 0): q5 + q7 is fixed, q5 is the reference's.
        let q = [0.3, 0.5, 0.0, 1.0, 0.4, 0.0, 0.2];
        let (p, r) = ik.fk(&q);
        let reference = [0.3, 0.5, 0.0, 1.0, 0.1, 0.0, 0.5];
        let s = ik.solve(&p, &r, &reference).unwrap();
        assert!(s.singular.wrist);
        assert!((s.joints[4] - 0.1).abs() < 1e-12 && (s.joints[6] - 0.5).abs() < 1e-9);
        // Shoulder singular: the wrist centre on the base axis; q1 is the reference's.
        // The horizontal reach d_ew sin(q4 - q2) - d_se sin(q2) vanishes.
        let q4 = 0.6 + (0.4 / 0.39 * 0.6f64.sin()).asin();
        let q = [0.0, 0.6, 0.0, q4, 0.0, 0.6, 0.0];
        let (p, r) = ik.fk(&q);
        let w = p - r.column(2) * 0.078;
        assert!(w.x.hypot(w.y) < 1e-12, "{w}");
        let reference = [0.7, 0.6, 0.0, q4, 0.0, 0.6, 0.0];
        let s = ik.solve(&p, &r, &reference).unwrap();
        assert!(s.singular.shoulder);
        assert_eq!(s.joints[0], 0.7);
        let (ps, rs) = ik.fk(&s.joints);
        assert!((ps - p).norm() < 1e-12 && rotation_angle(&rs, &r) < 1e-12);
        // Elbow stretched: q4 = 0 exactly.
        let q = [0.2, 0.3, 0.0, 0.0, 0.1, 0.4, 0.1];
        let (p, r) = ik.fk(&q);
        let s = ik.solve(&p, &r, &q).unwrap();
        assert!(s.singular.elbow);
        let (ps, rs) = ik.fk(&s.joints);
        assert!((ps - p).norm() < 1e-9 && rotation_angle(&rs, &r) < 1e-9);
    }

    #[test]
    fn limits_are_never_left_and_a_pose_only_outside_them_is_refused() {
        let ik = solver().with_limits(JointLimits::lwr_soft());
        // q2 = 115 deg is inside the hard limit, outside the soft one; no other branch reaches
        // this pose inside the soft limits.
        let q = [0.0, 115f64.to_radians(), 0.0, 0.3, 0.0, 0.3, 0.0];
        let (p, r) = ik.fk(&q);
        match ik.solve(&p, &r, &q) {
            Err(IkError::OutsideLimits { .. }) => {}
            Ok(s) => assert!(ik.limits().contains(&s.joints), "{s:?}"),
            Err(e) => panic!("{e}"),
        }
        assert!(matches!(
            JointLimits::new([[0.0, 0.0]; 7]),
            Err(IkError::BadLimits { joint: 0, .. })
        ));
        assert!(matches!(
            ik.solve(&Vector3::new(f64::NAN, 0.0, 0.5), &r, &q),
            Err(IkError::NotFinite { .. })
        ));
        assert!(matches!(
            ik.solve(&p, &(r * 2.0), &q),
            Err(IkError::NotARotation { .. })
        ));
    }

    fn joint(lo: f64, hi: f64) -> impl Strategy<Value = f64> {
        // Strictly inside the limits.
        (lo + 1e-6)..(hi - 1e-6)
    }

    fn inside_q3_zero() -> impl Strategy<Value = [f64; 7]> {
        let l = |d: f64| d.to_radians();
        (
            joint(-l(170.0), l(170.0)),
            joint(-l(120.0), l(120.0)),
            joint(-l(120.0), l(120.0)),
            joint(-l(170.0), l(170.0)),
            joint(-l(120.0), l(120.0)),
            joint(-l(170.0), l(170.0)),
        )
            .prop_map(|(a, b, c, d, e, f)| [a, b, 0.0, c, d, e, f])
    }

    /// Any configuration strictly inside the hard limits, q3 free, the elbow bent.
    fn inside_any() -> impl Strategy<Value = [f64; 7]> {
        let l = |d: f64| d.to_radians();
        (
            inside_q3_zero(),
            joint(-l(170.0), l(170.0)),
            prop_oneof![joint(l(6.0), l(120.0)), joint(-l(120.0), -l(6.0))],
        )
            .prop_map(|(mut q, q3, q4)| {
                q[2] = q3;
                q[3] = q4;
                q
            })
    }

    #[test]
    fn the_arm_angle_at_zero_is_the_q3_zero_solution() {
        let ik = solver();
        let q = [0.4, 0.6, 0.0, -1.2, 0.3, 0.7, -0.2];
        let (p, r) = ik.fk(&q);
        // A q3 = 0 configuration lies in the reference plane: the shoulder pointing at the
        // wrist centre (arm angle 0) or away from it (pi).
        let own = ik.arm_angle(&q).unwrap();
        assert!(own.abs() < 1e-9 || (own.abs() - std::f64::consts::PI).abs() < 1e-9);
        let s = ik.solve_arm_angle(&p, &r, own, &q).unwrap();
        for (a, b) in s.joints.iter().zip(q) {
            assert!((a - b).abs() < 1e-9, "{:?}", s.joints);
        }
        let s = ik.solve_arm_angle(&p, &r, 0.0, &q).unwrap();
        let front = ik.solve(&p, &r, &s.joints).unwrap();
        for (a, b) in s.joints.iter().zip(front.joints) {
            assert!((a - b).abs() < 1e-9, "{:?} vs {:?}", s.joints, front.joints);
        }
        // Turning the elbow keeps the flange and moves q3.
        let s = ik.solve_arm_angle(&p, &r, own + 0.5, &q).unwrap();
        assert!(s.joints[2].abs() > 0.1);
        assert!(wrap(ik.arm_angle(&s.joints).unwrap() - own - 0.5).abs() < 1e-9);
        let (p2, r2) = ik.fk(&s.joints);
        assert!((p2 - p).norm() < 1e-9 && rotation_angle(&r2, &r) < 1e-9);
        // The elbow turned far is refused by name, never returned outside the limits.
        let tight = ik.with_limits(JointLimits::lwr_soft());
        let far = tight.solve_arm_angle(&p, &r, 3.0, &q);
        assert!(
            matches!(far, Err(IkError::OutsideLimits { .. }))
                || far.is_ok_and(|s| tight.limits().contains(&s.joints)),
        );
        assert!(matches!(
            ik.solve_arm_angle(&p, &r, f64::NAN, &q),
            Err(IkError::NotFinite {
                field: "arm_angle",
                ..
            })
        ));
        assert!(matches!(
            ik.solve_arm_angle(&Vector3::new(2.0, 0.0, 0.3), &r, 0.0, &q),
            Err(IkError::Unreachable { .. })
        ));
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(512))]

        #[test]
        fn fk_of_ik_with_the_arm_angle_is_the_pose(
            q in inside_any(),
            psi in -std::f64::consts::PI..std::f64::consts::PI,
            reference in inside_any(),
        ) {
            let robot = lwr();
            let ik = solver();
            let target = robot.fk(&q).unwrap();
            // Its own arm angle: a solution exists (q itself) and the nearest one is q.
            let own = ik.arm_angle(&q).unwrap();
            let s = ik.solve_arm_angle(&target.position, &target.rotation, own, &q).unwrap();
            let d = s.joints.iter().zip(q).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
            prop_assert!(d < 1e-6, "{:?} vs {:?}", s.joints, q);
            // Any arm angle: inside the limits with the exact pose and that angle, or refused.
            match ik.solve_arm_angle(&target.position, &target.rotation, psi, &reference) {
                Ok(s) => {
                    prop_assert!(ik.limits().contains(&s.joints));
                    let got = robot.fk(&s.joints).unwrap();
                    prop_assert!((got.position - target.position).norm() < 1e-9);
                    prop_assert!(rotation_angle(&got.rotation, &target.rotation) < 1e-9);
                    let a = ik.arm_angle(&s.joints).unwrap();
                    prop_assert!(wrap(a - psi).abs() < 1e-7, "{} vs {}", a, psi);
                }
                Err(e) => prop_assert!(matches!(e, IkError::OutsideLimits { .. }), "{}", e),
            }
            // Every candidate reaches the pose, inside the limits or not.
            let w = target.position - target.rotation.column(2) * ik.geometry().d_wf;
            for (c, _) in ik.candidates_arm_angle(&w, &target.rotation, psi, &reference).unwrap() {
                let (p, r) = ik.fk(&c);
                prop_assert!((p - target.position).norm() < 1e-9);
                prop_assert!(rotation_angle(&r, &target.rotation) < 1e-9);
            }
        }

        #[test]
        fn fk_of_ik_is_the_pose(q in inside_q3_zero(), reference in inside_q3_zero()) {
            let robot = lwr();
            let ik = solver();
            let target = robot.fk(&q).unwrap();
            let s = ik.solve(&target.position, &target.rotation, &reference).unwrap();
            prop_assert!(ik.limits().contains(&s.joints));
            prop_assert_eq!(s.joints[2], 0.0);
            let got = robot.fk(&s.joints).unwrap();
            prop_assert!((got.position - target.position).norm() < 1e-9);
            prop_assert!(rotation_angle(&got.rotation, &target.rotation) < 1e-9);
        }

        #[test]
        fn the_generating_branch_is_found_from_itself(q in inside_q3_zero()) {
            let ik = solver();
            let (p, r) = ik.fk(&q);
            let s = ik.solve(&p, &r, &q).unwrap();
            let d = s.joints.iter().zip(q).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
            // Exact unless q sits at a singular angle where the free angle is the reference's.
            prop_assert!(d < 1e-6, "{:?} vs {:?}", s.joints, q);
        }
    }
}
