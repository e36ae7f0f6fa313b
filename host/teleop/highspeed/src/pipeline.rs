//! The whole 1 kHz chain of the high-speed hand paper in one time loop (Sec. 3 and 4: the
//! 1000 fps camera, the CNN in its own process, ROI tracking fused by Eq. 5, polar features,
//! the decision tree, the debounce, the link to the real-time controller and the hand;
//! `docs/teleop/highspeed.md` section 9).
//!
//! [`Pipeline`] owns every stage by value and [`Pipeline::tick`] runs one frame in this order:
//!
//! 1. the camera renders frame k (its exposure ends at k ms + 0.5 ms); a dropped frame
//!    (fault) never reaches the image PC;
//! 2. the CNN stage: results due by now go to the tracker (a NaN result is injected here as a
//!    fault); the CNN, free, takes the newest frame (low-latency) or every T-th frame
//!    (high-accuracy), which then waits for its result at most the timeout;
//! 3. ROI tracking and Eq. 5 fusion, the polar features (calibrated on the first CNN result:
//!    the sequences start with the hand open), the tree, the debounce, the 80-byte datagram;
//! 4. the network path (the core's fault injector, then a real socket on 127.0.0.1);
//! 5. one controller tick on what arrived, one plant tick.
//!
//! The CNN runs in its own thread ([`CnnWorker`]). In simulated time (the default, and every
//! test) the delays are drawn from the delay model and the loop takes a result when the
//! simulated clock reaches its arrival, waiting for the thread if it is still computing, so a
//! run is a pure function of its seed however fast the machine is. [`Pipeline::run_live`]
//! paces the same stages at real 1 kHz wall time instead, with the worker holding its results
//! back by the drawn delays, and counts the frames whose result missed its 1 ms slot.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use inhand_rng::{Rng, mix};
use inhand_teleop::clock::Time;
use inhand_teleop::runtime::latency::Summary;
use inhand_teleop::transport::udp::Datagram;
use serde::Serialize;
use thiserror::Error;

use crate::camera::{CameraConfig, CameraError, Frame, HighSpeedCamera, Rendered};
use crate::cnn::CnnEngine;
use crate::cnn_worker::CnnWorker;
use crate::controller::{
    ControlOutput, Controller, ControllerConfig, ControllerError, ControllerSpec, ControllerStats,
    settling_samples,
};
use crate::debounce::{Debounce, DebounceConfig, DebounceError};
use crate::delay::DelayModel;
use crate::features::PolarFeatures;
use crate::link::{
    self, Flags, NetworkPath, NetworkSpec, Outgoing, PathError, PathStats, ReceiverStats, Sender,
};
use crate::plant::{HandPlant, JOINTS, Joint, PlantConfig, PlantError};
use crate::points::{GraspLabel, HandPoints, Px};
use crate::sequence::Sequence;
use crate::track::TrackSettings;
use crate::track::{CnnResult, Mode, TrackConfig, TrackError, TrackStats, Tracker};
use crate::tree::Cart;

