//! `inhand demo [--quick] [--out DIR] [--jobs N]`: the whole toolchain in one folder. It runs
//! the accelerator cycle by cycle (the main job), the Fast Reactive Grasping paper's three
//! experiments on the modelled hand, and the four teleoperation pipelines, each as the same
//! `inhand` command a user would type (so every run in the folder can be repeated by hand),
//! at most `--jobs` at a time. Each run leaves its JSON report, its plot, its MCAP recording
//! (Foxglove, the `mcap` Python package) and its log in `DIR`; the summary table sets the
//! headline figure of each run beside its paper's, and `DIR/index.html` shows them all.
//!
//! A run that fails does not stop the others: its row says so and names its log, and the
//! command fails at the end. The folder is checked for writing before any run starts.

use std::ffi::OsString;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};

use super::{ensure_dir, print_json};

#[derive(clap::Args)]
pub struct Args {
    /// Short runs (fewer trials, frames and seconds): under a minute on 2 cores.
    #[arg(long)]
    quick: bool,
    /// The folder for the reports, plots, recordings, logs and index.html.
    #[arg(long, default_value = "demo")]
    out: PathBuf,
    /// Runs at once (default: the machine's cores).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=64))]
    jobs: Option<u32>,
    /// Print the summary as JSON instead of a table.
    #[arg(long)]
    json: bool,
}

/// One run of the demo: an `inhand` command line and what its JSON report's headline is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
enum Demo {
    /// `simulate`: one inference cycle by cycle on the modelled accelerator.
    Simulate,
    /// `estimate`: the event-level model's per-layer timeline.
    Estimate,
    /// `scenario catch`: the falling ruler.
    Catch,
    /// `scenario handover`: the drill handed over by a person.
    Handover,
    /// `scenario pencil`: the pencil pinched out of a cup during an arm sweep.
    Pencil,
    /// `teleop lwr run`: the RGB-D marker arm-and-hand pipeline.
    Lwr(LwrTask),
    /// `teleop lwr run --grasp-trigger handover`: the in-hand trigger on the LWR's hand.
    LwrHandover,
    /// `teleop highspeed run`: the 1 kHz high-speed hand.
    Highspeed(HsSequence),
    /// `teleop go1 run`: the quadruped with its arm, on the default script.
    Go1,
    /// `teleop go1 mission`: the pick-and-place mission of the go1 paper's Table 4.
    Go1Mission,
    /// `teleop uhand run`: the webcam-to-uHand pipeline.
    Uhand,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
enum LwrTask {
    Power,
    Pinch,
    Tripod,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
enum HsSequence {
    Power,
    Precision,
    OpenClose,
}

impl LwrTask {
    fn name(self) -> &'static str {
        match self {
            LwrTask::Power => "power",
            LwrTask::Pinch => "pinch",
            LwrTask::Tripod => "tripod",
        }
    }
}

impl HsSequence {
    fn name(self) -> &'static str {
        match self {
            HsSequence::Power => "power",
            HsSequence::Precision => "precision",
            HsSequence::OpenClose => "open-close",
        }
    }
}

/// The headline of a run: ours beside the paper's.
#[derive(Clone, Debug, Serialize)]
struct Headline {
    ours: String,
    paper: String,
}

impl Demo {
    /// The runs, longest first (so that `--jobs` packs them well).
    fn plan(quick: bool) -> Vec<Demo> {
        let mut runs = vec![Demo::LwrHandover, Demo::Lwr(LwrTask::Power)];
        if !quick {
            runs.extend([Demo::Lwr(LwrTask::Pinch), Demo::Lwr(LwrTask::Tripod)]);
        }
        runs.extend([
            Demo::Go1,
            Demo::Go1Mission,
            Demo::Highspeed(HsSequence::Power),
        ]);
        if !quick {
            runs.extend([
                Demo::Highspeed(HsSequence::Precision),
                Demo::Highspeed(HsSequence::OpenClose),
            ]);
        }
        runs.extend([
            Demo::Handover,
            Demo::Catch,
            Demo::Pencil,
            Demo::Uhand,
            Demo::Simulate,
            Demo::Estimate,
        ]);
        runs
    }

