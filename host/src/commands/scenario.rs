//! `inhand scenario catch|handover|pencil`: the paper's three experiments on the modelled
//! hand (see [`crate::scenario`]).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde::Serialize;

use super::print_json;
use crate::ethercat::load::{self, LoadRow};
use crate::ethercat::pdo::FINGERS;
use crate::mcu::FlashImage;
use crate::mcu::flash::STM32H753_FLASH_BYTES;
use crate::scenario::catch::{CatchConfig, CatchReport};
use crate::scenario::handover::{HandoverConfig, HandoverReport};
use crate::scenario::pencil::{PencilConfig, PencilReport};
use crate::scenario::plot::{CatchFigure, TraceFigure};
use crate::scenario::{Faults, Setup};

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Which {
    /// Catch a falling ruler (Fig. 7): response time from the fallen distance.
    Catch,
    /// Take a power drill handed over by a person.
    Handover,
    /// Pinch a pencil out of a cup during a 20 cm arm sweep (Fig. 8).
    Pencil,
}

impl Which {
    fn object(self) -> &'static str {
        match self {
            Which::Catch => "ruler",
            Which::Handover => "drill",
            Which::Pencil => "pencil",
        }
    }

    fn default_trials(self) -> u32 {
        match self {
            Which::Catch => 13,
            Which::Handover => 10,
            Which::Pencil => 1,
        }
    }
}

#[derive(clap::Args)]
pub struct Args {
    pub which: Which,
    /// Trials (default: the paper's 13 catches, 10 handovers, 1 pencil sweep).
    #[arg(long)]
    pub trials: Option<u32>,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Per-trial results and the summary as JSON.
    #[arg(long)]
    pub json: bool,
    /// Draw the experiment's figure (.svg or .png).
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
    /// A flash image to load the weights from (see `inhand flash`).
    #[arg(long, conflicts_with = "packages")]
    pub flash: Option<PathBuf>,
    /// Packages to put in the flash (default: weights/ruler/ruler.inhand,
    /// weights/drill/drill.inhand and weights/pencil/pencil.inhand).
    #[arg(long = "package", num_args = 1.., value_name = "PKG")]
    pub packages: Vec<PathBuf>,
    /// Object class to select (default: the experiment's object, or the only one in the flash).
    #[arg(long)]
    pub object: Option<String>,
    /// Trigger threshold in positive pixels (default: the experiment's).
    #[arg(long)]
    pub threshold: Option<u32>,
    /// Catch: margin over the largest sum seen while calibrating on the held ruler.
    #[arg(long)]
    pub margin: Option<u32>,
    /// Fingers whose positive pixels are summed, e.g. thumb,index (default: the experiment's).
    #[arg(long, value_delimiter = ',', value_parser = parse_finger)]
    pub fingers: Vec<usize>,
    /// Consecutive camera periods for the handover and pencil triggers.
    #[arg(long)]
    pub periods: Option<u32>,
    /// Paint the target object R,G,B (0..1 each; e.g. 0.85,0.1,0.1 for the red-object example).
    #[arg(long, value_name = "R,G,B", value_parser = parse_rgb)]
    pub paint: Option<[f32; 3]>,
    /// Share of MCU-link record transfers corrupted (0..1).
    #[arg(long, default_value_t = 0.0)]
    pub link_errors: f64,
    /// Share of camera images dropped.
    #[arg(long, default_value_t = 0.0)]
    pub frame_drops: f64,
    /// Share of camera images torn.
    #[arg(long, default_value_t = 0.0)]
    pub torn_frames: f64,
    /// Share of EtherCAT frames lost.
    #[arg(long, default_value_t = 0.0)]
    pub ethercat_loss: f64,
    /// Share of EtherCAT frames corrupted.
    #[arg(long, default_value_t = 0.0)]
    pub ethercat_corrupt: f64,
}

fn parse_finger(s: &str) -> Result<usize, String> {
    crate::ethercat::pdo::FINGER_NAMES
        .iter()
        .position(|n| *n == s.trim())
        .ok_or_else(|| format!("`{s}`: fingers are thumb, index, middle, ring, little"))
}

