//! The per-layer report (design.md sections 5-7): cycles, compute and IO-stall
//! cycles, milliseconds, DSP utilisation, GOPS, BRAM traffic, energy, the microcontroller
//! estimate and the speed-up, per layer and in total. It serialises to the `--json` shape
//! (`{"layers": [...], "total": {...}}`, the total with `mop`, `mean_gops`,
//! `power_w` and `gop_per_j` added, plus the conv-only figures and the power split).
//!
//! The workload is the true 15,225,408 multiplications (15.23 MOP). The paper's Table I prints
//! 2.05 MOP for conv3 and 16.77 MOP in total, but its own runtimes, OPS columns and 3.58 GOPS
//! mean only agree with conv3 at 18x22 with 12 -> 12 features, i.e. 0.513 MOP (design.md section 2).
//!
//! Definitions, following Fast Reactive Grasping Table I:
//! - `gops` = multiplications / compute time (IO stalls excluded), so conv1 shows 1.283;
//! - `dsp_utilisation` = Cin / lanes for a convolution (the share of DSPs enabled), 0 for
//!   pooling and upsampling; in the total, DSP operations / (DSPs x cycles);
//! - `speedup` = MCU time / compute time per layer; in the total, MCU time / whole FPGA time
//!   (x247), with `conv_speedup` = conv MCU time / conv compute time (x318 in the paper);
//! - `mean_gops` = all multiplications / conv compute time (3.580), `power_w` = energy / time,
//!   `gop_per_j` = `mean_gops / power_w` (the paper's OPS_FPGA / P, 14.7).

use std::fmt;

use serde::Serialize;

use crate::config::Validated;
use crate::energy::Energy;
use crate::mcu;
use crate::program::StepKind;
use crate::stats::{LayerStats, Stats};

/// One row of the table.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LayerRow {
    pub name: String,
    pub cycles: u64,
    pub compute_cycles: u64,
    pub stall_cycles: u64,
    pub ms: f64,
    pub dsp_utilisation: f64,
    pub gops: f64,
    pub bram_reads: u64,
    pub bram_writes: u64,
    pub energy_mj: f64,
    pub mcu_ms: f64,
    pub speedup: f64,
}

/// The total row.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TotalRow {
    #[serde(flatten)]
    pub row: LayerRow,
    /// Workload in millions of multiplications.
    pub mop: f64,
    pub mean_gops: f64,
    pub power_w: f64,
    pub gop_per_j: f64,
    /// Compute time of the convolutions, ms.
    pub conv_ms: f64,
    pub conv_mcu_ms: f64,
    pub conv_speedup: f64,
    pub static_w: f64,
    pub dynamic_w: f64,
    /// Shares of the dynamic energy.
    pub ram_share: f64,
    pub dsp_share: f64,
}

/// The whole report.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Report {
    pub layers: Vec<LayerRow>,
    pub total: TotalRow,
    /// Label of the microcontroller column.
    pub mcu_model: &'static str,
}

fn ratio(a: f64, b: f64) -> f64 {
    if b > 0.0 { a / b } else { 0.0 }
}

impl Report {
    /// Build the report of `stats` under configuration `hw`.
    pub fn new(hw: &Validated, stats: &Stats) -> Self {
        let cfg = &hw.config();
        let cs = hw.cycle_s();
        let ms = |c: u64| c as f64 * cs * 1e3;
        let steps = hw.program().steps();
        let mut layers = Vec::with_capacity(stats.layers.len());
        let mut conv_cycles = 0;
        let mut conv_mcu = 0.0;
        let mut mcu_total = 0.0;
        for (l, s) in stats.layers.iter().zip(steps) {
            let mcu_ms = mcu::layer_ms(&cfg.mcu, s);
            mcu_total += mcu_ms;
            let util = match s.kind {
                StepKind::Conv { .. } => s.input.c as f64 / cfg.lanes as f64,
                _ => 0.0,
            };
            if s.is_conv() {
                conv_cycles += l.compute_cycles();
                conv_mcu += mcu_ms;
            }
            layers.push(row(hw, l, util, mcu_ms));
        }
        let t = stats.total();
        let energy = Energy::of(&cfg.energy, &t, cs);
        let time_s = t.cycles as f64 * cs;
        let util = ratio(
            t.dsp_ops as f64,
            hw.geometry().dsps as f64 * t.cycles as f64,
        );
        let mut total = row(hw, &t, util, mcu_total);
        total.speedup = ratio(mcu_total, total.ms);
        let mean_gops = ratio(t.multiplications as f64, conv_cycles as f64 * cs) / 1e9;
        let power_w = ratio(energy.total_j(), time_s);
        Self {
            layers,
            total: TotalRow {
                row: total,
                mop: t.multiplications as f64 / 1e6,
                mean_gops,
                power_w,
                gop_per_j: ratio(mean_gops, power_w),
                conv_ms: ms(conv_cycles),
                conv_mcu_ms: conv_mcu,
                conv_speedup: ratio(conv_mcu, ms(conv_cycles)),
                static_w: ratio(energy.static_j, time_s),
                dynamic_w: ratio(energy.dynamic_j(), time_s),
                ram_share: ratio(energy.bram_j, energy.dynamic_j()),
                dsp_share: ratio(energy.dsp_j, energy.dynamic_j()),
            },
            mcu_model: mcu::ESTIMATE_LABEL,
        }
    }

