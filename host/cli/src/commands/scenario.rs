//! `inhand scenario catch|handover|pencil`: the paper's three experiments on the modelled
//! hand (see [`inhand_scenario`]). Every experiment goes through one path, [`run_arm`]: the
//! flash, the object, the fault injection and the trial count come from the common flags,
//! each experiment adds only the flags it uses, and [`Arm`] gives its text report and figure.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde::Serialize;

use super::print_json;
use super::record::{self, RecordArgs};
use inhand_scenario::catch::{CatchConfig, CatchReport};
use inhand_scenario::handover::{HandoverConfig, HandoverReport};
use inhand_scenario::pencil::{PencilConfig, PencilReport};
use inhand_scenario::plot::{CatchFigure, TraceFigure};
use inhand_scenario::{Experiment, Faults, Setup, run_trials};
use inhand_system::ethercat::load::{self, LoadRow};
use inhand_system::ethercat::pdo::{FINGER_NAMES, FINGERS};
use inhand_system::fpga::EngineKind;
use inhand_system::mcu::FlashImage;
use inhand_system::mcu::flash::{FlashObject, STM32H753_FLASH_BYTES};
use quant::package::Package;

#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    which: Which,
}

#[derive(clap::Subcommand)]
enum Which {
    /// Catch a falling ruler (Fig. 7): response time from the fallen distance.
    Catch {
        #[command(flatten)]
        common: Common,
        /// Margin over the largest sum seen while calibrating on the held ruler (default: 300).
        #[arg(long)]
        margin: Option<u32>,
        /// Fingers whose positive pixels are summed, e.g. thumb,index (default: all five).
        #[arg(long, value_delimiter = ',', value_parser = parse_finger)]
        fingers: Vec<usize>,
    },
    /// Take a power drill handed over by a person.
    Handover {
        #[command(flatten)]
        common: Common,
        /// Consecutive camera periods the drill must be seen in (default: the experiment's).
        #[arg(long)]
        periods: Option<u32>,
    },
    /// Pinch a pencil out of a cup during a 20 cm arm sweep (Fig. 8).
    Pencil {
        #[command(flatten)]
        common: Common,
        /// Consecutive camera periods the pencil must be seen in (default: the experiment's).
        #[arg(long)]
        periods: Option<u32>,
    },
}

/// The flags every experiment takes.
#[derive(clap::Args)]
struct Common {
    /// Trials (default: the paper's 13 catches, 10 handovers, 1 pencil sweep).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
    trials: Option<u32>,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Per-trial results and the summary as JSON.
    #[arg(long)]
    json: bool,
    /// Draw the experiment's figure (.svg or .png).
    #[arg(long, value_name = "FILE")]
    plot: Option<PathBuf>,
    /// A flash image to load the weights from (see `inhand flash`).
    #[arg(long, conflicts_with = "packages")]
    flash: Option<PathBuf>,
    /// Packages to put in the flash (default: the built-in ruler, drill and pencil packages,
    /// weights/OBJECT/OBJECT.inhand).
    #[arg(long = "package", num_args = 1.., value_name = "PKG")]
    packages: Vec<PathBuf>,
    /// Object class to select (default: the experiment's object, or the only one in the flash).
    #[arg(long)]
    object: Option<String>,
    /// Trigger threshold in positive pixels (default: the experiment's).
    #[arg(long)]
    threshold: Option<u32>,
    /// Paint the target object R,G,B (0..1 each; e.g. 0.85,0.1,0.1 for the red-object example).
    #[arg(long, value_name = "R,G,B", value_parser = parse_rgb)]
    paint: Option<[f32; 3]>,
    /// Share of MCU-link record transfers corrupted (0..1).
    #[arg(long, default_value_t = 0.0)]
    link_errors: f64,
    /// Share of camera images dropped.
    #[arg(long, default_value_t = 0.0)]
    frame_drops: f64,
    /// Share of camera images torn.
    #[arg(long, default_value_t = 0.0)]
    torn_frames: f64,
    /// Share of EtherCAT frames lost.
    #[arg(long, default_value_t = 0.0)]
    ethercat_loss: f64,
    /// Share of EtherCAT frames corrupted.
    #[arg(long, default_value_t = 0.0)]
    ethercat_corrupt: f64,
    /// The FPGA's engine: the cycle-accurate simulator, or the golden model's mask with the
    /// event-level cycle count (the same masks; the same times on clean transfers).
    #[arg(long, value_enum, default_value_t = Accelerator::Cycle)]
    accelerator: Accelerator,
    #[command(flatten)]
    rec: RecordArgs,
    /// Capture every EtherCAT frame sent and returned as a pcap file for Wireshark.
    #[arg(long, value_name = "FILE.pcap")]
    pcap: Option<PathBuf>,
}

/// `--accelerator cycle|estimate`.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum Accelerator {
    Cycle,
    Estimate,
}

impl From<Accelerator> for EngineKind {
    fn from(a: Accelerator) -> Self {
        match a {
            Accelerator::Cycle => EngineKind::Cycle,
            Accelerator::Estimate => EngineKind::Estimate,
        }
    }
}

