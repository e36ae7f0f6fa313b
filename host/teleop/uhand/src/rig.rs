//! The whole webcam-to-uHand pipeline on one simulated clock (`docs/teleop/uhand.md` section
//! 7): landmark frames arrive with MediaPipe's processing latency, the PC side
//! ([`HostChain`]) turns each into a SET_PULSES frame, the core's serial link writes it into a
//! pseudo-terminal pair, and on the other end the host-built firmware of the simulated Uno
//! ([`HandSim`]) drives the simulated PCA9685 and servos. This is the system of the
//! MediaPipe-to-uHand paper (Sec. 3: webcam, MediaPipe, PC, USB serial at 115200 baud, Arduino
//! Uno, PCA9685, six servos), with the parts the paper leaves open filled as section 7 says.
//!
//! Tick order, every `tick_us` of simulated time `t`:
//! 1. the clock is set to `t`;
//! 2. every landmark frame that has arrived by `t` (capture time plus latency, in order) goes
//!    through the PC side; the newest command is kept;
//! 3. at most every `send_interval_us`, the newest unsent command is submitted to the link
//!    (it keeps one frame: a newer one replaces an unsent one);
//! 4. the link ticks: opens (the Uno resets and boots), waits, pings, writes;
//! 5. the bytes it wrote are read from the other end of the pseudo-terminal and reach the Uno's
//!    UART after the USB-CDC delay (drawn per write); the UART then takes 86.8 us per byte;
//! 6. the simulated hand runs to `t` (firmware, I2C, PCA9685, servos); its replies go back into
//!    the pseudo-terminal for the link to read at the next tick;
//! 7. the servo angles (and, every `sample_us`, the ground truth) are recorded.
//!
//! The real kernel pseudo-terminal sits between the two ends, so after each write the rig waits
//! (in real time, bounded) until the bytes are readable on the other end: the run does not
//! depend on the kernel's scheduling.

use std::collections::VecDeque;
use std::io::{Read, Write};
use std::time::{Duration, Instant};

use inhand_rng::Rng;
use inhand_teleop::clock::{Clock, SimClock, Time};
use inhand_teleop::landmarks::{Frame, LandmarkSource, SourceStats, SyntheticSource, TruthLine};
use inhand_teleop::operator::Operator;
use inhand_teleop::transport::serial::{LinkState, Opener, SerialConfig, SerialLink, SerialStats};
use serialport::{SerialPort, TTYPort};
use thiserror::Error;

use crate::CHANNELS;
use crate::command::CommandState;
use crate::firmware::TwiWrite;
use crate::hand_sim::{HandInput, HandSim, HandSimConfig, HandSimError};
use crate::handshake::PingHandshake;
use crate::pca9685::ChannelOutput;
use crate::pipeline::{HostChain, HostConfig, HostStats, Missing, PipelineError};
use crate::protocol::{Command, Decoder, Reply, Side, Status};
use crate::servo::ServoLoad;
use crate::truth::{TruthMap, joint_space_human};

