//! `inhand teleop go1 run`: the pipeline of `inhand_teleop_go1::pipeline` on a synthetic
//! operator (the default), a landmark recording (`--landmarks`) or live landmark datagrams
//! (`--udp`), into the simulated Go1, myCobot and LIMO it starts on loopback and on
//! pseudo-terminals, or into the real robots at `--go1`, `--mycobot` and `--limo`
//! (`docs/teleop/go1.md`, sections 1 and 8). Ctrl-C sends zero velocity before it ends the run.

use std::net::{SocketAddr, ToSocketAddrs};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{Context, Result, bail};
use inhand_plot::series::{Panel, Series, TimeSeries};
use inhand_teleop::landmarks::SourceStats;
use inhand_teleop::operator::{Profile, Script};
use inhand_teleop_go1::go1::detect::Go1Health;
use inhand_teleop_go1::go1::sim::{Go1Pose, Go1SimStats};
use inhand_teleop_go1::pipeline::robots::{LIMO_BAUD, MYCOBOT_BAUD};
use inhand_teleop_go1::pipeline::{
    ArmReport, FrameRecord, Go1Target, InputConfig, LimoReport, Pipeline, PipelineConfig,
    PipelineStats, SerialTarget, default_script,
};
use inhand_teleop_go1::state::Mode;
use serde::Serialize;

use crate::commands::record::{self, RecordArgs, Sinks, Tap};
use crate::commands::teleop::{DEFAULT_PROFILE, OperatorArgs};

#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub operator: OperatorArgs,
    /// A landmark recording (JSONL, the core's format; hands may carry `depth_m` per keypoint,
    /// which is lifted like the depth camera's) instead of the synthetic operator.
    #[arg(long, value_name = "FILE.jsonl", conflicts_with_all = ["udp", "operator", "script"])]
    pub landmarks: Option<PathBuf>,
    /// Receive landmark datagrams on this loopback address (127.0.0.1:PORT) instead of the
    /// synthetic operator.
    #[arg(long, value_name = "ADDR", conflicts_with_all = ["operator", "script"])]
    pub udp: Option<SocketAddr>,
    /// The Go1's HighCmd address (a real robot: 192.168.123.161:8082). Without it a simulated
    /// Go1 runs on 127.0.0.1.
    #[arg(long, value_name = "HOST:PORT")]
    pub go1: Option<String>,
    /// Local UDP port the Go1's HighState is awaited on with `--go1` (0: any; the SDK
    /// client's is 8090).
    #[arg(long, default_value_t = 0)]
    pub state_port: u16,
    /// The myCobot 280's serial port (a real arm: /dev/ttyAMA0 on its Raspberry Pi), behind
    /// the UDP relay. Without it a simulated arm runs on a pseudo-terminal.
    #[arg(long, value_name = "SERIAL")]
    pub mycobot: Option<String>,
    /// The myCobot's baud rate (the 280 Pi's; the 280 M5's is 115200).
    #[arg(long, default_value_t = MYCOBOT_BAUD)]
    pub mycobot_baud: u32,
    /// The LIMO's serial port (a real base: /dev/ttyTHS1), driven in Mecanum mode with the
    /// Go1's base commands. Without it a simulated LIMO runs on a pseudo-terminal.
    #[arg(long, value_name = "SERIAL")]
    pub limo: Option<String>,
    /// The LIMO's baud rate.
    #[arg(long, default_value_t = LIMO_BAUD)]
    pub limo_baud: u32,
    /// Seconds to run (default: the script's or the recording's length; 10 s with `--udp`).
    #[arg(long)]
    pub seconds: Option<f64>,
    /// Seed of the operator, the noise and the depth camera.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Print a JSON summary instead of text.
    #[arg(long)]
    pub json: bool,
    /// Draw states, gestures, base velocity and arm joints over time (SVG or PNG).
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
    #[command(flatten)]
    pub rec: RecordArgs,
    /// Capture every UDP datagram the run sends (`HighCmd`, `HighState`, the myCobot relay's
    /// envelopes) as a pcap file for Wireshark. Not with `--udp`: those datagrams come from
    /// outside the run (capture them on `lo` with tcpdump or Wireshark).
    #[arg(long, value_name = "FILE.pcap", conflicts_with = "udp")]
    pub pcap: Option<PathBuf>,
}

