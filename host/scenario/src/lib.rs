//! The paper's three experiments end to end (Fast Reactive Grasping section IV-B; design.md section 8): `inhand
//! scenario catch|handover|pencil`. Each trial builds the whole system ([`system`]) around the
//! experiment's plants and scenes ([`catch`], [`handover`], [`pencil`]), segments every camera
//! image with the selected package on the cycle-accurate accelerator, and reports what
//! happened, where the time went, and every fault that was injected and how it was handled.
//! Trials are independent and run in parallel ([`run_trials`]); trial `i` of seed `s`
//! depends only on `(s, i)`.
//!
//! May depend on `inhand-system` (the units), `inhand-grasp` (the controllers),
//! `inhand-render` (the pictures), `inhand-plot` (the figures), `inhand-rng`, `quant` and
//! `sim`; never on the CLI.

pub mod catch;
pub mod handover;
pub mod pencil;
pub mod plot;
pub mod scenes;
pub mod system;
#[cfg(test)]
mod tests;

use std::ops::AddAssign;

use inhand_grasp::{ControlStats, Controller, TriggerConfig};
use inhand_render::geometry::Rgb;
use inhand_rng::Rng;
use inhand_system::camera::{CameraError, CameraStats};
use inhand_system::ethercat::MasterStats;
use inhand_system::fpga::{EngineKind, Fpga};
use inhand_system::inference::InferenceStats;
use inhand_system::mcu::firmware::{Firmware, FirmwareConfig};
use inhand_system::mcu::{FlashImage, Loader, LoaderConfig, LoaderStats};
use serde::Serialize;
use sim::{HwConfig, SimError};
use thiserror::Error;

use system::{InHand, RunLog, SystemConfig, World};