    /// The file stem of the run's outputs.
    fn name(self) -> String {
        match self {
            Demo::Simulate => "simulate".into(),
            Demo::Estimate => "estimate".into(),
            Demo::Catch => "scenario-catch".into(),
            Demo::Handover => "scenario-handover".into(),
            Demo::Pencil => "scenario-pencil".into(),
            Demo::Lwr(t) => format!("lwr-{}", t.name()),
            Demo::LwrHandover => "lwr-handover-trigger".into(),
            Demo::Highspeed(s) => format!("highspeed-{}", s.name()),
            Demo::Go1 => "go1".into(),
            Demo::Go1Mission => "go1-mission".into(),
            Demo::Uhand => "uhand".into(),
        }
    }

    fn title(self) -> String {
        match self {
            Demo::Simulate => {
                "Accelerator, cycle by cycle (Fast Reactive Grasping, Table I)".into()
            }
            Demo::Estimate => "Accelerator, event-level estimate: per-layer timeline".into(),
            Demo::Catch => "Ruler catch (Fast Reactive Grasping, Sec. IV-B, Fig. 7)".into(),
            Demo::Handover => "Drill handover (Fast Reactive Grasping, Sec. IV-B)".into(),
            Demo::Pencil => "Pencil from a cup (Fast Reactive Grasping, Sec. IV-B, Fig. 8)".into(),
            Demo::Lwr(t) => format!(
                "RGB-D markers to KUKA LWR and DLR/HIT hand, {} grasp (Figs. 4-6)",
                t.name()
            ),
            Demo::LwrHandover => {
                "In-hand trigger on the LWR's hand: drill handover against the operator's power gesture"
                    .into()
            }
            Demo::Highspeed(s) => format!(
                "1 kHz high-speed hand, {} sequence (Exp. 1-B, Figs. 9, 14, 15)",
                s.name()
            ),
            Demo::Go1 => "Go1 with myCobot arm, default script (states, gestures, arm)".into(),
            Demo::Go1Mission => "Go1 pick-and-place mission (Table 4)".into(),
            Demo::Uhand => "Webcam to uHand (delay, Sec. 6)".into(),
        }
    }

    /// The subcommand and its flags; `plot` and `record` are the output files.
    fn args(self, quick: bool, plot: &Path, record: &Path) -> Vec<OsString> {
        let trials =
            |paper: u32, quick_trials: u32| if quick { quick_trials } else { paper }.to_string();
        let words: Vec<String> = match self {
            Demo::Simulate => vec!["simulate".into()],
            Demo::Estimate => vec!["estimate".into()],
            Demo::Catch => vec![
                "scenario".into(),
                "catch".into(),
                "--trials".into(),
                trials(13, 3),
            ],
            Demo::Handover => vec![
                "scenario".into(),
                "handover".into(),
                "--trials".into(),
                trials(10, 2),
            ],
            Demo::Pencil => vec![
                "scenario".into(),
                "pencil".into(),
                "--trials".into(),
                "1".into(),
            ],
            Demo::Lwr(t) => ["teleop", "lwr", "run", "--scenario", t.name()]
                .map(String::from)
                .into(),
            Demo::LwrHandover => {
                let mut w: Vec<String> = [
                    "teleop",
                    "lwr",
                    "run",
                    "--scenario",
                    "power",
                    "--grasp-trigger",
                    "handover",
                    "--trials",
                ]
                .map(String::from)
                .into();
                w.push(trials(10, 1));
                if quick {
                    // The event-level engine: the same decisions, half the time.
                    w.extend(["--accelerator".into(), "estimate".into()]);
                }
                w
            }
            Demo::Highspeed(s) => ["teleop", "highspeed", "run", "--sequence", s.name()]
                .map(String::from)
                .into(),
            Demo::Go1 => ["teleop", "go1", "run"].map(String::from).into(),
            Demo::Go1Mission => vec![
                "teleop".into(),
                "go1".into(),
                "mission".into(),
                "--trials".into(),
                trials(15, 2),
            ],
            Demo::Uhand => ["teleop", "uhand", "run"].map(String::from).into(),
        };
        let mut a: Vec<OsString> = words.into_iter().map(OsString::from).collect();
        a.push("--json".into());
        if self.plots() {
            a.extend(["--plot".into(), plot.into()]);
        }
        if self.records() {
            a.extend(["--record".into(), record.into()]);
        }
        a
    }

    fn plots(self) -> bool {
        self != Demo::Simulate
    }

    fn records(self) -> bool {
        !matches!(self, Demo::Simulate | Demo::Estimate | Demo::Go1Mission)
    }

