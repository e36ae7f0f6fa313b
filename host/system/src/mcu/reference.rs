//! The microcontroller reference inference (Fast Reactive Grasping section III-D and Table I; design.md section
//! 7): the Cortex-M7 runs the same 43 records with the same shifts in C, so its outputs are
//! the golden model's ([`quant::golden`]), and its time is `sim`'s two-term cost model
//! ([`sim::mcu`], coefficients in [`sim::config::McuModel`]). The time is an estimate, not a
//! simulation of the processor, and is labelled so ([`sim::mcu::ESTIMATE_LABEL`]).

use quant::Tensor3;
use quant::record::RecordStream;
use serde::Serialize;
use sim::config::McuModel;
use sim::program::Program;

/// One reference inference.
#[derive(Clone, Debug, Serialize)]
pub struct Reference {
    /// Positive mask pixels (logit > threshold).
    pub positive_pixels: u32,
    /// Estimated time per layer, ms, in program order.
    pub layer_ms: Vec<(String, f64)>,
    /// Estimated time of the whole inference, ms.
    pub total_ms: f64,
    pub label: &'static str,
    #[serde(skip)]
    pub mask: Vec<bool>,
}

/// Estimated time per layer of one inference at `width x height`, ms, in program order.
pub fn layer_times(model: &McuModel, width: usize, height: usize) -> Vec<(String, f64)> {
    Program::new(width, height)
        .steps()
        .iter()
        .map(|st| (st.name.to_string(), sim::mcu::layer_ms(model, st)))
        .collect()
}

/// Run the reference on a `[3, 72, 88]` image.
pub fn infer(
    model: &McuModel,
    stream: &RecordStream,
    threshold: i8,
    image: &Tensor3<u8>,
) -> quant::Result<Reference> {
    let out = quant::golden::infer(stream, image)?;
    let mask = out.mask(threshold);
    let s = image.shape();
    let layer_ms = layer_times(model, s.w, s.h);
    Ok(Reference {
        positive_pixels: mask.iter().filter(|&&m| m).count() as u32,
        total_ms: layer_ms.iter().map(|(_, ms)| ms).sum(),
        layer_ms,
        label: sim::mcu::ESTIMATE_LABEL,
        mask,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mcu::flash::tests::object;
    use quant::golden::Fmap;
    use sim::{Accelerator, HwConfig};

    #[test]
    fn reference_matches_the_fpga_mask_and_the_paper_time() {
        let stream = object("pencil", 3).stream;
        let shape = quant::Shape::new(3, 72, 88);
        let image = Tensor3::from_vec(
            shape,
            (0..shape.len()).map(|i| (i * 13 % 256) as u8).collect(),
        )
        .unwrap();
        let r = infer(&McuModel::default(), &stream, 0, &image).unwrap();
        let sim = Accelerator::new(&HwConfig::default())
            .unwrap()
            .run(&stream, &image)
            .unwrap();
        let Some(Fmap::I8(logits)) = sim.outputs.last() else {
            panic!("last layer is the logit");
        };
        let fpga: Vec<bool> = logits.data().iter().map(|&v| v > 0).collect();
        assert_eq!(r.mask, fpga);
        // Paper: 1358 ms in all; the cost model is within 2.5 % per conv row.
        assert!((r.total_ms / 1358.0 - 1.0).abs() < 0.025, "{}", r.total_ms);
        assert_eq!(r.layer_ms.len(), 9);
    }
}
