//! The weight loader of the microcontroller firmware (Fast Reactive Grasping section III-C: the MCU streams
//! the selected class's weights to the FPGA over the shared parallel interface during every
//! inference; design.md sections 4 and 5).
//!
//! The robot selects the object class over the bus ([`Loader::select`]; an unknown id is
//! refused and the previous selection kept). For every inference the loader is the
//! [`sim::link::LinkFeed`] of the simulated accelerator: `sim`'s link asks it for each byte at
//! the slot timing of design.md section 5 (113 slots of 37 cycles per record), so the cycle counts
//! of an inference come out of this code path. Each record is checked as it completes: the
//! FPGA's receiver computes the CRC-32 of the 112 bytes it sampled and compares it with the
//! record's CRC-32 that the MCU computed from flash when the class was selected (the value
//! rides with the record-select command slot; the paper's timing has no spare slot, and
//! `sim`'s `link.header_bytes` can be raised to give it one). A mismatch discards the record
//! from the shadow register and sends it again, up to [`LoaderConfig::max_retries`] times;
//! then the inference is aborted. A corrupt record therefore never reaches a pass.
//!
//! Link faults are injected per record transfer ([`LoaderConfig::record_error_rate`]): one
//! random bit of one random byte flips on the wire. Everything is counted in [`LoaderStats`].

use quant::network::RECORD_BYTES;
use quant::record::RecordStream;
use serde::Serialize;
use sim::link::{LinkFeed, Verdict};
use thiserror::Error;

use super::flash::FlashImage;
use inhand_rng::Rng;

/// Loader configuration.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct LoaderConfig {
    /// Retransmissions of one record before the inference is aborted.
    pub max_retries: u32,
    /// Probability that one record transfer is corrupted on the wire (fault injection).
    pub record_error_rate: f64,
}

impl Default for LoaderConfig {
    fn default() -> Self {
        Self {
            max_retries: 2,
            record_error_rate: 0.0,
        }
    }
}

/// What the loader counted.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct LoaderStats {
    /// Record transfers started (retransmissions included).
    pub transfers: u64,
    /// Transfers the injector corrupted.
    pub corrupted: u64,
    /// Transfers whose check failed (every corrupted one).
    pub check_failures: u64,
    pub retransmissions: u64,
    /// Inferences aborted on a record that failed every retry.
    pub aborts: u64,
    /// Object-select commands refused (unknown id).
    pub refused_selects: u64,
}

impl std::ops::AddAssign for LoaderStats {
    fn add_assign(&mut self, rhs: Self) {
        self.transfers += rhs.transfers;
        self.corrupted += rhs.corrupted;
        self.check_failures += rhs.check_failures;
        self.retransmissions += rhs.retransmissions;
        self.aborts += rhs.aborts;
        self.refused_selects += rhs.refused_selects;
    }
}

/// Loader refusals.
#[derive(Debug, Error, PartialEq, Eq)]
pub enum LoaderError {
    #[error("unknown object id {id}: the flash holds {count} object classes (ids 0..{count})")]
    UnknownObject { id: u16, count: usize },
    #[error("no object class selected")]
    NothingSelected,
}

/// The class being streamed, as the firmware keeps it in RAM.
#[derive(Clone, Debug)]
struct Selected {
    id: u16,
    bytes: Vec<u8>,
    record_crcs: Vec<u32>,
    threshold: i8,
}

/// The firmware's loader state.
#[derive(Clone, Debug)]
pub struct Loader {
    flash: FlashImage,
    config: LoaderConfig,
    selected: Option<Selected>,
    rng: Rng,
    stats: LoaderStats,
    /// Transfer in flight: its attempt number and, if corrupted, (byte, bit).
    attempt: u32,
    fault: Option<(u8, u8)>,
}

impl Loader {
    pub fn new(flash: FlashImage, config: LoaderConfig, seed: u64) -> Self {
        Self {
            flash,
            config,
            selected: None,
            rng: Rng::new(seed),
            stats: LoaderStats::default(),
            attempt: 0,
            fault: None,
        }
    }

    pub fn stats(&self) -> LoaderStats {
        self.stats
    }

    /// The robot's object-select command.
    pub fn select(&mut self, id: u16) -> Result<(), LoaderError> {
        let Some(object) = self.flash.objects().get(id as usize) else {
            self.stats.refused_selects += 1;
            return Err(LoaderError::UnknownObject {
                id,
                count: self.flash.objects().len(),
            });
        };
        let bytes = object.stream.to_bytes();
        let record_crcs = bytes.chunks(RECORD_BYTES).map(crc32fast::hash).collect();
        self.selected = Some(Selected {
            id,
            bytes,
            record_crcs,
            threshold: object.threshold,
        });
        Ok(())
    }

    /// The selected class id.
    pub fn selected(&self) -> Option<u16> {
        self.selected.as_ref().map(|s| s.id)
    }

    /// The selected class's mask threshold.
    pub fn threshold(&self) -> Result<i8, LoaderError> {
        self.selected
            .as_ref()
            .map(|s| s.threshold)
            .ok_or(LoaderError::NothingSelected)
    }

