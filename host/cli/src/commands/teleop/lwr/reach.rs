//! `inhand teleop lwr reach`: the robot side of the arm-and-hand paper's Fig. 5/6
//! (`docs/teleop/lwr.md` sections 7.6 and 8): a scripted operator (index flexed for quadrant
//! 1, a 0.2 m planar wrist move along the camera's x axis, then the grasp's code and the
//! release) through the command logic, T2CMD over loopback UDP (optionally with loss,
//! duplicates, reordering and delay), the mapping, the geometric IK, the interpolator and the
//! FRI-like loop into the simulated LWR; the flange against the mapped wrist after removing the
//! best constant lag.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use inhand_plot::series::{Panel, Series, TimeSeries};
use inhand_teleop::transport::fault::{FaultConfig, FaultyLink};
use inhand_teleop::transport::udp::{DatagramLimit, UdpSender};
use inhand_teleop_lwr::robot_pc::{RobotPcConfig, ScriptedRun, run_scripted};
use inhand_teleop_lwr::t2cmd::T2CMD_LEN;
use serde::Serialize;

use super::hand::Grasp;
use crate::commands::print_json;

#[derive(clap::Args)]
pub struct Args {
    #[arg(long, value_enum, default_value = "power")]
    grasp: Grasp,
    /// Probability of each of loss, duplication, reordering and delay (up to 30 ms) of a
    /// T2CMD datagram.
    #[arg(long, default_value_t = 0.0, value_name = "P")]
    faults: f32,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    #[arg(long)]
    json: bool,
    /// The flange and the mapped wrist over time (SVG or PNG by extension).
    #[arg(long, value_name = "FILE.svg|FILE.png")]
    plot: Option<PathBuf>,
}

#[derive(Serialize)]
struct Report {
    grasp: Option<&'static str>,
    ee_rms_mm: Option<f64>,
    ee_max_mm: Option<f64>,
    lag_ms: Option<f64>,
    targets: u64,
    ik_saturated: u64,
    ik_refused: u64,
    t2_accepted: u64,
    t2_stale: u64,
    t2_duplicate: u64,
    fri_cycles: u64,
    fri_misses: u64,
    fri_velocity_faults: u64,
}

pub fn run(a: Args) -> Result<()> {
    anyhow::ensure!(
        (0.0..=0.5).contains(&a.faults),
        "--faults {}: must be in [0, 0.5]",
        a.faults
    );
    let spec = super::t2_faults(a.seed, a.faults);
    let faults = FaultConfig::new(spec)?;
    let r: ScriptedRun = run_scripted(
        a.grasp.into(),
        RobotPcConfig::default(),
        |addr| {
            Ok(FaultyLink::new(
                faults,
                UdpSender::new(addr, DatagramLimit::new(T2CMD_LEN)?)?,
            ))
        },
        |l| l.sink().stats().sent,
    )?;
    let rep = Report {
        grasp: r.grasp.map(|g| g.name()),
        ee_rms_mm: r.tracking.map(|t| t.rms_m * 1e3),
        ee_max_mm: r.tracking.map(|t| t.max_m * 1e3),
        lag_ms: r.tracking.map(|t| t.lag_s * 1e3),
        targets: r.stats.targets,
        ik_saturated: r.stats.saturated,
        ik_refused: r.stats.refused,
        t2_accepted: r.t2.accepted,
        t2_stale: r.t2.stale,
        t2_duplicate: r.t2.duplicate,
        fri_cycles: r.fri.cycles,
        fri_misses: r.fri.misses,
        fri_velocity_faults: r.fri.velocity_faults,
    };
    if let Some(p) = &a.plot {
        plot(&r, p).with_context(|| format!("--plot {}", p.display()))?;
    }
    if a.json {
        return print_json(&rep);
    }
    let mm = |v: Option<f64>| v.map_or("n/a".to_string(), |x| format!("{x:.2}"));
    outln!(
        "grasp {}; end effector RMS {} mm (max {} mm) after removing a {} ms lag",
        rep.grasp.unwrap_or("none"),
        mm(rep.ee_rms_mm),
        mm(rep.ee_max_mm),
        mm(rep.lag_ms)
    );
    outln!(
        "  {} targets ({} saturated, {} refused); T2CMD accepted {}, stale {}, duplicate {}; FRI {} cycles, {} missed, {} velocity faults",
        rep.targets,
        rep.ik_saturated,
        rep.ik_refused,
        rep.t2_accepted,
        rep.t2_stale,
        rep.t2_duplicate,
        rep.fri_cycles,
        rep.fri_misses,
        rep.fri_velocity_faults
    );
    if let Some(p) = &a.plot {
        outln!("plot: {}", p.display());
    }
    Ok(())
}

fn plot(r: &ScriptedRun, path: &Path) -> Result<()> {
    let axis = |k: usize, name: &str| Panel {
        title: format!("{name} (base frame)"),
        y_desc: "m".into(),
        series: vec![
            Series {
                name: "mapped wrist (Fig. 5)".into(),
                points: r
                    .outputs
                    .iter()
                    .filter_map(|o| o.target_m.map(|p| (o.t_s, p[k])))
                    .collect(),
            },
            Series {
                name: "flange (Fig. 6)".into(),
                points: r.outputs.iter().map(|o| (o.t_s, o.flange_m[k])).collect(),
            },
        ],
    };
    let fig = TimeSeries::new(
        "Fig. 5/6: scaled wrist and robot end effector",
        "time (s)",
        vec![axis(0, "x"), axis(1, "y"), axis(2, "z")],
    )?;
    inhand_plot::save(&fig, path)?;
    Ok(())
}
