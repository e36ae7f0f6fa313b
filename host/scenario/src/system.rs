//! The whole in-hand system in one time loop (Fast Reactive Grasping sections III-A and IV-B; design.md section
//! 8): cameras -> FPGA (with the MCU's weight link) -> MCU process data -> EtherCAT -> PC
//! controller -> commands back over EtherCAT -> hand motors, with the experiment's plants and
//! renderer behind a [`World`].
//!
//! Time advances in ticks of `tick_us` (10 us). In each tick, in this order: the camera rig
//! (an exposure captures the world's five images; a readout hands them to the FPGA's banks,
//! dropped images go to the firmware as drops), the FPGA (the next image starts when it is
//! idle; a result is released when its simulated cycles have elapsed), the firmware takes the
//! result; at every 1 ms cycle boundary the master sends a frame, the bus carries it through
//! the hand's slave controller (which reads the firmware's inputs and delivers the outputs to
//! it: a new grasp command starts the motors) and back, the master checks it, and the
//! controller decides; its command goes out with the next cycle's frame. Then the motors and
//! the world's plants advance.

use quant::Tensor3;
use serde::Serialize;
use thiserror::Error;

use inhand_grasp::{ControlStats, Controller, Decision, TracePoint, Trigger};
use inhand_system::camera::{
    CameraConfig, CameraError, CameraEvent, CameraRig, CameraStats, ImageFault,
};
use inhand_system::ethercat::pdo::{FINGERS, GraspCommand, Inputs, Outputs};
use inhand_system::ethercat::{Bus, BusConfig, BusStats, Master, MasterStats, Slave};
use inhand_system::fpga::{Fpga, Job};
use inhand_system::inference::FingerResult;
use inhand_system::mcu::LoaderStats;
use inhand_system::mcu::firmware::Firmware;
use inhand_system::plant::{HandConfig, Motor, MotorIn, MotorOut};

/// Timing of the system outside the units' own configurations.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SystemConfig {
    /// Simulation tick, us.
    pub tick_us: f64,
    pub camera: CameraConfig,
    pub bus: BusConfig,
    pub hand: HandConfig,
    /// PC time from decoding a frame to the controller's decision, us.
    pub controller_us: f64,
    /// Per-image budget, us (10.4 Hz x 5 images: 19.2 ms).
    pub budget_us: f64,
    /// The object class the PC selects (id in the flash's object table).
    pub class: u8,
    /// The run ends at this time at the latest, us.
    pub max_us: f64,
}

impl Default for SystemConfig {
    fn default() -> Self {
        let camera = CameraConfig::default();
        Self {
            tick_us: 10.0,
            camera,
            bus: BusConfig::default(),
            hand: HandConfig::default(),
            controller_us: 100.0,
            budget_us: camera.period_us() / FINGERS as f64,
            class: 0,
            max_us: 1e6,
        }
    }
}

/// The longest run a configuration may ask for: ten minutes of simulated time, us.
pub const MAX_RUN_US: f64 = 600e6;
/// The most ticks a run may take (`max_us / tick_us`).
pub const MAX_TICKS: u64 = 100_000_000;
/// The finest tick, us.
pub const MIN_TICK_US: f64 = 0.1;
/// The highest camera frame rate, Hz (the FPGA segments five images in 27.3 ms, so faster
/// cameras only queue images).
pub const MAX_RATE_HZ: f64 = 200.0;

/// A [`SystemConfig`] value that cannot work.
#[derive(Debug, Error, PartialEq)]
#[error("system {field} = {value}: {reason}")]
pub struct SystemError {
    pub field: String,
    pub value: f64,
    pub reason: String,
}

/// A [`SystemConfig`] checked once by [`SystemConfig::validate`]: every time is finite and
/// in range, the bus cycle is a whole number of ticks (at least one) and the run is at most
/// [`MAX_TICKS`] ticks long.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ValidSystem {
    config: SystemConfig,
    cycle_ticks: u64,
}

impl ValidSystem {
    pub fn config(&self) -> &SystemConfig {
        &self.config
    }
}

