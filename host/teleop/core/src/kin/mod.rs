//! Kinematics of serial chains of revolute joints described by Denavit-Hartenberg tables
//! (`docs/teleop/core.md` section 3).
//!
//! A robot is data ([`RobotSpec`]: name, DH convention, one [`DhRow`] per joint, joint
//! limits, velocity limits and an optional linear [`Coupling`] of the joints to one actuated
//! value), validated once into a [`Robot`] that cannot hold a non-finite value, an empty or
//! inverted range or mismatched counts. On a robot:
//!
//! - [`Robot::fk`]: the pose of the last frame, the product of the rows alone (no base or
//!   tool transform), as a position and a 3x3 rotation;
//! - [`Robot::jacobian`]: the geometric Jacobian (6xN, linear rows first);
//! - [`ik`]: damped-least-squares IK with the joint limits clamped inside each iteration, the
//!   closed-form wrist-point IK of the four-row finger of the MediaPipe-to-uHand paper
//!   (Sec. 4.2, Eqs. 18-20) and the one-dimensional IK of a coupled finger;
//! - [`workspace`]: a grid over the joint limits and its reach;
//! - [`robots`]: the built-in robots (the index fingers of the paper's Table 1);
//! - [`report`]: the serializable reports of `inhand robot list|fk|ik`.
//!
//! Conventions: angles in radians, lengths in metres. In the standard convention row i gives
//! `A_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)`; in the modified one (Craig's) row i holds
//! `a_{i-1}, alpha_{i-1}, d_i` and gives `Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i) Tz(d_i)`. In
//! both, `theta_i = q_i + offset_i`.

pub mod ik;
pub mod report;
pub mod robots;
pub mod workspace;

use nalgebra::{Matrix3, Matrix4, Matrix6xX, Vector3};
use serde::{Deserialize, Serialize};

/// Why a robot description, a joint vector or a kinematic request was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum KinError {
    #[error("a robot needs a name")]
    EmptyName,
    #[error("robot {robot}: the DH table has no rows")]
    NoRows { robot: String },
    #[error("robot {robot}: {field} = {value} is not finite")]
    NotFinite {
        robot: String,
        field: String,
        value: f64,
    },
    #[error("robot {robot}: {field} has {got} entries, the DH table has {expected} rows")]
    CountMismatch {
        robot: String,
        field: &'static str,
        expected: usize,
        got: usize,
    },
    #[error(
        "robot {robot}: joint {joint} limits [{lo}, {hi}] rad: the lower must be below the upper"
    )]
    BadLimits {
        robot: String,
        joint: usize,
        lo: f64,
        hi: f64,
    },
    #[error("robot {robot}: joint {joint} velocity limit {value} rad/s must be positive")]
    BadVelocity {
        robot: String,
        joint: usize,
        value: f64,
    },
    #[error(
        "robot {robot}: the coupling puts joint {joint} at {value} rad at u = {u}, outside its limits [{lo}, {hi}]"
    )]
    CouplingOutsideLimits {
        robot: String,
        joint: usize,
        u: f64,
        value: f64,
        lo: f64,
        hi: f64,
    },
    #[error("no robot named {name:?} (known: {known})")]
    UnknownRobot { name: String, known: String },
    #[error("robot {robot}: expected {expected} joint values (one per DH row), got {got}")]
    JointCount {
        robot: String,
        expected: usize,
        got: usize,
    },
    #[error("robot {robot}: joint {joint} = {value} is not finite")]
    JointNotFinite {
        robot: String,
        joint: usize,
        value: f64,
    },
    #[error("robot {robot} has no coupling")]
    NoCoupling { robot: String },
    #[error("robot {robot}: the coupled input takes exactly one value u, got {got}")]
    CoupledCount { robot: String, got: usize },
    #[error("robot {robot}: coupled input u = {u} is outside [0, 1]")]
    CouplingDomain { robot: String, u: f64 },
    #[error(
        "robot {robot}: a coupled robot has one degree of freedom and cannot follow a rotation"
    )]
    CoupledRotation { robot: String },
    #[error("robot {robot}: the coupled IK searches all of u in [0, 1] and takes no start joints")]
    CoupledStart { robot: String },
    #[error("target {field} = {value} is not finite")]
    TargetNotFinite { field: String, value: f64 },
    #[error("target rotation is not a rotation matrix: {detail}")]
    BadRotation { detail: String },
    #[error("IK option {field} = {value}: {reason}")]
    BadIkOption {
        field: &'static str,
        value: f64,
        reason: &'static str,
    },
    #[error("robot {robot} is not a four-row finger ({reason}): no closed-form IK")]
    NotAFinger { robot: String, reason: String },
    #[error(
        "workspace grid of {steps} steps over {joints} joints has too many points (limit {limit})"
    )]
    TooManyPoints {
        steps: usize,
        joints: usize,
        limit: usize,
    },
    #[error("workspace grid needs at least 2 steps per joint, got {steps}")]
    TooFewSteps { steps: usize },
}