    /// Figures a run draws beside its `--plot` file (`NAME_SUFFIX.svg`).
    fn extra_plots(self) -> &'static [&'static str] {
        match self {
            Demo::Highspeed(_) => &["fig14", "fig15"],
            _ => &[],
        }
    }

    /// The headline of the run's JSON report.
    fn headline(self, json: &[u8]) -> Result<Headline> {
        let pct = |x: f64| format!("{:.1} %", 100.0 * x);
        let ms = |x: Option<f64>| x.map_or("-".into(), |v| format!("{v:.0} ms"));
        Ok(match self {
            Demo::Simulate => {
                let r: SimulateJson = serde_json::from_slice(json)?;
                Headline {
                    ours: format!(
                        "{} cycles, {:.3} ms, {:.2} GOPS, {:.3} mJ; bit-exact with the golden model: {}",
                        r.total.cycles,
                        r.total.ms,
                        r.total.gops,
                        r.total.energy_mj,
                        r.bit_exact_with_golden
                    ),
                    paper: "5.46 ms per inference (Table I)".into(),
                }
            }
            Demo::Estimate => {
                let r: EstimateJson = serde_json::from_slice(json)?;
                Headline {
                    ours: format!(
                        "{} cycles ({} stalled), {:.3} ms, {:.2} GOPS, {:.3} mJ",
                        r.total.cycles,
                        r.total.stall_cycles,
                        r.total.ms,
                        r.total.gops,
                        r.total.energy_mj
                    ),
                    paper: "5.46 ms, 16 % of it IO (Table I)".into(),
                }
            }
            Demo::Catch => {
                let r: ScenarioJson<CatchJson> = serde_json::from_slice(json)?;
                let s = r.report.summary;
                Headline {
                    ours: format!(
                        "caught {}/{}, median response {}",
                        s.caught,
                        s.trials,
                        ms(s.median_ms)
                    ),
                    paper: format!(
                        "caught {}/{}, median {:.0} ms (humans {:.0}-{:.0} ms)",
                        s.paper.caught,
                        s.paper.trials,
                        s.paper.median_ms,
                        s.paper.humans_ms[0],
                        s.paper.humans_ms[1]
                    ),
                }
            }
            Demo::Handover => {
                let r: ScenarioJson<HandoverJson> = serde_json::from_slice(json)?;
                Headline {
                    ours: format!(
                        "{}/{} handovers taken",
                        r.report.successes,
                        r.report.trials.len()
                    ),
                    paper: format!(
                        "{}/{}",
                        r.report.paper_successes[0], r.report.paper_successes[1]
                    ),
                }
            }
            Demo::Pencil => {
                let r: ScenarioJson<PencilJson> = serde_json::from_slice(json)?;
                Headline {
                    ours: format!(
                        "{}/{} pencils pinched",
                        r.report.successes,
                        r.report.trials.len()
                    ),
                    paper: "1/1 (one sweep)".into(),
                }
            }
            Demo::Lwr(_) => {
                let r: LwrJson = serde_json::from_slice(json)?;
                let markers = r.markers.map_or("no markers scored".into(), |m| {
                    format!(
                        "{} of marker frames under 5 mm (p99 {:.1} mm, {} id switches)",
                        pct(m.under_5mm),
                        m.p99_mm,
                        m.id_switches
                    )
                });
                Headline {
                    ours: format!(
                        "{markers}; grasp {} ({}); EE RMS {}",
                        r.grasp.as_deref().unwrap_or("none"),
                        if r.grasp_right { "right" } else { "WRONG" },
                        r.ee_rms_mm.map_or("-".into(), |v| format!("{v:.2} mm"))
                    ),
                    paper: "marker error always < 5 mm (Fig. 4); the right grasp".into(),
                }
            }
            Demo::LwrHandover => {
                let r: TriggerJson = serde_json::from_slice(json)?;
                let c = r.comparison;
                let median =
                    |d: Option<Median>| d.map_or("-".into(), |d| format!("{:.0} ms", d.median));
                Headline {
                    ours: format!(
                        "grasped {}/{}, the trigger first in {}; from the drill within reach: trigger {}, operator {} (median advantage {})",
                        c.grasped,
                        c.trials.len(),
                        c.trigger_first,
                        median(c.trigger),
                        median(c.operator),
                        ms(c.median_advantage_ms)
                    ),
                    paper: "target: >= 9 of 10 grasped, >= 200 ms before the operator's gesture"
                        .into(),
                }
            }
            Demo::Highspeed(_) => {
                let r: HsJson = serde_json::from_slice(json)?;
                let frame = |f: Option<u64>| f.map_or("-".into(), |v| v.to_string());
                Headline {
                    ours: format!(
                        "{}: judged at frame {}, released at {}; {} cross-class; exposure to joints in band {:.0} ms ({:.0} ms debounce)",
                        r.decisions.grasp.as_deref().unwrap_or("no grasp"),
                        frame(r.decisions.judged),
                        frame(r.decisions.judged_release),
                        r.decisions.cross_class,
                        r.budget.total_ms,
                        r.budget.debounce_ms
                    ),
                    paper: match r.targets.detect_frame {
                        Some(f) => format!(
                            "judged at frame {f}, released near {}; 40 ms without debounce",
                            r.targets.release_frame
                        ),
                        None => "no grasp; 40 ms without debounce".into(),
                    },
                }
            }
            Demo::Go1 => {
                let r: Go1Json = serde_json::from_slice(json)?;
                Headline {
                    ours: format!(
                        "{} frames in {:.1} s, {} gesture events, {} state changes; {} HighCmd sent, Go1 {}",
                        r.frames,
                        r.seconds,
                        r.stats.events,
                        r.stats.transitions,
                        r.stats.highcmd_sent,
                        r.go1_health
                    ),
                    paper: "(the mission below is the paper's comparison)".into(),
                }
            }
            Demo::Go1Mission => {
                let r: MissionJson = serde_json::from_slice(json)?;
                let s = r.summary;
                Headline {
                    ours: format!(
                        "{}/{} completed, mean {:.1} s",
                        s.completed, s.trials, s.mean_time_s
                    ),
                    paper: format!(
                        "{}/{} completed, mean {:.2} s",
                        s.paper_completed, s.paper_trials, s.paper_mean_time_s
                    ),
                }
            }
            Demo::Uhand => {
                let r: UhandJson = serde_json::from_slice(json)?;
                Headline {
                    ours: format!(
                        "added delay median {:.0} ms, p99 {:.0} ms over {} motions",
                        r.latency_ms.median, r.latency_ms.p99, r.latency_ms.transitions
                    ),
                    paper: "overall delay under 0.3 s (Sec. 6)".into(),
                }
            }
        })
    }
}