/// The `--fingers` selection, or `default`.
fn fingers(list: &[usize], default: [bool; FINGERS]) -> [bool; FINGERS] {
    if list.is_empty() {
        return default;
    }
    std::array::from_fn(|f| list.contains(&f))
}

fn parse_rgb(s: &str) -> Result<[f32; 3], String> {
    let v: Vec<f32> = s
        .split(',')
        .map(|p| p.trim().parse::<f32>().map_err(|e| format!("`{p}`: {e}")))
        .collect::<Result<_, _>>()?;
    match v[..] {
        [r, g, b] if v.iter().all(|c| (0.0..=1.0).contains(c)) => Ok([r, g, b]),
        _ => Err(format!(
            "`{s}`: expected three numbers in 0..1, like 0.85,0.1,0.1"
        )),
    }
}

/// The default packages, looked up in the current folder, then in the source tree.
fn default_packages() -> Vec<PathBuf> {
    let roots = [
        PathBuf::from("."),
        Path::new(env!("CARGO_MANIFEST_DIR")).join(".."),
    ];
    ["ruler", "drill", "pencil"]
        .iter()
        .filter_map(|o| {
            let rel = PathBuf::from(format!("weights/{o}/{o}.inhand"));
            roots
                .iter()
                .map(|r| r.join(&rel))
                .find(|p| p.is_file())
                .map(|p| std::fs::canonicalize(&p).unwrap_or(p))
        })
        .collect()
}

fn flash(a: &Args) -> Result<(FlashImage, String)> {
    if let Some(f) = &a.flash {
        let bytes = std::fs::read(f).with_context(|| format!("reading {}", f.display()))?;
        let img = FlashImage::from_bytes(&bytes)
            .with_context(|| format!("{}: not a valid flash image", f.display()))?;
        return Ok((img, f.display().to_string()));
    }
    let packages = if a.packages.is_empty() {
        let found = default_packages();
        if found.is_empty() {
            bail!(
                "no package for the `{}` experiment: weights/{o}/{o}.inhand does not exist; give --package PKG or --flash FILE (e.g. --package weights/example/example.inhand --paint 0.85,0.1,0.1 for the red-object example)",
                a.which.object(),
                o = a.which.object()
            );
        }
        found
    } else {
        a.packages.clone()
    };
    let names = packages
        .iter()
        .map(|p| p.display().to_string())
        .collect::<Vec<_>>()
        .join(", ");
    let img = FlashImage::build(super::flash::objects(&packages)?, STM32H753_FLASH_BYTES)
        .context("building the flash image")?;
    Ok((img, names))
}

fn object(a: &Args, img: &FlashImage) -> Result<String> {
    if let Some(o) = &a.object {
        return Ok(o.clone());
    }
    let want = a.which.object();
    if img.id_of(want).is_some() {
        return Ok(want.into());
    }
    if img.objects().len() == 1 {
        return Ok(img.objects()[0].name.clone());
    }
    bail!(
        "the flash has no `{want}` class; pick one with --object ({})",
        img.objects()
            .iter()
            .map(|o| o.name.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    )
}

/// What `--json` prints besides the experiment's report.
#[derive(Serialize)]
struct JsonReport<'a, R: Serialize> {
    experiment: &'static str,
    weights: &'a str,
    object: &'a str,
    faults: Faults,
    report: &'a R,
    bus_load: &'a [LoadRow],
    mcu_reference_ms: f64,
    mcu_estimate: &'static str,
}