impl SystemConfig {
    /// Check every field that sets the work or divides a time.
    pub fn validate(&self) -> Result<ValidSystem, SystemError> {
        let bad = |field: &str, value: f64, reason: String| {
            Err(SystemError {
                field: field.into(),
                value,
                reason,
            })
        };
        let t = self.tick_us;
        if !(t.is_finite() && t >= MIN_TICK_US) {
            return bad(
                "tick_us",
                t,
                format!("must be a finite time of at least {MIN_TICK_US} us"),
            );
        }
        let m = self.max_us;
        if !(m.is_finite() && (0.0..=MAX_RUN_US).contains(&m)) {
            return bad("max_us", m, format!("must be in 0..={MAX_RUN_US} us"));
        }
        if m / t > MAX_TICKS as f64 {
            return bad(
                "max_us",
                m,
                format!("takes {:.0} ticks of {t} us; at most {MAX_TICKS}", m / t),
            );
        }
        let cycle = self.bus.cycle_us as f64;
        let cycle_ticks = (cycle / t).round();
        if cycle_ticks < 1.0 || cycle_ticks > MAX_TICKS as f64 {
            return bad(
                "bus.cycle_us",
                cycle,
                format!("must be between one tick ({t} us) and {MAX_TICKS} ticks"),
            );
        }
        for (field, v) in [
            ("controller_us", self.controller_us),
            ("bus.slave_delay_us", self.bus.slave_delay_us),
        ] {
            if !(v.is_finite() && (0.0..=MAX_RUN_US).contains(&v)) {
                return bad(field, v, format!("must be in 0..={MAX_RUN_US} us"));
            }
        }
        for (field, v) in [
            ("budget_us", self.budget_us),
            ("bus.mbit_s", self.bus.mbit_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(field, v, "must be positive and finite".into());
            }
        }
        for (field, p) in [
            ("bus.loss_rate", self.bus.loss_rate),
            ("bus.corrupt_rate", self.bus.corrupt_rate),
            ("bus.skip_rate", self.bus.skip_rate),
        ] {
            if !(0.0..=1.0).contains(&p) {
                return bad(field, p, "must be a probability in 0..=1".into());
            }
        }
        if self.camera.rate_hz > MAX_RATE_HZ {
            return bad(
                "camera.rate_hz",
                self.camera.rate_hz,
                format!("at most {MAX_RATE_HZ} Hz"),
            );
        }
        if let Err(CameraError::Invalid {
            field,
            value,
            reason,
        }) = self.camera.validate()
        {
            return bad(&format!("camera.{field}"), value, reason.into());
        }
        for (name, m) in [
            ("hand.thumb", self.hand.thumb),
            ("hand.index", self.hand.index),
            ("hand.mrl", self.hand.mrl),
        ] {
            for (field, v, positive) in [
                ("travel_mm", m.travel_mm, true),
                ("dead_time_us", m.dead_time_us, false),
                ("tau_us", m.tau_us, true),
                ("max_speed_mm_s", m.max_speed_mm_s, true),
            ] {
                if !(v.is_finite() && if positive { v > 0.0 } else { v >= 0.0 }) {
                    let reason = format!(
                        "must be {} and finite",
                        if positive { "positive" } else { "non-negative" }
                    );
                    return bad(&format!("{name}.{field}"), v, reason);
                }
            }
        }
        Ok(ValidSystem {
            config: *self,
            cycle_ticks: cycle_ticks as u64,
        })
    }
}

/// The motors as the world sees them.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct HandState {
    pub thumb: MotorOut,
    pub index: MotorOut,
    pub mrl: MotorOut,
    /// The command the motors execute and when it reached the hand, us.
    pub command: GraspCommand,
    pub command_at_us: Option<f64>,
}

/// An experiment's plants and pictures.
pub trait World {
    /// Render the five images of frame `seq`, exposed around `mid_us` for `exposure_us`; no
    /// image for a dropped one.
    fn capture(
        &mut self,
        seq: u32,
        mid_us: f64,
        exposure_us: f64,
        faults: &[ImageFault; FINGERS],
    ) -> [Option<Tensor3<u8>>; FINGERS];
    /// Where the object stops each motor's fingertip (thumb, index, middle/ring/little), mm
    /// of travel.
    fn obstacles(&self) -> [Option<f64>; 3];
    /// Advance the plants to `now_us` with the hand's state and the arm-halt decision time;
    /// true when the trial is over.
    fn step(&mut self, now_us: f64, hand: &HandState, halt_us: Option<f64>) -> bool;
}

