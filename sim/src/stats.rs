//! Activity statistics of one inference (design.md sections 5 and 6): raw per-layer counters, kept
//! apart from the configuration and from the units' state. The cycle-by-cycle simulation and
//! the event-level estimator both produce a [`Stats`], and must produce the same one; energy,
//! GOPS and the report are computed from it ([`crate::report`]).

use serde::Serialize;

/// Counters of one layer.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize)]
pub struct LayerStats {
    pub name: &'static str,
    /// First cycle of the layer.
    pub start_cycle: u64,
    /// Cycles from the layer's first to its last cycle.
    pub cycles: u64,
    /// Of those, cycles the program control waited for the shadow weight register.
    pub stall_cycles: u64,
    /// Convolution passes.
    pub passes: u64,
    /// DSP48E1 operations (one per enabled DSP per pixel entering the multiply stage).
    pub dsp_ops: u64,
    /// Multiplications the layer's workload needs (design.md section 2).
    pub multiplications: u64,
    /// Bytes read from block RAM (one per plane per read bus use).
    pub bram_reads: u64,
    /// Bytes written to block RAM.
    pub bram_writes: u64,
    /// Link slots (command and data bytes) completed during the layer's cycles.
    pub link_bytes: u64,
}

impl LayerStats {
    /// Cycles the layer's unit was working (0 for counters with more stall than cycles).
    pub fn compute_cycles(&self) -> u64 {
        self.cycles.saturating_sub(self.stall_cycles)
    }
}

/// Counters of one inference.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Stats {
    pub layers: Vec<LayerStats>,
    /// Clock cycles of the whole inference.
    pub cycles: u64,
    /// Weight records streamed.
    pub records: u64,
}

impl Stats {
    /// Sum of the per-layer counters (the name is "total").
    pub fn total(&self) -> LayerStats {
        let mut t = LayerStats {
            name: "total",
            ..Default::default()
        };
        // Saturating: the counters are public data, not only a run's.
        for l in &self.layers {
            t.cycles = t.cycles.saturating_add(l.cycles);
            t.stall_cycles = t.stall_cycles.saturating_add(l.stall_cycles);
            t.passes = t.passes.saturating_add(l.passes);
            t.dsp_ops = t.dsp_ops.saturating_add(l.dsp_ops);
            t.multiplications = t.multiplications.saturating_add(l.multiplications);
            t.bram_reads = t.bram_reads.saturating_add(l.bram_reads);
            t.bram_writes = t.bram_writes.saturating_add(l.bram_writes);
            t.link_bytes = t.link_bytes.saturating_add(l.link_bytes);
        }
        t
    }
}