/// Errors of the pipeline, one per stage.
#[derive(Debug, Error)]
pub enum PipelineError {
    #[error("camera: {0}")]
    Camera(#[from] CameraError),
    #[error("tracker: {0}")]
    Track(#[from] TrackError),
    #[error("debounce: {0}")]
    Debounce(#[from] DebounceError),
    #[error("link: {0}")]
    Path(#[from] PathError),
    #[error("controller: {0}")]
    Controller(#[from] ControllerError),
    #[error("plant: {0}")]
    Plant(#[from] PlantError),
    #[error("frames = {0}: must be in 1..=100000")]
    Frames(u32),
    #[error("live seconds = {0}: must be finite and in (0, 600]")]
    Seconds(f64),
    #[error("fault {field} = {value}: {reason}")]
    Fault {
        field: &'static str,
        value: u64,
        reason: &'static str,
    },
    #[error("the CNN thread stopped")]
    WorkerGone,
}

/// Faults the loop injects itself (the network's are in [`NetworkSpec`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct LoopFaults {
    /// From this frame on the CNN never answers (stuck).
    pub cnn_stuck_from: Option<u64>,
    /// Every n-th CNN result arrives as NaN.
    pub cnn_nan_every: Option<u32>,
    /// Every n-th camera frame is dropped (frames n-1, 2n-1, ...).
    pub drop_every: Option<u32>,
    /// From this frame on the LED gives half the light.
    pub dim_from: Option<u64>,
}

/// One run's settings.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PipelineConfig {
    pub sequence: Sequence,
    pub mode: Mode,
    pub debounce_frames: u16,
    pub frames: u32,
    /// Seeds the operator, the camera noise, the oracle and the CNN delays.
    pub seed: u64,
    pub camera: CameraConfig,
    pub network: NetworkSpec,
    pub faults: LoopFaults,
}

impl PipelineConfig {
    /// The paper's run of `sequence`: high-accuracy mode with T = 10 for the Exp. 1-B grasps
    /// (as the paper ran them), low-latency mode for Exp. 1-A, debounce 10 frames, 1000
    /// frames, the 2-3 ms network without faults.
    pub fn paper(sequence: Sequence, seed: u64) -> PipelineConfig {
        PipelineConfig {
            sequence,
            mode: match sequence {
                Sequence::OpenClose => Mode::LowLatency,
                Sequence::Power | Sequence::Precision => Mode::high_accuracy(),
            },
            debounce_frames: crate::debounce::DEFAULT_FRAMES,
            frames: 1000,
            seed,
            camera: CameraConfig::default(),
            network: NetworkSpec::paper(),
            faults: LoopFaults::default(),
        }
    }
}

/// What one frame produced.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameRecord {
    pub frame: u64,
    /// The frame reached the image PC (false: dropped by the camera fault).
    pub received: bool,
    /// The points sent (the tracker's Q).
    pub points: HandPoints,
    /// The truth at mid-exposure.
    pub truth: HandPoints,
    pub raw: Option<GraspLabel>,
    pub decided: Option<GraspLabel>,
    pub flags: Flags,
    pub cnn_updated: bool,
    /// From the end of the exposure to the datagram leaving, ms (the paper's 1 ms slot plus
    /// the high-accuracy wait).
    pub result_ms: f64,
    /// Wall time of tracking, fusion, features, tree, debounce and encoding, ns.
    pub compute_ns: u64,
    pub control: ControlOutput,
    /// Joint angles after this tick, rad.
    pub theta: [f64; JOINTS],
}

/// The image PC's output for one frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImagePcOut {
    /// The tracker's Q.
    pub points: HandPoints,
    /// The tree's label (`None` before the calibration).
    pub raw: Option<GraspLabel>,
    /// The debounced label sent.
    pub decided: Option<GraspLabel>,
    pub flags: Flags,
    pub cnn_updated: bool,
    /// This frame calibrated the hand size.
    pub calibrated_now: bool,
}

/// The image PC's per-frame work after the CNN hand-over (step 3): ROI tracking and Eq. 5
/// fusion, the polar features (calibrated on the first CNN result), the tree, the debounce and
/// the 80-byte datagram.
pub struct ImagePc {
    tracker: Tracker,
    features: PolarFeatures,
    tree: Cart,
    debounce: Debounce,
    sender: Sender,
}

impl ImagePc {
    pub fn new(track: TrackSettings, tree: Cart, debounce: DebounceConfig) -> ImagePc {
        ImagePc {
            tracker: Tracker::new(track),
            features: PolarFeatures::new(),
            tree,
            debounce: Debounce::new(debounce),
            sender: Sender::new(),
        }
    }

    /// A CNN result has arrived (false: discarded by the tracker).
    pub fn push_cnn(&mut self, r: CnnResult) -> bool {
        self.tracker.push_cnn(r)
    }

    pub fn tracker(&self) -> &Tracker {
        &self.tracker
    }

    /// One frame: the output and the datagram, stamped as sent at `t_send_ns`.
    pub fn process(
        &mut self,
        frame: &Frame,
        t_send_ns: u64,
    ) -> (ImagePcOut, [u8; link::DATAGRAM_LEN]) {
        let out = self.tracker.push_frame(frame);
        let calibrated_now = out.cnn_updated
            && self.features.calibration().is_none()
            && self.features.calibrate(&out.points).is_ok();
        let raw = self
            .features
            .process(&out.points)
            .ok()
            .map(|f| self.tree.predict(&f));
        let decision = self.debounce.process(raw);
        let flags = Flags::empty()
            .with(Flags::STABLE, decision.label.is_some())
            .with(Flags::CNN_STALE, out.cnn_stale)
            .with(Flags::FINGER_LOST, out.any_lost())
            .with(
                Flags::HIGH_ACCURACY,
                matches!(self.tracker.config().mode, Mode::HighAccuracy { .. }),
            )
            .with(Flags::CALIBRATED, self.features.calibration().is_some());
        let bytes = self.sender.process(
            &Outgoing {
                t_exposure_end_ns: frame.t_ns(),
                label: decision.label,
                flags,
                cnn_age_frames: u16::try_from(out.cnn_age_frames).unwrap_or(u16::MAX),
                points: out.points,
            },
            t_send_ns,
        );
        let v = ImagePcOut {
            points: out.points,
            raw,
            decided: decision.label,
            flags,
            cnn_updated: out.cnn_updated,
            calibrated_now,
        };
        (v, bytes)
    }
}

/// The CNN's schedule in simulated time (ms, frame k's exposure ends at k).
struct Job {
    frame: u64,
    arrival: f64,
    /// False when the CNN is stuck: the thread never got the frame and no result comes.
    offered: bool,
}

struct CnnStage {
    worker: CnnWorker,
    model: DelayModel,
    rng: Rng,
    job: Option<Job>,
    /// Results taken from the thread, not yet due.
    done: VecDeque<(f64, CnnResult)>,
    free_at: f64,
    /// High-accuracy: a timeout happened and no result came since (do not wait again).
    degraded: bool,
    results: u64,
    compute_ms: f64,
}

impl CnnStage {
    fn start(&mut self, r: &Rendered, at: f64, stuck: bool) -> Result<(), PipelineError> {
        let arrival = if stuck {
            f64::INFINITY
        } else {
            // The thread is idle here: every earlier job's result was collected.
            if !self.worker.offer(r) {
                return Err(PipelineError::WorkerGone);
            }
            at + self.model.sample_ms(&mut self.rng)
        };
        self.free_at = arrival;
        self.job = Some(Job {
            frame: r.frame.index(),
            arrival,
            offered: !stuck,
        });
        Ok(())
    }

    /// Takes the running job's result from the thread (waiting for it) into `done`.
    fn collect(&mut self) -> Result<(), PipelineError> {
        if let Some(job) = self.job.take().filter(|j| j.offered) {
            let r = self
                .worker
                .wait(Duration::from_secs(600))
                .ok_or(PipelineError::WorkerGone)?;
            debug_assert_eq!(r.result.frame_index, job.frame);
            self.compute_ms += r.compute_ms;
            self.done.push_back((job.arrival, r.result));
        }
        Ok(())
    }
}

/// The pipeline: every stage, owned.
pub struct Pipeline {
    config: PipelineConfig,
    camera: HighSpeedCamera,
    cur: Rendered,
    prev: Option<Rendered>,
    cnn: CnnStage,
    image: ImagePc,
    /// Datagrams waiting for their send time.
    outbox: VecDeque<(Time, [u8; link::DATAGRAM_LEN])>,
    path: NetworkPath,
    controller: Controller,
    /// The controller's postures per grasp (for the in-band measurement).
    postures: [[f64; JOINTS]; 3],
    plant: HandPlant,
    frame: u64,
    /// Simulated time the image PC is busy until (high-accuracy waits), ms.
    busy_until: f64,
    /// Send-to-controller delays of every accepted datagram, ns.
    link_ns: Vec<u64>,
    stats: PipelineStats,
}

/// Counters of the loop.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct PipelineStats {
    pub frames: u64,
    pub received_frames: u64,
    pub dropped_frames: u64,
    pub results: u64,
    pub cnn_results: u64,
    pub cnn_nan_injected: u64,
    pub waits: u64,
    pub calibrated_at: Option<u64>,
}

impl Pipeline {
    pub fn new(
        config: PipelineConfig,
        tree: Cart,
        engine: CnnEngine,
    ) -> Result<Pipeline, PipelineError> {
        Self::build(config, tree, engine, None)
    }