    /// The report as pretty JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a report always serialises")
    }

    /// The per-layer rows and the total as CSV (header line first).
    pub fn to_csv(&self) -> String {
        let mut out = String::from(
            "name,cycles,compute_cycles,stall_cycles,ms,dsp_utilisation,gops,bram_reads,bram_writes,energy_mj,mcu_ms_estimate,speedup\n",
        );
        for r in self.layers.iter().chain([&self.total.row]) {
            out.push_str(&format!(
                "{},{},{},{},{},{},{},{},{},{},{},{}\n",
                r.name,
                r.cycles,
                r.compute_cycles,
                r.stall_cycles,
                r.ms,
                r.dsp_utilisation,
                r.gops,
                r.bram_reads,
                r.bram_writes,
                r.energy_mj,
                r.mcu_ms,
                r.speedup
            ));
        }
        out
    }
}

fn row(hw: &Validated, l: &LayerStats, util: f64, mcu_ms: f64) -> LayerRow {
    let cs = hw.cycle_s();
    let compute_s = l.compute_cycles() as f64 * cs;
    let e = Energy::of(&hw.config().energy, l, cs);
    LayerRow {
        name: l.name.to_string(),
        cycles: l.cycles,
        compute_cycles: l.compute_cycles(),
        stall_cycles: l.stall_cycles,
        ms: l.cycles as f64 * cs * 1e3,
        dsp_utilisation: util,
        gops: ratio(l.multiplications as f64, compute_s) / 1e9,
        bram_reads: l.bram_reads,
        bram_writes: l.bram_writes,
        energy_mj: e.total_j() * 1e3,
        mcu_ms,
        speedup: ratio(mcu_ms, compute_s * 1e3),
    }
}

impl fmt::Display for Report {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "{:<6} {:>8} {:>8} {:>7} {:>8} {:>5} {:>6} {:>9} {:>8} {:>7} {:>9} {:>7}",
            "layer",
            "cycles",
            "compute",
            "stall",
            "ms",
            "DSP%",
            "GOPS",
            "BRAM rd",
            "BRAM wr",
            "mJ",
            "MCU ms*",
            "speedup"
        )?;
        let line = |f: &mut fmt::Formatter<'_>, r: &LayerRow| {
            writeln!(
                f,
                "{:<6} {:>8} {:>8} {:>7} {:>8.4} {:>5.0} {:>6.3} {:>9} {:>8} {:>7.4} {:>9.2} {:>7.1}",
                r.name,
                r.cycles,
                r.compute_cycles,
                r.stall_cycles,
                r.ms,
                r.dsp_utilisation * 100.0,
                r.gops,
                r.bram_reads,
                r.bram_writes,
                r.energy_mj,
                r.mcu_ms,
                r.speedup
            )
        };
        for r in &self.layers {
            line(f, r)?;
        }
        line(f, &self.total.row)?;
        let t = &self.total;
        writeln!(
            f,
            "{:.2} MOP; conv-only {:.4} ms, mean {:.3} GOPS, conv speed-up x{:.0}; {:.3} W ({:.3} static, {:.3} dynamic: RAM {:.0} %, DSP {:.0} %), {:.1} GOP/J",
            t.mop,
            t.conv_ms,
            t.mean_gops,
            t.conv_speedup,
            t.power_w,
            t.static_w,
            t.dynamic_w,
            t.ram_share * 100.0,
            t.dsp_share * 100.0,
            t.gop_per_j
        )?;
        writeln!(f, "* {}", self.mcu_model)
    }
}
