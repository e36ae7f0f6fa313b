//! `inhand teleop uhand run`: the whole webcam-to-uHand pipeline (`docs/teleop/uhand.md`
//! section 7) on a synthetic operator, a landmark recording or UDP, into the simulated hand
//! over a pseudo-terminal (`--sim`, the default) or a real port (`--serial PORT`).

use std::net::SocketAddr;
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use inhand_plot::series::{Panel, Series, TimeSeries};
use inhand_teleop::filter::FilterKind;
use inhand_teleop::landmarks::{JsonlReader, LandmarkSource, NoiseConfig, UdpSource, read_truth};
use inhand_teleop::operator::Camera;
use inhand_teleop::transport::serial::{SerialConfig, SerialSpec};
use inhand_teleop_uhand::CHANNEL_NAMES;
use inhand_teleop_uhand::calibration::Calibration;
use inhand_teleop_uhand::report::{Report, table3_text};
use inhand_teleop_uhand::rig::{Input, RigConfig, RigSettings, RunRecord, run_port, truth_path};
use inhand_teleop_uhand::setup::Session;

use super::OperatorArgs;
use crate::commands::print_json;
use crate::commands::record::{self, PcapArgs, RecordArgs};

#[derive(clap::Args)]
pub struct Args {
    /// A landmark recording (JSONL); its truth sidecar NAME.truth.jsonl, when present, gives
    /// the metrics.
    #[arg(long, conflicts_with_all = ["udp", "operator"])]
    landmarks: Option<PathBuf>,
    /// Receive landmark datagrams on this loopback address (127.0.0.1:PORT).
    #[arg(long, conflicts_with = "operator")]
    udp: Option<SocketAddr>,
    #[command(flatten)]
    operator: OperatorArgs,
    /// A real serial port (the Uno); otherwise the simulated hand.
    #[arg(long, conflicts_with = "sim")]
    serial: Option<String>,
    /// The simulated hand over a pseudo-terminal (the default).
    #[arg(long)]
    sim: bool,
    #[arg(long, default_value = "kalman")]
    filter: FilterKind,
    /// Stop after this many seconds of script time.
    #[arg(long)]
    seconds: Option<f64>,
    /// The landmark noise preset of the synthetic source: clean, default, harsh.
    #[arg(long, default_value = "default")]
    noise: String,
    #[arg(long)]
    json: bool,
    /// Human (s_truth) against robot (s_robot) angles over time, one panel per channel
    /// (.svg or .png).
    #[arg(long)]
    plot: Option<PathBuf>,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// A calibration file (calib.toml) instead of the calibration session.
    #[arg(long)]
    calib: Option<PathBuf>,
    #[command(flatten)]
    rec: RecordArgs,
    /// Refused: the uHand run has no UDP datagram to capture.
    #[command(flatten)]
    pcap: PcapArgs,
}

/// A progress bar on stderr over `total` seconds of script time.
pub fn bar(total: f64, what: &str) -> ProgressBar {
    let bar = ProgressBar::with_draw_target(
        Some((total * 10.0).max(1.0) as u64),
        ProgressDrawTarget::stderr(),
    );
    bar.set_style(
        ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} x 0.1 s of script")
            .expect("a valid progress template"),
    );
    bar.set_message(what.to_string());
    bar
}

fn load_calibration(a: &Args) -> Result<Option<Calibration>> {
    a.calib
        .as_ref()
        .map(|p| Calibration::load(p).with_context(|| "loading the calibration"))
        .transpose()
}

/// Human against robot angles, one panel per channel.
pub fn plot(rec: &RunRecord, path: &std::path::Path) -> Result<()> {
    let panels = CHANNEL_NAMES
        .iter()
        .enumerate()
        .map(|(k, name)| Panel {
            title: (*name).to_string(),
            y_desc: "servo angle (deg)".into(),
            series: vec![
                Series {
                    name: "human (s_truth)".into(),
                    points: rec.truth.iter().map(|(t, a)| (*t, a[k])).collect(),
                },
                Series {
                    name: "robot (s_robot)".into(),
                    points: rec
                        .robot
                        .iter()
                        .step_by(10)
                        .map(|(t, a)| (*t, a[k]))
                        .collect(),
                },
            ]
            .into_iter()
            .filter(|s| !s.points.is_empty())
            .collect(),
        })
        .collect();
    let fig = TimeSeries::new("uHand: human vs robot servo angles", "time (s)", panels)?;
    inhand_plot::save(&fig, path)?;
    Ok(())
}

