//! `inhand teleop go1 mission`: the quadruped-with-arm paper's pick-and-place (Table 4) on the
//! simulated clock, `inhand_teleop_go1::mission` (`docs/teleop/go1.md`, section 8).

use std::path::PathBuf;

use anyhow::Result;
use inhand_plot::series::{Panel, Series, TimeSeries};
use inhand_teleop_go1::mission::{Course, Mission, MissionReport, OperatorModel};
use serde::Serialize;

#[derive(clap::Args)]
pub struct Args {
    /// Number of trials (the paper ran 15).
    #[arg(long, default_value_t = 15, value_parser = clap::value_parser!(u32).range(1..=1000))]
    pub trials: u32,
    /// Seed of the operator model.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Print `{"trials": [...], "summary": {...}}`.
    #[arg(long)]
    pub json: bool,
    /// Per-trial time and success (SVG or PNG).
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
}

#[derive(Serialize)]
struct Row<'a> {
    trial: u32,
    success: bool,
    time_s: f64,
    failure: Option<&'a str>,
}

pub fn run(a: Args) -> Result<()> {
    let r = Mission::new(OperatorModel::default(), Course::default())?.run(a.trials, a.seed)?;
    if a.json {
        let rows: Vec<Row> = r
            .trials
            .iter()
            .map(|t| Row {
                trial: t.trial,
                success: t.success,
                time_s: t.time_s,
                failure: t.failure.as_deref(),
            })
            .collect();
        let v = serde_json::json!({
            "trials": rows,
            "summary": r.summary,
            "operator": r.operator,
            "course": r.course,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "go1 mission (Table 4): trial, result, time; gestures recognised, mean recognition \
             time, repeats, other gestures fired"
        );
        for t in &r.trials {
            println!(
                "  {:3}  {:<24} {:6.1} s   {:2} gestures, {} s, {} repeated, {} other",
                t.trial,
                t.failure.as_deref().unwrap_or("completed"),
                t.time_s,
                t.recognised,
                t.mean_recognition_s
                    .map_or_else(|| "-".to_string(), |m| format!("{m:.2}")),
                t.repeats,
                t.false_events
            );
        }
        let s = &r.summary;
        println!(
            "  completed {} of {} (paper {} of {}); mean time {} (paper {:.2} s)",
            s.completed,
            s.trials,
            s.paper_completed,
            s.paper_trials,
            s.mean_time_s
                .map_or_else(|| "-".to_string(), |m| format!("{m:.2} s")),
            s.paper_mean_time_s
        );
        println!(
            "  the shipped GRU recognised {} gestures, mean {} from the start of the hand's \
             transition; {} repeated after {:.1} s, {} events of another gesture",
            s.recognised,
            s.mean_recognition_s
                .map_or_else(|| "-".to_string(), |m| format!("{m:.2} s")),
            s.repeats,
            r.operator.give_up_s,
            s.false_events
        );
    }
    if let Some(p) = &a.plot {
        plot(&r, p)?;
    }
    Ok(())
}

fn plot(r: &MissionReport, path: &std::path::Path) -> Result<()> {
    let pts = |ok: bool| -> Vec<(f64, f64)> {
        r.trials
            .iter()
            .filter(|t| t.success == ok)
            .map(|t| (f64::from(t.trial), t.time_s))
            .collect()
    };
    let mut series = vec![
        Series {
            name: "completed".into(),
            points: pts(true),
        },
        Series {
            name: "failed".into(),
            points: pts(false),
        },
    ];
    if let Some(m) = r.summary.mean_time_s {
        series.push(Series {
            name: "mean (ours)".into(),
            points: vec![(1.0, m), (f64::from(r.summary.trials), m)],
        });
    }
    series.push(Series {
        name: "mean (paper, 57.69 s)".into(),
        points: vec![
            (1.0, r.summary.paper_mean_time_s),
            (f64::from(r.summary.trials), r.summary.paper_mean_time_s),
        ],
    });
    let panels = vec![Panel {
        title: "trial time".into(),
        y_desc: "time (s)".into(),
        series: series
            .into_iter()
            .filter(|s| !s.points.is_empty())
            .collect(),
    }];
    let fig = TimeSeries::new("Go1 with arm: mission trials (Table 4)", "trial", panels)?;
    inhand_plot::save(&fig, path)?;
    Ok(())
}