/// Times of the trigger's way through the system.
#[derive(Clone, Debug, Serialize)]
pub struct TriggerLog {
    pub trigger: Trigger,
    /// Decision (decode + controller time), us.
    pub decided_us: f64,
    /// The command reached the hand's MCU, us (`None`: never delivered in the run).
    pub delivered_us: Option<f64>,
}

/// One EtherCAT cycle as it went over the bus (kept for recordings and captures): the frame
/// the master sent and the one that came back (FCS included), and the process data.
#[derive(Clone, Debug)]
pub struct BusCycle {
    /// The master sent the frame, us.
    pub sent_us: f64,
    pub sent: Vec<u8>,
    /// The frame came back (lost: `None`), and when, us.
    pub returned: Option<Vec<u8>>,
    pub returned_us: f64,
    pub outputs: Outputs,
    /// The inputs the master decoded (`None`: lost or refused).
    pub inputs: Option<Inputs>,
}

/// Everything a run recorded.
#[derive(Clone, Debug, Serialize)]
pub struct RunLog {
    pub results: Vec<FingerResult>,
    /// (finger, seq) of dropped images.
    pub drops: Vec<(usize, u32)>,
    /// Exposure start of each frame, us.
    pub exposures: Vec<f64>,
    pub trigger: Option<TriggerLog>,
    pub end_us: f64,
    pub camera: CameraStats,
    pub bus: BusStats,
    pub master: MasterStats,
    pub loader: LoaderStats,
    pub control: ControlStats,
    pub trace: Vec<TracePoint>,
    /// Process-data frame size (FCS included), bytes, and its wire time, us.
    pub frame_bytes: usize,
    pub frame_wire_us: f64,
    /// Images kept for checks (finger, seq, image), when asked for.
    #[serde(skip)]
    pub images: Vec<(usize, u32, Tensor3<u8>)>,
    /// Every bus cycle, when asked for (with the images).
    #[serde(skip)]
    pub cycles: Vec<BusCycle>,
}

/// A frame exposed and not yet read out: sequence number, mid-exposure time (us) and images.
type Exposed = (u32, f64, [Option<Tensor3<u8>>; FINGERS]);

/// What one EtherCAT cycle of [`InHand::tick`] did on the PC's side.
#[derive(Clone, Debug)]
pub struct CycleStep {
    /// The PC decoded the returned frame, us.
    pub decoded_us: f64,
    /// The inputs the master decoded (`None`: lost or refused).
    pub inputs: Option<Inputs>,
    /// The controller's decision on them.
    pub decision: Decision,
    /// The decision is ready (decode + controller time), us.
    pub decided_us: f64,
    /// The cycle's frames, when the system keeps images.
    pub bus: Option<BusCycle>,
}

/// What one tick did.
#[derive(Clone, Debug, Default)]
pub struct Step {
    /// The tick's time, us.
    pub now_us: f64,
    /// Exposure start of a frame exposed in this tick, us.
    pub exposures: Vec<f64>,
    /// (finger, seq) of images dropped in this tick.
    pub drops: Vec<(usize, u32)>,
    /// Images read out in this tick (finger, seq, image), when the system keeps images.
    pub images: Vec<(usize, u32, Tensor3<u8>)>,
    /// A result the FPGA released.
    pub result: Option<FingerResult>,
    /// The EtherCAT cycle, in ticks on a cycle boundary.
    pub cycle: Option<CycleStep>,
    /// The world says the trial is over.
    pub done: bool,
}

/// The whole in-hand system, advanced one tick per [`InHand::tick`] in the order of the
/// module documentation. It owns every unit: camera rig, FPGA, firmware, bus, master, slave,
/// controller and the three motors. The motors always tick: where they are not the actuator
/// (a teleoperated hand closes instead), a [`World`] whose obstacles are all `None` and that
/// ignores the [`HandState`] leaves them moving in free air, which changes nothing else.
pub struct InHand {
    system: ValidSystem,
    rig: CameraRig,
    fpga: Fpga,
    firmware: Firmware,
    bus: Bus,
    master: Master,
    slave: Slave,
    controller: Controller,
    motors: [Motor; 3],
    hand: HandState,
    outputs: Outputs,
    pending: Vec<Exposed>,
    halt_us: Option<f64>,
    /// The next tick's index.
    k: u64,
    keep_images: bool,
    trigger: Option<TriggerLog>,
    frame_bytes: usize,
    frame_wire_us: f64,
}

