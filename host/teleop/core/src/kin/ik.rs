//! Inverse kinematics (`docs/teleop/core.md` section 3.3):
//!
//! - [`dls`]: damped least squares on the geometric Jacobian, position-only or full pose,
//!   with the joint limits clamped inside each iteration;
//! - [`finger`]: the closed-form wrist-point solution of the four-row finger (the
//!   MediaPipe-to-uHand paper, Sec. 4.2, Eqs. 18-20: q1 from atan2, the total pitch phi, the
//!   cosine rule), unreachable targets projected to the boundary and flagged;
//! - [`coupled`]: the one-dimensional IK of a coupled robot, `argmin_u |FK(u) - p|` by a
//!   coarse scan and golden-section refinement.

use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

use super::{Convention, KinError, Result, Robot};

/// What the IK should reach.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Target {
    /// Metres, base frame.
    pub position: Vector3<f64>,
    /// The orientation of the last frame; `None` solves for the position only.
    pub rotation: Option<Matrix3<f64>>,
}

impl Target {
    /// A target from plain arrays: `rotation` is row-major. Refuses non-finite values and a
    /// matrix that is not a rotation (`|R^T R - I| > 1e-6` or `det R < 0`).
    pub fn new(position: [f64; 3], rotation: Option<[f64; 9]>) -> Result<Self> {
        for (i, &v) in position.iter().enumerate() {
            if !v.is_finite() {
                return Err(KinError::TargetNotFinite {
                    field: format!("position[{i}]"),
                    value: v,
                });
            }
        }
        let rotation = match rotation {
            None => None,
            Some(r) => {
                for (i, &v) in r.iter().enumerate() {
                    if !v.is_finite() {
                        return Err(KinError::TargetNotFinite {
                            field: format!("rotation[{i}]"),
                            value: v,
                        });
                    }
                }
                let m = Matrix3::from_row_slice(&r);
                let ortho = (m.transpose() * m - Matrix3::identity()).amax();
                if ortho > ROTATION_TOLERANCE {
                    return Err(KinError::BadRotation {
                        detail: format!("|R^T R - I| = {ortho:e} (at most {ROTATION_TOLERANCE:e})"),
                    });
                }
                let det = m.determinant();
                if det <= 0.0 {
                    return Err(KinError::BadRotation {
                        detail: format!("det R = {det} (a rotation has +1)"),
                    });
                }
                Some(m)
            }
        };
        Ok(Self {
            position: Vector3::from(position),
            rotation,
        })
    }
}

/// How far from orthonormal a target rotation may be.
pub const ROTATION_TOLERANCE: f64 = 1e-6;

/// Damped-least-squares settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DlsConfig {
    pub max_iterations: u32,
    /// Converged when the position error is at most this (metres)...
    pub position_tolerance_m: f64,
    /// ...and, for a full pose, the rotation error at most this (radians).
    pub rotation_tolerance_rad: f64,
    /// The fixed part lambda_0 of the damping: each step solves
    /// `dq = J^T (J J^T + (lambda_0^2 + |e|^2 / 2) I)^-1 e` (Sugihara's Levenberg-Marquardt
    /// weighting: heavily damped far from the target, Gauss-Newton near it).
    pub damping: f64,
    /// Largest joint step per iteration (radians, infinity norm).
    pub max_step_rad: f64,
}

impl Default for DlsConfig {
    /// 200 iterations, 1e-9 m, 1e-9 rad, lambda_0 = 1e-4 (*assumption*: a hundredth of the
    /// smallest useful singular value of a finger's Jacobian, a few mm), steps of at most
    /// 0.2 rad.
    fn default() -> Self {
        Self {
            max_iterations: 200,
            position_tolerance_m: 1e-9,
            rotation_tolerance_rad: 1e-9,
            damping: 1e-4,
            max_step_rad: 0.2,
        }
    }
}

/// A checked [`DlsConfig`]: positive, finite tolerances, damping and step; at least one
/// iteration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dls(DlsConfig);

impl DlsConfig {
    /// Check the settings once.
    pub fn validate(self) -> Result<Dls> {
        if self.max_iterations == 0 {
            return Err(KinError::BadIkOption {
                field: "max_iterations",
                value: 0.0,
                reason: "needs at least one iteration",
            });
        }
        for (field, value) in [
            ("position_tolerance_m", self.position_tolerance_m),
            ("rotation_tolerance_rad", self.rotation_tolerance_rad),
            ("damping", self.damping),
            ("max_step_rad", self.max_step_rad),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(KinError::BadIkOption {
                    field,
                    value,
                    reason: "must be positive and finite",
                });
            }
        }
        Ok(Dls(self))
    }
}

impl Dls {
    pub fn config(&self) -> &DlsConfig {
        &self.0
    }
}

