//! The microcontroller link (Fast Reactive Grasping section III-C and Fig. 4; design.md sections 4 and 5): the
//! STM32H753 streams the 43 records of the selected object class over a parallel interface,
//! one handshake slot per byte.
//!
//! Protocol, as modelled: the FPGA holds `ready` (here `accept`) high when the shadow weight
//! register will be free after the current clock edge: at reset, and in the cycle a pass swaps
//! the registers. The link then answers with `header_slots` command slots (the record select)
//! followed by the record's 112 data bytes; each slot lasts `byte_cycles` FPGA cycles (the
//! MCU's byte period seen through the FPGA's synchroniser, rounded up to whole cycles), and a
//! data byte is strobed into the shadow register at the edge that ends its slot. While the
//! shadow is full the FPGA keeps `ready` low and the link idles: that back-pressure is what
//! makes the link wait during pooling and upsampling and stall the 499-cycle conv3 passes.
//!
//! Record time: `L = (header_slots + 112) x byte_cycles`; by default (1 + 112) x 37 = 4,181
//! cycles (83.6 us at 50 MHz), see [`crate::config::LinkTiming`].

//!
//! # External feeds (the microcontroller firmware model)
//! The bytes come from a [`LinkFeed`]: a plain record stream (`[u8]`, every record it holds
//! whole accepted, any other aborted) or a firmware model that reads its flash, may corrupt bytes on the wire and checks each
//! record as it arrives. At the strobe of a record's last byte the receiver asks the feed for
//! a [`Verdict`]: on [`Verdict::Retransmit`] the last byte is not strobed, the link outputs
//! `rejected` (the shadow register discards what it holds, so it never becomes full and no
//! pass can compute with the record) and sends the same record again at once, with the same
//! slot timing; on [`Verdict::Abort`] it outputs `aborted` and the inference stops.

use quant::network::RECORD_BYTES;

use crate::error::{Result, SimError};

/// The receiver's decision on a record whose bytes have all arrived.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// The record is intact: strobe the last byte, the shadow becomes full.
    Accept,
    /// The record is corrupt: discard it and send it again.
    Retransmit,
    /// The record is corrupt and may not be sent again: abort the inference.
    Abort,
}

/// Where the link's bytes come from.
pub trait LinkFeed {
    /// The byte the receiver samples for byte `index` of record `record`.
    fn byte(&mut self, record: u16, index: u8) -> u8;
    /// Called in the slot of a record's last byte with all `received` bytes.
    fn check(&mut self, record: u16, received: &[u8; RECORD_BYTES]) -> Verdict;
}

/// A record stream in memory: every byte arrives as sent, and every record the slice holds
/// whole is accepted. A record it does not hold (the slice is too short) is aborted, so the
/// inference stops with [`SimError::LinkAborted`] naming it; its missing bytes read as 0.
impl LinkFeed for [u8] {
    #[inline(always)]
    fn byte(&mut self, record: u16, index: u8) -> u8 {
        self.get(record as usize * RECORD_BYTES + index as usize)
            .copied()
            .unwrap_or(0)
    }