    fn build(
        config: PipelineConfig,
        tree: Cart,
        engine: CnnEngine,
        live_timing: Option<(DelayModel, u64)>,
    ) -> Result<Pipeline, PipelineError> {
        if !(1..=100_000).contains(&config.frames) {
            return Err(PipelineError::Frames(config.frames));
        }
        for (field, v) in [
            ("cnn_nan_every", config.faults.cnn_nan_every),
            ("drop_every", config.faults.drop_every),
        ] {
            if v.is_some_and(|n| n < 2) {
                return Err(PipelineError::Fault {
                    field,
                    value: u64::from(v.unwrap_or(0)),
                    reason: "must be at least 2",
                });
            }
        }
        let settings = TrackConfig {
            mode: config.mode,
            ..TrackConfig::default()
        }
        .validate()?;
        let mut camera = HighSpeedCamera::new(config.camera, config.sequence, config.seed)?;
        let cur = camera.render(0);
        let plant = PlantConfig::default();
        let spec = ControllerSpec::for_plant(&plant);
        Ok(Pipeline {
            camera,
            cur,
            prev: None,
            cnn: CnnStage {
                worker: CnnWorker::spawn(engine, live_timing),
                model: DelayModel::paper(),
                rng: Rng::new(mix(config.seed, 0xde1a)),
                job: None,
                done: VecDeque::new(),
                free_at: 0.0,
                degraded: false,
                results: 0,
                compute_ms: 0.0,
            },
            image: ImagePc::new(settings, tree, DebounceConfig::new(config.debounce_frames)?),
            outbox: VecDeque::new(),
            path: NetworkPath::loopback(config.network)?,
            controller: Controller::new(ControllerConfig::new(spec)?, Time::ZERO),
            postures: spec.postures,
            plant: HandPlant::new(plant, [0.0; JOINTS])?,
            frame: 0,
            busy_until: 0.0,
            link_ns: Vec::new(),
            stats: PipelineStats::default(),
            config,
        })
    }

