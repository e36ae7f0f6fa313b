//! The microcontroller reference as an estimate model (design.md section 7; Fast Reactive Grasping section III-D
//! and Table I: Cortex-M7 at 400 MHz, C compiled with -Ofast, the same records and shifts).
//!
//! This is not a simulation of the processor: a two-term cost fit of the paper's measured
//! runtimes, about 24.8 cycles per multiplication plus 796 cycles per convolution output value
//! (within 2.5 % of every conv row), 12 cycles per pooling input value and 2.9 per upsampling
//! output value. The coefficients are configuration ([`crate::config::McuModel`]); reports
//! label the column as an estimate ([`ESTIMATE_LABEL`]).

use crate::config::McuModel;
use crate::program::{Step, StepKind};

/// How reports name this model.
pub const ESTIMATE_LABEL: &str =
    "MCU times are an estimate (design.md section 7 cost model), not a simulation";

/// Estimated Cortex-M7 cycles for one layer.
pub fn layer_cycles(m: &McuModel, step: &Step) -> f64 {
    match step.kind {
        StepKind::Conv { .. } => {
            step.multiplications() as f64 * m.cycles_per_mult
                + step.output.len() as f64 * m.cycles_per_conv_output
        }
        StepKind::Pool => step.input.len() as f64 * m.cycles_per_pool_input,
        StepKind::Upsample => step.output.len() as f64 * m.cycles_per_upsample_output,
    }
}

/// Estimated milliseconds for one layer.
pub fn layer_ms(m: &McuModel, step: &Step) -> f64 {
    layer_cycles(m, step) / (m.clock_mhz * 1e3)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::program::Program;

    #[test]
    fn fits_the_paper_within_2_5_percent_on_conv_rows() {
        let paper = [282.0, 660.0, 2.25, 0.58, 41.0, 0.14, 0.55, 338.0, 33.0];
        let m = McuModel::default();
        let p = Program::new(88, 72);
        for (s, want) in p.steps().iter().zip(paper) {
            let got = layer_ms(&m, s);
            let tol = if s.is_conv() { 0.025 } else { 0.05 };
            assert!(
                (got / want - 1.0).abs() < tol,
                "{}: {got} vs {want}",
                s.name
            );
        }
    }
}
