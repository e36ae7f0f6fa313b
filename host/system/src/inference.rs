//! The result of one image as the FPGA hands it to the microcontroller (Fast Reactive
//! Grasping section III-A: the MCU reports the FPGA's results over EtherCAT). It sits between
//! the FPGA schedule ([`crate::fpga`]), which produces it, and the firmware
//! ([`crate::mcu::firmware`]), which reports it, so that neither imports the other.

use serde::Serialize;

/// Outcome of one image.
#[derive(Clone, Debug, Serialize)]
pub struct FingerResult {
    pub finger: usize,
    pub seq: u32,
    pub capture_us: f64,
    pub ready_us: f64,
    pub start_us: f64,
    pub done_us: f64,
    /// Positive mask pixels; `None` when the inference was aborted.
    pub positive: Option<u32>,
    /// Simulated FPGA cycles of the inference (up to the abort).
    pub cycles: u64,
    /// Inference time over the per-image budget.
    pub over_budget: bool,
    /// Why there is no count.
    pub error: Option<String>,
}

impl FingerResult {
    /// Inference time, us.
    pub fn inference_us(&self) -> f64 {
        self.done_us - self.start_us
    }

    /// From the image in its bank to the result, us (queueing behind earlier fingers included).
    pub fn latency_us(&self) -> f64 {
        self.done_us - self.ready_us
    }
}

/// Counters over many images' results.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct InferenceStats {
    pub count: u64,
    pub total_ms: f64,
    pub mean_ms: f64,
    pub max_ms: f64,
    pub over_budget: u64,
    /// Image in its bank -> result (queueing behind earlier fingers included), ms.
    pub max_latency_ms: f64,
}

impl std::ops::AddAssign<&FingerResult> for InferenceStats {
    fn add_assign(&mut self, r: &FingerResult) {
        let ms = r.inference_us() / 1e3;
        self.count += 1;
        self.total_ms += ms;
        self.mean_ms = self.total_ms / self.count as f64;
        self.max_ms = self.max_ms.max(ms);
        self.max_latency_ms = self.max_latency_ms.max(r.latency_us() / 1e3);
        self.over_budget += r.over_budget as u64;
    }
}