pub fn run(a: Args) -> Result<()> {
    let (img, weights) = flash(&a)?;
    let object = object(&a, &img)?;
    let mut setup = Setup::new(img, &object)?;
    setup.faults = Faults {
        link_errors: a.link_errors,
        frame_drops: a.frame_drops,
        torn_frames: a.torn_frames,
        ethercat_loss: a.ethercat_loss,
        ethercat_corrupt: a.ethercat_corrupt,
    };
    setup.paint = a.paint;
    let trials = a.trials.unwrap_or(a.which.default_trials());
    if trials == 0 {
        bail!("--trials must be at least 1");
    }
    if let Some(p) = &a.plot {
        let ext = p
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        if !matches!(ext.as_deref(), Some("svg" | "png")) {
            bail!(
                "{}: cannot plot to this file: the name must end in .svg or .png",
                p.display()
            );
        }
    }
    let bar = ProgressBar::new(trials as u64);
    if a.json {
        bar.set_draw_target(ProgressDrawTarget::hidden());
    }
    bar.set_style(
        ProgressStyle::with_template("{msg:24} [{bar:40}] {pos}/{len} {elapsed_precise}")
            .expect("static template")
            .progress_chars("=> "),
    );
    bar.set_message(format!("{:?} trials", a.which).to_lowercase());
    let tick = || bar.inc(1);
    let hw = &setup.hw;
    let cam = &setup.system.camera;
    let params = load::LoadParams {
        cameras: FINGERS as u32,
        width: hw.image.width as u32,
        height: hw.image.height as u32,
        period_us: cam.period_us(),
        cycle_us: setup.system.bus.cycle_us as f64,
        mbit_s: setup.system.bus.mbit_s,
        processing_us: FINGERS as f64 * sim::estimate_stats(&hw.validate()?).cycles as f64
            / hw.clock_mhz,
    };
    let bus_load = load::compare(&params);
    let mcu_ms: f64 = crate::mcu::reference::layer_times(&hw.mcu, hw.image.width, hw.image.height)
        .iter()
        .map(|(_, ms)| ms)
        .sum();
    let ctx = |experiment| (experiment, weights.as_str(), object.as_str());
    match a.which {
        Which::Catch => {
            let mut c = CatchConfig::default();
            if let Some(t) = a.threshold {
                c.threshold = t;
            }
            if let Some(m) = a.margin {
                c.margin = m;
            }
            c.fingers = fingers(&a.fingers, c.fingers);
            let (r, _) = crate::scenario::catch::run(&setup, &c, trials, a.seed, &tick)?;
            bar.finish_and_clear();
            if let Some(p) = &a.plot {
                crate::plot::save(&CatchFigure(&r), p)?;
            }
            output(
                &a,
                ctx("catch"),
                setup.faults,
                &r,
                &bus_load,
                mcu_ms,
                || print_catch(&r),
            )?;
        }
        Which::Handover => {
            let mut c = HandoverConfig::default();
            if let Some(t) = a.threshold {
                c.threshold = t;
            }
            if let Some(n) = a.periods {
                c.periods = n;
            }
            let (r, _) = crate::scenario::handover::run(&setup, &c, trials, a.seed, &tick)?;
            bar.finish_and_clear();
            if let Some(p) = &a.plot {
                crate::plot::save(&handover_figure(&r), p)?;
            }
            output(
                &a,
                ctx("handover"),
                setup.faults,
                &r,
                &bus_load,
                mcu_ms,
                || print_handover(&r),
            )?;
        }
        Which::Pencil => {
            let mut c = PencilConfig::default();
            if let Some(t) = a.threshold {
                c.threshold = t;
            }
            if let Some(n) = a.periods {
                c.periods = n;
            }
            let (r, _) = crate::scenario::pencil::run(&setup, &c, trials, a.seed, &tick)?;
            bar.finish_and_clear();
            if let Some(p) = &a.plot {
                crate::plot::save(&pencil_figure(&r), p)?;
            }
            output(
                &a,
                ctx("pencil"),
                setup.faults,
                &r,
                &bus_load,
                mcu_ms,
                || print_pencil(&r),
            )?;
        }
    }
    Ok(())
}