    pub fn config(&self) -> &PipelineConfig {
        &self.config
    }

    fn dropped(&self, k: u64) -> bool {
        self.config
            .faults
            .drop_every
            .is_some_and(|n| k % u64::from(n) == u64::from(n) - 1)
    }

    fn stuck(&self, k: u64) -> bool {
        self.config.faults.cnn_stuck_from.is_some_and(|s| k >= s)
    }

    /// Step 2 in simulated time: the frame's processing time (ms) after any wait.
    fn cnn_step(&mut self, k: u64) -> Result<f64, PipelineError> {
        let t0 = k as f64;
        let mut t = t0.max(self.busy_until);
        let stuck = self.stuck(k);
        match self.config.mode {
            Mode::LowLatency => {
                if self.cnn.job.is_none() && self.cnn.done.is_empty() {
                    self.cnn.start(&self.cur, t0, stuck)?;
                }
                if self.cnn.job.as_ref().is_some_and(|j| j.arrival <= t) {
                    let arrival = self.cnn.free_at;
                    self.cnn.collect()?;
                    // Free at its arrival, the CNN takes the newest frame then.
                    let newest = if arrival.floor() as u64 >= k {
                        &self.cur
                    } else {
                        self.prev.as_ref().unwrap_or(&self.cur)
                    };
                    let newest = newest.clone();
                    self.cnn.start(&newest, arrival, stuck)?;
                }
            }
            Mode::HighAccuracy {
                period,
                timeout_frames,
            } => {
                if k.is_multiple_of(u64::from(period)) {
                    self.cnn.collect()?;
                    let start = t0.max(self.cnn.free_at);
                    let cur = self.cur.clone();
                    self.cnn.start(&cur, start, stuck)?;
                    if !self.cnn.degraded {
                        let arrival = self.cnn.free_at;
                        let limit = t0 + f64::from(timeout_frames);
                        if arrival > limit {
                            self.cnn.degraded = true;
                        }
                        t = t.max(arrival.min(limit));
                        self.stats.waits += 1;
                    }
                }
                if self.cnn.job.as_ref().is_some_and(|j| j.arrival <= t) {
                    self.cnn.collect()?;
                }
            }
        }
        while let Some((arrival, _)) = self.cnn.done.front() {
            if *arrival > t {
                break;
            }
            let (_, mut r) = self.cnn.done.pop_front().expect("front exists");
            self.deliver(&mut r);
        }
        Ok(t)
    }

    fn deliver(&mut self, r: &mut CnnResult) {
        self.cnn.results += 1;
        self.stats.cnn_results += 1;
        if self
            .config
            .faults
            .cnn_nan_every
            .is_some_and(|n| self.cnn.results.is_multiple_of(u64::from(n)))
        {
            r.points.0[1] = Px::new(f32::NAN, f32::NAN);
            self.stats.cnn_nan_injected += 1;
        }
        if self.image.push_cnn(*r) {
            self.cnn.degraded = false;
        }
    }

    /// Step 3 for the frame in `cur`, its datagram queued to leave at `send_at`.
    fn image_pc(&mut self, send_at: Time) -> ImagePcOut {
        let (v, bytes) = self.image.process(&self.cur.frame, send_at.as_nanos());
        if v.calibrated_now {
            self.stats.calibrated_at = Some(self.cur.frame.index());
        }
        self.outbox.push_back((send_at, bytes));
        v
    }