/// An IK answer.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    /// Inside the joint limits.
    pub joints: Vec<f64>,
    /// `|FK(joints) - target|`, metres.
    pub position_error_m: f64,
    /// The angle of `R_target R(joints)^T` (radians), for a full-pose target.
    pub rotation_error_rad: Option<f64>,
    /// The tolerances were met.
    pub converged: bool,
    /// Iterations run (Jacobian evaluations for DLS, function evaluations for `coupled`).
    pub iterations: u32,
}

/// Position and rotation error of `q` against `target`: (6-vector or 3-vector, |e_p|, angle).
fn error_of(robot: &Robot, q: &[f64], target: &Target) -> (DVector<f64>, f64, Option<f64>) {
    let pose = super::pose_of(&robot.fk_matrix(q));
    let ep = target.position - pose.position;
    match target.rotation {
        None => (DVector::from_column_slice(ep.as_slice()), ep.norm(), None),
        Some(rd) => {
            let eo = rotation_log(&(rd * pose.rotation.transpose()));
            let e = DVector::from_iterator(6, ep.iter().chain(eo.iter()).copied());
            (e, ep.norm(), Some(eo.norm()))
        }
    }
}

/// The rotation vector (axis times angle in [0, pi]) of the rotation matrix `m`, accurate
/// for small angles too: the angle is `atan2(|v|, (tr m - 1) / 2)` with `v` the axial
/// vector of the skew part of `m`; near pi the axis comes from the largest column of
/// `m + I`.
pub fn rotation_log(m: &Matrix3<f64>) -> Vector3<f64> {
    let v = Vector3::new(
        m[(2, 1)] - m[(1, 2)],
        m[(0, 2)] - m[(2, 0)],
        m[(1, 0)] - m[(0, 1)],
    ) / 2.0;
    let s = v.norm();
    let c = ((m.trace() - 1.0) / 2.0).clamp(-1.0, 1.0);
    let angle = s.atan2(c);
    if c > 0.0 || s > 1e-6 {
        if s == 0.0 {
            return Vector3::zeros();
        }
        return v * (angle / s);
    }
    // Near pi: m + I = 2 a a^T (+ a small skew part); its largest column is along a.
    let b = m + Matrix3::identity();
    let k = (0..3)
        .max_by(|&i, &j| b.column(i).norm().total_cmp(&b.column(j).norm()))
        .unwrap_or(0);
    let mut axis = b.column(k).normalize();
    // The skew part fixes the sign: v = sin(angle) a.
    if axis.dot(&v) < 0.0 {
        axis = -axis;
    }
    axis * angle
}

/// Damped-least-squares IK from `start` (one value per row, clamped into the limits first;
/// the middle of the ranges when `None`). Each iteration takes
/// `dq = J^T (J J^T + (lambda_0^2 + |e|^2 / 2) I)^-1 e`, scales it down to at most `max_step_rad`, adds it and
/// clamps into the limits; joints at a limit that the step would push past it are held for
/// that step. Returns the best iterate seen.
pub fn dls(robot: &Robot, target: &Target, start: Option<&[f64]>, cfg: &Dls) -> Result<Solution> {
    let cfg = cfg.config();
    let mut q = match start {
        Some(s) => {
            robot.check_joints(s)?;
            robot.clamp(s)
        }
        None => robot.mid_range(),
    };
    let rows = if target.rotation.is_some() { 6 } else { 3 };
    let lambda02 = cfg.damping * cfg.damping;
    let done = |ep: f64, eo: Option<f64>| {
        ep <= cfg.position_tolerance_m && eo.is_none_or(|a| a <= cfg.rotation_tolerance_rad)
    };
    let (mut e, mut ep, mut eo) = error_of(robot, &q, target);
    let mut best = (q.clone(), ep, eo, cost(ep, eo));
    let mut iterations = 0;
    while iterations < cfg.max_iterations && !done(ep, eo) {
        iterations += 1;
        let j6 = robot.jacobian_unchecked(&q);
        let lambda2 = lambda02 + e.norm_squared() / 2.0;
        let Some(mut dq) = limited_step(robot, &q, &j6, &e, rows, lambda2) else {
            break;
        };
        let step = dq.amax();
        if step > cfg.max_step_rad {
            dq *= cfg.max_step_rad / step;
        }
        for (qi, d) in q.iter_mut().zip(dq.iter()) {
            *qi += d;
        }
        q = robot.clamp(&q);
        (e, ep, eo) = error_of(robot, &q, target);
        let c = cost(ep, eo);
        if c < best.3 {
            best = (q.clone(), ep, eo, c);
        }
    }
    let (joints, ep, eo, _) = best;
    Ok(Solution {
        converged: done(ep, eo),
        joints,
        position_error_m: ep,
        rotation_error_rad: eo,
        iterations,
    })
}