fn parse_finger(s: &str) -> Result<usize, String> {
    FINGER_NAMES
        .iter()
        .position(|n| *n == s.trim())
        .ok_or_else(|| format!("`{s}`: fingers are thumb, index, middle, ring, little"))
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

/// The flash image and the names of the weights in it.
fn flash(c: &Common) -> Result<(FlashImage, String)> {
    flash_image(c.flash.as_deref(), &c.packages)
}

/// The flash image of `--flash FILE`, or else one built from `--package` files (none: the
/// built-in ruler, drill and pencil packages), and the names of the weights in it.
pub fn flash_image(flash: Option<&Path>, packages: &[PathBuf]) -> Result<(FlashImage, String)> {
    if let Some(f) = flash {
        return Ok((super::flash::read(f)?, f.display().to_string()));
    }
    let packages: Vec<(String, Package)> = if packages.is_empty() {
        crate::defaults::packages()?
            .into_iter()
            .map(|(name, p)| (name.to_string(), p))
            .collect()
    } else {
        super::flash::packages(packages)?
    };
    let names = packages
        .iter()
        .map(|(name, _)| name.as_str())
        .collect::<Vec<_>>()
        .join(", ");
    let objects = packages
        .iter()
        .map(|(_, p)| FlashObject::from_package(p))
        .collect();
    let img =
        FlashImage::build(objects, STM32H753_FLASH_BYTES).context("building the flash image")?;
    Ok((img, names))
}

fn object(c: &Common, want: &str, img: &FlashImage) -> Result<String> {
    if let Some(o) = &c.object {
        return Ok(o.clone());
    }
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

/// What the CLI adds to an experiment: its text report and its figure.
trait Arm: Experiment {
    fn print(report: &Self::Report) -> Result<()>;
    fn plot(report: &Self::Report, path: &Path) -> Result<()>;
}

impl Arm for CatchConfig {
    fn print(r: &CatchReport) -> Result<()> {
        print_catch(r)
    }
    fn plot(r: &CatchReport, path: &Path) -> Result<()> {
        Ok(inhand_plot::save(&CatchFigure(r), path)?)
    }
}

impl Arm for HandoverConfig {
    fn print(r: &HandoverReport) -> Result<()> {
        print_handover(r)
    }
    fn plot(r: &HandoverReport, path: &Path) -> Result<()> {
        Ok(inhand_plot::save(&TraceFigure::handover(r), path)?)
    }
}

impl Arm for PencilConfig {
    fn print(r: &PencilReport) -> Result<()> {
        print_pencil(r)
    }
    fn plot(r: &PencilReport, path: &Path) -> Result<()> {
        Ok(inhand_plot::save(&TraceFigure::pencil(r), path)?)
    }
}

pub fn run(a: Args) -> Result<()> {
    match a.which {
        Which::Catch {
            common,
            margin,
            fingers,
        } => {
            let mut c = CatchConfig::default();
            if let Some(t) = common.threshold {
                c.threshold = t;
            }
            if let Some(m) = margin {
                c.margin = m;
            }
            if !fingers.is_empty() {
                c.fingers = std::array::from_fn(|f| fingers.contains(&f));
            }
            run_arm(&c, &common)
        }
        Which::Handover { common, periods } => {
            let mut c = HandoverConfig::default();
            if let Some(t) = common.threshold {
                c.threshold = t;
            }
            if let Some(n) = periods {
                c.periods = n;
            }
            run_arm(&c, &common)
        }
        Which::Pencil { common, periods } => {
            let mut c = PencilConfig::default();
            if let Some(t) = common.threshold {
                c.threshold = t;
            }
            if let Some(n) = periods {
                c.periods = n;
            }
            run_arm(&c, &common)
        }
    }
}

/// Run `experiment` with the common flags and print (or draw) its report.
fn run_arm<E: Arm>(experiment: &E, c: &Common) -> Result<()> {
    let (img, weights) = flash(c)?;
    let object = object(c, E::OBJECT, &img)?;
    let mut setup = Setup::new(img, &object)?;
    setup.faults = Faults {
        link_errors: c.link_errors,
        frame_drops: c.frame_drops,
        torn_frames: c.torn_frames,
        ethercat_loss: c.ethercat_loss,
        ethercat_corrupt: c.ethercat_corrupt,
    };
    setup.paint = c.paint;
    setup.accelerator = c.accelerator.into();
    let mut sinks = c.rec.open(c.pcap.as_deref())?;
    setup.keep_images = sinks.mcap.is_some() || sinks.pcap.is_some();
    let trials = c.trials.unwrap_or(E::PAPER_TRIALS);
    if let Some(p) = &c.plot {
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
    if c.json {
        bar.set_draw_target(ProgressDrawTarget::hidden());
    }
    bar.set_style(
        ProgressStyle::with_template("{msg:24} [{bar:40}] {pos}/{len} {elapsed_precise}")
            .expect("static template")
            .progress_chars("=> "),
    );
    bar.set_message(format!("{} trials", E::NAME));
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
    let mcu_ms: f64 =
        inhand_system::mcu::reference::layer_times(&hw.mcu, hw.image.width, hw.image.height)
            .iter()
            .map(|(_, ms)| ms)
            .sum();
    let (report, logs) = run_trials(experiment, &setup, trials, c.seed, &|| bar.inc(1))?;
    bar.finish_and_clear();
    record::scenario::write(&mut sinks, &logs)?;
    sinks.finish()?;
    if let Some(p) = &c.plot {
        E::plot(&report, p)?;
    }
    if c.json {
        return print_json(&JsonReport {
            experiment: E::NAME,
            weights: &weights,
            object: &object,
            faults: setup.faults,
            report: &report,
            bus_load: &bus_load,
            mcu_reference_ms: mcu_ms,
            mcu_estimate: sim::mcu::ESTIMATE_LABEL,
        });
    }
    outln!(
        "{}: weights {weights}, object class `{object}`, seed {}",
        E::NAME,
        c.seed
    );
    E::print(&report)?;
    outln!("EtherCAT bus load at 1 kHz, 100 Mbit/s (5 cameras, 88x72, 10.4 Hz):");
    outln!(
        "  {:<44} {:>9} {:>7} {:>9} {:>8}",
        "payload",
        "B/cycle",
        "frames",
        "wire us",
        "load %"
    );
    for r in &bus_load {
        outln!(
            "  {:<44} {:>9} {:>7} {:>9.2} {:>8.2}",
            r.mode,
            r.bytes_per_cycle,
            r.frames_per_cycle,
            r.wire_us_per_cycle,
            r.load_percent
        );
    }
    outln!(
        "MCU reference: one image on the Cortex-M7 alone takes {mcu_ms:.0} ms ({}).",
        sim::mcu::ESTIMATE_LABEL
    );
    if let Some(p) = &c.plot {
        outln!("plot: {}", p.display());
    }
    Ok(())
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or("-".into(), |x| format!("{x:.digits$}"))
}

/// The failed trials, one line each, and the system's lines.
fn print_failures_and_system<'a>(
    failed: impl Iterator<Item = (u32, Option<&'a str>)>,
    system: &inhand_scenario::SystemSummary,
) -> Result<()> {
    for (trial, failure) in failed {
        outln!("  trial {trial}: {}", failure.unwrap_or("-"));
    }
    for l in system.lines() {
        outln!("{l}");
    }
    Ok(())
}

fn print_catch(r: &CatchReport) -> Result<()> {
    outln!(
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
        outln!(
            "{:>5} {:<13} {:>9} {:>7.1} {:>7.1} {:>7.1} {:>7}  {:>6} {:>6} {:>6} {:>6} {:>5} {:>6} {:>6}",
            t.trial,
            t.outcome.name(),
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
    outln!(
        "caught {} of {} (paper {} of {})",
        s.caught,
        s.trials,
        s.paper.caught,
        s.paper.trials
    );
    outln!(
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
        outln!(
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
        outln!("failures: {reason} x{n}");
    }
    print_failures_and_system(
        r.trials
            .iter()
            .filter(|t| !t.caught)
            .map(|t| (t.trial, t.failure.as_deref())),
        &s.system,
    )
}

fn print_handover(r: &HandoverReport) -> Result<()> {
    outln!(
        "{:>5} {:<13} {:>10} {:>12} {:>9} {:>8}",
        "trial",
        "outcome",
        "trigger ms",
        "at distance",
        "closed ms",
        "max sum"
    );
    for t in &r.trials {
        outln!(
            "{:>5} {:<13} {:>10} {:>12} {:>9} {:>8}",
            t.trial,
            t.outcome.name(),
            opt(t.trigger_ms, 1),
            opt(t.trigger_distance_mm, 0),
            opt(t.closed_ms, 1),
            t.max_sum
        );
    }
    outln!(
        "handovers: {} of {} succeeded (paper {} of {}); threshold {} positive pixels over 5 fingers for {} consecutive periods",
        r.successes,
        r.trials.len(),
        r.paper_successes[0],
        r.paper_successes[1],
        r.config.threshold,
        r.config.periods
    );
    print_failures_and_system(
        r.trials
            .iter()
            .filter(|t| !t.success)
            .map(|t| (t.trial, t.failure.as_deref())),
        &r.system,
    )
}

fn print_pencil(r: &PencilReport) -> Result<()> {
    for t in &r.trials {
        outln!(
            "trial {}: {}; pencils at {} mm from the cup centre; halt decided at {} ms, cameras' axis stopped at {:.1} mm",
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
        outln!(
            "  thumb + index positive pixels per camera period (time ms: count; threshold {}):",
            t.threshold
        );
        let line: Vec<String> = t
            .trace
            .iter()
            .map(|(ms, n)| format!("{ms:.0}: {n}"))
            .collect();
        for chunk in line.chunks(8) {
            outln!("    {}", chunk.join("  "));
        }
        if let Some(f) = &t.failure {
            outln!("  failed: {f}");
        }
    }
    outln!("pencil grasps: {} of {}", r.successes, r.trials.len());
    for l in r.system.lines() {
        outln!("{l}");
    }
    Ok(())
}