/// Scenario refusals.
#[derive(Debug, Error)]
pub enum ScenarioError {
    #[error("hardware configuration: {0}")]
    Sim(#[from] SimError),
    #[error(transparent)]
    Camera(#[from] CameraError),
    #[error(transparent)]
    System(#[from] system::SystemError),
    #[error("object `{name}` is not in the flash image (it holds: {available})")]
    UnknownObject { name: String, available: String },
    #[error("{field} = {value}: {reason}")]
    Invalid {
        field: &'static str,
        value: String,
        reason: &'static str,
    },
}

/// Fault injection.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Faults {
    /// Share of weight-record transfers corrupted on the MCU link.
    pub link_errors: f64,
    /// Share of camera images dropped.
    pub frame_drops: f64,
    /// Share of camera images torn.
    pub torn_frames: f64,
    /// Share of EtherCAT frames lost.
    pub ethercat_loss: f64,
    /// Share of EtherCAT frames corrupted in flight.
    pub ethercat_corrupt: f64,
}

impl Faults {
    fn check(&self) -> Result<(), ScenarioError> {
        for (field, p) in [
            ("link errors", self.link_errors),
            ("frame drops", self.frame_drops),
            ("torn frames", self.torn_frames),
            ("EtherCAT loss", self.ethercat_loss),
            ("EtherCAT corruption", self.ethercat_corrupt),
        ] {
            if !(0.0..=1.0).contains(&p) {
                return Err(ScenarioError::Invalid {
                    field,
                    value: p.to_string(),
                    reason: "must be a probability in 0..=1",
                });
            }
        }
        Ok(())
    }
}

/// Everything a scenario needs besides its own geometry.
#[derive(Clone, Debug)]
pub struct Setup {
    pub flash: FlashImage,
    /// Object class the PC selects: its id in the flash.
    pub class: u8,
    pub hw: HwConfig,
    /// The FPGA's engine: the cycle-accurate simulator or the event-level estimate.
    pub accelerator: EngineKind,
    pub system: SystemConfig,
    pub loader: LoaderConfig,
    pub firmware: FirmwareConfig,
    pub faults: Faults,
    /// Paint the target object this colour (the example package segments red objects).
    pub paint: Option<Rgb>,
    /// Keep every image and bus cycle in the run log (for checks in tests, recordings and
    /// captures).
    pub keep_images: bool,
}

/// What every trial of an experiment starts from: its own seed (mixed from the experiment's seed
/// and the trial index), the random stream drawn from it, and the camera's frame phase (the
/// stream's first draw, uniform over one frame period).
pub struct TrialStart {
    pub seed: u64,
    pub rng: Rng,
    pub phase_us: f64,
}

impl Setup {
    /// The seed, random stream and camera phase of trial `i` of an experiment run with `seed`.
    pub fn trial_start(&self, seed: u64, i: u32) -> TrialStart {
        let seed = inhand_rng::mix(seed, i as u64);
        let mut rng = Rng::new(seed);
        let phase_us = rng.f32() as f64 * self.system.camera.period_us();
        TrialStart {
            seed,
            rng,
            phase_us,
        }
    }

    /// A setup selecting `object` from `flash`.
    pub fn new(flash: FlashImage, object: &str) -> Result<Self, ScenarioError> {
        let id = flash
            .id_of(object)
            .ok_or_else(|| ScenarioError::UnknownObject {
                name: object.into(),
                available: flash
                    .objects()
                    .iter()
                    .map(|o| o.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
            })?;
        Ok(Self {
            flash,
            class: id as u8,
            hw: HwConfig::default(),
            accelerator: EngineKind::Cycle,
            system: SystemConfig::default(),
            loader: LoaderConfig::default(),
            firmware: FirmwareConfig::default(),
            faults: Faults::default(),
            paint: None,
            keep_images: false,
        })
    }

    /// The whole system of one trial with `trigger` and seed `seed`, ready to tick; `phase_us`
    /// sets the camera's first exposure relative to the start (the experiment's event happens
    /// at 0).
    pub fn inhand(
        &self,
        trigger: TriggerConfig,
        seed: u64,
        phase_us: f64,
        max_us: f64,
    ) -> Result<InHand, ScenarioError> {
        self.faults.check()?;
        let mut system = self.system;
        system.class = self.class;
        system.max_us = max_us;
        system.camera.phase_us = phase_us;
        system.camera.drop_rate = self.faults.frame_drops;
        system.camera.tear_rate = self.faults.torn_frames;
        system.bus.loss_rate = self.faults.ethercat_loss;
        system.bus.corrupt_rate = self.faults.ethercat_corrupt;
        let loader = Loader::new(
            self.flash.clone(),
            LoaderConfig {
                record_error_rate: self.faults.link_errors,
                ..self.loader
            },
            inhand_rng::mix(seed, 0x11c),
        );
        let system = system.validate()?;
        let fpga = Fpga::with_engine(self.accelerator.build(&self.hw)?, system.config().budget_us);
        let firmware = Firmware::new(self.firmware, loader);
        let controller = Controller::new(TriggerConfig {
            class: self.class,
            ..trigger
        });
        Ok(InHand::new(
            system,
            controller,
            fpga,
            firmware,
            seed,
            self.keep_images,
        )?)
    }

    /// Run one trial of `world` with `trigger` and seed `seed`; `phase_us` sets the camera's
    /// first exposure relative to the start (the experiment's event happens at 0).
    pub fn run(
        &self,
        world: &mut dyn World,
        trigger: TriggerConfig,
        seed: u64,
        phase_us: f64,
        max_us: f64,
    ) -> Result<RunLog, ScenarioError> {
        let inhand = self.inhand(trigger, seed, phase_us, max_us)?;
        Ok(system::run_system(inhand, world))
    }
}

/// Median of a sample (`None` when empty).
pub fn median(v: &[f64]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    Some(if n % 2 == 1 {
        s[n / 2]
    } else {
        (s[n / 2 - 1] + s[n / 2]) / 2.0
    })
}

/// Mean and sample standard deviation.
pub fn mean_sd(v: &[f64]) -> Option<(f64, f64)> {
    if v.is_empty() {
        return None;
    }
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let var = if v.len() > 1 {
        v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)
    } else {
        0.0
    };
    Some((mean, var.sqrt()))
}

/// What the system did over all trials: images, budget, faults and how they were handled;
/// each part is the sum of the runs' counters of one unit.
#[derive(Clone, Debug, Default, Serialize)]
pub struct SystemSummary {
    pub budget_ms: f64,
    pub inference: InferenceStats,
    pub camera: CameraStats,
    pub link: LoaderStats,
    pub ethercat: MasterStats,
    pub controller: ControlStats,
    /// Process-data frame size (FCS included), bytes, and its wire time, us.
    pub frame_bytes: usize,
    pub frame_wire_us: f64,
}

impl AddAssign<&RunLog> for SystemSummary {
    fn add_assign(&mut self, l: &RunLog) {
        for r in &l.results {
            self.inference += r;
        }
        self.camera += l.camera;
        self.link += l.loader;
        self.ethercat += l.master;
        self.controller += l.control;
        self.frame_bytes = l.frame_bytes;
        self.frame_wire_us = l.frame_wire_us;
    }
}

impl SystemSummary {
    pub fn of(logs: &[RunLog], budget_us: f64) -> Self {
        let mut s = Self {
            budget_ms: budget_us / 1e3,
            ..Default::default()
        };
        for l in logs {
            s += l;
        }
        s
    }

    /// Lines for the text report.
    pub fn lines(&self) -> Vec<String> {
        let (i, c, l, e, k) = (
            &self.inference,
            &self.camera,
            &self.link,
            &self.ethercat,
            &self.controller,
        );
        vec![
            format!(
                "images {} (dropped {}, torn {}), inferences {}: mean {:.3} ms, max {:.3} ms, budget {:.1} ms, over budget {}; image-to-result latency max {:.2} ms",
                c.images,
                c.dropped,
                c.torn,
                i.count,
                i.mean_ms,
                i.max_ms,
                self.budget_ms,
                i.over_budget,
                i.max_latency_ms
            ),
            format!(
                "MCU link: {} record transfers, {} corrupted, {} retransmitted, {} inferences aborted",
                l.transfers, l.corrupted, l.retransmissions, l.aborts
            ),
            format!(
                "EtherCAT: {} frames of {} B ({:.2} us on the wire), {} good, {} lost, {} FCS errors, {} WKC errors, {} other, {} counter gaps",
                e.sent,
                self.frame_bytes,
                self.frame_wire_us,
                e.good,
                e.lost,
                e.fcs_errors,
                e.wkc_errors,
                e.layout_errors + e.sequence_errors,
                e.counter_gaps
            ),
            format!(
                "controller left out: {} cycles without data, {} finger values not valid or flagged (no result yet, dropped, aborted), {} stale values, {} cycles with the hand in error (no weights yet, unknown class)",
                k.missing, k.flagged_values, k.stale_values, k.hand_errors
            ),
        ]
    }
}

/// One of the paper's experiments: its configuration runs trial `i` of a seed, and the
/// trials of a run make its report.
pub trait Experiment: Sync {
    /// Its name on the command line and in reports: `catch`, `handover` or `pencil`.
    const NAME: &'static str;
    /// The object class it is about.
    const OBJECT: &'static str;
    /// The paper's number of trials.
    const PAPER_TRIALS: u32;
    /// The outcome of one trial.
    type Trial: Send;
    /// The report of a run.
    type Report: Serialize;
    /// Run trial `i` of seed `seed`.
    fn trial(
        &self,
        setup: &Setup,
        seed: u64,
        i: u32,
    ) -> Result<(Self::Trial, RunLog), ScenarioError>;
    /// The report of the trials (in trial order) and their logs.
    fn report(
        &self,
        setup: &Setup,
        seed: u64,
        trials: Vec<Self::Trial>,
        logs: &[RunLog],
    ) -> Self::Report;
}

/// Run trials `0..trials` of `experiment` in parallel (calling `progress` after each) and make
/// the report; returns it with the trials' logs.
pub fn run_trials<E: Experiment>(
    experiment: &E,
    setup: &Setup,
    trials: u32,
    seed: u64,
    progress: &(dyn Fn() + Sync),
) -> Result<(E::Report, Vec<RunLog>), ScenarioError> {
    use rayon::prelude::*;
    let results: Vec<(E::Trial, RunLog)> = (0..trials)
        .into_par_iter()
        .map(|i| {
            let r = experiment.trial(setup, seed, i);
            progress();
            r
        })
        .collect::<Result<_, _>>()?;
    let (trials_out, logs): (Vec<_>, Vec<_>) = results.into_iter().unzip();
    Ok((experiment.report(setup, seed, trials_out, &logs), logs))
}

/// Check that every value a trigger acted on is what the FPGA computed for that finger and
/// frame, from an image that arrived, with no aborted inference: the trigger used neither
/// stale, flagged, missing nor corrupted data. Returns the first violation.
#[cfg(test)]
pub fn check_trigger_evidence(log: &RunLog, max_age_ms: u8) -> Result<(), String> {
    let Some(t) = &log.trigger else {
        return Ok(());
    };
    for e in &t.trigger.evidence {
        if e.age_ms > max_age_ms {
            return Err(format!(
                "finger {} seq {}: age {} ms",
                e.finger, e.seq, e.age_ms
            ));
        }
        let r = log
            .results
            .iter()
            .find(|r| r.finger == e.finger && r.seq as u16 == e.seq)
            .ok_or_else(|| format!("finger {} seq {}: no such FPGA result", e.finger, e.seq))?;
        if r.positive != Some(e.positive as u32) {
            return Err(format!(
                "finger {} seq {}: trigger used {} but the FPGA computed {:?}",
                e.finger, e.seq, e.positive, r.positive
            ));
        }
        if r.done_us > t.trigger.at_us {
            return Err(format!(
                "finger {} seq {}: used before it was computed",
                e.finger, e.seq
            ));
        }
        if log.drops.contains(&(e.finger, e.seq as u32)) {
            return Err(format!(
                "finger {} seq {}: a dropped frame",
                e.finger, e.seq
            ));
        }
    }
    Ok(())
}