// The parts of the runs' JSON reports the headlines read.

#[derive(Deserialize)]
struct SimulateJson {
    bit_exact_with_golden: bool,
    total: SimulateTotal,
}

#[derive(Deserialize)]
struct SimulateTotal {
    cycles: u64,
    ms: f64,
    gops: f64,
    energy_mj: f64,
}

#[derive(Deserialize)]
struct EstimateJson {
    total: EstimateTotal,
}

#[derive(Deserialize)]
struct EstimateTotal {
    cycles: u64,
    stall_cycles: u64,
    ms: f64,
    gops: f64,
    energy_mj: f64,
}

#[derive(Deserialize)]
struct ScenarioJson<R> {
    report: R,
}

#[derive(Deserialize)]
struct CatchJson {
    summary: CatchSummaryJson,
}

#[derive(Deserialize)]
struct CatchSummaryJson {
    trials: u32,
    caught: u32,
    median_ms: Option<f64>,
    paper: PaperCatchJson,
}

#[derive(Deserialize)]
struct PaperCatchJson {
    median_ms: f64,
    trials: u32,
    caught: u32,
    humans_ms: [f64; 2],
}

#[derive(Deserialize)]
struct HandoverJson {
    trials: Vec<serde::de::IgnoredAny>,
    successes: u32,
    paper_successes: [u32; 2],
}

#[derive(Deserialize)]
struct PencilJson {
    trials: Vec<serde::de::IgnoredAny>,
    successes: u32,
}

#[derive(Deserialize)]
struct LwrJson {
    markers: Option<LwrMarkers>,
    grasp: Option<String>,
    grasp_right: bool,
    ee_rms_mm: Option<f64>,
}

#[derive(Deserialize)]
struct LwrMarkers {
    under_5mm: f64,
    p99_mm: f64,
    id_switches: u64,
}

