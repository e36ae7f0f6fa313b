//! EtherCAT at 1 kHz between the hand's microcontroller and the robot's control PC (Fast Reactive Grasping
//! section III-A; design.md sections 1 and 8): real frames ([`frame`]), the hand's process data
//! ([`pdo`]), the three parties of one cycle as units with a `tick`, and the bus-load
//! comparison that motivates in-hand processing ([`load`]).
//!
//! One cycle: at each millisecond the PC's [`Master`] sends a frame with two datagrams, LRD of
//! the hand's inputs and LWR of its outputs. The [`Bus`] carries it to the hand (wire time at
//! 100 Mbit/s; lost or corrupted frames can be injected), the hand's slave controller
//! ([`Slave`]) fills in the inputs, takes the outputs and increments each working counter, and
//! the frame travels back. The master decodes it and checks the FCS, lengths, datagram index
//! (its sequence), working counters and the hand's cycle counter; a frame that fails any check
//! is counted and its data never reaches a controller.

pub mod frame;
pub mod load;
pub mod pdo;

use serde::Serialize;
use thiserror::Error;

use frame::{Command, Datagram, FrameError};
use inhand_rng::Rng;
use pdo::{INPUT_BYTES, Inputs, OUTPUT_BYTES, Outputs};

/// Logical addresses of the hand's inputs and outputs.
pub const INPUT_ADDRESS: u32 = 0x0001_0000;
pub const OUTPUT_ADDRESS: u32 = 0x0002_0000;

/// Bus configuration.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct BusConfig {
    /// Cycle time, us (1 kHz).
    pub cycle_us: u64,
    /// Line rate, Mbit/s.
    pub mbit_s: f64,
    /// Delay through the hand's slave controller, us (processing on the fly).
    pub slave_delay_us: f64,
    /// Probability a frame is lost (fault injection).
    pub loss_rate: f64,
    /// Probability a frame is corrupted in flight (one bit flips; fault injection).
    pub corrupt_rate: f64,
    /// Probability the slave does not process a frame (working counter stays 0).
    pub skip_rate: f64,
}

impl Default for BusConfig {
    fn default() -> Self {
        Self {
            cycle_us: 1_000,
            mbit_s: 100.0,
            slave_delay_us: 1.0,
            loss_rate: 0.0,
            corrupt_rate: 0.0,
            skip_rate: 0.0,
        }
    }
}

/// Why the master refused a returned frame.
#[derive(Debug, Error, PartialEq, Eq)]
pub enum CycleError {
    #[error("no frame came back in cycle {cycle}")]
    Lost { cycle: u16 },
    #[error("frame of cycle {cycle}: {source}")]
    Frame {
        cycle: u16,
        #[source]
        source: FrameError,
    },
    #[error("frame of cycle {cycle}: {detail}")]
    Layout { cycle: u16, detail: String },
    #[error("frame of cycle {cycle}: datagram index {found}, sent {sent}")]
    Sequence { cycle: u16, sent: u8, found: u8 },
    #[error("frame of cycle {cycle}: {datagram} working counter {found}, expected {expected}")]
    WorkingCounter {
        cycle: u16,
        datagram: &'static str,
        found: u16,
        expected: u16,
    },
}

/// What the master counted.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct MasterStats {
    pub sent: u64,
    pub good: u64,
    pub lost: u64,
    pub fcs_errors: u64,
    pub layout_errors: u64,
    pub sequence_errors: u64,
    pub wkc_errors: u64,
    /// Hand cycle-counter steps other than +1 between good frames (frames lost on the way).
    pub counter_gaps: u64,
}

impl std::ops::AddAssign for MasterStats {
    fn add_assign(&mut self, rhs: Self) {
        self.sent += rhs.sent;
        self.good += rhs.good;
        self.lost += rhs.lost;
        self.fcs_errors += rhs.fcs_errors;
        self.layout_errors += rhs.layout_errors;
        self.sequence_errors += rhs.sequence_errors;
        self.wkc_errors += rhs.wkc_errors;
        self.counter_gaps += rhs.counter_gaps;
    }
}

/// The PC side.
#[derive(Clone, Debug)]
pub struct Master {
    index: u8,
    cycle: u16,
    last_hand_cycle: Option<u16>,
    stats: MasterStats,
}

impl Default for Master {
    fn default() -> Self {
        Self::new()
    }
}

impl Master {
    pub fn new() -> Self {
        Self {
            index: 0,
            cycle: 0,
            last_hand_cycle: None,
            stats: MasterStats::default(),
        }
    }

    pub fn stats(&self) -> MasterStats {
        self.stats
    }

    /// The frame of the next cycle, carrying `outputs`.
    pub fn send(&mut self, outputs: Outputs) -> Vec<u8> {
        self.cycle = self.cycle.wrapping_add(1);
        self.index = self.index.wrapping_add(2);
        self.stats.sent += 1;
        let out = Outputs {
            cycle: self.cycle,
            ..outputs
        };
        frame::encode(&[
            Datagram {
                command: Command::Lrd,
                index: self.index,
                address: INPUT_ADDRESS,
                data: vec![0; INPUT_BYTES],
                wkc: 0,
            },
            Datagram {
                command: Command::Lwr,
                index: self.index.wrapping_add(1),
                address: OUTPUT_ADDRESS,
                data: out.to_bytes().to_vec(),
                wkc: 0,
            },
        ])
    }