pub fn run(a: Args) -> Result<()> {
    let noise = NoiseConfig::preset(&a.noise)?.validate()?;
    let (profile, script) = a.operator.load()?;
    if let Some(s) = a.seconds
        && !(s.is_finite() && s > 0.0)
    {
        bail!("--seconds {s}: must be a positive number");
    }
    let session = Session {
        profile: profile.clone(),
        script,
        noise,
        filter: a.filter,
        seconds: a.seconds,
        seed: a.seed,
        calibration: load_calibration(&a)?,
        rig: RigSettings::default(),
    };
    let spec = session.spec()?;
    let input = if let Some(path) = &a.landmarks {
        let mut reader = JsonlReader::open(path)?;
        let mut frames = Vec::new();
        while let Some(f) = reader.poll() {
            frames.push(f);
        }
        let sidecar = truth_path(path);
        let truth = if sidecar.exists() {
            Some((read_truth(&sidecar)?, Camera::c920().focal_px()))
        } else {
            None
        };
        Input::Recorded {
            frames,
            truth,
            stats: *reader.stats(),
        }
    } else if let Some(addr) = a.udp {
        if !addr.ip().is_loopback() {
            bail!("--udp {addr}: only loopback addresses are accepted");
        }
        Input::Live(Box::new(UdpSource::bind(addr)?))
    } else {
        Input::Synthetic(Box::new(session.source()))
    };
    let total = a.seconds.unwrap_or(match &input {
        Input::Synthetic(s) => s.operator().duration(),
        Input::Recorded { frames, .. } => frames.last().map_or(0.0, |f| f.t_ms() / 1000.0),
        Input::Live(_) => 10.0,
    });
    if let Some(p) = &a.pcap.pcap {
        bail!(
            "--pcap {}: the uHand run sends no UDP datagram to capture (the servo link is serial, \
             over a pseudo-terminal or --serial; landmarks from --udp are not captured)",
            p.display()
        );
    }
    if a.serial.is_some() && a.rec.record.is_some() {
        bail!("--record: not with --serial (the real port's run keeps no per-tick record)");
    }
    let mut sinks = a.rec.open(None)?;
    let progress = bar(total, "uhand run");
    let mut tick = |t: f64| progress.set_position((t * 10.0) as u64);
    if let Some(port) = &a.serial {
        let serial = SerialConfig::new(SerialSpec::arduino_uno())?;
        let rig = RigConfig::new(RigSettings::default())?;
        let out = run_port(&spec.host, serial, &rig, port, input, total, &mut tick)
            .with_context(|| format!("running on serial port {port}"))?;
        progress.finish_and_clear();
        if a.json {
            return print_json(&out);
        }
        outln!(
            "{} frames ({} dropped), {} commands sent, ready after {:.2} s",
            out.frames,
            out.dropped,
            out.serial.frames_sent,
            out.connect_s
        );
        return Ok(());
    }
    let rec = inhand_teleop_uhand::rig::run(&spec, input, &mut tick)?;
    progress.finish_and_clear();
    if let Some(r) = sinks.mcap.as_mut() {
        record::uhand::record(r, &rec)?;
    }
    sinks.finish()?;
    let report = Report::of(&rec, &spec.host.channels);
    if let Some(p) = &a.plot {
        plot(&rec, p)?;
    }
    if a.json {
        return print_json(&report);
    }
    outln!(
        "{} frames, {} dropped; link ready after {:.2} s; {} commands sent",
        report.frames,
        report.dropped,
        report.connect_s,
        report.serial.frames_sent
    );
    if let Some(m) = &report.metrics {
        outln!("{}", table3_text(m));
    } else {
        outln!("no ground truth: robot-side outputs only");
    }
    if let Some(l) = &report.latency_ms {
        outln!(
            "motion to 50 % servo travel: median {:.0} ms, p99 {:.0} ms ({} transitions)",
            l.median,
            l.p99,
            l.transitions
        );
    }
    Ok(())
}