    /// Steps 4 and 5 at `now`.
    fn robot(
        &mut self,
        now: Time,
        wait: Duration,
        tap: &mut dyn FnMut(Time, Datagram<'_>),
    ) -> Result<ControlOutput, PipelineError> {
        while let Some((at, _)) = self.outbox.front() {
            if *at > now {
                break;
            }
            let (at, bytes) = self.outbox.pop_front().expect("front exists");
            self.path.send(at, bytes);
        }
        let arrived = self.path.pump_with(now, wait, tap)?;
        for b in &arrived {
            if let Ok(d) = link::decode(b) {
                self.link_ns
                    .push(now.as_nanos().saturating_sub(d.t_send_ns));
            }
        }
        let encoders = self.plant.read();
        let control = self.controller.tick(now, &arrived, &encoders);
        self.plant.step(control.torque);
        Ok(control)
    }

    /// One frame in simulated time: steps 1 to 5.
    pub fn tick(&mut self) -> Result<FrameRecord, PipelineError> {
        self.tick_with(&mut |_, _| ())
    }

    /// [`Pipeline::tick`], handing every datagram that crossed the loopback socket this frame
    /// to `tap` with its arrival time on the run's clock (for a packet capture).
    pub fn tick_with(
        &mut self,
        tap: &mut dyn FnMut(Time, Datagram<'_>),
    ) -> Result<FrameRecord, PipelineError> {
        let k = self.frame;
        self.frame += 1;
        self.stats.frames += 1;
        if self.config.faults.dim_from == Some(k) {
            self.camera
                .set_brightness(self.config.camera.brightness * 0.5)?;
        }
        if k > 0 {
            let mut next = self.prev.take().unwrap_or_else(|| Rendered {
                frame: Frame::black(k, 0),
                truth: self.cur.truth.clone(),
            });
            next.truth = self.camera.render_into(k, &mut next.frame);
            self.prev = Some(std::mem::replace(&mut self.cur, next));
        }
        let exposure_end = Time::from_nanos(self.cur.frame.t_ns());
        let received = !self.dropped(k);
        let (mut points, mut raw, mut decided, mut flags) =
            (HandPoints::default(), None, None, Flags::empty());
        let (mut cnn_updated, mut result_ms, mut compute_ns) = (false, 0.0, 0);
        if received {
            self.stats.received_frames += 1;
            let t = self.cnn_step(k)?;
            self.busy_until = t;
            // The paper's 1 ms from the end of imaging to the end of transmission, after the
            // high-accuracy wait.
            result_ms = t - k as f64 + 1.0;
            let send_at = exposure_end.saturating_add(Duration::from_secs_f64(result_ms / 1e3));
            let start = Instant::now();
            let v = self.image_pc(send_at);
            (points, raw, decided, flags, cnn_updated) =
                (v.points, v.raw, v.decided, v.flags, v.cnn_updated);
            compute_ns = inhand_teleop::clock::nanos_of(start.elapsed());
            self.stats.results += 1;
        } else {
            self.stats.dropped_frames += 1;
        }
        let control = self.robot(exposure_end, Duration::from_millis(50), tap)?;
        Ok(FrameRecord {
            frame: k,
            received,
            points,
            truth: self.cur.truth.points,
            raw,
            decided,
            flags,
            cnn_updated,
            result_ms,
            compute_ns,
            control,
            theta: self.plant.angles(),
        })
    }

    pub fn tracker_stats(&self) -> TrackStats {
        *self.image.tracker().stats()
    }

    pub fn controller_stats(&self) -> ControllerStats {
        self.controller.stats()
    }

    pub fn path_stats(&self) -> PathStats {
        self.path.stats()
    }

    pub fn stats(&self) -> PipelineStats {
        self.stats
    }

    /// Runs every frame of the configuration in simulated time and measures the run.
    pub fn run(
        config: PipelineConfig,
        tree: Cart,
        engine: CnnEngine,
    ) -> Result<RunReport, PipelineError> {
        Pipeline::run_with(config, tree, engine, &mut |_, _| ())
    }

    /// [`Pipeline::run`], handing every datagram of the run to `tap` (see
    /// [`Pipeline::tick_with`]).
    pub fn run_with(
        config: PipelineConfig,
        tree: Cart,
        engine: CnnEngine,
        tap: &mut dyn FnMut(Time, Datagram<'_>),
    ) -> Result<RunReport, PipelineError> {
        let cnn = engine.name();
        let mut p = Pipeline::new(config, tree, engine)?;
        let mut records = Vec::with_capacity(config.frames as usize);
        for _ in 0..config.frames {
            records.push(p.tick_with(tap)?);
        }
        Ok(RunReport::measure(&p, cnn, records))
    }

    /// The same stages paced at real 1 kHz wall time for `seconds`: frame k is taken when its
    /// exposure ends (k ms + 0.5 ms after the start); a frame whose exposure ended while the
    /// loop was still busy with an older one is skipped (the camera's buffer holds the newest
    /// frame only); a processed frame whose datagram leaves more than 1 ms after its exposure
    /// ended is late. Both count as dropped. The controller and the plant tick once per
    /// millisecond slot, catching up after a late frame. The CNN's results come when the
    /// worker thread sends them, held back by the drawn delays.
    pub fn run_live(
        mut config: PipelineConfig,
        tree: Cart,
        engine: CnnEngine,
        seconds: f64,
    ) -> Result<LiveReport, PipelineError> {
        if !(seconds.is_finite() && seconds > 0.0 && seconds <= 600.0) {
            return Err(PipelineError::Seconds(seconds));
        }
        let slots = (seconds * 1000.0).round().max(1.0) as u64;
        config.frames = u32::try_from(slots).map_err(|_| PipelineError::Seconds(seconds))?;
        let timing = Some((DelayModel::paper(), mix(config.seed, 0x11fe)));
        let mut p = Pipeline::build(config, tree, engine, timing)?;
        let slot = Duration::from_millis(1);
        let exposure = Duration::from_secs_f64(config.camera.exposure_ms / 1e3);
        let t0 = Instant::now();
        let (mut next, mut ticked) = (0u64, 0u64);
        let mut report = LiveReport {
            seconds,
            slots,
            ..LiveReport::default()
        };
        let mut compute = Vec::with_capacity(slots as usize);
        let mut render = Vec::with_capacity(slots as usize);
        let mut lateness = Vec::with_capacity(slots as usize);
        while next < slots {
            let due = exposure + slot * u32::try_from(next).unwrap_or(u32::MAX);
            pace_until(t0, due);
            let now = t0.elapsed();
            let newest = (now.saturating_sub(exposure).as_nanos() / slot.as_nanos()) as u64;
            let newest = newest.min(slots - 1);
            if newest > next {
                report.skipped += newest - next;
                next = newest;
            }
            let k = next;
            let r0 = Instant::now();
            p.cur.truth = p.camera.render_into(k, &mut p.cur.frame);
            render.push(inhand_teleop::clock::nanos_of(r0.elapsed()));
            let c0 = Instant::now();
            p.live_cnn(k)?;
            let sent = Time::from_nanos(inhand_teleop::clock::nanos_of(t0.elapsed()));
            p.image_pc(sent);
            compute.push(inhand_teleop::clock::nanos_of(c0.elapsed()));
            p.stats.results += 1;
            report.processed += 1;
            let deadline = due + slot;
            let sent_at = t0.elapsed();
            if sent_at > deadline {
                report.late += 1;
            }
            lateness.push(inhand_teleop::clock::nanos_of(sent_at.saturating_sub(due)));
            // The controller's 1 kHz ticks up to this slot.
            while ticked <= k {
                let at = Time::from_nanos(inhand_teleop::clock::nanos_of(t0.elapsed()));
                p.robot(at, Duration::from_millis(1), &mut |_, _| ())?;
                ticked += 1;
            }
            next += 1;
        }
        report.dropped = report.skipped + report.late;
        report.render = Summary::of(&render);
        report.compute = Summary::of(&compute);
        report.result = Summary::of(&lateness);
        report.cnn_updates = p.image.tracker().stats().cnn_updates;
        report.link = Summary::of(&p.link_ns);
        report.receiver = p.controller.stats().link;
        report.elapsed_s = t0.elapsed().as_secs_f64();
        Ok(report)
    }

    /// Step 2 in wall time: results the worker sent go to the tracker; the free worker takes
    /// the frame (every frame offered in low-latency mode, every T-th in high-accuracy mode,
    /// which then waits for it at most the timeout).
    fn live_cnn(&mut self, k: u64) -> Result<(), PipelineError> {
        while let Some(r) = self.cnn.worker.poll() {
            let mut res = r.result;
            self.deliver(&mut res);
        }
        match self.config.mode {
            Mode::LowLatency => {
                self.cnn.worker.offer(&self.cur);
            }
            Mode::HighAccuracy {
                period,
                timeout_frames,
            } => {
                if k.is_multiple_of(u64::from(period)) && self.cnn.worker.offer(&self.cur) {
                    let limit = Instant::now() + Duration::from_millis(u64::from(timeout_frames));
                    while self.image.tracker().waits_for_cnn(k) {
                        let left = limit.saturating_duration_since(Instant::now());
                        match self.cnn.worker.wait(left) {
                            Some(r) => {
                                let mut res = r.result;
                                self.deliver(&mut res);
                            }
                            None => break,
                        }
                    }
                    self.stats.waits += 1;
                }
            }
        }
        Ok(())
    }
}

/// Sleeps until `due` after `t0`, the last 0.2 ms by yielding (the kernel's sleep overshoots).
fn pace_until(t0: Instant, due: Duration) {
    loop {
        let now = t0.elapsed();
        if now >= due {
            return;
        }
        let left = due - now;
        if left > Duration::from_micros(300) {
            std::thread::sleep(left - Duration::from_micros(200));
        } else {
            std::thread::yield_now();
        }
    }
}

/// The frames of the grasp's decisions.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Decisions {
    /// The grasp the sequence performs (none for open-close).
    pub grasp: Option<GraspLabel>,
    /// First frame the tree labels with the grasp, and the first debounced.
    pub detected_raw: Option<u64>,
    pub detected: Option<u64>,
    /// First frame after the detection the tree labels non-grasp again, and debounced.
    pub released_raw: Option<u64>,
    pub released: Option<u64>,
    /// The first frame of the run of identical labels the debounce accepted (the decided
    /// frame minus the debounce): the frame the tree judged the grasp and the release at, as
    /// the paper's Figs. 10 and 11 show them (82 and 72, 440).
    pub judged: Option<u64>,
    pub judged_release: Option<u64>,
    /// Frames labelled with the other grasp (cross-class), by the tree and after the debounce.
    pub cross_class_raw: usize,
    pub cross_class: usize,
    /// Changes of the debounced label.
    pub decided_changes: usize,
}

/// The latency budget of the grasp's decision, ms of the run's clock.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Budget {
    /// The camera's exposure.
    pub exposure_ms: f64,
    /// End of the decided frame's exposure to its datagram leaving (1 ms, plus any
    /// high-accuracy wait).
    pub result_ms: Option<f64>,
    /// Datagram leaving to the controller's output switching (network and the tick).
    pub link_ms: Option<f64>,
    /// Control output to every moving joint staying within +-10 %.
    pub robot_ms: Option<f64>,
    pub slowest_joint: Option<Joint>,
    /// End of the decided frame's exposure to in band: the paper's 1 + 3 + 36 = 40 ms
    /// (what the run takes without a debounce).
    pub decision_to_band_ms: Option<f64>,
    /// The debounce's wait: from the first frame the tree named the grasp to the decision.
    pub debounce_ms: Option<f64>,
    /// From the first recognised frame's exposure end to in band (with the debounce).
    pub total_ms: Option<f64>,
}

/// A simulated run's measurements.
#[derive(Clone, Debug, Serialize)]
pub struct RunReport {
    pub config: PipelineConfig,
    pub cnn: &'static str,
    pub frames: u64,
    pub results: u64,
    pub stats: PipelineStats,
    pub decisions: Decisions,
    pub budget: Budget,
    /// Wall time per frame of tracking, fusion, features, tree, debounce and encoding.
    pub compute: Summary,
    /// Send-to-controller delays of the accepted datagrams.
    pub link: Summary,
    /// End of exposure to datagram leaving, per frame (the high-accuracy waits).
    pub result: Summary,
    pub cnn_updates: u64,
    pub frames_per_cnn_update: f64,
    pub tracker: TrackStats,
    pub receiver: ReceiverStats,
    pub network: PathStats,
    pub controller: ControllerStats,
    #[serde(skip)]
    pub records: Vec<FrameRecord>,
}

impl RunReport {
    fn measure(p: &Pipeline, cnn: &'static str, records: Vec<FrameRecord>) -> RunReport {
        let grasp = match p.config.sequence {
            Sequence::OpenClose => None,
            Sequence::Power => Some(GraspLabel::Power),
            Sequence::Precision => Some(GraspLabel::Precision),
        };
        let mut d = Decisions {
            grasp,
            ..Decisions::default()
        };
        let other = |l: Option<GraspLabel>| {
            l.is_some_and(|l| l != GraspLabel::NonGrasp && Some(l) != grasp)
        };
        d.cross_class_raw = records.iter().filter(|r| other(r.raw)).count();
        d.cross_class = records.iter().filter(|r| other(r.decided)).count();
        d.decided_changes = records
            .windows(2)
            .filter(|w| w[0].decided != w[1].decided)
            .count();
        let first = |from: usize, f: &dyn Fn(&FrameRecord) -> bool| {
            records[from.min(records.len())..]
                .iter()
                .position(f)
                .map(|i| i + from)
        };
        let mut budget = Budget {
            exposure_ms: p.config.camera.exposure_ms,
            ..Budget::default()
        };
        if let Some(g) = grasp {
            let raw = first(0, &|r| r.raw == Some(g));
            let dec = first(0, &|r| r.decided == Some(g));
            d.detected_raw = raw.map(|i| i as u64);
            d.detected = dec.map(|i| i as u64);
            d.released_raw = raw
                .and_then(|i| first(i, &|r| r.raw == Some(GraspLabel::NonGrasp)))
                .map(|i| i as u64);
            d.released = dec
                .and_then(|i| first(i, &|r| r.decided == Some(GraspLabel::NonGrasp)))
                .map(|i| i as u64);
            let n = u64::from(p.config.debounce_frames);
            d.judged = d.detected.map(|f| f.saturating_sub(n));
            d.judged_release = d.released.map(|f| f.saturating_sub(n));
            budget = grasp_budget(p, &records, g, raw, dec, budget);
        }
        let received: Vec<&FrameRecord> = records.iter().filter(|r| r.received).collect();
        let updates: Vec<u64> = received
            .iter()
            .filter(|r| r.cnn_updated)
            .map(|r| r.frame)
            .collect();
        let gaps: Vec<f64> = updates.windows(2).map(|w| (w[1] - w[0]) as f64).collect();
        RunReport {
            config: p.config,
            cnn,
            frames: records.len() as u64,
            results: p.stats.results,
            stats: p.stats,
            decisions: d,
            budget,
            compute: Summary::of(&received.iter().map(|r| r.compute_ns).collect::<Vec<_>>()),
            link: Summary::of(&p.link_ns),
            result: Summary::of(
                &received
                    .iter()
                    .map(|r| (r.result_ms * 1e6).round() as u64)
                    .collect::<Vec<_>>(),
            ),
            cnn_updates: updates.len() as u64,
            frames_per_cnn_update: if gaps.is_empty() {
                0.0
            } else {
                gaps.iter().sum::<f64>() / gaps.len() as f64
            },
            tracker: p.tracker_stats(),
            receiver: p.controller.stats().link,
            network: p.path_stats(),
            controller: p.controller_stats(),
            records,
        }
    }
}

fn grasp_budget(
    p: &Pipeline,
    records: &[FrameRecord],
    g: GraspLabel,
    raw: Option<usize>,
    dec: Option<usize>,
    mut b: Budget,
) -> Budget {
    let exposure_end = |k: usize| p.camera.t_end_ns(k as u64) as f64 / 1e6;
    let Some(dec) = dec else {
        return b;
    };
    b.result_ms = Some(records[dec].result_ms);
    b.debounce_ms = raw.map(|r| (dec - r) as f64);
    let sent = exposure_end(dec) + records[dec].result_ms;
    let Some(c) = records
        .iter()
        .position(|r| r.control.switched && r.control.label == Some(g))
    else {
        return b;
    };
    b.link_ms = Some(exposure_end(c) - sent);
    // The joints' traces from the control output to the next switch (the release).
    let end = records[c + 1..]
        .iter()
        .position(|r| r.control.switched)
        .map_or(records.len(), |i| i + c + 1);
    let (start, posture) = (p.postures[0], p.postures[usize::from(g.number())]);
    let mut in_band: Option<usize> = None;
    for j in Joint::ALL {
        let i = j.index();
        if posture[i] == start[i] {
            continue;
        }
        let trace: Vec<f64> = records[c.saturating_sub(1)..end]
            .iter()
            .map(|r| r.theta[i])
            .collect();
        let Some(k) = settling_samples(&trace, start[i], posture[i], 0.1) else {
            return Budget {
                slowest_joint: Some(j),
                ..b
            };
        };
        if in_band.is_none_or(|t| c + k > t) {
            in_band = Some(c + k);
            b.slowest_joint = Some(j);
        }
    }
    if let Some(t) = in_band {
        let band = exposure_end(t);
        b.robot_ms = Some((t - c) as f64);
        b.decision_to_band_ms = Some(band - exposure_end(dec));
        b.total_ms = raw.map(|r| band - exposure_end(r));
    }
    b
}

/// A live run's measurements.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct LiveReport {
    pub seconds: f64,
    pub elapsed_s: f64,
    /// Millisecond slots (frames the camera exposed).
    pub slots: u64,
    pub processed: u64,
    /// Frames never processed (the loop was busy when a newer frame's exposure ended).
    pub skipped: u64,
    /// Processed frames whose datagram left more than 1 ms after their exposure ended.
    pub late: u64,
    /// Skipped plus late: frames whose result missed its 1 ms slot.
    pub dropped: u64,
    /// Wall time of rendering a frame.
    pub render: Summary,
    /// Wall time of the CNN hand-over, tracking, fusion, features, tree, debounce, encoding.
    pub compute: Summary,
    /// End of exposure to the datagram leaving.
    pub result: Summary,
    pub link: Summary,
    pub cnn_updates: u64,
    pub receiver: ReceiverStats,
}

#[cfg(test)]
mod tests;