/// What the Go1 received.
#[derive(Serialize)]
struct Go1Report {
    target: String,
    highcmd_sent: u64,
    highstate_received: u64,
    health: Go1Health,
    /// The simulated Go1's own account: packets accepted and refused, and where it walked.
    simulated: Option<(Go1SimStats, Go1Pose)>,
}

#[derive(Serialize)]
struct Robots {
    go1: Go1Report,
    mycobot: ArmReport,
    limo: LimoReport,
}

#[derive(Serialize)]
struct Summary {
    input: String,
    go1: String,
    frames: usize,
    seconds: f64,
    stats: PipelineStats,
    /// What the landmark input delivered and dropped (bad datagrams by kind).
    input_stats: SourceStats,
    go1_health: Go1Health,
    robots: Robots,
    events: Vec<(f64, String)>,
    /// The state machine's transitions: time, from, to.
    transitions: Vec<(f64, Mode, Mode)>,
    /// Ctrl-C ended the run (after zero velocity was sent).
    interrupted: bool,
    warnings: Vec<String>,
}

fn resolve(addr: &str) -> Result<SocketAddr> {
    addr.to_socket_addrs()
        .with_context(|| format!("--go1 {addr}: not HOST:PORT"))?
        .next()
        .with_context(|| format!("--go1 {addr}: no address"))
}

/// The synthetic operator's profile and script (`run`'s default script without `--script`).
pub fn operator_input(operator: &OperatorArgs, seed: u64) -> Result<(Profile, Script)> {
    let name = operator.operator.as_deref().unwrap_or(DEFAULT_PROFILE);
    let profile = Profile::load(name).with_context(|| format!("--operator {name}"))?;
    let script = match &operator.script {
        Some(s) => Script::load(s).with_context(|| format!("--script {s}"))?,
        None => default_script(seed)?,
    };
    Ok((profile, script))
}

fn serial(port: &Option<String>, baud: u32) -> SerialTarget {
    match port {
        Some(path) => SerialTarget::Port {
            path: path.clone(),
            baud,
        },
        None => SerialTarget::Simulated,
    }
}

fn config(a: &Args) -> Result<PipelineConfig> {
    if let Some(s) = a.seconds
        && !(s.is_finite() && s > 0.0 && s <= 3600.0)
    {
        bail!("--seconds {s}: must be a number of seconds in (0, 3600]");
    }
    let input = if let Some(path) = &a.landmarks {
        InputConfig::recording(path)?
    } else if let Some(addr) = a.udp {
        if !addr.ip().is_loopback() {
            bail!("--udp {addr}: only loopback addresses are accepted");
        }
        InputConfig::Udp { addr }
    } else {
        let (profile, script) = operator_input(&a.operator, a.seed)?;
        InputConfig::Operator { profile, script }
    };
    let go1 = match &a.go1 {
        Some(addr) => Go1Target::Address {
            robot: resolve(addr)?,
            state_port: a.state_port,
        },
        None => Go1Target::Simulated,
    };
    Ok(PipelineConfig {
        input,
        seed: a.seed,
        seconds: a.seconds,
        go1,
        mycobot: serial(&a.mycobot, a.mycobot_baud),
        limo: serial(&a.limo, a.limo_baud),
    })
}

fn describe_input(a: &Args, cfg: &PipelineConfig) -> String {
    match &cfg.input {
        InputConfig::Operator { .. } => format!(
            "synthetic operator {} ({})",
            a.operator.operator.as_deref().unwrap_or(DEFAULT_PROFILE),
            a.operator
                .script
                .as_deref()
                .unwrap_or("run's default script")
        ),
        InputConfig::Recorded { name, frames } => {
            format!("recording {name} ({} frames)", frames.len())
        }
        InputConfig::Udp { addr } => format!("landmark datagrams on {addr}"),
    }
}