fn output<R: Serialize>(
    a: &Args,
    (experiment, weights, object): (&'static str, &str, &str),
    faults: Faults,
    report: &R,
    bus_load: &[LoadRow],
    mcu_ms: f64,
    text: impl FnOnce(),
) -> Result<()> {
    if a.json {
        return print_json(&JsonReport {
            experiment,
            weights,
            object,
            faults,
            report,
            bus_load,
            mcu_reference_ms: mcu_ms,
            mcu_estimate: sim::mcu::ESTIMATE_LABEL,
        });
    }
    println!(
        "{experiment}: weights {weights}, object class `{object}`, seed {}",
        a.seed
    );
    text();
    println!("EtherCAT bus load at 1 kHz, 100 Mbit/s (5 cameras, 88x72, 10.4 Hz):");
    println!(
        "  {:<44} {:>9} {:>7} {:>9} {:>8}",
        "payload", "B/cycle", "frames", "wire us", "load %"
    );
    for r in bus_load {
        println!(
            "  {:<44} {:>9} {:>7} {:>9.2} {:>8.2}",
            r.mode, r.bytes_per_cycle, r.frames_per_cycle, r.wire_us_per_cycle, r.load_percent
        );
    }
    println!(
        "MCU reference: one image on the Cortex-M7 alone takes {mcu_ms:.0} ms ({}).",
        sim::mcu::ESTIMATE_LABEL
    );
    if let Some(p) = &a.plot {
        println!("plot: {}", p.display());
    }
    Ok(())
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or("-".into(), |x| format!("{x:.digits$}"))
}

fn print_catch(r: &CatchReport) {
    println!(
        "{:>5} {:<13} {:>9} {:>7} {:>7} {:>7} {:>7}  {:>6} {:>6} {:>6} {:>6} {:>5} {:>6} {:>6}",
        "trial",
        "outcome",
        "resp ms",
        "fall mm",
        "phase",
        "offset",
        "finger",
        "wait",
        "exp+ro",
        "proc",
        "ec-up",
        "ctrl",
        "ec-dn",
        "motion"
    );
    for t in &r.trials {
        let b = t.breakdown;
        println!(
            "{:>5} {:<13} {:>9} {:>7.1} {:>7.1} {:>7.1} {:>7}  {:>6} {:>6} {:>6} {:>6} {:>5} {:>6} {:>6}",
            t.trial,
            format!("{:?}", t.outcome).to_lowercase(),
            opt(t.response_ms, 1),
            t.fallen_mm,
            t.phase_ms,
            t.lateral_offset_mm,
            t.trigger_finger.as_deref().unwrap_or("-"),
            opt(b.map(|b| b.wait_for_frame), 1),
            opt(b.map(|b| b.exposure_and_readout), 1),
            opt(b.map(|b| b.five_camera_processing), 2),
            opt(b.map(|b| b.ethercat_to_pc), 2),
            opt(b.map(|b| b.controller), 2),
            opt(b.map(|b| b.ethercat_to_hand), 2),
            opt(b.map(|b| b.finger_motion), 1),
        );
    }
    let s = &r.summary;
    println!(
        "caught {} of {} (paper {} of {})",
        s.caught, s.trials, s.paper.caught, s.paper.trials
    );
    println!(
        "response time of the caught trials: median {} ms (paper {}), mean {} ms, SD {} ms (paper {}), range {}-{} ms; humans (paper) {}-{} ms",
        opt(s.median_ms, 1),
        s.paper.median_ms,
        opt(s.mean_ms, 1),
        opt(s.sd_ms, 1),
        s.paper.sd_ms,
        opt(s.min_ms, 1),
        opt(s.max_ms, 1),
        s.paper.humans_ms[0],
        s.paper.humans_ms[1]
    );
    if let Some(b) = &s.breakdown_median {
        println!(
            "median breakdown (ms): wait for frame {:.1} + exposure and readout {:.1} + five-camera processing {:.2} + EtherCAT to PC {:.2} + controller {:.2} + EtherCAT to hand {:.2} + finger motion {:.1} = {:.1}",
            b.wait_for_frame,
            b.exposure_and_readout,
            b.five_camera_processing,
            b.ethercat_to_pc,
            b.controller,
            b.ethercat_to_hand,
            b.finger_motion,
            b.total()
        );
    }
    for (reason, n) in &s.failures {
        println!("failures: {reason} x{n}");
    }
    for t in r.trials.iter().filter(|t| !t.caught) {
        println!(
            "  trial {}: {}",
            t.trial,
            t.failure.as_deref().unwrap_or("-")
        );
    }
    for l in s.system.lines() {
        println!("{l}");
    }
}

fn print_handover(r: &HandoverReport) {
    println!(
        "{:>5} {:<13} {:>10} {:>12} {:>9} {:>8}",
        "trial", "outcome", "trigger ms", "at distance", "closed ms", "max sum"
    );
    for t in &r.trials {
        println!(
            "{:>5} {:<13} {:>10} {:>12} {:>9} {:>8}",
            t.trial,
            format!("{:?}", t.outcome).to_lowercase(),
            opt(t.trigger_ms, 1),
            opt(t.trigger_distance_mm, 0),
            opt(t.closed_ms, 1),
            t.max_sum
        );
    }
    println!(
        "handovers: {} of {} succeeded (paper {} of {}); threshold {} positive pixels over 5 fingers for {} consecutive periods",
        r.successes,
        r.trials.len(),
        r.paper_successes[0],
        r.paper_successes[1],
        r.config.threshold,
        r.config.periods
    );
    for t in r.trials.iter().filter(|t| !t.success) {
        println!(
            "  trial {}: {}",
            t.trial,
            t.failure.as_deref().unwrap_or("-")
        );
    }
    for l in r.system.lines() {
        println!("{l}");
    }
}

fn print_pencil(r: &PencilReport) {
    for t in &r.trials {
        println!(
            "trial {}: {:?}; pencils at {} mm from the cup centre; halt decided at {} ms, cameras' axis stopped at {:.1} mm",
            t.trial,
            t.outcome,
            t.pencils_mm
                .iter()
                .map(|p| format!("{p:.1}"))
                .collect::<Vec<_>>()
                .join(", "),
            opt(t.halt_ms, 1),
            t.stop_mm
        );
        println!(
            "  thumb + index positive pixels per camera period (time ms: count; threshold {}):",
            t.threshold
        );
        let line: Vec<String> = t
            .trace
            .iter()
            .map(|(ms, n)| format!("{ms:.0}: {n}"))
            .collect();
        for chunk in line.chunks(8) {
            println!("    {}", chunk.join("  "));
        }
        if let Some(f) = &t.failure {
            println!("  failed: {f}");
        }
    }
    println!("pencil grasps: {} of {}", r.successes, r.trials.len());
    for l in r.system.lines() {
        println!("{l}");
    }
}

fn pencil_figure(r: &PencilReport) -> TraceFigure {
    TraceFigure {
        title: format!(
            "Pencil: thumb + index positive pixels during the 20 cm sweep ({} of {} grasped)",
            r.successes,
            r.trials.len()
        ),
        y_desc: "positive pixels (thumb + index)".into(),
        traces: r
            .trials
            .iter()
            .map(|t| {
                (
                    format!("trial {}", t.trial),
                    t.trace.iter().map(|&(ms, n)| (ms / 1e3, n)).collect(),
                    t.halt_ms.map(|ms| ms / 1e3),
                    t.success,
                )
            })
            .collect(),
        threshold: r.config.threshold,
    }
}

fn handover_figure(r: &HandoverReport) -> TraceFigure {
    TraceFigure {
        title: format!(
            "Drill handover: positive pixels over 5 fingers per camera period ({} of {} taken)",
            r.successes,
            r.trials.len()
        ),
        y_desc: "positive pixels (5 fingers)".into(),
        traces: r
            .trials
            .iter()
            .map(|t| {
                (
                    format!("trial {}", t.trial),
                    t.trace.iter().map(|&(ms, n)| (ms / 1e3, n)).collect(),
                    t.trigger_ms.map(|ms| ms / 1e3),
                    t.success,
                )
            })
            .collect(),
        threshold: r.config.threshold,
    }
}