#[derive(Deserialize)]
struct TriggerJson {
    comparison: ComparisonJson,
}

#[derive(Deserialize)]
struct ComparisonJson {
    trials: Vec<serde::de::IgnoredAny>,
    grasped: u32,
    trigger_first: u32,
    trigger: Option<Median>,
    operator: Option<Median>,
    median_advantage_ms: Option<f64>,
}

#[derive(Clone, Copy, Deserialize)]
struct Median {
    median: f64,
}

#[derive(Deserialize)]
struct HsJson {
    decisions: HsDecisions,
    budget: HsBudget,
    targets: HsTargets,
}

#[derive(Deserialize)]
struct HsDecisions {
    grasp: Option<String>,
    judged: Option<u64>,
    judged_release: Option<u64>,
    cross_class: u64,
}

#[derive(Deserialize)]
struct HsBudget {
    total_ms: f64,
    debounce_ms: f64,
}

#[derive(Deserialize)]
struct HsTargets {
    detect_frame: Option<u64>,
    release_frame: u64,
}

#[derive(Deserialize)]
struct Go1Json {
    frames: u64,
    seconds: f64,
    stats: Go1Stats,
    go1_health: String,
}

#[derive(Deserialize)]
struct Go1Stats {
    events: u64,
    transitions: u64,
    highcmd_sent: u64,
}

#[derive(Deserialize)]
struct MissionJson {
    summary: MissionSummary,
}

#[derive(Deserialize)]
struct MissionSummary {
    trials: u32,
    completed: u32,
    mean_time_s: f64,
    paper_trials: u32,
    paper_completed: u32,
    paper_mean_time_s: f64,
}

#[derive(Deserialize)]
struct UhandJson {
    latency_ms: UhandLatency,
}

#[derive(Deserialize)]
struct UhandLatency {
    median: f64,
    p99: f64,
    transitions: u64,
}

/// The files of one run, relative to the demo folder.
#[derive(Clone, Debug, Serialize)]
struct Files {
    json: Option<String>,
    log: String,
    plots: Vec<String>,
    record: Option<String>,
}

/// What became of one run.
#[derive(Clone, Debug, Serialize)]
struct Row {
    run: Demo,
    name: String,
    title: String,
    /// The command line, as a user would type it.
    command: String,
    seconds: f64,
    /// Why the run failed (`None`: it succeeded).
    error: Option<String>,
    headline: Option<Headline>,
    files: Files,
}

/// What `--json` prints and `summary.json` holds.
#[derive(Serialize)]
struct Summary<'a> {
    quick: bool,
    jobs: usize,
    seconds: f64,
    runs: &'a [Row],
}

