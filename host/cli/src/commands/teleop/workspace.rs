//! `inhand teleop uhand workspace`: the index fingertip workspaces of the human hand and of the
//! uHand (MediaPipe-to-uHand paper, Sec. 5.3, Fig. 12c: robot blue, human red; `docs/teleop/core.md` sections 3.2 and 3.4).
//!
//! Both robots' DH chains are sampled on an even grid of their joint limits
//! (`kin::workspace::grid`), and the uHand's single-servo coupling along its curve of u
//! (`kin::workspace::coupled`). Rows 2-4 of both chains flex in the base x-z plane and row 1
//! (abduction) turns that plane about the base z axis, so the figure shows every point in its
//! flexion plane: horizontal sign(x)·hypot(x, y) (along the extended finger), vertical z (towards
//! the palm). Points are thinned to one per 0.5 mm cell of that plane for drawing; the reach is
//! the largest distance from the base of all sampled points.

use std::collections::BTreeSet;
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use inhand_plot::series::{Mark, Scatter, ScatterSeries, colour};
use inhand_teleop::kin::{Robot, workspace};
use serde::Serialize;

use crate::commands::print_json;

/// The paper's reach of the uHand's index finger, millimetres: the sum of its Table 1 link
/// lengths (30 + 30 + 20 mm).
pub const PAPER_ROBOT_REACH_MM: f64 = 80.0;
/// ... and of the human index finger (43 + 26 + 23 mm).
pub const PAPER_HUMAN_REACH_MM: f64 = 92.0;

/// Reaches within this of the paper's count as agreeing, millimetres (the paper gives whole mm).
pub const REACH_TOLERANCE_MM: f64 = 0.5;

/// The drawing raster, millimetres.
const CELL_MM: f64 = 0.5;

#[derive(clap::Args)]
pub struct Args {
    /// The figure (SVG or PNG by extension).
    #[arg(long, value_name = "FILE.svg|FILE.png")]
    plot: PathBuf,
    /// Grid values per joint, limits included (steps^4 points per finger).
    #[arg(long, default_value_t = 12)]
    steps: usize,
    #[arg(long)]
    json: bool,
}

#[derive(Debug, Serialize)]
struct FingerReport {
    robot: String,
    points: usize,
    reach_mm: f64,
    paper_reach_mm: f64,
    agrees: bool,
}

#[derive(Debug, Serialize)]
struct Report {
    plot: String,
    steps: usize,
    human: FingerReport,
    robot: FingerReport,
    /// The uHand's coupled fingertip curve (one servo for all joints).
    coupled: CurveReport,
}

#[derive(Debug, Serialize)]
struct CurveReport {
    points: usize,
    reach_mm: f64,
}

/// Points of a workspace in their flexion plane, millimetres.
fn plane_mm(ws: &workspace::Workspace) -> Vec<(f64, f64)> {
    ws.points
        .iter()
        .map(|p| (p.x.signum() * p.x.hypot(p.y) * 1000.0, p.z * 1000.0))
        .collect()
}

/// One point per raster cell, in cell order.
fn thinned(points: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let cells: BTreeSet<(i64, i64)> = points
        .iter()
        .map(|&(x, z)| ((x / CELL_MM).round() as i64, (z / CELL_MM).round() as i64))
        .collect();
    cells
        .into_iter()
        .map(|(i, j)| (i as f64 * CELL_MM, j as f64 * CELL_MM))
        .collect()
}

fn finger(name: &str, steps: usize, paper: f64) -> Result<(workspace::Workspace, FingerReport)> {
    let robot = Robot::by_name(name)?;
    let ws = workspace::grid(&robot, steps).with_context(|| format!("--steps {steps}"))?;
    let reach_mm = ws.reach_m * 1000.0;
    let report = FingerReport {
        robot: name.into(),
        points: ws.points.len(),
        reach_mm,
        paper_reach_mm: paper,
        agrees: (reach_mm - paper).abs() <= REACH_TOLERANCE_MM,
    };
    Ok((ws, report))
}

pub fn run(a: Args) -> Result<()> {
    if a.steps < 2 {
        bail!("--steps {}: needs at least 2 values per joint", a.steps);
    }
    let (human_ws, human) = finger("human-index", a.steps, PAPER_HUMAN_REACH_MM)?;
    let (robot_ws, robot) = finger("uhand-index", a.steps, PAPER_ROBOT_REACH_MM)?;
    let curve = workspace::coupled(&Robot::by_name("uhand-index")?, 200)?;
    let figure = Scatter::new(
        &format!(
            "Index fingertip workspaces: human reach {:.1} mm, uHand reach {:.1} mm",
            human.reach_mm, robot.reach_mm
        ),
        "along the extended finger (mm)",
        "towards the palm (mm)",
        vec![
            ScatterSeries {
                name: format!("human ({:.0} mm)", human.reach_mm),
                points: thinned(&plane_mm(&human_ws)),
                mark: Mark::Dots,
                colour: colour(1),
            },
            ScatterSeries {
                name: format!("uHand DH model ({:.0} mm)", robot.reach_mm),
                points: thinned(&plane_mm(&robot_ws)),
                mark: Mark::Dots,
                colour: colour(0),
            },
            ScatterSeries {
                name: "uHand coupled (one servo)".into(),
                points: plane_mm(&curve),
                mark: Mark::Line,
                colour: colour(2),
            },
        ],
        true,
    )?;
    inhand_plot::save(&figure, &a.plot)?;
    let report = Report {
        plot: a.plot.display().to_string(),
        steps: a.steps,
        human,
        robot,
        coupled: CurveReport {
            points: curve.points.len(),
            reach_mm: curve.reach_m * 1000.0,
        },
    };
    if a.json {
        return print_json(&report);
    }
    outln!(
        "{}: index fingertip workspaces, {} steps per joint",
        report.plot,
        report.steps
    );
    for f in [&report.human, &report.robot] {
        outln!(
            "  {:<12} reach {:.1} mm over {} points (paper: {:.0} mm, {})",
            f.robot,
            f.reach_mm,
            f.points,
            f.paper_reach_mm,
            if f.agrees { "agrees" } else { "DIFFERS" }
        );
    }
    outln!(
        "  uhand-index coupled: reach {:.1} mm along its {}-point curve",
        report.coupled.reach_mm,
        report.coupled.points
    );
    Ok(())
}