/// The warnings of a run: what the robots did not confirm and what the input lacked.
fn warnings(p: &Pipeline, s: &Summary) -> Vec<String> {
    let mut w = Vec::new();
    let st = &s.stats;
    if st.highstate_received == 0 {
        w.push(
            "the Go1 sent no HighState: commands were sent, but nothing confirms the robot \
             received them"
                .to_string(),
        );
    }
    if st.unresponsive_stops > 0 {
        w.push(format!(
            "the Go1 ignored commands {} time(s): the dog was stopped",
            st.unresponsive_stops
        ));
    }
    let arm = &s.robots.mycobot;
    if arm.serial.handshakes == 0 {
        w.push(format!(
            "the myCobot ({}) never answered GET_ANGLES: its commands were not written",
            arm.port
        ));
    }
    let limo = &s.robots.limo;
    if limo.serial.handshakes == 0 {
        w.push(format!(
            "the LIMO ({}) never sent feedback: its commands were not written",
            limo.port
        ));
    }
    if st.hand_frames > 0 && st.lifted_frames == 0 {
        w.push(
            "no hand could be lifted to 3-D (recorded or live frames without depth_m): the \
             base and the arm got no motion, only the gestures acted"
                .to_string(),
        );
    }
    let dropped = s.input_stats.dropped.total();
    if dropped > 0 {
        w.push(format!(
            "the landmark input dropped {dropped} bad or stale frame(s) ({:?})",
            s.input_stats.dropped
        ));
    }
    if matches!(p.go1_health(), Go1Health::NoState) && st.highstate_received > 0 {
        w.push("the Go1's HighState stopped during the run".to_string());
    }
    w
}

pub fn run(a: Args) -> Result<()> {
    let cfg = config(&a)?;
    let Sinks { mut mcap, mut pcap } = a.rec.open(a.pcap.as_deref())?;
    let mut tap = Tap::new(pcap.as_mut());
    let input = describe_input(&a, &cfg);
    let mut p = Pipeline::new(cfg)?;
    let go1 = match &a.go1 {
        Some(addr) => addr.clone(),
        None => format!(
            "simulated on {}",
            p.go1_addr().map_or_else(String::new, |s| s.to_string())
        ),
    };
    // Ctrl-C: the loop ends at the next frame and the robots get zero velocity first.
    let interrupt = Arc::new(AtomicBool::new(false));
    let flag = interrupt.clone();
    ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst))
        .context("installing the Ctrl-C handler")?;
    let mut recs = Vec::new();
    let mut channels = mcap.as_mut().map(record::go1::Channels::new).transpose()?;
    // A recording that cannot be written ends the run like Ctrl-C: zero velocity first.
    let mut record_error = None;
    while !interrupt.load(Ordering::SeqCst) {
        match p.step_with(&mut |t, d| tap.write(t, d))? {
            Some(r) => {
                if let (Some(rec), Some(c)) = (mcap.as_mut(), channels.as_mut())
                    && let Err(e) = c.write(rec, &r)
                {
                    record_error = Some(e);
                    break;
                }
                recs.push(r)
            }
            None => break,
        }
    }
    p.halt_with(&mut |t, d| tap.write(t, d))?;
    if let Some(e) = record_error {
        return Err(e);
    }
    tap.done()?;
    Sinks { mcap, pcap }.finish()?;
    let stats = p.stats();
    let mut transitions = Vec::new();
    let mut last = Mode::DogStop;
    for r in &recs {
        if r.mode != last {
            transitions.push((r.t_s, last, r.mode));
            last = r.mode;
        }
    }
    let mut summary = Summary {
        input,
        go1: go1.clone(),
        frames: recs.len(),
        seconds: recs.last().map_or(0.0, |r| r.t_s),
        stats,
        input_stats: p.input_stats(),
        go1_health: p.go1_health(),
        robots: Robots {
            go1: Go1Report {
                target: go1,
                highcmd_sent: stats.highcmd_sent,
                highstate_received: stats.highstate_received,
                health: p.go1_health(),
                simulated: p.go1_report(),
            },
            mycobot: p.mycobot_report(),
            limo: p.limo_report(),
        },
        events: recs
            .iter()
            .filter_map(|r| r.event.map(|g| (r.t_s, g.name().to_string())))
            .collect(),
        transitions,
        interrupted: interrupt.load(Ordering::SeqCst),
        warnings: Vec::new(),
    };
    summary.warnings = warnings(&p, &summary);
    for w in &summary.warnings {
        eprintln!("warning: {w}");
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        print_text(&summary);
    }
    if let Some(path) = &a.plot {
        plot(&recs, path)?;
    }
    Ok(())
}

