//! The reports `inhand robot list|fk|ik --json` prints (`docs/teleop/core.md` section 3.5),
//! in metres and radians, rotations 3x3 row-major.

use nalgebra::{Matrix3, Vector3};
use serde::Serialize;

use super::ik::{self, Dls, DlsConfig, Target};
use super::{Convention, Coupling, DhRow, KinError, Result, Robot};

/// `{"robots": [...]}`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RobotList {
    pub robots: Vec<RobotSummary>,
}

/// One robot of the list.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RobotSummary {
    pub name: String,
    /// Number of joints (= DH rows).
    pub joints: usize,
    /// `[lo, hi]` per joint, radians.
    pub limits: Vec<[f64; 2]>,
    pub convention: Convention,
    /// rad/s per joint.
    pub velocity_limits: Vec<f64>,
    pub dh: Vec<DhRow>,
    /// `q = base + u span`, or null.
    pub coupling: Option<Coupling>,
}

impl From<&Robot> for RobotSummary {
    fn from(r: &Robot) -> Self {
        Self {
            name: r.name().into(),
            joints: r.joints(),
            limits: r.limits().to_vec(),
            convention: r.convention(),
            velocity_limits: r.velocity_limits().to_vec(),
            dh: r.rows().to_vec(),
            coupling: r.coupling().cloned(),
        }
    }
}

/// The list of `robots`.
pub fn robot_list(robots: &[Robot]) -> RobotList {
    RobotList {
        robots: robots.iter().map(RobotSummary::from).collect(),
    }
}

/// `{"robot", "convention", "dh", "joints", "position", "rotation"}` (+ `"u"` when coupled).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FkReport {
    pub robot: String,
    pub convention: Convention,
    pub dh: Vec<DhRow>,
    /// One value per DH row, radians (for a coupled request, the joints of u).
    pub joints: Vec<f64>,
    /// The coupled input, present only for a coupled request.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub u: Option<f64>,
    /// Metres.
    pub position: [f64; 3],
    /// Row-major.
    pub rotation: [[f64; 3]; 3],
}

fn rows_of(m: &Matrix3<f64>) -> [[f64; 3]; 3] {
    std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)]))
}

fn array_of(v: &Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

/// FK of `robot` at `joints` (radians, exactly one per DH row, any finite value; limits do
/// not bind), or, with `coupled`, at the single value `joints = [u]`, u in [0, 1].
pub fn fk_report(robot: &Robot, joints: &[f64], coupled: bool) -> Result<FkReport> {
    let (q, u) = if coupled {
        if robot.coupling().is_none() {
            return Err(KinError::NoCoupling {
                robot: robot.name().into(),
            });
        }
        let &[u] = joints else {
            return Err(KinError::CoupledCount {
                robot: robot.name().into(),
                got: joints.len(),
            });
        };
        (robot.coupled_joints(u)?, Some(u))
    } else {
        (joints.to_vec(), None)
    };
    let pose = robot.fk(&q)?;
    Ok(FkReport {
        robot: robot.name().into(),
        convention: robot.convention(),
        dh: robot.rows().to_vec(),
        joints: q,
        u,
        position: array_of(&pose.position),
        rotation: rows_of(&pose.rotation),
    })
}

/// `{"joints", "position_error_m", "converged", "iterations"}` (+ `"rotation_error_rad"` for
/// a full-pose request, `"u"` for a coupled one).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct IkReport {
    /// Radians, inside the joint limits.
    pub joints: Vec<f64>,
    pub position_error_m: f64,
    pub converged: bool,
    pub iterations: u32,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rotation_error_rad: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub u: Option<f64>,
}

/// What `inhand robot ik` asks.
#[derive(Debug, Clone, PartialEq)]
pub struct IkRequest<'a> {
    /// Metres.
    pub position: [f64; 3],
    /// Row-major; `None` solves for the position only.
    pub rotation: Option<[f64; 9]>,
    /// Start joints (one per DH row); the middle of the ranges when `None`.
    pub from: Option<&'a [f64]>,
    /// Solve for the coupled input u instead (position only; a start is refused).
    pub coupled: bool,
}

/// IK of `robot`: damped least squares with [`DlsConfig::default`] (limits bind), or with
/// `coupled` the 1-D search of [`ik::coupled`] (refused with a rotation, with start joints or
/// on a robot without coupling).
pub fn ik_report(robot: &Robot, request: &IkRequest<'_>) -> Result<IkReport> {
    ik_report_with(robot, request, &DlsConfig::default().validate()?)
}

/// [`ik_report`] with explicit DLS settings.
pub fn ik_report_with(robot: &Robot, request: &IkRequest<'_>, dls: &Dls) -> Result<IkReport> {
    let target = Target::new(request.position, request.rotation)?;
    if request.coupled {
        if target.rotation.is_some() {
            return Err(KinError::CoupledRotation {
                robot: robot.name().into(),
            });
        }
        if request.from.is_some() {
            return Err(KinError::CoupledStart {
                robot: robot.name().into(),
            });
        }
        let (u, s) = ik::coupled(robot, target.position, dls.config().position_tolerance_m)?;
        return Ok(IkReport {
            joints: s.joints,
            position_error_m: s.position_error_m,
            converged: s.converged,
            iterations: s.iterations,
            rotation_error_rad: None,
            u: Some(u),
        });
    }
    let s = ik::dls(robot, &target, request.from, dls)?;
    Ok(IkReport {
        joints: s.joints,
        position_error_m: s.position_error_m,
        converged: s.converged,
        iterations: s.iterations,
        rotation_error_rad: s.rotation_error_rad,
        u: None,
    })
}
