//! `inhand teleop highspeed step`: 0.8 rad step responses of the simulated hand's joints through
//! the 1 kHz PD controller, the time to stay within +-10 % against the paper's Table 3, and the
//! Fig. 14 plot with the band (`docs/teleop/highspeed.md` sections 6 and 7).

use std::path::{Path, PathBuf};

use anyhow::{Result, bail};
use inhand_plot::series::{Panel, Series, TimeSeries};
use inhand_teleop_highspeed::controller::{
    ControllerSpec, StepResponse, ZETA, omega_n, step_response,
};
use inhand_teleop_highspeed::plant::{Joint, PERIOD_S, PlantConfig};
use serde::Serialize;

/// Ticks simulated per step (150 ms).
const TICKS: usize = 150;

#[derive(clap::Args)]
pub struct Args {
    /// The joint (middle_root, middle_tip, left_thumb_root, left_thumb_tip,
    /// left_thumb_rotation, right_thumb_root, right_thumb_tip, right_thumb_rotation,
    /// wrist_flexion, wrist_rotation) or `all`.
    #[arg(long, value_name = "NAME", default_value = "all")]
    pub joint: String,
    /// Step from 0 to this angle, rad (the paper's Fig. 14: 0.8).
    #[arg(long, default_value_t = 0.8)]
    pub amplitude: f64,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
    /// Write the step responses with their +-10 % bands (SVG or PNG by extension).
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
}

#[derive(Serialize)]
struct Row {
    joint: &'static str,
    t10_ms: Option<f64>,
    paper_t10_ms: Option<f64>,
    peak_rad: f64,
    omega_n: f64,
    zeta: f64,
    kp: f64,
    kd: f64,
    torque_saturated: u64,
}

#[derive(Serialize)]
struct Report {
    amplitude_rad: f64,
    band: f64,
    joints: Vec<Row>,
}

/// Fig. 14: step responses with their +-10 % bands (SVG or PNG by extension).
pub fn plot(responses: &[StepResponse], path: &Path) -> Result<()> {
    let t = |k: usize| k as f64 * PERIOD_S * 1e3;
    let line = |name: &str, v: f64, n: usize| Series {
        name: name.into(),
        points: vec![(0.0, v), (t(n - 1), v)],
    };
    let panels = responses
        .iter()
        .map(|r| {
            let n = r.theta.len();
            let step = r.target_rad - r.start_rad;
            Panel {
                title: r.joint.name().into(),
                y_desc: "rad".into(),
                series: vec![
                    Series {
                        name: "joint angle".into(),
                        points: r
                            .theta
                            .iter()
                            .enumerate()
                            .map(|(k, v)| (t(k), *v))
                            .collect(),
                    },
                    line("reference", r.target_rad, n),
                    line("+10 %", r.target_rad + 0.1 * step.abs(), n),
                    line("-10 %", r.target_rad - 0.1 * step.abs(), n),
                ],
            }
        })
        .collect();
    let fig = TimeSeries::new(
        "Step responses, 1 kHz PD (Table 3, Fig. 14)",
        "time from the step (ms)",
        panels,
    )?;
    inhand_plot::save(&fig, path)?;
    Ok(())
}

pub fn run(a: Args) -> Result<()> {
    let joints: Vec<Joint> = if a.joint == "all" {
        Joint::ALL.to_vec()
    } else {
        match Joint::from_name(&a.joint) {
            Some(j) => vec![j],
            None => bail!(
                "--joint {}: unknown joint (known: all, {})",
                a.joint,
                Joint::ALL.map(Joint::name).join(", ")
            ),
        }
    };
    let plant = PlantConfig::default();
    let spec = ControllerSpec::for_plant(&plant);
    let mut responses = Vec::new();
    for j in &joints {
        let p = plant.joint(*j);
        if !(a.amplitude.is_finite() && a.amplitude >= p.lower && a.amplitude <= p.upper) {
            bail!(
                "--amplitude {}: outside {}'s limits [{}, {}] rad",
                a.amplitude,
                j.name(),
                p.lower,
                p.upper
            );
        }
        responses.push(step_response(&plant, &spec, *j, 0.0, a.amplitude, TICKS)?);
    }
    if let Some(p) = &a.plot {
        plot(&responses, p)?;
    }
    let rows: Vec<Row> = responses
        .iter()
        .map(|r| {
            let g = spec.gains[r.joint.index()];
            Row {
                joint: r.joint.name(),
                t10_ms: r.t10_ms,
                paper_t10_ms: r.joint.paper_t10_ms(),
                peak_rad: r.peak_rad,
                omega_n: omega_n(r.joint),
                zeta: ZETA,
                kp: g.kp,
                kd: g.kd,
                torque_saturated: r.torque_saturated,
            }
        })
        .collect();
    if a.json {
        let report = Report {
            amplitude_rad: a.amplitude,
            band: 0.1,
            joints: rows,
        };
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    println!(
        "highspeed step: 0 -> {} rad, time to stay within +-10 % (1 kHz PD, one-sample delay)",
        a.amplitude
    );
    println!(
        "  {:<22} {:>8} {:>8} {:>10} {:>7}",
        "joint", "ours ms", "paper ms", "peak rad", "omega_n"
    );
    let ms = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.0}"));
    for r in &rows {
        println!(
            "  {:<22} {:>8} {:>8} {:>10.3} {:>7.0}",
            r.joint,
            ms(r.t10_ms),
            ms(r.paper_t10_ms),
            r.peak_rad,
            r.omega_n
        );
    }
    Ok(())
}