pub type Result<T, E = KinError> = std::result::Result<T, E>;

/// The two DH conventions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Convention {
    /// `A_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)`.
    Standard,
    /// Craig's: row i holds `a_{i-1}, alpha_{i-1}, d_i`,
    /// `A_i = Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i) Tz(d_i)`.
    Modified,
}

/// One row of a DH table (metres and radians); the joint angle is `theta = q + offset`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DhRow {
    pub a: f64,
    pub alpha: f64,
    pub d: f64,
    pub offset: f64,
}

/// A linear coupling of all joints to one actuated value u in [0, 1]: `q_j = base_j + u *
/// span_j` (radians). The uHand's finger: one servo drives (q2, q3, q4) = u (30, 90, 100) deg.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Coupling {
    pub base: Vec<f64>,
    pub span: Vec<f64>,
}

/// A robot as data, before validation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotSpec {
    pub name: String,
    pub convention: Convention,
    pub rows: Vec<DhRow>,
    /// `[lo, hi]` per joint, radians.
    pub limits: Vec<[f64; 2]>,
    /// Per joint, rad/s.
    pub velocity_limits: Vec<f64>,
    pub coupling: Option<Coupling>,
}

/// A validated robot: every value finite, `lo < hi` for each joint, positive velocity limits,
/// one limit, velocity limit and coupling entry per DH row, the coupling inside the limits.
#[derive(Debug, Clone, PartialEq)]
pub struct Robot {
    spec: RobotSpec,
}

/// The pose of the last frame in the base frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Metres.
    pub position: Vector3<f64>,
    pub rotation: Matrix3<f64>,
}

fn finite(robot: &str, field: impl FnOnce() -> String, value: f64) -> Result<()> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(KinError::NotFinite {
            robot: robot.into(),
            field: field(),
            value,
        })
    }
}

fn count(robot: &str, field: &'static str, expected: usize, got: usize) -> Result<()> {
    if expected == got {
        Ok(())
    } else {
        Err(KinError::CountMismatch {
            robot: robot.into(),
            field,
            expected,
            got,
        })
    }
}

impl Robot {
    /// Validate `spec` (see [`Robot`] for what is checked); errors name the robot, the field
    /// and the value.
    pub fn new(spec: RobotSpec) -> Result<Self> {
        let name = spec.name.as_str();
        if name.trim().is_empty() {
            return Err(KinError::EmptyName);
        }
        let n = spec.rows.len();
        if n == 0 {
            return Err(KinError::NoRows { robot: name.into() });
        }
        for (i, row) in spec.rows.iter().enumerate() {
            for (field, v) in [
                ("a", row.a),
                ("alpha", row.alpha),
                ("d", row.d),
                ("offset", row.offset),
            ] {
                finite(name, || format!("rows[{i}].{field}"), v)?;
            }
        }
        count(name, "limits", n, spec.limits.len())?;
        for (j, &[lo, hi]) in spec.limits.iter().enumerate() {
            finite(name, || format!("limits[{j}][0]"), lo)?;
            finite(name, || format!("limits[{j}][1]"), hi)?;
            if lo >= hi {
                return Err(KinError::BadLimits {
                    robot: name.into(),
                    joint: j,
                    lo,
                    hi,
                });
            }
        }
        count(name, "velocity_limits", n, spec.velocity_limits.len())?;
        for (j, &v) in spec.velocity_limits.iter().enumerate() {
            finite(name, || format!("velocity_limits[{j}]"), v)?;
            if v <= 0.0 {
                return Err(KinError::BadVelocity {
                    robot: name.into(),
                    joint: j,
                    value: v,
                });
            }
        }
        if let Some(c) = &spec.coupling {
            count(name, "coupling.base", n, c.base.len())?;
            count(name, "coupling.span", n, c.span.len())?;
            for j in 0..n {
                finite(name, || format!("coupling.base[{j}]"), c.base[j])?;
                finite(name, || format!("coupling.span[{j}]"), c.span[j])?;
                let [lo, hi] = spec.limits[j];
                // Linear in u: both ends inside the limits keep the whole segment inside.
                for u in [0.0, 1.0] {
                    let value = c.base[j] + u * c.span[j];
                    if !value.is_finite() || value < lo || value > hi {
                        return Err(KinError::CouplingOutsideLimits {
                            robot: name.into(),
                            joint: j,
                            u,
                            value,
                            lo,
                            hi,
                        });
                    }
                }
            }
        }
        Ok(Self { spec })
    }

