//! VCD waveform output (`--vcd`): the program-control state, layer, pass,
//! shadow-full, link busy, stall, the datapath's BRAM read and write addresses and enables,
//! and the DSP valid signal, one sample per cycle, written with the `vcd` crate to any
//! [`std::io::Write`] (the CLI writes to a temporary file and renames it). Only changes are
//! written; the time unit is picoseconds so any clock period is exact to 1 ps.
//!
//! `pc_state` codes: 0 wait for shadow, 1 convolution pass, 2 pooling, 3 upsampling, 4 done.

use std::io::{self, Write};

use vcd::{IdCode, TimescaleUnit, Value};

use crate::config::{MAX_PLANES, Validated};
use crate::observe::{Observer, Probe};

/// Name and width of every signal, in file order.
pub const SIGNALS: [(&str, u32); 13] = [
    ("pc_state", 3),
    ("layer", 4),
    ("pass", 4),
    ("shadow_full", 1),
    ("link_busy", 1),
    ("stall", 1),
    ("rd_bank", 3),
    ("rd_addr", 0),
    ("rd_en", MAX_PLANES as u32),
    ("wr_bank", 3),
    ("wr_addr", 0),
    ("wr_en", MAX_PLANES as u32),
    ("dsp_valid", 1),
];

/// Writes a VCD file while the simulation runs.
pub struct VcdObserver<W: Write> {
    w: vcd::Writer<W>,
    ids: Vec<(IdCode, u32)>,
    last: Option<[u64; SIGNALS.len()]>,
    period_ps: u64,
    error: Option<io::Error>,
}

fn values(p: &Probe) -> [u64; SIGNALS.len()] {
    [
        p.state as u64,
        p.layer as u64,
        p.pass as u64,
        p.shadow_full as u64,
        p.link_busy as u64,
        p.stall as u64,
        p.rd_bank as u64,
        p.rd_addr as u64,
        p.rd_en as u64,
        p.wr_bank as u64,
        p.wr_addr as u64,
        p.wr_en as u64,
        p.dsp_valid as u64,
    ]
}

impl<W: Write> VcdObserver<W> {
    /// Write the header for configuration `hw` and get ready for samples.
    pub fn new(out: W, hw: &Validated) -> io::Result<Self> {
        let addr_bits = usize::BITS - (hw.geometry().plane_bytes - 1).leading_zeros();
        let mut w = vcd::Writer::new(out);
        w.comment(
            "in-hand CNN accelerator (Fast Reactive Grasping Fig. 4), cycle-accurate model `sim`",
        )?;
        w.timescale(1, TimescaleUnit::PS)?;
        w.add_module("inhand")?;
        let mut ids = Vec::with_capacity(SIGNALS.len());
        for (name, width) in SIGNALS {
            let width = if width == 0 { addr_bits.max(1) } else { width };
            ids.push((w.add_wire(width, name)?, width));
        }
        w.upscope()?;
        w.enddefinitions()?;
        Ok(Self {
            w,
            ids,
            last: None,
            period_ps: (1e6 / hw.config().clock_mhz).round() as u64,
            error: None,
        })
    }

    fn sample(&mut self, p: &Probe) -> io::Result<()> {
        let now = values(p);
        let mut changed = 0u32;
        for (i, v) in now.iter().enumerate() {
            if self.last.is_none_or(|prev| prev[i] != *v) {
                changed |= 1 << i;
            }
        }
        if changed != 0 {
            self.w.timestamp(p.cycle * self.period_ps)?;
            while changed != 0 {
                let i = changed.trailing_zeros() as usize;
                changed &= changed - 1;
                let (id, width) = self.ids[i];
                if width == 1 {
                    self.w.change_scalar(id, now[i] != 0)?;
                } else {
                    self.w.change_vector(
                        id,
                        (0..width)
                            .rev()
                            .map(|b| Value::from((now[i] >> b) & 1 == 1)),
                    )?;
                }
            }
        }
        self.last = Some(now);
        Ok(())
    }

    /// Close the waveform at `cycles` and flush, or return the first write error. Pass a
    /// `&mut` writer to keep ownership of it.
    pub fn finish(mut self, cycles: u64) -> io::Result<()> {
        if let Some(e) = self.error.take() {
            return Err(e);
        }
        self.w.timestamp(cycles * self.period_ps)?;
        self.w.flush()
    }
}

impl<W: Write> Observer for VcdObserver<W> {
    const CYCLES: bool = true;

    fn cycle(&mut self, probe: &Probe) {
        if self.error.is_none()
            && let Err(e) = self.sample(probe)
        {
            self.error = Some(e);
        }
    }
}