    #[inline(always)]
    fn check(&mut self, record: u16, _received: &[u8; RECORD_BYTES]) -> Verdict {
        if (record as usize + 1) * RECORD_BYTES <= self.len() {
            Verdict::Accept
        } else {
            Verdict::Abort
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum LinkState {
    Idle,
    Slot { slot: u32, left: u32 },
}

/// Inputs of one cycle.
#[derive(Clone, Copy, Debug, Default)]
pub struct LinkIn {
    /// The shadow register is free after this edge (the FPGA's ready).
    pub accept: bool,
}

/// Outputs of one cycle.
#[derive(Clone, Copy, Debug, Default)]
pub struct LinkOut {
    /// Data byte strobed into the shadow at this edge: (index in record, value).
    pub byte: Option<(u8, u8)>,
    /// A slot (command or data byte) completed this cycle.
    pub slot_done: bool,
    /// A record transfer started this cycle.
    pub started: Option<u16>,
    /// The last byte of a record was strobed this cycle.
    pub finished: Option<u16>,
    /// The record failed its check: the shadow discards it; the link sends it again.
    pub rejected: Option<u16>,
    /// The record failed its check for good: the inference stops.
    pub aborted: Option<u16>,
}

/// The MCU side and the FPGA-side receiver of the link.
#[derive(Clone, Debug)]
pub struct McuLink {
    byte_cycles: u32,
    header_slots: u32,
    records: usize,
    next_record: usize,
    state: LinkState,
    /// The receiver's copy of the record in flight (what the check sees).
    received: [u8; RECORD_BYTES],
}

impl McuLink {
    /// A link whose slots take `byte_cycles` (at least 1) FPGA cycles, with `header_slots`
    /// command slots before each record's data.
    pub fn new(byte_cycles: u32, header_slots: u32) -> Result<Self> {
        if byte_cycles == 0 {
            return Err(SimError::Unit {
                unit: "link",
                detail: "a byte slot of 0 cycles; it takes at least 1".into(),
            });
        }
        Ok(Self {
            byte_cycles,
            header_slots,
            records: 0,
            next_record: 0,
            state: LinkState::Idle,
            received: [0; RECORD_BYTES],
        })
    }

    /// Prepare the link for an inference of `records` records (at most 65,535: records are
    /// numbered with 16 bits) and reset it.
    pub fn load(&mut self, records: usize) -> Result<()> {
        if records > u16::MAX as usize {
            return Err(SimError::Unit {
                unit: "link",
                detail: format!("{records} records, at most {}", u16::MAX),
            });
        }
        self.records = records;
        self.next_record = 0;
        self.state = LinkState::Idle;
        Ok(())
    }

    /// A record transfer is in progress (registered).
    #[inline]
    pub fn busy(&self) -> bool {
        self.state != LinkState::Idle
    }

    /// Records not yet started.
    pub fn remaining(&self) -> usize {
        self.records - self.next_record
    }

    /// Index of the record the link is sending or will send next.
    pub fn record(&self) -> usize {
        if self.busy() {
            self.next_record - 1
        } else {
            self.next_record
        }
    }

    /// Cycles from now in which a tick with `accept` would output nothing: a slot counting
    /// down before its last cycle, or an idle link that may not or need not start a record
    /// (`u64::MAX`: it waits for `accept`).
    #[inline]
    pub fn quiet_cycles(&self, accept: bool) -> u64 {
        match self.state {
            LinkState::Idle if accept && self.remaining() > 0 => 0,
            LinkState::Idle => u64::MAX,
            LinkState::Slot { left, .. } => (left - 1) as u64,
        }
    }

    /// `n` quiet ticks at once ([`Self::quiet_cycles`] at least `n`): what `n` ticks without
    /// output would do, a slot counted down by `n`.
    #[inline]
    pub fn skip(&mut self, n: u64) {
        if let LinkState::Slot { left, .. } = &mut self.state {
            assert!(
                n < *left as u64,
                "skipping {n} link cycles of a slot with {left} left"
            );
            *left -= n as u32;
        }
    }

    /// One clock edge, the bytes coming from `feed`.
    #[inline(always)]
    pub fn tick<F: LinkFeed + ?Sized>(&mut self, input: LinkIn, feed: &mut F) -> LinkOut {
        let mut out = LinkOut::default();
        if self.state == LinkState::Idle {
            if !(input.accept && self.remaining() > 0) {
                return out;
            }
            out.started = Some(self.next_record as u16);
            self.next_record += 1;
            self.state = LinkState::Slot {
                slot: 0,
                left: self.byte_cycles,
            };
        }
        if let LinkState::Slot { slot, left } = &mut self.state {
            *left -= 1;
            if *left == 0 {
                out.slot_done = true;
                let record = (self.next_record - 1) as u16;
                let last = *slot + 1 == self.header_slots + RECORD_BYTES as u32;
                if *slot >= self.header_slots {
                    let i = (*slot - self.header_slots) as u8;
                    let value = feed.byte(record, i);
                    self.received[i as usize] = value;
                    let verdict = if last {
                        feed.check(record, &self.received)
                    } else {
                        Verdict::Accept
                    };
                    match verdict {
                        Verdict::Accept => out.byte = Some((i, value)),
                        Verdict::Retransmit => {
                            out.rejected = Some(record);
                            *slot = 0;
                            *left = self.byte_cycles;
                            return out;
                        }
                        Verdict::Abort => {
                            out.aborted = Some(record);
                            self.next_record = self.records;
                            self.state = LinkState::Idle;
                            return out;
                        }
                    }
                }
                if last {
                    out.finished = Some(record);
                    self.state = LinkState::Idle;
                } else {
                    *slot += 1;
                    *left = self.byte_cycles;
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn record_takes_113_slots() {
        let mut link = McuLink::new(37, 1).unwrap();
        let stream = &mut [7u8; 2 * RECORD_BYTES][..];
        link.load(2).unwrap();
        let mut bytes = 0;
        let mut cycle = 0u64;
        let finished = loop {
            let out = link.tick(LinkIn { accept: cycle == 0 }, stream);
            bytes += out.byte.is_some() as usize;
            if out.finished.is_some() {
                break cycle;
            }
            cycle += 1;
        };
        assert_eq!(finished + 1, 4_181);
        assert_eq!(bytes, RECORD_BYTES);
        // Back-pressure: without accept the link waits.
        for _ in 0..100 {
            assert!(
                link.tick(LinkIn { accept: false }, stream)
                    .started
                    .is_none()
            );
        }
        assert_eq!(link.tick(LinkIn { accept: true }, stream).started, Some(1));
    }

    /// Rejects the first transfer of record 0, then aborts record 1.
    struct Picky {
        checks: Vec<u16>,
    }

    impl LinkFeed for Picky {
        fn byte(&mut self, record: u16, index: u8) -> u8 {
            record as u8 ^ index
        }

        fn check(&mut self, record: u16, received: &[u8; RECORD_BYTES]) -> Verdict {
            assert!(
                received
                    .iter()
                    .enumerate()
                    .all(|(i, &b)| b == record as u8 ^ i as u8)
            );
            self.checks.push(record);
            match (record, self.checks.len()) {
                (0, 1) => Verdict::Retransmit,
                (0, _) => Verdict::Accept,
                _ => Verdict::Abort,
            }
        }
    }

    #[test]
    fn a_rejected_record_is_sent_again_and_an_abort_stops_the_link() {
        let mut link = McuLink::new(37, 1).unwrap();
        let mut feed = Picky { checks: Vec::new() };
        link.load(2).unwrap();
        let mut strobed = 0;
        let mut events = Vec::new();
        for cycle in 0..3 * 4_181u64 {
            let out = link.tick(LinkIn { accept: true }, &mut feed);
            strobed += out.byte.is_some() as usize;
            if let Some(r) = out.rejected {
                events.push(("rejected", r, cycle));
                // The 111 bytes strobed so far are discarded by the shadow.
                assert_eq!(strobed, RECORD_BYTES - 1);
                strobed = 0;
            }
            if let Some(r) = out.finished {
                events.push(("finished", r, cycle));
            }
            if let Some(r) = out.aborted {
                events.push(("aborted", r, cycle));
            }
        }
        // Each transfer takes the full 113 slots: the retry doubles record 0's time.
        assert_eq!(
            events,
            [
                ("rejected", 0, 4_180),
                ("finished", 0, 2 * 4_181 - 1),
                ("aborted", 1, 3 * 4_181 - 1)
            ]
        );
        assert_eq!(feed.checks, [0, 0, 1]);
        assert!(!link.busy());
        assert_eq!(link.remaining(), 0);
    }
}
