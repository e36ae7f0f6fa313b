//! `inhand teleop lwr run --grasp-trigger handover`: the LWR pipeline and the in-hand system in
//! one time loop (`docs/teleop/trigger.md` section 5): the fingertip cameras on the DLR/HIT hand
//! see the drill a person holds out, the in-hand handover trigger closes the power grasp through
//! the arbiter (armed in REACH), and the summary compares it trial by trial with the operator's
//! power-gesture path.

use std::borrow::Cow;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use inhand_plot::series::{Panel, Series, TimeSeries};
use inhand_scenario::Setup;
use inhand_teleop::runtime::record::msg::Decision as DecisionMsg;
use inhand_teleop_lwr::pipeline::PipelineConfig;
use inhand_teleop_trigger::compare::Comparison;
use inhand_teleop_trigger::lwr::{HandoverTrial, default_run};
use serde::Serialize;

use crate::commands::print_json;
use crate::commands::record::{self, RecordArgs};
use crate::commands::scenario::Accelerator;

/// The in-hand trigger's flags of `teleop lwr run`.
#[derive(clap::Args)]
pub struct TriggerArgs {
    /// Mount the in-hand system on the hand and let its trigger grasp (the LWR's: handover).
    #[arg(long, value_enum, value_name = "TRIGGER")]
    pub grasp_trigger: Option<GraspTrigger>,
    /// A flash image to load the weights from (default: the built-in drill package).
    #[arg(long, requires = "grasp_trigger")]
    pub flash: Option<PathBuf>,
    /// The in-hand FPGA's engine.
    #[arg(long, value_enum, default_value_t = Accelerator::Cycle, requires = "grasp_trigger")]
    pub accelerator: Accelerator,
    /// Trials (seeds seed, seed+1, ...).
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u32).range(1..=100), requires = "grasp_trigger")]
    pub trials: u32,
}

/// `--grasp-trigger`.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum GraspTrigger {
    Catch,
    Handover,
    Pencil,
}

#[derive(Serialize)]
struct JsonReport<'a> {
    grasp_trigger: &'static str,
    accelerator: &'static str,
    weights: &'a str,
    seed: u64,
    comparison: &'a Comparison,
    trials: &'a [HandoverTrial],
}

pub fn run(
    a: &TriggerArgs,
    pipeline: PipelineConfig,
    seed: u64,
    json: bool,
    rec: &RecordArgs,
    plot: Option<&Path>,
) -> Result<()> {
    match a.grasp_trigger {
        Some(GraspTrigger::Handover) => {}
        Some(t) => bail!(
            "--grasp-trigger {}: the LWR pipeline hands a drill over; its trigger is `handover` (a ruler or a pencil has no place in its scene)",
            format!("{t:?}").to_lowercase()
        ),
        None => bail!("--grasp-trigger is required"),
    }
    let (flash, weights) = crate::commands::scenario::flash_image(a.flash.as_deref(), &[])?;
    let mut setup = Setup::new(flash, "drill")?;
    setup.accelerator = a.accelerator.into();
    let mut sinks = rec.open(None)?;
    setup.keep_images = sinks.mcap.is_some();
    let mut run = default_run(pipeline, setup);
    run.keep_steps = sinks.mcap.is_some();
    let mut trials = Vec::with_capacity(a.trials as usize);
    for i in 0..a.trials {
        trials.push(
            run.trial(seed, i)
                .with_context(|| format!("trial {i} (seed {})", seed + i as u64))?,
        );
    }
    if let Some(rec) = sinks.mcap.as_mut() {
        let mut c = record::scenario::Channels::new(rec)?;
        let mut arbiter = rec.channel("/hand/arbiter", &[])?;
        let mut offset_s = 0.0;
        for t in &trials {
            record::scenario::trial(rec, &mut c, &t.inhand, (offset_s + run.inhand_from_s) * 1e6)?;
            for d in &t.decisions {
                let msg = DecisionMsg {
                    label: Cow::Owned(format!("{:?}", d.command)),
                    reason: Cow::Owned(format!(
                        "{:?}{}",
                        d.reason,
                        d.age_ms
                            .map_or(String::new(), |a| format!(", data age {a:.1} ms"))
                    )),
                };
                rec.log(
                    &mut arbiter,
                    record::seconds(offset_s + d.t_us * 1e-6),
                    &msg,
                )?;
            }
            offset_s += t.ticks.last().map_or(0.0, |k| k.robot.t_s) + 1.0;
        }
    }
    sinks.finish()?;
    let comparison = Comparison::of(trials.iter().map(|t| t.times).collect());
    if let Some(p) = plot {
        draw(&comparison, p).with_context(|| format!("--plot {}", p.display()))?;
    }
    let accelerator = match a.accelerator {
        Accelerator::Cycle => "cycle",
        Accelerator::Estimate => "estimate",
    };
    if json {
        return print_json(&JsonReport {
            grasp_trigger: "handover",
            accelerator,
            weights: &weights,
            seed,
            comparison: &comparison,
            trials: &trials,
        });
    }
    outln!(
        "LWR handover with the in-hand trigger: weights {weights}, accelerator {accelerator}, seeds {}..{}",
        seed,
        seed + a.trials as u64 - 1
    );
    outln!(
        "times from the drill within reach; operator = reaction {:.0} ms + the gesture path's recognition measured in the run",
        run.reaction_s * 1e3
    );
    out!("{}", comparison.table());
    Ok(())
}

/// The grasp times of each trial from the drill within reach: the in-hand trigger's and the
/// operator's gesture path's.
fn draw(c: &Comparison, path: &Path) -> Result<()> {
    let series =
        |name: &str, f: fn(&inhand_teleop_trigger::compare::Trial) -> Option<f64>| Series {
            name: name.into(),
            points: c
                .trials
                .iter()
                .filter_map(|t| f(t).map(|ms| (f64::from(t.trial), ms)))
                .collect(),
        };
    let fig = TimeSeries::new(
        "LWR handover: grasp command after the drill came within reach",
        "trial",
        vec![Panel {
            title: "in-hand trigger against the operator's power gesture".into(),
            y_desc: "ms after the event".into(),
            series: vec![
                series("in-hand trigger", |t| t.trigger_after_event_ms()),
                series("operator gesture path", |t| t.operator_after_event_ms()),
            ],
        }],
    )?;
    inhand_plot::save(&fig, path)?;
    Ok(())
}