    /// The selected class's stream (for the MCU reference inference).
    pub fn stream(&self) -> Result<&RecordStream, LoaderError> {
        self.selected
            .as_ref()
            .map(|s| &self.flash.objects()[s.id as usize].stream)
            .ok_or(LoaderError::NothingSelected)
    }

    /// Ready the loader for one inference (fails when nothing is selected).
    pub fn begin(&mut self) -> Result<(), LoaderError> {
        if self.selected.is_none() {
            return Err(LoaderError::NothingSelected);
        }
        self.attempt = 0;
        self.fault = None;
        Ok(())
    }
}

impl LinkFeed for Loader {
    fn byte(&mut self, record: u16, index: u8) -> u8 {
        if index == 0 {
            self.stats.transfers += 1;
            self.fault = None;
            if self.config.record_error_rate > 0.0
                && self.rng.chance(self.config.record_error_rate as f32)
            {
                self.stats.corrupted += 1;
                self.fault = Some((self.rng.below(RECORD_BYTES) as u8, self.rng.below(8) as u8));
            }
        }
        let sel = self
            .selected
            .as_ref()
            .expect("begin() checked a class is selected");
        let b = sel.bytes[record as usize * RECORD_BYTES + index as usize];
        match self.fault {
            Some((at, bit)) if at == index => b ^ (1 << bit),
            _ => b,
        }
    }

    fn check(&mut self, record: u16, received: &[u8; RECORD_BYTES]) -> Verdict {
        let sel = self
            .selected
            .as_ref()
            .expect("begin() checked a class is selected");
        if crc32fast::hash(received) == sel.record_crcs[record as usize] {
            self.attempt = 0;
            return Verdict::Accept;
        }
        self.stats.check_failures += 1;
        if self.attempt < self.config.max_retries {
            self.attempt += 1;
            self.stats.retransmissions += 1;
            Verdict::Retransmit
        } else {
            self.attempt = 0;
            self.stats.aborts += 1;
            Verdict::Abort
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mcu::flash::tests::object;
    use sim::{Accelerator, HwConfig, SimError};

    fn flash() -> FlashImage {
        FlashImage::build(vec![object("ruler", 1), object("drill", 2)], 1 << 21).unwrap()
    }

    fn image() -> quant::Tensor3<u8> {
        let shape = quant::Shape::new(3, 72, 88);
        quant::Tensor3::from_vec(
            shape,
            (0..shape.len()).map(|i| (i * 37 % 251) as u8).collect(),
        )
        .unwrap()
    }

    #[test]
    fn the_loader_drives_the_link_with_the_spec_timing() {
        let mut loader = Loader::new(flash(), LoaderConfig::default(), 1);
        loader.select(1).unwrap();
        loader.begin().unwrap();
        let mut acc = Accelerator::new(&HwConfig::default()).unwrap();
        let fed = acc.run_fed(&mut loader, &image(), 2, &mut ()).unwrap();
        assert_eq!(fed.stats.cycles, 273_188);
        assert_eq!(loader.stats().transfers, 43);
        let plain = acc.run(&object("drill", 2).stream, &image()).unwrap();
        assert_eq!(fed.outputs, plain.outputs);
    }

    #[test]
    fn unknown_ids_are_refused_and_counted() {
        let mut loader = Loader::new(flash(), LoaderConfig::default(), 1);
        assert_eq!(loader.begin(), Err(LoaderError::NothingSelected));
        loader.select(0).unwrap();
        assert_eq!(
            loader.select(7),
            Err(LoaderError::UnknownObject { id: 7, count: 2 })
        );
        assert_eq!(loader.selected(), Some(0));
        assert_eq!(loader.stats().refused_selects, 1);
    }

    #[test]
    fn corrupted_transfers_are_retransmitted_or_abort_never_computed() {
        let stream = object("ruler", 1).stream;
        let mut acc = Accelerator::new(&HwConfig::default()).unwrap();
        let plain = acc.run(&stream, &image()).unwrap();
        // 20 % of transfers corrupted: many retransmissions, some aborts; every finished
        // inference is bit-identical to the clean one.
        let config = LoaderConfig {
            max_retries: 1,
            record_error_rate: 0.2,
        };
        let mut loader = Loader::new(flash(), config, 7);
        loader.select(0).unwrap();
        let (mut done, mut aborted) = (0, 0);
        for _ in 0..6 {
            loader.begin().unwrap();
            match acc.run_fed(&mut loader, &image(), 0, &mut ()) {
                Ok(sim) => {
                    assert_eq!(sim.outputs, plain.outputs);
                    assert!(sim.stats.cycles >= plain.stats.cycles);
                    done += 1;
                }
                Err(SimError::LinkAborted { .. }) => aborted += 1,
                Err(e) => panic!("{e}"),
            }
        }
        let s = loader.stats();
        assert_eq!(done + aborted, 6);
        assert!(s.corrupted > 0);
        assert_eq!(s.check_failures, s.corrupted);
        assert_eq!(s.check_failures, s.retransmissions + s.aborts);
        assert_eq!(s.aborts, aborted);
    }
}