/// Errors of a run.
#[derive(Debug, Error)]
pub enum RigError {
    #[error(transparent)]
    Pipeline(#[from] PipelineError),
    #[error(transparent)]
    Hand(#[from] HandSimError),
    #[error("pseudo-terminal: {0}")]
    Pty(#[from] serialport::Error),
    #[error("pseudo-terminal I/O: {0}")]
    Io(#[from] std::io::Error),
    #[error("rig setting `{field}` = {value}: {reason}")]
    Setting {
        field: &'static str,
        value: f64,
        reason: &'static str,
    },
    #[error("the serial link never became ready within {waited_s} s of simulated time: {last}")]
    NotReady { waited_s: f64, last: String },
    #[error("the ground truth of the operator could not be measured at t = {t_s} s")]
    Truth { t_s: f64 },
}

/// Raw bytes submitted to the link at a time, bypassing the encoder (a fault injection: garbage
/// and truncated frames at the firmware).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SerialInjection {
    /// Microseconds after the script starts.
    pub at_us: u64,
    pub bytes: Vec<u8>,
}

/// The rig's settings as written; [`RigConfig::new`] checks them.
#[derive(Clone, Debug, PartialEq)]
pub struct RigSettings {
    /// The simulation step, microseconds.
    pub tick_us: u64,
    /// Ground-truth sampling period, microseconds.
    pub sample_us: u64,
    /// Shortest time between two commands sent (50 Hz: docs section 2, rate).
    pub send_interval_us: u64,
    /// The Uno's bootloader after the reset that opening the port causes: bytes sent before it
    /// ends are lost.
    pub uno_boot_us: u64,
    /// The USB-CDC delay, uniform in this range, milliseconds.
    pub usb_cdc_ms: [f64; 2],
    /// Fault: the first this-many opens fail (the Uno is unplugged).
    pub unplugged_opens: u32,
    pub injections: Vec<SerialInjection>,
    /// Longest wait for the link to become ready, seconds of simulated time.
    pub connect_timeout_s: f64,
    /// Time run after the last frame before STATUS is read, seconds.
    pub settle_s: f64,
    /// The servos' loads: the fingers pull their tendons, the wrist turns free.
    pub load: [ServoLoad; CHANNELS],
    pub seed: u64,
}

impl Default for RigSettings {
    fn default() -> Self {
        Self {
            tick_us: 1_000,
            sample_us: 10_000,
            send_interval_us: 20_000,
            uno_boot_us: 1_000_000,
            usb_cdc_ms: [1.0, 4.0],
            unplugged_opens: 0,
            injections: Vec::new(),
            connect_timeout_s: 30.0,
            settle_s: 0.5,
            load: [
                ServoLoad::Tendon,
                ServoLoad::Tendon,
                ServoLoad::Tendon,
                ServoLoad::Tendon,
                ServoLoad::Tendon,
                ServoLoad::Free,
            ],
            seed: 1,
        }
    }
}

/// A checked [`RigSettings`].
#[derive(Clone, Debug, PartialEq)]
pub struct RigConfig(RigSettings);

impl RigConfig {
    pub fn new(s: RigSettings) -> Result<Self, RigError> {
        let bad = |field, value: f64, reason| {
            Err(RigError::Setting {
                field,
                value,
                reason,
            })
        };
        for (field, v) in [
            ("tick_us", s.tick_us),
            ("sample_us", s.sample_us),
            ("send_interval_us", s.send_interval_us),
        ] {
            if v == 0 || v > 1_000_000 {
                return bad(field, v as f64, "must be 1 us to 1 s");
            }
        }
        let [lo, hi] = s.usb_cdc_ms;
        if !(lo.is_finite() && hi.is_finite() && lo >= 0.0 && hi >= lo && hi <= 100.0) {
            return bad("usb_cdc_ms", hi, "must be 0 <= lo <= hi <= 100 ms");
        }
        for (field, v) in [
            ("connect_timeout_s", s.connect_timeout_s),
            ("settle_s", s.settle_s),
        ] {
            if !(v.is_finite() && (0.0..=3600.0).contains(&v)) {
                return bad(field, v, "must be 0 to 3600 s");
            }
        }
        Ok(Self(s))
    }

    pub fn settings(&self) -> &RigSettings {
        &self.0
    }
}

/// Where the landmark frames come from.
pub enum Input {
    /// The synthetic operator through the noise models; the truth is the operator itself.
    Synthetic(Box<SyntheticSource>),
    /// A recording, frames arriving at their timestamps; with its truth sidecar when there is one
    /// (and the camera's focal length to rebuild the noise-free landmarks).
    Recorded {
        frames: Vec<Frame>,
        truth: Option<(Vec<TruthLine>, f64)>,
        stats: SourceStats,
    },
    /// A live source (UDP): frames arrive when polled; the rig paces the simulated clock with the
    /// wall clock.
    Live(Box<dyn LandmarkSource>),
}

/// One landmark frame's passage through the PC side.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameLog {
    /// Capture and arrival, seconds after the script start.
    pub capture_s: f64,
    pub arrival_s: f64,
    pub measured: Option<[f64; CHANNELS]>,
    pub filtered: Option<[f64; CHANNELS]>,
    pub missing: Option<Missing>,
    pub command: [f64; CHANNELS],
    pub pulses: [u16; CHANNELS],
    pub state: CommandState,
}

/// Everything a run recorded.
#[derive(Clone, Debug)]
pub struct RunRecord {
    /// Nominal frame period of the input, seconds (median of the capture-time differences).
    pub frame_period_s: f64,
    pub frames: Vec<FrameLog>,
    /// Servo shaft angles every tick: (seconds after the script start, degrees).
    pub robot: Vec<(f64, [f64; CHANNELS])>,
    /// The angle each PCA9685 output's pulse stands for, every tick (NaN while it sends none).
    pub pca: Vec<(f64, [f64; CHANNELS])>,
    /// `s_truth` samples (servo space) and the operator's joint-space values.
    pub truth: Vec<(f64, [f64; CHANNELS])>,
    pub joints: Vec<(f64, [f64; CHANNELS])>,
    pub host: HostStats,
    pub source: SourceStats,
    pub link: SerialStats,
    /// Simulated time from the start to the link's first Ready, seconds.
    pub connect_s: f64,
    /// Commands replaced by a newer one before they were sent (the 50 Hz send limit).
    pub coalesced: u64,
    /// The STATUS reply read at the end.
    pub status: Option<Status>,
    /// Per command: first channel write's START to the last one's STOP, microseconds.
    pub i2c_us: Vec<f64>,
    /// Per channel write: its STOP to the next PWM period start, microseconds.
    pub pwm_align_us: Vec<f64>,
    /// Per write: the drawn USB-CDC delay, microseconds.
    pub usb_cdc_us: Vec<f64>,
    /// Per frame: capture to arrival, milliseconds.
    pub landmark_latency_ms: Vec<f64>,
    /// Per frame: wall-clock compute of the PC side, microseconds.
    pub compute_us: Vec<f64>,
}

/// Opens "the port": the PC end of the pseudo-terminal pair, or fails while unplugged.
struct PtyOpener {
    master: TTYPort,
    unplugged: u32,
}

impl Opener for PtyOpener {
    type Port = TTYPort;

    fn name(&self) -> String {
        "the simulated Uno (pseudo-terminal)".into()
    }

    fn open(&mut self) -> Result<TTYPort, serialport::Error> {
        if self.unplugged > 0 {
            self.unplugged -= 1;
            return Err(serialport::Error::new(
                serialport::ErrorKind::NoDevice,
                "the simulated Uno is unplugged",
            ));
        }
        let mut port = self.master.try_clone_native()?;
        SerialPort::set_timeout(&mut port, Duration::ZERO)?;
        Ok(port)
    }
}

/// Waits (real time, bounded) until `port` has at least `n` bytes to read.
fn await_bytes(port: &TTYPort, n: usize) -> Result<(), RigError> {
    let deadline = Instant::now() + Duration::from_millis(500);
    while (port.bytes_to_read()? as usize) < n && Instant::now() < deadline {
        std::thread::sleep(Duration::from_micros(20));
    }
    Ok(())
}

/// The simulated Uno's end of the wire: the bootloader window, the USB-CDC queue, the hand.
struct UnoEnd {
    device: TTYPort,
    probe: TTYPort,
    hand: Option<HandSim>,
    hand_config: HandSimConfig,
    /// When the current hand's clock read zero (absolute simulated microseconds).
    origin_us: u64,
    boot_until_us: Option<u64>,
    opens_seen: u64,
    queue: VecDeque<(u64, Vec<u8>)>,
    rng: Rng,
    angles: [f64; CHANNELS],
    outputs: [ChannelOutput; CHANNELS],
}

impl UnoEnd {
    fn step(
        &mut self,
        now_us: u64,
        opens: u64,
        sent: usize,
        cfg: &RigSettings,
        rec: &mut RunRecord,
    ) -> Result<(), RigError> {
        if opens > self.opens_seen {
            // Opening the port pulls DTR: the Uno resets and its bootloader runs.
            self.opens_seen = opens;
            if self.hand.is_none() {
                self.boot_until_us = Some(now_us + cfg.uno_boot_us);
            }
        }
        if sent > 0 {
            await_bytes(&self.device, sent)?;
            let mut buf = vec![0u8; sent.max(self.device.bytes_to_read()? as usize)];
            let n = self.device.read(&mut buf)?;
            buf.truncate(n);
            let [lo, hi] = cfg.usb_cdc_ms;
            let cdc_us = (self.rng.range_f64(lo, hi) * 1000.0).round() as u64;
            rec.usb_cdc_us.push(cdc_us as f64);
            self.queue.push_back((now_us + cdc_us, buf));
        }
        if let Some(until) = self.boot_until_us
            && now_us >= until
        {
            self.boot_until_us = None;
            self.hand = Some(HandSim::new(&self.hand_config)?);
            self.origin_us = until;
            // What arrived during the bootloader is gone.
            self.queue.retain(|(at, _)| *at >= until);
        }
        let Some(mut hand) = self.hand.take() else {
            self.queue.retain(|(at, _)| *at > now_us);
            return Ok(());
        };
        let mut hand_t = self.origin_us + hand.time_us();
        let mut tx = Vec::new();
        let mut twi: Vec<TwiWrite> = Vec::new();
        let load = cfg.load;
        let mut feed = |hand: &mut HandSim, at: u64, rx: &[u8], hand_t: &mut u64| {
            let out = hand.tick(HandInput {
                rx,
                dt_us: at.saturating_sub(*hand_t),
                load,
            });
            *hand_t = at.max(*hand_t);
            tx.extend(out.tx);
            twi.extend(out.twi);
            (out.angles_deg, out.outputs)
        };
        while let Some((at, _)) = self.queue.front()
            && *at <= now_us
        {
            let (at, bytes) = self.queue.pop_front().expect("front exists");
            feed(&mut hand, at, &[], &mut hand_t);
            let (a, o) = feed(&mut hand, at, &bytes, &mut hand_t);
            self.angles = a;
            self.outputs = o;
        }
        let (a, o) = feed(&mut hand, now_us, &[], &mut hand_t);
        self.angles = a;
        self.outputs = o;
        let writes: Vec<&TwiWrite> = twi
            .iter()
            .filter(|w| (0x06..=0x45).contains(&w.bytes.first().copied().unwrap_or(0)))
            .collect();
        if let (Some(first), Some(last)) = (writes.first(), writes.last()) {
            rec.i2c_us.push((last.end_us - first.start_us) as f64);
        }
        for w in &writes {
            if let Some(timing) = hand.pca().output(w.end_us).timing {
                let since = (w.end_us as f64 - timing.origin_us).rem_euclid(timing.period_us);
                rec.pwm_align_us.push(timing.period_us - since);
            }
        }
        self.hand = Some(hand);
        if !tx.is_empty() {
            let before = self.probe.bytes_to_read()? as usize;
            self.device.write_all(&tx)?;
            self.device.flush()?;
            await_bytes(&self.probe, before + tx.len())?;
        }
        Ok(())
    }
}

/// Where frames come from, with the truth beside them.
struct Frames {
    input: Input,
    /// The next frame and its arrival, seconds of script time.
    next: Option<(f64, Frame)>,
    /// Recorded input: the index of the next frame.
    cursor: usize,
    last_arrival: f64,
    end_s: f64,
}

impl Frames {
    fn pull(&mut self, script_s: f64) -> Option<(f64, Frame)> {
        if self.next.is_none() {
            self.next = match &mut self.input {
                Input::Synthetic(src) => src.next_frame().map(|f| {
                    let a = (f.arrival_ms / 1000.0).max(self.last_arrival);
                    (a, f.frame)
                }),
                Input::Recorded { frames, .. } => {
                    let f = frames.get(self.cursor).cloned();
                    self.cursor += 1;
                    f.map(|f| ((f.t_ms() / 1000.0).max(self.last_arrival), f))
                }
                Input::Live(src) => src.poll().map(|f| (script_s, f)),
            };
        }
        match &self.next {
            Some((a, _)) if *a <= script_s && *a <= self.end_s => {
                self.last_arrival = *a;
                self.next.take()
            }
            _ => None,
        }
    }

    fn ended(&self, script_s: f64) -> bool {
        if script_s > self.end_s {
            return true;
        }
        match &self.input {
            Input::Synthetic(src) => self.next.is_none() && src.ended(),
            Input::Recorded { frames, .. } => self.next.is_none() && self.cursor >= frames.len(),
            Input::Live(_) => false,
        }
    }

    fn stats(&self) -> SourceStats {
        match &self.input {
            Input::Synthetic(src) => *src.stats(),
            Input::Recorded { stats, .. } => *stats,
            Input::Live(src) => *src.stats(),
        }
    }
}

/// What the rig needs besides the input.
#[derive(Clone, Debug)]
pub struct RigSpec {
    pub host: HostConfig,
    pub hand: HandSimConfig,
    pub serial: SerialConfig,
    pub rig: RigConfig,
    /// Stop after this many seconds of script time (the input's end when `None`).
    pub seconds: Option<f64>,
}

/// The truth of the run: the operator at any time, or a recording's sidecar at its frames.
enum Truth {
    Operator(Box<Operator>),
    Lines(Vec<TruthLine>, usize),
    None,
}

/// Run the pipeline on `input`; `progress` gets the script time reached, seconds.
pub fn run(
    spec: &RigSpec,
    input: Input,
    progress: &mut dyn FnMut(f64),
) -> Result<RunRecord, RigError> {
    let cfg = spec.rig.settings();
    let mut chain = HostChain::new(&spec.host)?;
    let truth_map = |focal: f64| {
        TruthMap::new(
            spec.host.calibration,
            spec.host.channels,
            spec.host.map,
            focal,
        )
    };
    let (mut truth, map) = match &input {
        Input::Synthetic(src) => {
            let op = src.operator().clone();
            let focal = op.camera().focal_px();
            (Truth::Operator(Box::new(op)), Some(truth_map(focal)))
        }
        Input::Recorded {
            truth: Some((lines, focal)),
            ..
        } => (Truth::Lines(lines.clone(), 0), Some(truth_map(*focal))),
        _ => (Truth::None, None),
    };
    let paced = matches!(input, Input::Live(_));
    let script_end = match (&input, spec.seconds) {
        (_, Some(s)) => s,
        (Input::Synthetic(src), None) => src.operator().duration(),
        (Input::Recorded { frames, .. }, None) => frames.last().map_or(0.0, |f| f.t_ms() / 1000.0),
        (Input::Live(_), None) => 10.0,
    };
    let mut frames = Frames {
        input,
        next: None,
        cursor: 0,
        last_arrival: f64::NEG_INFINITY,
        end_s: script_end,
    };

    let (master, device) = TTYPort::pair()?;
    let probe = master.try_clone_native()?;
    let clock = SimClock::new(Time::from_nanos(0));
    let mut link = SerialLink::new(
        spec.serial,
        PtyOpener {
            master,
            unplugged: cfg.unplugged_opens,
        },
        PingHandshake::new(),
        clock.now(),
    );
    let mut uno = UnoEnd {
        device,
        probe,
        hand: None,
        hand_config: spec.hand.clone(),
        origin_us: 0,
        boot_until_us: None,
        opens_seen: 0,
        queue: VecDeque::new(),
        rng: Rng::new(inhand_rng::mix(cfg.seed, 0xcdc)),
        angles: spec.hand.initial_deg,
        outputs: [ChannelOutput::Off; CHANNELS],
    };
    let mut rec = RunRecord {
        frame_period_s: 0.0,
        frames: Vec::new(),
        robot: Vec::new(),
        pca: Vec::new(),
        truth: Vec::new(),
        joints: Vec::new(),
        host: HostStats::default(),
        source: SourceStats::default(),
        link: SerialStats::default(),
        connect_s: 0.0,
        coalesced: 0,
        status: None,
        i2c_us: Vec::new(),
        pwm_align_us: Vec::new(),
        usb_cdc_us: Vec::new(),
        landmark_latency_ms: Vec::new(),
        compute_us: Vec::new(),
    };
    let mut injections: VecDeque<SerialInjection> = cfg.injections.clone().into();
    let mut decoder = Decoder::new(Side::Host);
    let mut pending: Option<Vec<u8>> = None;
    let mut last_send_us: Option<u64> = None;
    let mut script_t0: Option<u64> = None;
    let mut end_at: Option<u64> = None;
    let mut status_asked: Option<u64> = None;
    let mut t_us: u64 = 0;
    let timeout_us = (cfg.connect_timeout_s * 1e6) as u64;
    let wall = Instant::now();
    loop {
        t_us += cfg.tick_us;
        clock
            .set(Time::from_nanos(t_us.saturating_mul(1000)))
            .expect("the rig's clock only moves forward");
        if paced {
            let ahead = Duration::from_micros(t_us).saturating_sub(wall.elapsed());
            std::thread::sleep(ahead);
        }
        // 2. Frames that have arrived.
        if let Some(t0) = script_t0 {
            let script_s = (t_us - t0) as f64 * 1e-6;
            while let Some((arrival, frame)) = frames.pull(script_s) {
                let started = Instant::now();
                let out = chain.process(&frame);
                rec.compute_us.push(started.elapsed().as_secs_f64() * 1e6);
                rec.landmark_latency_ms.push((arrival - out.t_s) * 1000.0);
                if pending.replace(out.bytes.clone()).is_some() {
                    rec.coalesced += 1;
                }
                rec.frames.push(FrameLog {
                    capture_s: out.t_s,
                    arrival_s: arrival,
                    measured: out.measured,
                    filtered: out.filtered,
                    missing: out.missing,
                    command: out.command.map(|a| a.deg()),
                    pulses: out.pulses,
                    state: out.state,
                });
            }
            while let Some(inj) = injections.front()
                && inj.at_us <= t_us - t0
            {
                let inj = injections.pop_front().expect("front exists");
                link.submit(inj.bytes);
            }
            // 3. The send limit.
            let due = last_send_us.is_none_or(|l| t_us - l >= cfg.send_interval_us);
            if due
                && !link.has_pending()
                && let Some(bytes) = pending.take()
            {
                link.submit(bytes);
                last_send_us = Some(t_us);
            }
            progress(script_s);
            if end_at.is_none() && frames.ended(script_s) {
                end_at = Some(t_us + (cfg.settle_s * 1e6) as u64);
            }
        }
        // 4. The link.
        let before = link.stats().bytes_sent;
        let state = link.tick(&clock);
        let stats = link.stats();
        let sent = (stats.bytes_sent - before) as usize;
        if script_t0.is_none() {
            if state == LinkState::Ready {
                script_t0 = Some(t_us);
                rec.connect_s = t_us as f64 * 1e-6;
            } else if t_us > timeout_us {
                return Err(RigError::NotReady {
                    waited_s: cfg.connect_timeout_s,
                    last: link
                        .last_error()
                        .map_or_else(|| format!("{state:?}"), |e| e.to_string()),
                });
            }
        }
        // 5.-6. The Uno's end.
        uno.step(t_us, stats.opens, sent, cfg, &mut rec)?;
        for frame in decoder.push_all(&link.take_received()) {
            if let Ok(Reply::Status(s)) = Reply::from_frame(&frame) {
                rec.status = Some(s);
            }
        }
        // 7. Record.
        if let Some(t0) = script_t0 {
            let ts = (t_us - t0) as f64 * 1e-6;
            rec.robot.push((ts, uno.angles));
            rec.pca.push((
                ts,
                uno.outputs.map(|o| match o {
                    ChannelOutput::Pulse { width_us } => (width_us - 500.0) * 180.0 / 2000.0,
                    _ => f64::NAN,
                }),
            ));
            let on_sample = (t_us - t0).is_multiple_of(cfg.sample_us);
            sample_truth(&mut truth, map.as_ref(), ts, on_sample, &mut rec)?;
        }
        if let Some(end) = end_at
            && t_us >= end
        {
            match status_asked {
                None => {
                    link.submit(Command::Status.encode());
                    status_asked = Some(t_us);
                }
                Some(asked) => {
                    let waited = t_us - asked;
                    if rec.status.is_some() || waited > 300_000 {
                        break;
                    }
                }
            }
        }
    }
    rec.host = chain.stats();
    rec.source = frames.stats();
    rec.link = link.stats();
    let mut dts: Vec<f64> = rec
        .frames
        .windows(2)
        .map(|w| w[1].capture_s - w[0].capture_s)
        .filter(|d| *d > 0.0)
        .collect();
    dts.sort_by(f64::total_cmp);
    rec.frame_period_s = dts.get(dts.len() / 2).copied().unwrap_or(0.0);
    Ok(rec)
}

fn sample_truth(
    truth: &mut Truth,
    map: Option<&TruthMap>,
    ts: f64,
    on_sample: bool,
    rec: &mut RunRecord,
) -> Result<(), RigError> {
    let Some(map) = map else { return Ok(()) };
    match truth {
        Truth::Operator(op) if on_sample => {
            let h = op.sample(ts);
            let a = map.angles(&h).map_err(|_| RigError::Truth { t_s: ts })?;
            rec.truth.push((ts, a));
            rec.joints.push((ts, joint_space_human(&h.joints)));
        }
        Truth::Lines(lines, next) => {
            while let Some(line) = lines.get(*next)
                && line.t_ms / 1000.0 <= ts
            {
                *next += 1;
                let t = line.t_ms / 1000.0;
                let a = map
                    .angles(&line.truth)
                    .map_err(|_| RigError::Truth { t_s: t })?;
                rec.truth.push((t, a));
                rec.joints.push((t, joint_space_human(&line.truth.joints)));
            }
        }
        Truth::Operator(_) | Truth::None => {}
    }
    Ok(())
}

/// The ground-truth sidecar beside a landmark recording: `NAME.jsonl` -> `NAME.truth.jsonl`.
pub fn truth_path(landmarks: &std::path::Path) -> std::path::PathBuf {
    let stem = landmarks
        .file_stem()
        .map_or_else(String::new, |s| s.to_string_lossy().into_owned());
    landmarks.with_file_name(format!("{stem}.truth.jsonl"))
}

/// What a run on a real port did (no simulated hand: robot-side counters only).
#[derive(Clone, Debug, serde::Serialize)]
pub struct PortRun {
    pub frames: u64,
    pub dropped: u64,
    pub host: HostStats,
    pub source: SourceStats,
    pub serial: SerialStats,
    /// Seconds until the link first became ready.
    pub connect_s: f64,
}

/// The PC side on a real serial port, paced by the wall clock: the link opens `port` (the Uno
/// resets), waits, pings, and only then do frames flow; a missing or unplugged port is reopened
/// with backoff. Fails when the link is not ready within the connect timeout, naming why.
pub fn run_port(
    host: &HostConfig,
    serial: SerialConfig,
    rig: &RigConfig,
    port: &str,
    input: Input,
    seconds: f64,
    progress: &mut dyn FnMut(f64),
) -> Result<PortRun, RigError> {
    use inhand_teleop::clock::MonotonicClock;
    use inhand_teleop::transport::serial::PortPath;
    let cfg = rig.settings();
    let mut chain = HostChain::new(host)?;
    let clock = MonotonicClock::new();
    let opener = PortPath::new(port, 115_200).map_err(|e| RigError::NotReady {
        waited_s: 0.0,
        last: e.to_string(),
    })?;
    let mut link = SerialLink::new(serial, opener, PingHandshake::new(), clock.now());
    let start = Instant::now();
    let mut frames = Frames {
        input,
        next: None,
        cursor: 0,
        last_arrival: f64::NEG_INFINITY,
        end_s: seconds,
    };
    let mut ready_at: Option<Instant> = None;
    let mut pending: Option<Vec<u8>> = None;
    let mut last_send: Option<Instant> = None;
    let send_every = Duration::from_micros(cfg.send_interval_us);
    loop {
        let state = link.tick(&clock);
        if ready_at.is_none() {
            if state == LinkState::Ready {
                ready_at = Some(Instant::now());
            } else if start.elapsed().as_secs_f64() > cfg.connect_timeout_s {
                return Err(RigError::NotReady {
                    waited_s: cfg.connect_timeout_s,
                    last: link
                        .last_error()
                        .map_or_else(|| format!("{state:?}"), |e| e.to_string()),
                });
            }
        }
        if let Some(t0) = ready_at {
            let script_s = t0.elapsed().as_secs_f64();
            while let Some((_, frame)) = frames.pull(script_s) {
                pending = Some(chain.process(&frame).bytes);
            }
            if last_send.is_none_or(|l| l.elapsed() >= send_every)
                && let Some(bytes) = pending.take()
            {
                link.submit(bytes);
                last_send = Some(Instant::now());
            }
            progress(script_s);
            if frames.ended(script_s) {
                break;
            }
        }
        std::thread::sleep(Duration::from_micros(cfg.tick_us));
    }
    let source = frames.stats();
    Ok(PortRun {
        frames: chain.stats().frames,
        dropped: source.dropped.total(),
        host: chain.stats(),
        source,
        serial: link.stats(),
        connect_s: ready_at.map_or(0.0, |r| (r - start).as_secs_f64()),
    })
}