    /// Check the frame that came back in this cycle (`None`: nothing came back).
    pub fn receive(&mut self, returned: Option<&[u8]>) -> Result<Inputs, CycleError> {
        let cycle = self.cycle;
        let r = self.check(cycle, returned);
        match &r {
            Ok(inputs) => {
                self.stats.good += 1;
                if let Some(last) = self.last_hand_cycle
                    && inputs.cycle != last.wrapping_add(1)
                {
                    self.stats.counter_gaps += 1;
                }
                self.last_hand_cycle = Some(inputs.cycle);
            }
            Err(CycleError::Lost { .. }) => self.stats.lost += 1,
            Err(CycleError::Frame {
                source: FrameError::Fcs { .. },
                ..
            }) => self.stats.fcs_errors += 1,
            Err(CycleError::Frame { .. }) | Err(CycleError::Layout { .. }) => {
                self.stats.layout_errors += 1
            }
            Err(CycleError::Sequence { .. }) => self.stats.sequence_errors += 1,
            Err(CycleError::WorkingCounter { .. }) => self.stats.wkc_errors += 1,
        }
        r
    }

    fn check(&self, cycle: u16, returned: Option<&[u8]>) -> Result<Inputs, CycleError> {
        let bytes = returned.ok_or(CycleError::Lost { cycle })?;
        let dgs = frame::decode(bytes).map_err(|source| CycleError::Frame { cycle, source })?;
        let layout = |detail: String| CycleError::Layout { cycle, detail };
        if dgs.len() != 2 {
            return Err(layout(format!("{} datagrams, expected 2", dgs.len())));
        }
        let (rd, wr) = (&dgs[0], &dgs[1]);
        if rd.command != Command::Lrd || wr.command != Command::Lwr {
            return Err(layout(format!(
                "commands {:?}, {:?}, expected LRD, LWR",
                rd.command, wr.command
            )));
        }
        if rd.address != INPUT_ADDRESS || wr.address != OUTPUT_ADDRESS {
            return Err(layout(format!(
                "addresses {:#x}, {:#x}",
                rd.address, wr.address
            )));
        }
        if rd.data.len() != INPUT_BYTES || wr.data.len() != OUTPUT_BYTES {
            return Err(layout(format!(
                "data lengths {} and {}, expected {INPUT_BYTES} and {OUTPUT_BYTES}",
                rd.data.len(),
                wr.data.len()
            )));
        }
        for (d, sent) in [(rd, self.index), (wr, self.index.wrapping_add(1))] {
            if d.index != sent {
                return Err(CycleError::Sequence {
                    cycle,
                    sent,
                    found: d.index,
                });
            }
        }
        for (d, name) in [(rd, "LRD"), (wr, "LWR")] {
            if d.wkc != 1 {
                return Err(CycleError::WorkingCounter {
                    cycle,
                    datagram: name,
                    found: d.wkc,
                    expected: 1,
                });
            }
        }
        Inputs::from_bytes(&rd.data).ok_or_else(|| layout("input data does not parse".into()))
    }
}

/// The hand's EtherCAT slave controller: it answers the logical read with the MCU's latest
/// inputs and delivers the written outputs to the MCU.
#[derive(Clone, Debug, Default)]
pub struct Slave {
    cycle: u16,
}

impl Slave {
    /// Process a passing frame: fill in `inputs` (its cycle counter is set here) and return the
    /// outputs written to the hand, if the frame was for it and intact.
    pub fn process(&mut self, frame: &mut [u8], inputs: Inputs) -> Option<Outputs> {
        // The slave checks the FCS on the fly; a frame that fails it is forwarded untouched
        // (the master will see the bad FCS and a working counter of 0).
        frame::decode(frame).ok()?;
        let (rd, rd_wkc) = frame::datagram_span(frame, 0)?;
        let (wr, wr_wkc) = frame::datagram_span(frame, 1)?;
        if rd.len() != INPUT_BYTES || wr.len() != OUTPUT_BYTES {
            return None;
        }
        self.cycle = self.cycle.wrapping_add(1);
        let data = Inputs {
            cycle: self.cycle,
            ..inputs
        };
        frame[rd].copy_from_slice(&data.to_bytes());
        let outputs = Outputs::from_bytes(&frame[wr]);
        for at in [rd_wkc, wr_wkc] {
            let w = u16::from_le_bytes([frame[at], frame[at + 1]]).wrapping_add(1);
            frame[at..at + 2].copy_from_slice(&w.to_le_bytes());
        }
        frame::refresh_fcs(frame);
        outputs
    }
}

/// What the bus did to frames.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct BusStats {
    pub frames: u64,
    pub lost: u64,
    pub corrupted: u64,
    pub skipped: u64,
    /// Busy time of the line, us (one direction).
    pub wire_us: f64,
}