fn print_text(s: &Summary) {
    println!(
        "go1 run: {} frames, {:.1} s, input {}{}",
        s.frames,
        s.seconds,
        s.input,
        if s.interrupted {
            " (interrupted: zero velocity sent)"
        } else {
            ""
        }
    );
    let g = &s.robots.go1;
    println!(
        "  Go1 {}: HighCmd sent {}, HighState received {}, health {:?}",
        g.target, g.highcmd_sent, g.highstate_received, g.health
    );
    if let Some((st, pose)) = &g.simulated {
        println!(
            "    received {} (accepted {}, bad CRC {}, malformed {}), at x {:.2} m, y {:.2} m",
            st.received, st.accepted, st.bad_crc, st.malformed, pose.x, pose.y
        );
    }
    let m = &s.robots.mycobot;
    println!(
        "  myCobot {} via relay {}: joints sent {}, gripper sent {}, forwarded {}, serial frames {}",
        m.port,
        m.relay,
        m.joint_commands_sent,
        m.gripper_commands_sent,
        m.relay_stats.forwarded,
        m.serial.frames_sent
    );
    if let Some(a) = &m.simulated {
        println!(
            "    received {} (rejected {}, garbage bytes {}), angles {:?} deg, gripper {:.0}",
            a.stats.commands,
            a.stats.rejected,
            a.parser.garbage_bytes,
            a.angles_deg.map(|d| (d * 10.0).round() / 10.0),
            a.gripper
        );
    }
    let l = &s.robots.limo;
    println!(
        "  LIMO {}: serial frames {}, feedback frames read {}",
        l.port, l.serial.frames_sent, l.feedback_parser.frames
    );
    if let Some(b) = &l.simulated {
        println!(
            "    received {} (bad checksum {}), at x {:.2} m, y {:.2} m, yaw {:.2} rad",
            b.stats.commands, b.parser.bad_checksum, b.pose.x, b.pose.y, b.pose.yaw
        );
    }
    let d = s.input_stats.dropped;
    println!(
        "  input: {} received, {} delivered, {} dropped",
        s.input_stats.received,
        s.input_stats.delivered,
        d.total()
    );
    for (t, g) in &s.events {
        println!("  {t:6.2} s  gesture {g}");
    }
    for (t, from, to) in &s.transitions {
        println!("  {t:6.2} s  {} -> {}", from.name(), to.name());
    }
}

/// States, gestures, base velocity and arm joints over time.
pub fn plot(recs: &[FrameRecord], path: &std::path::Path) -> Result<()> {
    let series = |name: &str, f: &dyn Fn(&FrameRecord) -> f64| Series {
        name: name.into(),
        points: recs.iter().map(|r| (r.t_s, f(r))).collect(),
    };
    let panels = vec![
        Panel {
            title: "state (0 DOG_STOP, 1 DOG_MOVE, 2 ARM_HOLD, 3 ARM_TRACK)".into(),
            y_desc: "state".into(),
            series: vec![series("state", &|r| r.mode.index() as f64)],
        },
        Panel {
            title: "fired gesture (0 fist, 1 palm, 2 pinch, 3 switch, 4 empty; -1 none)".into(),
            y_desc: "gesture".into(),
            series: vec![series("event", &|r| {
                r.event.map_or(-1.0, |g| g as u8 as f64)
            })],
        },
        Panel {
            title: "base velocity".into(),
            y_desc: "m/s, rad/s".into(),
            series: vec![
                series("forward", &|r| r.cmd[0]),
                series("side", &|r| r.cmd[1]),
                series("yaw", &|r| r.cmd[2]),
            ],
        },
        Panel {
            title: "arm joints".into(),
            y_desc: "rad".into(),
            series: (0..6)
                .map(|j| series(&format!("J{}", j + 1), &|r| r.joints[j]))
                .collect(),
        },
    ];
    let fig = TimeSeries::new(
        "Go1 with arm: states, gestures, commands",
        "time (s)",
        panels,
    )?;
    inhand_plot::save(&fig, path)?;
    Ok(())
}