    /// The built-in robot called `name` (see [`robots::builtin`]).
    pub fn by_name(name: &str) -> Result<Self> {
        let all = robots::builtin();
        let known = all
            .iter()
            .map(|r| r.name().to_owned())
            .collect::<Vec<_>>()
            .join(", ");
        all.into_iter()
            .find(|r| r.name() == name)
            .ok_or_else(|| KinError::UnknownRobot {
                name: name.into(),
                known,
            })
    }

    pub fn name(&self) -> &str {
        &self.spec.name
    }

    pub fn convention(&self) -> Convention {
        self.spec.convention
    }

    pub fn rows(&self) -> &[DhRow] {
        &self.spec.rows
    }

    /// Number of joints (= DH rows).
    pub fn joints(&self) -> usize {
        self.spec.rows.len()
    }

    /// `[lo, hi]` per joint, radians.
    pub fn limits(&self) -> &[[f64; 2]] {
        &self.spec.limits
    }

    /// rad/s per joint.
    pub fn velocity_limits(&self) -> &[f64] {
        &self.spec.velocity_limits
    }

    pub fn coupling(&self) -> Option<&Coupling> {
        self.spec.coupling.as_ref()
    }

    /// The description this robot was validated from.
    pub fn spec(&self) -> &RobotSpec {
        &self.spec
    }

    /// `q` clamped into the joint limits (same length as `q`; extra values are kept).
    pub fn clamp(&self, q: &[f64]) -> Vec<f64> {
        q.iter()
            .enumerate()
            .map(|(j, &v)| match self.spec.limits.get(j) {
                Some(&[lo, hi]) => v.clamp(lo, hi),
                None => v,
            })
            .collect()
    }

    /// The middle of each joint's range.
    pub fn mid_range(&self) -> Vec<f64> {
        self.spec
            .limits
            .iter()
            .map(|&[lo, hi]| 0.5 * (lo + hi))
            .collect()
    }

    /// Refuse a joint vector that does not have one finite value per DH row.
    pub fn check_joints(&self, q: &[f64]) -> Result<()> {
        if q.len() != self.joints() {
            return Err(KinError::JointCount {
                robot: self.spec.name.clone(),
                expected: self.joints(),
                got: q.len(),
            });
        }
        match q.iter().position(|v| !v.is_finite()) {
            Some(joint) => Err(KinError::JointNotFinite {
                robot: self.spec.name.clone(),
                joint,
                value: q[joint],
            }),
            None => Ok(()),
        }
    }

    /// The joint values of the coupling at `u`; `u` must lie in [0, 1].
    pub fn coupled_joints(&self, u: f64) -> Result<Vec<f64>> {
        let c = self.coupling().ok_or_else(|| KinError::NoCoupling {
            robot: self.spec.name.clone(),
        })?;
        if !(0.0..=1.0).contains(&u) {
            return Err(KinError::CouplingDomain {
                robot: self.spec.name.clone(),
                u,
            });
        }
        Ok(c.base.iter().zip(&c.span).map(|(b, s)| b + u * s).collect())
    }

    /// The transform of each row at the joint values `q` (which must have one value per row).
    fn row_transforms<'a>(&'a self, q: &'a [f64]) -> impl Iterator<Item = Matrix4<f64>> + 'a {
        let convention = self.spec.convention;
        self.spec
            .rows
            .iter()
            .zip(q)
            .map(move |(row, &qi)| row_transform(convention, row, qi + row.offset))
    }

    /// Forward kinematics: the pose of the last frame, the product of the rows alone. Any
    /// finite joint values are computed (limits do not bind); `q` needs one value per row.
    pub fn fk(&self, q: &[f64]) -> Result<Pose> {
        self.check_joints(q)?;
        Ok(pose_of(&self.fk_matrix(q)))
    }

    /// [`Robot::fk`] without the checks, as a homogeneous matrix (`q.len()` = rows).
    pub(crate) fn fk_matrix(&self, q: &[f64]) -> Matrix4<f64> {
        self.row_transforms(q)
            .fold(Matrix4::identity(), |acc, a| acc * a)
    }

