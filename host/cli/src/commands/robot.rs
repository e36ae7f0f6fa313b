//! `inhand robot list|fk|ik`: the teleoperation robots as data, their forward and inverse
//! kinematics (metres and radians; `docs/teleop/core.md` section 3).

use anyhow::{Context, Result};
use inhand_teleop::kin::ik::rotation_log;
use inhand_teleop::kin::report::IkReport;
use inhand_teleop::kin::report::{self, IkRequest};
use inhand_teleop::kin::{Robot, robots};
use inhand_teleop_lwr::ik::LwrIk;
use nalgebra::{Matrix3, Vector3};

use super::print_json;

#[derive(clap::Subcommand)]
pub enum Command {
    /// The built-in robots: DH table, joint and velocity limits, coupling.
    List {
        #[arg(long)]
        json: bool,
    },
    /// Forward kinematics: the pose of the last frame (the product of the DH rows alone).
    Fk {
        /// Robot name (`inhand robot list`).
        #[arg(long)]
        robot: String,
        /// Joint angles in radians, one per DH row; with `--coupled`, the single actuated value
        /// u in [0, 1].
        #[arg(
            long,
            value_delimiter = ',',
            allow_hyphen_values = true,
            required = true
        )]
        joints: Vec<f64>,
        /// Drive the robot through its coupling (one actuator for all joints).
        #[arg(long)]
        coupled: bool,
        #[arg(long)]
        json: bool,
    },
    /// Inverse kinematics (damped least squares inside the joint limits; position only unless
    /// a rotation is given; an LWR-like arm with a rotation: the geometric solution with
    /// q3 = 0, the branch nearest to `--from`).
    Ik {
        #[arg(long)]
        robot: String,
        /// Target position X,Y,Z in metres.
        #[arg(
            long,
            value_delimiter = ',',
            allow_hyphen_values = true,
            required = true
        )]
        position: Vec<f64>,
        /// Target rotation R11,...,R33 (row-major).
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        rotation: Option<Vec<f64>>,
        /// Start joints, radians (default: the middle of each range).
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        from: Option<Vec<f64>>,
        /// With an LWR-like arm and a rotation: the redundancy as the arm angle (radians, the
        /// elbow's turn about the shoulder-wrist axis from the q3 = 0 plane) instead of q3 = 0.
        #[arg(long, allow_hyphen_values = true, requires = "rotation")]
        arm_angle: Option<f64>,
        /// Solve for the coupled actuator value u instead.
        #[arg(long)]
        coupled: bool,
        #[arg(long)]
        json: bool,
    },
}

fn robot(name: &str) -> Result<Robot> {
    Ok(Robot::by_name(name)?)
}

fn triple(field: &str, v: &[f64]) -> Result<[f64; 3]> {
    v.try_into()
        .ok()
        .with_context(|| format!("--{field} takes 3 values X,Y,Z, got {}", v.len()))
}

fn fmt_list(v: &[f64]) -> String {
    v.iter()
        .map(|x| format!("{x:.6}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The geometric IK of an LWR-like arm (q3 = 0), the branch nearest to `from` (zeros when not
/// given); an unreachable pose or one outside the limits is refused. A closed form takes no
/// iterations: the report says 0.
fn geometric_ik(
    robot: &Robot,
    solver: &LwrIk,
    position: [f64; 3],
    rotation: [f64; 9],
    from: Option<&[f64]>,
    arm_angle: Option<f64>,
) -> Result<IkReport> {
    let reference: [f64; 7] = match from {
        Some(f) => {
            robot.check_joints(f)?;
            f.try_into().context("--from takes 7 joint values")?
        }
        None => [0.0; 7],
    };
    let p = Vector3::from(position);
    let r = Matrix3::from_row_slice(&rotation);
    let s = match arm_angle {
        Some(psi) => solver.solve_arm_angle(&p, &r, psi, &reference),
        None => solver.solve(&p, &r, &reference),
    }
    .with_context(|| format!("{}: geometric IK", robot.name()))?;
    let pose = robot.fk(&s.joints)?;
    Ok(IkReport {
        joints: s.joints.to_vec(),
        position_error_m: (pose.position - p).norm(),
        converged: true,
        iterations: 0,
        rotation_error_rad: Some(rotation_log(&(r * pose.rotation.transpose())).norm()),
        u: None,
    })
}

pub fn run(c: Command) -> Result<()> {
    match c {
        Command::List { json } => {
            let list = report::robot_list(&robots::builtin());
            if json {
                return print_json(&list);
            }
            for r in &list.robots {
                outln!(
                    "{}: {} joints, {:?} DH{}",
                    r.name,
                    r.joints,
                    r.convention,
                    if r.coupling.is_some() {
                        ", coupled (--coupled)"
                    } else {
                        ""
                    }
                );
                for (i, (row, lim)) in r.dh.iter().zip(&r.limits).enumerate() {
                    outln!(
                        "  joint {}: a {:.4} m, alpha {:.4} rad, d {:.4} m, offset {:.4} rad, limits [{:.4}, {:.4}] rad",
                        i + 1,
                        row.a,
                        row.alpha,
                        row.d,
                        row.offset,
                        lim[0],
                        lim[1]
                    );
                }
            }
            Ok(())
        }
        Command::Fk {
            robot: name,
            joints,
            coupled,
            json,
        } => {
            let r = robot(&name)?;
            let fk = report::fk_report(&r, &joints, coupled)?;
            if json {
                return print_json(&fk);
            }
            outln!("{}: joints [{}] rad", fk.robot, fmt_list(&fk.joints));
            outln!("position [{}] m", fmt_list(&fk.position));
            for row in fk.rotation {
                outln!("rotation [{}]", fmt_list(&row));
            }
            Ok(())
        }
        Command::Ik {
            robot: name,
            position,
            rotation,
            from,
            arm_angle,
            coupled,
            json,
        } => {
            let r = robot(&name)?;
            let position = triple("position", &position)?;
            let rotation = match rotation {
                Some(v) => Some(<[f64; 9]>::try_from(v.as_slice()).ok().with_context(|| {
                    format!("--rotation takes 9 values R11,...,R33, got {}", v.len())
                })?),
                None => None,
            };
            let geometric = match (rotation, coupled) {
                (Some(rot), false) => LwrIk::for_robot(&r).ok().map(|solver| (solver, rot)),
                _ => None,
            };
            anyhow::ensure!(
                arm_angle.is_none() || geometric.is_some(),
                "--arm-angle: {name} is not an LWR-like 7-joint arm (or --coupled was given)"
            );
            let (ik, closed_form) = match geometric {
                Some((solver, rot)) => (
                    geometric_ik(&r, &solver, position, rot, from.as_deref(), arm_angle)?,
                    true,
                ),
                None => {
                    let request = IkRequest {
                        position,
                        rotation,
                        from: from.as_deref(),
                        coupled,
                    };
                    (report::ik_report(&r, &request)?, false)
                }
            };
            if json {
                return print_json(&ik);
            }
            let (method, how) = if closed_form {
                let method = if arm_angle.is_some() {
                    "geometric (arm angle)"
                } else {
                    "geometric (q3 = 0)"
                };
                (method, "closed form".to_string())
            } else {
                let verdict = if ik.converged {
                    "converged"
                } else {
                    "NOT converged (clamped to the limits)"
                };
                (
                    "damped least squares",
                    format!("{verdict} after {} iterations", ik.iterations),
                )
            };
            outln!(
                "{name}: {method}: joints [{}] rad, position error {:.3e} m, {how}",
                fmt_list(&ik.joints),
                ik.position_error_m,
            );
            Ok(())
        }
    }
}