/// One DLS step with the joints that sit at a limit and would be pushed past it held still
/// (their Jacobian columns zeroed, the step solved again), so the free joints take up the
/// error instead of losing it to the clamp. `None` if `J J^T + lambda^2 I` does not factor.
fn limited_step(
    robot: &Robot,
    q: &[f64],
    j6: &nalgebra::Matrix6xX<f64>,
    e: &DVector<f64>,
    rows: usize,
    lambda2: f64,
) -> Option<DVector<f64>> {
    let n = robot.joints();
    let mut held = vec![false; n];
    loop {
        let j = DMatrix::from_fn(rows, n, |r, c| if held[c] { 0.0 } else { j6[(r, c)] });
        let jjt = &j * j.transpose() + DMatrix::identity(rows, rows) * lambda2;
        let dq = j.transpose() * jjt.cholesky()?.solve(e);
        let mut changed = false;
        for (c, &[lo, hi]) in robot.limits().iter().enumerate() {
            if !held[c] && ((q[c] <= lo && dq[c] < 0.0) || (q[c] >= hi && dq[c] > 0.0)) {
                held[c] = true;
                changed = true;
            }
        }
        if !changed {
            return Some(dq);
        }
    }
}

/// The quantity the best iterate minimises: the error vector's squared norm.
fn cost(ep: f64, eo: Option<f64>) -> f64 {
    ep * ep + eo.map_or(0.0, |a| a * a)
}

/// The closed-form answer for a four-row finger.
#[derive(Debug, Clone, PartialEq)]
pub struct FingerSolution {
    /// q1..q4, radians, inside the joint limits.
    pub joints: Vec<f64>,
    /// The wrist point was within reach (`|cos q3| <= 1`); if not, it was projected to the
    /// boundary (the finger stretched or folded towards it).
    pub reachable: bool,
    /// Some joint was clamped into its limits.
    pub clamped: bool,
    /// `|FK(joints) - target|`, metres.
    pub position_error_m: f64,
}

/// The four-row finger's lengths, if `robot` is one: standard DH, row 1 `a = d = 0` and
/// `alpha = +90 deg`, rows 2-4 `alpha = d = 0`.
fn finger_lengths(robot: &Robot) -> Result<[f64; 3]> {
    let not = |reason: String| KinError::NotAFinger {
        robot: robot.name().into(),
        reason,
    };
    if robot.convention() != Convention::Standard {
        return Err(not("modified DH convention".into()));
    }
    let rows = robot.rows();
    if rows.len() != 4 {
        return Err(not(format!("{} rows", rows.len())));
    }
    let r1 = rows[0];
    if r1.a != 0.0 || r1.d != 0.0 || (r1.alpha - std::f64::consts::FRAC_PI_2).abs() > 1e-12 {
        return Err(not("row 1 must be a = 0, d = 0, alpha = 90 deg".into()));
    }
    for (i, r) in rows[1..].iter().enumerate() {
        if r.alpha != 0.0 || r.d != 0.0 {
            return Err(not(format!("row {} must have alpha = 0 and d = 0", i + 2)));
        }
    }
    Ok([rows[1].a, rows[2].a, rows[3].a])
}

/// The closed-form IK of a four-row finger (see the module docs): fingertip `position`
/// (metres) and total pitch `phi = theta2 + theta3 + theta4` (radians, the DH angles, offsets
/// included). q1 = atan2(y, x) (or the opposite direction with a negative reach when only
/// that lies in q1's limits); the wrist point `(r - L4 cos phi, z - L4 sin phi)` gives
/// `cos theta3` by the cosine rule; theta3 takes the non-negative root (flexion), so the
/// answer is exact for theta3 in [0, pi]. When `|cos theta3| > 1` the wrist point is projected
/// to the boundary of the annulus the two first links reach and the answer is flagged.
/// Joints are clamped into their limits last.
pub fn finger(robot: &Robot, position: Vector3<f64>, phi: f64) -> Result<FingerSolution> {
    let [l2, l3, l4] = finger_lengths(robot)?;
    for (i, &v) in position.iter().enumerate() {
        if !v.is_finite() {
            return Err(KinError::TargetNotFinite {
                field: format!("position[{i}]"),
                value: v,
            });
        }
    }
    if !phi.is_finite() {
        return Err(KinError::TargetNotFinite {
            field: "phi".into(),
            value: phi,
        });
    }
    let off: Vec<f64> = robot.rows().iter().map(|r| r.offset).collect();
    let [lo1, hi1] = robot.limits()[0];
    let (x, y, z) = (position.x, position.y, position.z);
    // q1 and the signed reach in the finger plane.
    let t1 = y.atan2(x);
    let r = x.hypot(y);
    let inside = |t: f64| (lo1..=hi1).contains(&(t - off[0]));
    let flip = if t1 > 0.0 {
        t1 - std::f64::consts::PI
    } else {
        t1 + std::f64::consts::PI
    };
    let (theta1, r) = if inside(t1) || !inside(flip) {
        (t1, r)
    } else {
        (flip, -r)
    };
    let rw = r - l4 * phi.cos();
    let zw = z - l4 * phi.sin();
    let c3 = (rw * rw + zw * zw - l2 * l2 - l3 * l3) / (2.0 * l2 * l3);
    let reachable = c3.abs() <= 1.0;
    let c3 = c3.clamp(-1.0, 1.0);
    let s3 = (1.0 - c3 * c3).sqrt();
    let theta3 = s3.atan2(c3);
    let theta2 = zw.atan2(rw) - (l3 * s3).atan2(l2 + l3 * c3);
    let theta4 = phi - theta2 - theta3;
    let raw = [
        theta1 - off[0],
        wrap(theta2 - off[1]),
        theta3 - off[2],
        wrap(theta4 - off[3]),
    ];
    let joints = robot.clamp(&raw);
    let clamped = joints.iter().zip(&raw).any(|(a, b)| a != b);
    let p = super::pose_of(&robot.fk_matrix(&joints)).position;
    Ok(FingerSolution {
        position_error_m: (p - position).norm(),
        joints,
        reachable,
        clamped,
    })
}