    /// FK of the coupled robot at the actuated value `u` in [0, 1].
    pub fn fk_coupled(&self, u: f64) -> Result<Pose> {
        let q = self.coupled_joints(u)?;
        self.fk(&q)
    }

    /// The geometric Jacobian at `q` (6xN: rows 0-2 map joint rates to the linear velocity
    /// of the last frame's origin, rows 3-5 to its angular velocity, in the base frame).
    pub fn jacobian(&self, q: &[f64]) -> Result<Matrix6xX<f64>> {
        self.check_joints(q)?;
        Ok(self.jacobian_unchecked(q))
    }

    pub(crate) fn jacobian_unchecked(&self, q: &[f64]) -> Matrix6xX<f64> {
        let n = self.joints();
        // Axis z and origin o of each joint, in the base frame.
        let mut axes = Vec::with_capacity(n);
        let mut t = Matrix4::identity();
        for (row, &qi) in self.spec.rows.iter().zip(q) {
            let theta = qi + row.offset;
            match self.spec.convention {
                Convention::Standard => {
                    // Joint i turns about z_{i-1}, at the origin of frame i-1.
                    axes.push(axis_of(&t));
                    t *= row_transform(Convention::Standard, row, theta);
                }
                Convention::Modified => {
                    // Joint i turns about z_i, after the row's Rx(alpha) Tx(a).
                    let pre = rx(row.alpha) * tx(row.a);
                    axes.push(axis_of(&(t * pre)));
                    t = t * pre * rz(theta) * tz(row.d);
                }
            }
        }
        let p = Vector3::new(t[(0, 3)], t[(1, 3)], t[(2, 3)]);
        let mut j = Matrix6xX::zeros(n);
        for (i, (z, o)) in axes.iter().enumerate() {
            let v = z.cross(&(p - o));
            j.fixed_view_mut::<3, 1>(0, i).copy_from(&v);
            j.fixed_view_mut::<3, 1>(3, i).copy_from(z);
        }
        j
    }
}

fn axis_of(t: &Matrix4<f64>) -> (Vector3<f64>, Vector3<f64>) {
    (
        Vector3::new(t[(0, 2)], t[(1, 2)], t[(2, 2)]),
        Vector3::new(t[(0, 3)], t[(1, 3)], t[(2, 3)]),
    )
}

pub(crate) fn pose_of(t: &Matrix4<f64>) -> Pose {
    Pose {
        position: Vector3::new(t[(0, 3)], t[(1, 3)], t[(2, 3)]),
        rotation: t.fixed_view::<3, 3>(0, 0).into_owned(),
    }
}

fn rz(theta: f64) -> Matrix4<f64> {
    let (s, c) = theta.sin_cos();
    Matrix4::new(
        c, -s, 0.0, 0.0, s, c, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0,
    )
}

fn rx(alpha: f64) -> Matrix4<f64> {
    let (s, c) = alpha.sin_cos();
    Matrix4::new(
        1.0, 0.0, 0.0, 0.0, 0.0, c, -s, 0.0, 0.0, s, c, 0.0, 0.0, 0.0, 0.0, 1.0,
    )
}

fn tx(a: f64) -> Matrix4<f64> {
    let mut m = Matrix4::identity();
    m[(0, 3)] = a;
    m
}

fn tz(d: f64) -> Matrix4<f64> {
    let mut m = Matrix4::identity();
    m[(2, 3)] = d;
    m
}

/// The transform of one row at joint angle `theta` (offset already added).
pub(crate) fn row_transform(convention: Convention, row: &DhRow, theta: f64) -> Matrix4<f64> {
    let (st, ct) = theta.sin_cos();
    let (sa, ca) = row.alpha.sin_cos();
    match convention {
        // The paper's Eq. (12).
        Convention::Standard => Matrix4::new(
            ct,
            -st * ca,
            st * sa,
            row.a * ct,
            st,
            ct * ca,
            -ct * sa,
            row.a * st,
            0.0,
            sa,
            ca,
            row.d,
            0.0,
            0.0,
            0.0,
            1.0,
        ),
        // Rx(alpha) Tx(a) Rz(theta) Tz(d), multiplied out (Craig, Eq. 3.6).
        Convention::Modified => Matrix4::new(
            ct,
            -st,
            0.0,
            row.a,
            st * ca,
            ct * ca,
            -sa,
            -sa * row.d,
            st * sa,
            ct * sa,
            ca,
            ca * row.d,
            0.0,
            0.0,
            0.0,
            1.0,
        ),
    }
}

#[cfg(test)]
mod tests;
