//! The event-level estimator (`inhand estimate`): the same mechanics as the cycle-by-cycle
//! model, stepped from event to event without pixel data, in closed form per pass and per
//! record. Its [`Stats`] must equal the simulation's for every valid configuration (the tests
//! check this on random configurations), so its rules are the simulator's, stated once more:
//!
//! - record `i` is accepted by the link at cycle `a_i` and is in the shadow from `a_i + L`
//!   (`L = (header + 112) x byte_cycles`); `a_0 = 0` (the shadow is empty at reset), and
//!   `a_{i+1}` is the cycle of the pass that swaps record `i` into the active register;
//! - a convolution pass with record `i` starts at `max(free, a_i + L)`, where `free` is the
//!   first cycle after the previous pass or layer; the difference is IO stall. It lasts
//!   `(H + 1)(W + 3) + latency` cycles;
//! - a pooling layer lasts `H x W` cycles, an upsampling layer `2H x 2W`, with no gap;
//! - slot `j` of record `i` completes at `a_i + (j + 1) x byte_cycles - 1` and counts for the
//!   layer whose cycles contain it. The slots of one record are an arithmetic sequence, so the
//!   count a layer gets is a difference of two divisions ([`slots_before`]), not a loop over
//!   the slots.

use crate::config::Validated;
use crate::conv::ConvUnit;
use crate::program::StepKind;
use crate::report::Report;
use crate::stats::{LayerStats, Stats};

/// Activity of one inference from the event-level model.
pub fn estimate_stats(hw: &Validated) -> Stats {
    let l = hw.timing().record_cycles;
    let b = hw.timing().byte_cycles as u64;
    let slots = hw.timing().header_slots as u64 + quant::network::RECORD_BYTES as u64;
    let records = hw.program().records();
    let mut accept = vec![0u64; records];
    let mut next = 0usize;
    let mut free = 0u64;
    let mut layers = Vec::with_capacity(hw.program().steps().len());
    for s in hw.program().steps() {
        let mut ls = LayerStats {
            name: s.name,
            start_cycle: free,
            multiplications: s.multiplications(),
            ..Default::default()
        };
        let (i, o) = (s.input, s.output);
        match s.kind {
            StepKind::Conv { .. } => {
                let pass = ConvUnit::pass_cycles(i.h, i.w, hw.timing().pipeline_latency);
                for _ in 0..o.c {
                    let start = free.max(accept[next] + l);
                    ls.stall_cycles += start - free;
                    if next + 1 < records {
                        accept[next + 1] = start;
                    }
                    next += 1;
                    free = start + pass;
                    ls.passes += 1;
                    ls.dsp_ops += (i.plane() * i.c * quant::network::TAPS) as u64;
                    ls.bram_reads += (i.plane() * i.c) as u64;
                    ls.bram_writes += i.plane() as u64;
                }
            }
            StepKind::Pool => {
                free += i.plane() as u64;
                ls.bram_reads += i.len() as u64;
                ls.bram_writes += o.len() as u64;
            }
            StepKind::Upsample => {
                free += o.plane() as u64;
                ls.bram_reads += o.len() as u64;
                ls.bram_writes += o.len() as u64;
            }
        }
        ls.cycles = free - ls.start_cycle;
        layers.push(ls);
    }
    for &a in &accept {
        for ls in &mut layers {
            let end = ls.start_cycle + ls.cycles;
            ls.link_bytes +=
                slots_before(a, b, slots, end) - slots_before(a, b, slots, ls.start_cycle);
        }
    }
    Stats {
        layers,
        cycles: free,
        records: records as u64,
    }
}

/// How many of the `slots` slots of a record accepted at cycle `a`, each of `b` cycles, complete
/// before cycle `t`: slot `j` completes at `a + (j + 1) b - 1`, so those with
/// `j < (t - a - b + 1) / b`, rounded up.
fn slots_before(a: u64, b: u64, slots: u64, t: u64) -> u64 {
    let first = a + b - 1;
    if t <= first {
        0
    } else {
        (t - first).div_ceil(b).min(slots)
    }
}

/// The per-layer report of the event-level model.
pub fn estimate(hw: &Validated) -> Report {
    Report::new(hw, &estimate_stats(hw))
}
