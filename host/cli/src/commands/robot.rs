//! `inhand robot list|fk|ik`: the teleoperation robots as data, their forward and inverse
//! kinematics (metres and radians; `docs/teleop/core.md` section 3).

use anyhow::{Context, Result};
use inhand_teleop::kin::report::{self, IkRequest};
use inhand_teleop::kin::{Robot, robots};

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
    /// a rotation is given).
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
            let request = IkRequest {
                position,
                rotation,
                from: from.as_deref(),
                coupled,
            };
            let ik = report::ik_report(&r, &request)?;
            if json {
                return print_json(&ik);
            }
            outln!(
                "{name}: joints [{}] rad, position error {:.3e} m, {} after {} iterations",
                fmt_list(&ik.joints),
                ik.position_error_m,
                if ik.converged {
                    "converged"
                } else {
                    "NOT converged (clamped to the limits)"
                },
                ik.iterations
            );
            Ok(())
        }
    }
}