impl InHand {
    /// The system at time 0; `seed` drives the cameras' and the bus's fault injection;
    /// `keep_images` keeps every image and bus cycle in the steps.
    pub fn new(
        system: ValidSystem,
        controller: Controller,
        fpga: Fpga,
        firmware: Firmware,
        seed: u64,
        keep_images: bool,
    ) -> Result<Self, CameraError> {
        let config = system.config();
        Ok(Self {
            rig: CameraRig::new(config.camera, seed)?,
            bus: Bus::new(config.bus, inhand_rng::mix(seed, 0xb05)),
            master: Master::new(),
            slave: Slave::default(),
            motors: [
                Motor::new(config.hand.thumb),
                Motor::new(config.hand.index),
                Motor::new(config.hand.mrl),
            ],
            hand: HandState::default(),
            outputs: Outputs {
                class: config.class,
                command: GraspCommand::Hold,
                cycle: 0,
            },
            pending: Vec::new(),
            halt_us: None,
            k: 0,
            keep_images,
            trigger: None,
            frame_bytes: 0,
            frame_wire_us: 0.0,
            system,
            controller,
            fpga,
            firmware,
        })
    }

    /// The time of the next tick, us.
    pub fn now_us(&self) -> f64 {
        self.k as f64 * self.system.config().tick_us
    }

    pub fn system(&self) -> &ValidSystem {
        &self.system
    }

    pub fn controller(&self) -> &Controller {
        &self.controller
    }

    pub fn firmware(&self) -> &Firmware {
        &self.firmware
    }

    pub fn hand(&self) -> &HandState {
        &self.hand
    }

    /// The controller's trigger on its way through the system.
    pub fn trigger(&self) -> Option<&TriggerLog> {
        self.trigger.as_ref()
    }

    /// Process-data frame size (FCS included), bytes, and its wire time, us (0 before the
    /// first cycle).
    pub fn frame(&self) -> (usize, f64) {
        (self.frame_bytes, self.frame_wire_us)
    }

    /// Advance one tick with `world`; `None` once the tick's time is past `max_us` (nothing
    /// advanced).
    pub fn tick(&mut self, world: &mut dyn World) -> Option<Step> {
        let config = *self.system.config();
        let now = self.now_us();
        if now > config.max_us {
            return None;
        }
        let mut step = Step {
            now_us: now,
            ..Default::default()
        };
        // Cameras.
        let mut arrivals = Vec::new();
        for e in self.rig.tick(now) {
            match e {
                CameraEvent::Expose {
                    seq,
                    start_us,
                    mid_us,
                    faults,
                } => {
                    step.exposures.push(start_us);
                    let images = world.capture(seq, mid_us, config.camera.exposure_us, &faults);
                    for (f, fault) in faults.iter().enumerate() {
                        if *fault == ImageFault::Dropped {
                            step.drops.push((f, seq));
                        }
                    }
                    self.pending.push((seq, mid_us, images));
                }
                CameraEvent::ReadOut { seq, done_us } => {
                    let Some(i) = self.pending.iter().position(|p| p.0 == seq) else {
                        continue;
                    };
                    let (_, mid_us, images) = self.pending.remove(i);
                    for (finger, image) in images.into_iter().enumerate() {
                        match image {
                            Some(image) => {
                                if self.keep_images {
                                    step.images.push((finger, seq, image.clone()));
                                }
                                arrivals.push(Job {
                                    finger,
                                    seq,
                                    capture_us: mid_us,
                                    ready_us: done_us,
                                    image,
                                });
                            }
                            None => self.firmware.on_drop(finger, seq, mid_us, done_us),
                        }
                    }
                }
            }
        }
        // FPGA and firmware.
        if let Some(r) = self.fpga.tick(now, arrivals, self.firmware.loader_mut()) {
            self.firmware.on_result(&r);
            step.result = Some(r);
        }
        // EtherCAT cycle.
        let mut motor_commands: [Option<(bool, f64)>; 3] = [None; 3];
        if self.k.is_multiple_of(self.system.cycle_ticks) {
            step.cycle = Some(self.cycle(now, &mut motor_commands));
        }
        // Motors and plants.
        let obstacles = world.obstacles();
        let outs: Vec<MotorOut> = self
            .motors
            .iter_mut()
            .zip(obstacles.into_iter().zip(motor_commands))
            .map(|(m, (obstacle_mm, command))| {
                m.tick(
                    now,
                    MotorIn {
                        command,
                        obstacle_mm,
                    },
                )
            })
            .collect();
        self.hand.thumb = outs[0];
        self.hand.index = outs[1];
        self.hand.mrl = outs[2];
        step.done = world.step(now, &self.hand, self.halt_us);
        self.k += 1;
        Some(step)
    }

