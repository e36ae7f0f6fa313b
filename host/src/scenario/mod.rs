//! The paper's three experiments end to end (Fast Reactive Grasping section IV-B; design.md section 8): `inhand
//! scenario catch|handover|pencil`. Each trial builds the whole system ([`system`]) around the
//! experiment's plants and scenes ([`catch`], [`handover`], [`pencil`]), segments every camera
//! image with the selected package on the cycle-accurate accelerator, and reports what
//! happened, where the time went, and every fault that was injected and how it was handled.
//! Trials are independent and run in parallel; trial `i` of seed `s` depends only on
//! `(s, i)`.

pub mod catch;
pub mod handover;
pub mod pencil;
pub mod plot;
pub mod scenes;
pub mod system;
#[cfg(test)]
mod tests;

use serde::Serialize;
use sim::{Accelerator, HwConfig, SimError};
use thiserror::Error;

use crate::camera::CameraError;
use crate::control::{Controller, TriggerConfig};
use crate::dataset::geometry::Rgb;
use crate::fpga::Fpga;
use crate::mcu::firmware::{Firmware, FirmwareConfig};
use crate::mcu::{FlashImage, Loader, LoaderConfig};
use system::{RunLog, SystemConfig, World};

/// Scenario refusals.
#[derive(Debug, Error)]
pub enum ScenarioError {
    #[error("hardware configuration: {0}")]
    Sim(#[from] SimError),
    #[error("{0}")]
    Camera(#[from] CameraError),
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
    pub system: SystemConfig,
    pub loader: LoaderConfig,
    pub firmware: FirmwareConfig,
    pub faults: Faults,
    /// Paint the target object this colour (the example package segments red objects).
    pub paint: Option<Rgb>,
    /// Keep every image in the run log (for checks in tests).
    pub keep_images: bool,
}

impl Setup {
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
            system: SystemConfig::default(),
            loader: LoaderConfig::default(),
            firmware: FirmwareConfig::default(),
            faults: Faults::default(),
            paint: None,
            keep_images: false,
        })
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
            crate::dataset::rng::mix(seed, 0x11c),
        );
        let fpga = Fpga::new(Accelerator::new(&self.hw)?, system.budget_us);
        let firmware = Firmware::new(self.firmware, loader);
        let mut controller = Controller::new(TriggerConfig {
            class: self.class,
            ..trigger
        });
        Ok(system::run(
            &system,
            world,
            &mut controller,
            fpga,
            firmware,
            seed,
            self.keep_images,
        )?)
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

/// What the system did over all trials: images, budget, faults and how they were handled.
#[derive(Clone, Debug, Default, Serialize)]
pub struct SystemSummary {
    pub images: u64,
    pub inferences: u64,
    pub mean_inference_ms: f64,
    pub max_inference_ms: f64,
    pub budget_ms: f64,
    pub over_budget: u64,
    /// Image in its bank -> result (queueing behind earlier fingers included).
    pub max_image_latency_ms: f64,
    pub frames_dropped: u64,
    pub frames_torn: u64,
    pub link_transfers: u64,
    pub link_corrupted: u64,
    pub link_retransmissions: u64,
    pub link_aborts: u64,
    pub ethercat_frames: u64,
    pub ethercat_good: u64,
    pub ethercat_lost: u64,
    pub ethercat_fcs_errors: u64,
    pub ethercat_wkc_errors: u64,
    pub ethercat_other_errors: u64,
    pub ethercat_counter_gaps: u64,
    pub controller_missing_cycles: u64,
    pub controller_flagged_values: u64,
    pub controller_stale_values: u64,
    pub controller_hand_errors: u64,
    pub frame_bytes: usize,
    pub frame_wire_us: f64,
}

impl SystemSummary {
    pub fn of(logs: &[&RunLog], budget_us: f64) -> Self {
        let mut s = Self {
            budget_ms: budget_us / 1e3,
            ..Default::default()
        };
        let mut total_inference = 0.0;
        for l in logs {
            s.images += l.camera.images;
            s.inferences += l.results.len() as u64;
            for r in &l.results {
                let ms = r.inference_us() / 1e3;
                total_inference += ms;
                s.max_inference_ms = s.max_inference_ms.max(ms);
                s.max_image_latency_ms = s.max_image_latency_ms.max(r.latency_us() / 1e3);
                s.over_budget += r.over_budget as u64;
            }
            s.frames_dropped += l.camera.dropped;
            s.frames_torn += l.camera.torn;
            s.link_transfers += l.loader.transfers;
            s.link_corrupted += l.loader.corrupted;
            s.link_retransmissions += l.loader.retransmissions;
            s.link_aborts += l.loader.aborts;
            s.ethercat_frames += l.master.sent;
            s.ethercat_good += l.master.good;
            s.ethercat_lost += l.master.lost;
            s.ethercat_fcs_errors += l.master.fcs_errors;
            s.ethercat_wkc_errors += l.master.wkc_errors;
            s.ethercat_other_errors += l.master.layout_errors + l.master.sequence_errors;
            s.ethercat_counter_gaps += l.master.counter_gaps;
            s.controller_missing_cycles += l.control.missing;
            s.controller_flagged_values += l.control.flagged_values;
            s.controller_stale_values += l.control.stale_values;
            s.controller_hand_errors += l.control.hand_errors;
            s.frame_bytes = l.frame_bytes;
            s.frame_wire_us = l.frame_wire_us;
        }
        if s.inferences > 0 {
            s.mean_inference_ms = total_inference / s.inferences as f64;
        }
        s
    }

    /// Lines for the text report.
    pub fn lines(&self) -> Vec<String> {
        vec![
            format!(
                "images {} (dropped {}, torn {}), inferences {}: mean {:.3} ms, max {:.3} ms, budget {:.1} ms, over budget {}; image-to-result latency max {:.2} ms",
                self.images,
                self.frames_dropped,
                self.frames_torn,
                self.inferences,
                self.mean_inference_ms,
                self.max_inference_ms,
                self.budget_ms,
                self.over_budget,
                self.max_image_latency_ms
            ),
            format!(
                "MCU link: {} record transfers, {} corrupted, {} retransmitted, {} inferences aborted",
                self.link_transfers,
                self.link_corrupted,
                self.link_retransmissions,
                self.link_aborts
            ),
            format!(
                "EtherCAT: {} frames of {} B ({:.2} us on the wire), {} good, {} lost, {} FCS errors, {} WKC errors, {} other, {} counter gaps",
                self.ethercat_frames,
                self.frame_bytes,
                self.frame_wire_us,
                self.ethercat_good,
                self.ethercat_lost,
                self.ethercat_fcs_errors,
                self.ethercat_wkc_errors,
                self.ethercat_other_errors,
                self.ethercat_counter_gaps
            ),
            format!(
                "controller left out: {} cycles without data, {} finger values not valid or flagged (no result yet, dropped, aborted), {} stale values, {} cycles with the hand in error (no weights yet, unknown class)",
                self.controller_missing_cycles,
                self.controller_flagged_values,
                self.controller_stale_values,
                self.controller_hand_errors
            ),
        ]
    }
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