pub fn run(a: Args) -> Result<()> {
    let dir = a.out.as_path();
    ensure_dir(&dir.join("logs"))?;
    // Fail before any run starts if the folder cannot be written.
    let probe = dir.join("summary.json");
    inhand_fsio::write_atomic(&probe, |w| w.write_all(b"{}\n"))
        .with_context(|| format!("--out {}: the folder cannot be written", dir.display()))?;
    let exe = std::env::current_exe().context("finding the inhand binary to run the demo with")?;
    let plan = Demo::plan(a.quick);
    let jobs = a
        .jobs
        .map_or_else(
            || std::thread::available_parallelism().map_or(1, |n| n.get()),
            |j| j as usize,
        )
        .min(plan.len());
    let bar = ProgressBar::new(plan.len() as u64);
    if a.json {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    bar.set_style(
        ProgressStyle::with_template("demo [{bar:30}] {pos}/{len} runs {elapsed_precise} {msg}")
            .expect("static template")
            .progress_chars("=> "),
    );
    let start = Instant::now();
    let next = Mutex::new(0usize);
    let rows: Mutex<Vec<Option<Row>>> = Mutex::new(vec![None; plan.len()]);
    std::thread::scope(|s| {
        for _ in 0..jobs {
            s.spawn(|| {
                loop {
                    let i = {
                        let mut n = next.lock().unwrap_or_else(|e| e.into_inner());
                        let i = *n;
                        *n += 1;
                        i
                    };
                    let Some(&demo) = plan.get(i) else { break };
                    bar.set_message(demo.name());
                    let row = run_one(&exe, dir, demo, a.quick);
                    rows.lock().unwrap_or_else(|e| e.into_inner())[i] = Some(row);
                    bar.inc(1);
                }
            });
        }
    });
    bar.finish_and_clear();
    let seconds = start.elapsed().as_secs_f64();
    let mut rows: Vec<Row> = rows
        .into_inner()
        .unwrap_or_else(|e| e.into_inner())
        .into_iter()
        .flatten()
        .collect();
    rows.sort_by_key(|r| display_rank(r.run));
    let summary = Summary {
        quick: a.quick,
        jobs,
        seconds,
        runs: &rows,
    };
    let index = dir.join("index.html");
    inhand_fsio::write_atomic(&index, |w| w.write_all(html(&summary).as_bytes()))?;
    let json = serde_json::to_string_pretty(&summary).context("serializing the summary")?;
    inhand_fsio::write_atomic(&probe, |w| writeln!(w, "{json}"))?;
    if a.json {
        print_json(&summary)?;
    } else {
        print_table(&summary, dir)?;
    }
    let failed: Vec<&str> = rows
        .iter()
        .filter(|r| r.error.is_some())
        .map(|r| r.name.as_str())
        .collect();
    if !failed.is_empty() {
        bail!(
            "{} of {} runs failed: {} (their logs are in {})",
            failed.len(),
            rows.len(),
            failed.join(", "),
            dir.join("logs").display()
        );
    }
    Ok(())
}

/// The summary's order: the accelerator, the in-hand experiments, then the pipelines.
fn display_rank(d: Demo) -> u32 {
    match d {
        Demo::Simulate | Demo::Estimate => 0,
        Demo::Catch => 1,
        Demo::Handover => 2,
        Demo::Pencil => 3,
        Demo::Lwr(t) => 10 + t as u32,
        Demo::LwrHandover => 13,
        Demo::Highspeed(s) => 20 + s as u32,
        Demo::Go1 => 30,
        Demo::Go1Mission => 31,
        Demo::Uhand => 40,
    }
}

/// Run one command, keep its report and log, read its headline.
fn run_one(exe: &Path, dir: &Path, demo: Demo, quick: bool) -> Row {
    let name = demo.name();
    let plot = dir.join(format!("{name}.svg"));
    let record = dir.join(format!("{name}.mcap"));
    let log = format!("logs/{name}.log");
    let args = demo.args(quick, &plot, &record);
    let command = std::iter::once("inhand".to_string())
        .chain(args.iter().map(|a| shell_word(&a.to_string_lossy())))
        .collect::<Vec<_>>()
        .join(" ");
    let start = Instant::now();
    let out = Command::new(exe)
        .args(&args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .output();
    let seconds = start.elapsed().as_secs_f64();
    let mut row = Row {
        run: demo,
        name: name.clone(),
        title: demo.title(),
        command,
        seconds,
        error: None,
        headline: None,
        files: Files {
            json: None,
            log: log.clone(),
            plots: Vec::new(),
            record: None,
        },
    };
    let result = (|| -> Result<Headline> {
        let out = out.context("starting the run")?;
        let mut text = format!("$ {}\n", row.command).into_bytes();
        text.extend_from_slice(&out.stderr);
        if !out.status.success() {
            text.extend_from_slice(&out.stdout);
        }
        inhand_fsio::write_atomic(&dir.join(&log), |w| w.write_all(&text))?;
        if !out.status.success() {
            let last = String::from_utf8_lossy(&out.stderr)
                .lines()
                .rev()
                .find(|l| !l.trim().is_empty())
                .unwrap_or("no message")
                .to_string();
            bail!("{} ({last})", out.status);
        }
        let json = format!("{name}.json");
        inhand_fsio::write_atomic(&dir.join(&json), |w| w.write_all(&out.stdout))?;
        row.files.json = Some(json);
        if demo.plots() {
            row.files.plots.push(format!("{name}.svg"));
            for extra in demo.extra_plots() {
                let file = format!("{name}_{extra}.svg");
                if dir.join(&file).is_file() {
                    row.files.plots.push(file);
                }
            }
        }
        if demo.records() {
            row.files.record = Some(format!("{name}.mcap"));
        }
        demo.headline(&out.stdout)
            .context("reading the headline from the run's JSON report")
    })();
    match result {
        Ok(h) => row.headline = Some(h),
        Err(e) => row.error = Some(format!("{e:#}")),
    }
    row
}

/// A word as a POSIX shell reads it back.
fn shell_word(w: &str) -> String {
    if !w.is_empty()
        && w.chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_./=,:+@".contains(c))
    {
        w.to_string()
    } else {
        format!("'{}'", w.replace('\'', r"'\''"))
    }
}

fn print_table(s: &Summary, dir: &Path) -> Result<()> {
    let width = s.runs.iter().map(|r| r.name.len()).max().unwrap_or(0);
    outln!("{:width$}  {:>6}  {}", "run", "s", "ours | paper");
    for r in s.runs {
        match (&r.headline, &r.error) {
            (Some(h), _) => outln!(
                "{:width$}  {:>6.1}  {} | {}",
                r.name,
                r.seconds,
                h.ours,
                h.paper
            ),
            (None, Some(e)) => outln!("{:width$}  {:>6.1}  FAILED: {e}", r.name, r.seconds),
            (None, None) => outln!("{:width$}  {:>6.1}  (no headline)", r.name, r.seconds),
        }
    }
    outln!(
        "{} runs in {:.1} s ({} at a time); open {}",
        s.runs.len(),
        s.seconds,
        s.jobs,
        dir.join("index.html").display()
    );
    Ok(())
}

/// Text for HTML.
fn esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&#39;"),
            c => o.push(c),
        }
    }
    o
}