/// The cable between the PC and the hand, with fault injection.
#[derive(Clone, Debug)]
pub struct Bus {
    config: BusConfig,
    rng: Rng,
    stats: BusStats,
}

/// One cycle on the bus.
#[derive(Clone, Debug)]
pub struct BusOut {
    /// The frame as the master gets it back (`None`: lost).
    pub returned: Option<Vec<u8>>,
    /// Outputs the hand received this cycle.
    pub delivered: Option<Outputs>,
    /// Time from send to the hand's slave controller, and back to the PC, us.
    pub to_hand_us: f64,
    pub round_trip_us: f64,
}

impl Bus {
    pub fn new(config: BusConfig, seed: u64) -> Self {
        Self {
            config,
            rng: Rng::new(seed),
            stats: BusStats::default(),
        }
    }

    pub fn config(&self) -> &BusConfig {
        &self.config
    }

    pub fn stats(&self) -> BusStats {
        self.stats
    }

    fn flip(&mut self, frame: &mut [u8]) {
        let i = self.rng.below(frame.len());
        frame[i] ^= 1 << self.rng.below(8);
    }

    /// Carry one frame from the master through the hand and back.
    pub fn tick(&mut self, mut frame: Vec<u8>, slave: &mut Slave, inputs: Inputs) -> BusOut {
        let c = self.config;
        self.stats.frames += 1;
        let wire = frame::wire_us(frame.len(), c.mbit_s);
        self.stats.wire_us += wire;
        let to_hand_us = wire + c.slave_delay_us;
        let round_trip_us = 2.0 * wire + c.slave_delay_us;
        let mut out = BusOut {
            returned: None,
            delivered: None,
            to_hand_us,
            round_trip_us,
        };
        // A fault hits the way to the hand or the way back, with equal odds.
        let lost = self
            .rng
            .chance(c.loss_rate as f32)
            .then(|| self.rng.chance(0.5));
        let corrupt = self
            .rng
            .chance(c.corrupt_rate as f32)
            .then(|| self.rng.chance(0.5));
        let skip = self.rng.chance(c.skip_rate as f32);
        if lost.is_some() {
            self.stats.lost += 1;
        }
        if corrupt.is_some() {
            self.stats.corrupted += 1;
        }
        if lost == Some(true) {
            return out;
        }
        if corrupt == Some(true) {
            self.flip(&mut frame);
        }
        if skip {
            self.stats.skipped += 1;
        } else {
            out.delivered = slave.process(&mut frame, inputs);
        }
        if lost == Some(false) {
            return out;
        }
        if corrupt == Some(false) {
            self.flip(&mut frame);
        }
        out.returned = Some(frame);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pdo::GraspCommand;

    #[test]
    fn a_clean_cycle_delivers_both_ways() {
        let mut m = Master::new();
        let mut s = Slave::default();
        let mut bus = Bus::new(BusConfig::default(), 1);
        let mut inputs = Inputs {
            class: 1,
            ..Default::default()
        };
        inputs.fingers[1].positive = 321;
        for k in 1..=3u16 {
            let f = m.send(Outputs {
                class: 1,
                command: GraspCommand::Catch,
                cycle: 0,
            });
            assert_eq!(f.len(), 118);
            let out = bus.tick(f, &mut s, inputs);
            assert_eq!(out.delivered.unwrap().command, GraspCommand::Catch);
            let got = m.receive(out.returned.as_deref()).unwrap();
            assert_eq!(got.cycle, k);
            assert_eq!(got.fingers[1].positive, 321);
            // 138 bytes on the wire each way at 100 Mbit/s, plus the slave's delay.
            assert!((out.round_trip_us - 23.08).abs() < 1e-9);
        }
        assert_eq!(m.stats().good, 3);
        assert_eq!(m.stats().counter_gaps, 0);
    }

    #[test]
    fn faults_are_detected_and_counted() {
        let mut m = Master::new();
        let mut s = Slave::default();
        let config = BusConfig {
            loss_rate: 0.1,
            corrupt_rate: 0.1,
            skip_rate: 0.1,
            ..Default::default()
        };
        let mut bus = Bus::new(config, 5);
        let (mut good, mut bad) = (0, 0);
        for _ in 0..2_000 {
            let f = m.send(Outputs::default());
            let out = bus.tick(f, &mut s, Inputs::default());
            match m.receive(out.returned.as_deref()) {
                Ok(_) => good += 1,
                Err(_) => bad += 1,
            }
        }
        let (ms, bs) = (m.stats(), bus.stats());
        assert_eq!(ms.lost, bs.lost);
        // Every corrupted frame that came back fails the FCS; a skipped intact frame comes
        // back with working counters of 0.
        assert!(ms.fcs_errors > 0 && ms.fcs_errors <= bs.corrupted);
        assert!(ms.wkc_errors > 0 && ms.wkc_errors <= bs.skipped);
        assert_eq!(good + bad, 2_000);
        assert_eq!(ms.good, good);
        assert_eq!(ms.good + ms.lost + ms.fcs_errors + ms.wkc_errors, 2_000);
        // Frames the hand processed but the PC never got leave gaps in its cycle counter.
        assert!(ms.counter_gaps > 0);
    }
}
