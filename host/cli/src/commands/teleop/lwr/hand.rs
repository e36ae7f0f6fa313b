//! `inhand teleop lwr hand --grasp power|pinch|tripod`: the arm-and-hand paper's Fig. 3 and
//! Table 1 (`docs/teleop/lwr.md` sections 7.5 and 8): the DLR/HIT Hand II pre-shapes and closes
//! to a grasp of the database under joint impedance, once in free space (the executed joints
//! against the targets) and once on the 60 mm cylinder (the joints where the contacts stop
//! them, and the torques the impedance presses with, beside the paper's Table 1).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use inhand_plot::series::{Mark, Scatter, ScatterSeries, colour};
use inhand_teleop_lwr::code::GraspType;
use inhand_teleop_lwr::hand::{GraspDb, GraspResult, Hand, TABLE1_MNM, close, table1_layout};
use serde::Serialize;

use crate::commands::print_json;

/// The grasps, as named on the command line.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum Grasp {
    Power,
    Pinch,
    Tripod,
}

impl From<Grasp> for GraspType {
    fn from(g: Grasp) -> Self {
        match g {
            Grasp::Power => GraspType::Power,
            Grasp::Pinch => GraspType::Pinch,
            Grasp::Tripod => GraspType::Tripod,
        }
    }
}

#[derive(clap::Args)]
pub struct Args {
    #[arg(long, value_enum)]
    grasp: Grasp,
    /// Pre-shape time, then closing time (s, simulated).
    #[arg(long, default_value_t = 0.5, value_name = "S")]
    preshape_s: f64,
    #[arg(long, default_value_t = 1.0, value_name = "S")]
    close_s: f64,
    #[arg(long)]
    json: bool,
    /// Executed against target joints (SVG or PNG by extension).
    #[arg(long, value_name = "FILE.svg|FILE.png")]
    plot: Option<PathBuf>,
}

const FINGERS: [&str; 5] = ["thumb", "index", "middle", "ring", "little"];
const JOINTS: [&str; 3] = ["aa", "mcp", "pip"];

#[derive(Serialize)]
struct Joint {
    finger: &'static str,
    joint: &'static str,
    target_deg: f64,
    free_deg: f64,
    on_object_deg: f64,
    torque_mnm: f64,
}

#[derive(Serialize)]
struct Report {
    grasp: &'static str,
    preshape_s: f64,
    close_s: f64,
    free_rms_deg: f64,
    contacts: Vec<&'static str>,
    joints: Vec<Joint>,
    /// Rows F/E PIP, F/E MCP, A/A MCP; columns thumb..little (mNm).
    table1_ours_mnm: [[f64; 5]; 3],
    table1_paper_mnm: [[f64; 5]; 3],
    thumb_and_index_mcp_largest: bool,
}

fn report(r: &GraspResult, a: &Args) -> Report {
    let joints = (0..15)
        .map(|i| Joint {
            finger: FINGERS[i / 3],
            joint: JOINTS[i % 3],
            target_deg: r.target[i].to_degrees(),
            free_deg: r.free.joints[i].to_degrees(),
            on_object_deg: r.on_object.joints[i].to_degrees(),
            torque_mnm: r.on_object.torques[i] * 1e3,
        })
        .collect();
    let ours = table1_layout(&r.on_object);
    let mcp = ours[1];
    Report {
        grasp: r.grasp.name(),
        preshape_s: a.preshape_s,
        close_s: a.close_s,
        free_rms_deg: r.free_rms_rad.to_degrees(),
        contacts: (0..5)
            .filter(|&f| r.on_object.contacts[f])
            .map(|f| FINGERS[f])
            .collect(),
        joints,
        table1_ours_mnm: ours,
        table1_paper_mnm: TABLE1_MNM,
        thumb_and_index_mcp_largest: [2, 3, 4]
            .iter()
            .all(|&o| mcp[0] > mcp[o] && mcp[1] > mcp[o]),
    }
}

pub fn run(a: Args) -> Result<()> {
    for (field, v) in [("--preshape-s", a.preshape_s), ("--close-s", a.close_s)] {
        anyhow::ensure!(
            v.is_finite() && (0.0..=10.0).contains(&v),
            "{field} {v}: must be in [0, 10] s"
        );
    }
    let hand = Hand::standard()?;
    let db = GraspDb::standard();
    db.check(hand.kinematics(), hand.settings())?;
    let grasp = GraspType::from(a.grasp);
    let entry = db
        .entry(grasp)
        .with_context(|| format!("no {} grasp in the database", grasp.name()))?;
    let r = close(&hand, entry, a.preshape_s, a.close_s);
    let rep = report(&r, &a);
    if let Some(p) = &a.plot {
        plot(&r, p).with_context(|| format!("--plot {}", p.display()))?;
    }
    if a.json {
        return print_json(&rep);
    }
    outln!(
        "{} grasp: free closing RMS {:.3} deg against the targets; on the cylinder: contacts {}",
        rep.grasp,
        rep.free_rms_deg,
        if rep.contacts.is_empty() {
            "none".to_string()
        } else {
            rep.contacts.join(", ")
        }
    );
    outln!("  joint        target  free    on object  torque (mNm)");
    for j in &rep.joints {
        outln!(
            "  {:6} {:3}  {:6.1}  {:6.1}  {:6.1}     {:7.1}",
            j.finger,
            j.joint,
            j.target_deg,
            j.free_deg,
            j.on_object_deg,
            j.torque_mnm
        );
    }
    outln!("  Table 1 (mNm)  thumb   index  middle    ring  little");
    for (k, row) in ["F/E PIP", "F/E MCP", "A/A MCP"].iter().enumerate() {
        let fmt = |v: &[f64; 5]| {
            v.iter()
                .map(|x| format!("{x:7.1}"))
                .collect::<Vec<_>>()
                .join(" ")
        };
        outln!("  {row} ours   {}", fmt(&rep.table1_ours_mnm[k]));
        outln!("  {row} paper  {}", fmt(&rep.table1_paper_mnm[k]));
    }
    outln!(
        "  thumb and index MCP flexion largest: {}",
        rep.thumb_and_index_mcp_largest
    );
    if let Some(p) = &a.plot {
        outln!("plot: {}", p.display());
    }
    Ok(())
}

fn plot(r: &GraspResult, path: &Path) -> Result<()> {
    let pts = |q: &[f64; 15]| -> Vec<(f64, f64)> {
        (0..15).map(|i| (i as f64, q[i].to_degrees())).collect()
    };
    let fig = Scatter::new(
        &format!(
            "Fig. 3: {} grasp, joints 0-14 (thumb..little x A/A, MCP, PIP)",
            r.grasp.name()
        ),
        "joint",
        "angle (deg)",
        vec![
            ScatterSeries {
                name: "database target".into(),
                points: pts(&r.target),
                mark: Mark::Line,
                colour: colour(0),
            },
            ScatterSeries {
                name: "executed, free space".into(),
                points: pts(&r.free.joints),
                mark: Mark::Dots,
                colour: colour(1),
            },
            ScatterSeries {
                name: "executed, on the cylinder".into(),
                points: pts(&r.on_object.joints),
                mark: Mark::Dots,
                colour: colour(2),
            },
        ],
        false,
    )?;
    inhand_plot::save(&fig, path)?;
    Ok(())
}