/// A relative file name as an HTML attribute (the names are ours: letters, digits, `-_./`).
fn href(file: &str) -> String {
    esc(file)
}

/// `index.html`: the summary table, then each run's command and plots.
fn html(s: &Summary) -> String {
    let mut h = String::new();
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\n\
         <title>inhand demo</title>\n<style>\n\
         body {{ font-family: sans-serif; margin: 2em; max-width: 1400px; }}\n\
         table {{ border-collapse: collapse; }}\n\
         td, th {{ border: 1px solid #bbb; padding: 4px 8px; vertical-align: top; text-align: left; }}\n\
         .failed {{ color: #b00; font-weight: bold; }}\n\
         pre {{ background: #f4f4f4; padding: 6px; overflow-x: auto; }}\n\
         img {{ max-width: 100%; border: 1px solid #ddd; margin: 4px 0; }}\n\
         </style></head><body>\n\
         <h1>inhand demo{}</h1>\n\
         <p>{} runs in {:.1} s, {} at a time. Every run is an <code>inhand</code> command \
         (below each plot); its JSON report, MCAP recording (open it in Foxglove) and log are \
         linked in the table.</p>\n",
        if s.quick { " (quick)" } else { "" },
        s.runs.len(),
        s.seconds,
        s.jobs
    );
    h.push_str(
        "<table><tr><th>run</th><th>what</th><th>ours</th><th>paper</th><th>s</th><th>files</th></tr>\n",
    );
    for r in s.runs {
        let (ours, paper) = match (&r.headline, &r.error) {
            (Some(hl), _) => (esc(&hl.ours), esc(&hl.paper)),
            (None, e) => (
                format!(
                    "<span class=\"failed\">FAILED: {}</span>",
                    esc(e.as_deref().unwrap_or("no headline"))
                ),
                String::new(),
            ),
        };
        let mut files = Vec::new();
        if let Some(j) = &r.files.json {
            files.push(format!("<a href=\"{}\">JSON</a>", href(j)));
        }
        if let Some(m) = &r.files.record {
            files.push(format!("<a href=\"{}\">MCAP</a>", href(m)));
        }
        files.push(format!("<a href=\"{}\">log</a>", href(&r.files.log)));
        let _ = writeln!(
            h,
            "<tr><td><a href=\"#{}\">{}</a></td><td>{}</td><td>{ours}</td><td>{paper}</td><td>{:.1}</td><td>{}</td></tr>",
            href(&r.name),
            esc(&r.name),
            esc(&r.title),
            r.seconds,
            files.join(" ")
        );
    }
    h.push_str("</table>\n");
    for r in s.runs {
        let _ = writeln!(
            h,
            "<h2 id=\"{}\">{}</h2>\n<pre>{}</pre>",
            href(&r.name),
            esc(&r.title),
            esc(&r.command)
        );
        for p in &r.files.plots {
            let _ = writeln!(
                h,
                "<a href=\"{0}\"><img src=\"{0}\" alt=\"{1}\"></a>",
                href(p),
                esc(p)
            );
        }
    }
    h.push_str("</body></html>\n");
    h
}