/// An angle in (-pi, pi].
fn wrap(a: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let w = a - two_pi * (a / two_pi).round();
    if w <= -std::f64::consts::PI {
        w + two_pi
    } else {
        w
    }
}

/// Samples of the coarse scan before the golden-section search of [`coupled`].
pub const COUPLED_SCAN: u32 = 64;
/// The golden-section search stops when its bracket on u is this narrow.
pub const COUPLED_U_TOLERANCE: f64 = 1e-12;

/// IK of a coupled robot: the u in [0, 1] nearest to `position` (metres), found by a scan of
/// [`COUPLED_SCAN`] + 1 evenly spaced values (the distance along the fingertip curve need not
/// be unimodal) and a golden-section search in the two intervals around the best sample.
/// Returns u, the joints of u, the distance and `converged` = the distance is within
/// `tolerance_m`.
pub fn coupled(robot: &Robot, position: Vector3<f64>, tolerance_m: f64) -> Result<(f64, Solution)> {
    let c = robot.coupling().ok_or_else(|| KinError::NoCoupling {
        robot: robot.name().into(),
    })?;
    for (i, &v) in position.iter().enumerate() {
        if !v.is_finite() {
            return Err(KinError::TargetNotFinite {
                field: format!("position[{i}]"),
                value: v,
            });
        }
    }
    if !(tolerance_m.is_finite() && tolerance_m > 0.0) {
        return Err(KinError::BadIkOption {
            field: "position_tolerance_m",
            value: tolerance_m,
            reason: "must be positive and finite",
        });
    }
    let joints_of =
        |u: f64| -> Vec<f64> { c.base.iter().zip(&c.span).map(|(b, s)| b + u * s).collect() };
    let dist =
        |u: f64| (super::pose_of(&robot.fk_matrix(&joints_of(u))).position - position).norm();
    let mut evaluations = 0u32;
    let mut best = (0.0, f64::INFINITY);
    for k in 0..=COUPLED_SCAN {
        let u = f64::from(k) / f64::from(COUPLED_SCAN);
        let d = dist(u);
        evaluations += 1;
        if d < best.1 {
            best = (u, d);
        }
    }
    let h = 1.0 / f64::from(COUPLED_SCAN);
    let (mut a, mut b) = ((best.0 - h).max(0.0), (best.0 + h).min(1.0));
    let g = (5f64.sqrt() - 1.0) / 2.0;
    let mut x1 = b - g * (b - a);
    let mut x2 = a + g * (b - a);
    let (mut f1, mut f2) = (dist(x1), dist(x2));
    evaluations += 2;
    while b - a > COUPLED_U_TOLERANCE {
        if f1 <= f2 {
            b = x2;
            x2 = x1;
            f2 = f1;
            x1 = b - g * (b - a);
            f1 = dist(x1);
        } else {
            a = x1;
            x1 = x2;
            f1 = f2;
            x2 = a + g * (b - a);
            f2 = dist(x2);
        }
        evaluations += 1;
    }
    for (u, d) in [(x1, f1), (x2, f2)] {
        if d < best.1 {
            best = (u, d);
        }
    }
    let (u, d) = best;
    Ok((
        u,
        Solution {
            joints: joints_of(u),
            position_error_m: d,
            rotation_error_rad: None,
            converged: d <= tolerance_m,
            iterations: evaluations,
        },
    ))
}