    /// One EtherCAT cycle at `now`: the frame out and back, the firmware's commands to the
    /// motors, the controller's decision.
    fn cycle(&mut self, now: f64, motor_commands: &mut [Option<(bool, f64)>; 3]) -> CycleStep {
        let config = *self.system.config();
        let frame = self.master.send(self.outputs);
        self.frame_bytes = frame.len();
        self.frame_wire_us =
            inhand_system::ethercat::frame::wire_us(frame.len(), config.bus.mbit_s);
        let at_hand = now + bus_delay(&self.bus, frame.len()).0;
        let sent = self.keep_images.then(|| frame.clone());
        let out = self
            .bus
            .tick(frame, &mut self.slave, self.firmware.inputs(at_hand));
        if let Some(o) = out.delivered
            && let Some(cmd) = self.firmware.on_outputs(o)
        {
            let at = now + out.to_hand_us;
            self.hand.command = cmd;
            self.hand.command_at_us = Some(at);
            let (close_tim, close_mrl) = match cmd {
                GraspCommand::Catch | GraspCommand::Pinch => (Some(true), Some(false)),
                GraspCommand::Power => (Some(true), Some(true)),
                GraspCommand::Open => (Some(false), Some(false)),
                GraspCommand::Hold => (None, None),
            };
            for (c, close) in motor_commands
                .iter_mut()
                .zip([close_tim, close_tim, close_mrl])
            {
                *c = close.map(|close| (close, at));
            }
            if let Some(t) = &mut self.trigger
                && t.delivered_us.is_none()
                && cmd != GraspCommand::Hold
            {
                t.delivered_us = Some(at);
            }
        }
        let decoded_us = now + out.round_trip_us;
        let data = self.master.receive(out.returned.as_deref()).ok();
        let bus = sent.map(|sent| BusCycle {
            sent_us: now,
            sent,
            returned: out.returned.clone(),
            returned_us: decoded_us,
            outputs: self.outputs,
            inputs: data,
        });
        let decision = self.controller.cycle(decoded_us, data.as_ref());
        let decided_us = decoded_us + config.controller_us;
        if let Some(cmd) = decision.command {
            self.outputs.command = cmd;
            if decision.halt_arm {
                self.halt_us = Some(decided_us);
            }
            if self.trigger.is_none()
                && let Some(t) = self.controller.trigger()
            {
                self.trigger = Some(TriggerLog {
                    trigger: t.clone(),
                    decided_us,
                    delivered_us: None,
                });
            }
        }
        CycleStep {
            decoded_us,
            inputs: data,
            decision,
            decided_us,
            bus,
        }
    }

    /// The units' counters and the controller's trace into `log`.
    pub fn finish(&self, log: &mut RunLog) {
        log.trigger = self.trigger.clone();
        log.camera = self.rig.stats();
        log.bus = self.bus.stats();
        log.master = self.master.stats();
        log.loader = self.firmware.loader().stats();
        log.control = self.controller.stats();
        log.trace = self.controller.trace().to_vec();
        (log.frame_bytes, log.frame_wire_us) = self.frame();
    }
}

impl RunLog {
    /// An empty log.
    pub fn empty() -> Self {
        Self {
            results: Vec::new(),
            drops: Vec::new(),
            exposures: Vec::new(),
            trigger: None,
            end_us: 0.0,
            camera: CameraStats::default(),
            bus: BusStats::default(),
            master: MasterStats::default(),
            loader: LoaderStats::default(),
            control: ControlStats::default(),
            trace: Vec::new(),
            frame_bytes: 0,
            frame_wire_us: 0.0,
            images: Vec::new(),
            cycles: Vec::new(),
        }
    }

    /// Add one tick's step.
    pub fn push(&mut self, step: Step) {
        self.exposures.extend(step.exposures);
        self.drops.extend(step.drops);
        self.images.extend(step.images);
        self.results.extend(step.result);
        if let Some(bus) = step.cycle.and_then(|c| c.bus) {
            self.cycles.push(bus);
        }
        self.end_us = step.now_us;
    }
}

/// Run one trial until the world says it is over or `max_us`: a loop over [`InHand::tick`].
pub fn run(
    system: &ValidSystem,
    world: &mut dyn World,
    controller: Controller,
    fpga: Fpga,
    firmware: Firmware,
    seed: u64,
    keep_images: bool,
) -> Result<RunLog, CameraError> {
    let inhand = InHand::new(*system, controller, fpga, firmware, seed, keep_images)?;
    Ok(run_system(inhand, world))
}

/// Tick `inhand` until `world` says the trial is over or the run's `max_us`.
pub fn run_system(mut inhand: InHand, world: &mut dyn World) -> RunLog {
    let mut log = RunLog::empty();
    while let Some(step) = inhand.tick(world) {
        let done = step.done;
        log.push(step);
        if done {
            break;
        }
    }
    inhand.finish(&mut log);
    log
}

/// Wire time to the hand and back for a frame of `len` bytes, us.
fn bus_delay(bus: &Bus, len: usize) -> (f64, f64) {
    let c = bus.config();
    let wire = inhand_system::ethercat::frame::wire_us(len, c.mbit_s);
    (wire + c.slave_delay_us, 2.0 * wire + c.slave_delay_us)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn configurations_that_cannot_run_are_refused_naming_the_field() {
        let ok = SystemConfig::default().validate().unwrap();
        assert_eq!(ok.cycle_ticks, 100);
        let refused = |c: SystemConfig| c.validate().unwrap_err();
        // A zero tick never advances time; a cycle shorter than half a tick rounds to zero
        // ticks (a division by zero in the cycle test).
        let e = refused(SystemConfig {
            tick_us: 0.0,
            ..Default::default()
        });
        assert_eq!(e.field, "tick_us");
        assert_eq!(
            e.to_string(),
            "system tick_us = 0: must be a finite time of at least 0.1 us"
        );
        let mut c = SystemConfig {
            tick_us: 10.0,
            ..Default::default()
        };
        c.bus.cycle_us = 4;
        assert_eq!(refused(c).field, "bus.cycle_us");
        for tick in [f64::NAN, f64::INFINITY, -1.0] {
            let c = SystemConfig {
                tick_us: tick,
                ..Default::default()
            };
            assert_eq!(refused(c).field, "tick_us", "{tick}");
        }
        let e = refused(SystemConfig {
            tick_us: 0.1,
            max_us: 100e6,
            ..Default::default()
        });
        assert_eq!(e.field, "max_us");
        assert!(e.reason.contains("at most 100000000"), "{e}");
        for max in [f64::INFINITY, -1.0, 601e6] {
            let c = SystemConfig {
                max_us: max,
                ..Default::default()
            };
            assert_eq!(refused(c).field, "max_us", "{max}");
        }
        let mut c = SystemConfig::default();
        c.bus.mbit_s = 0.0;
        assert_eq!(refused(c).field, "bus.mbit_s");
        let mut c = SystemConfig::default();
        c.camera.rate_hz = 1e9;
        assert_eq!(refused(c).field, "camera.rate_hz");
        let mut c = SystemConfig::default();
        c.camera.phase_us = f64::NAN;
        assert_eq!(refused(c).field, "camera.phase_us");
        let mut c = SystemConfig::default();
        c.hand.index.tau_us = 0.0;
        assert_eq!(
            refused(c).to_string(),
            "system hand.index.tau_us = 0: must be positive and finite"
        );
        let c = SystemConfig {
            budget_us: f64::NAN,
            ..Default::default()
        };
        assert_eq!(refused(c).field, "budget_us");
    }
}
