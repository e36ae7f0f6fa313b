//! The in-hand FPGA as the system sees it (Fast Reactive Grasping section III-A: "parallelization of frame
//! processing is not intended"; design.md sections 5 and 8): the five images of a camera period
//! wait in their camera banks and are segmented one after another, in finger order, by the
//! cycle-accurate accelerator of `sim`, whose weight link is driven by the microcontroller's
//! [`Loader`]. An inference's time is its simulated cycle count at the FPGA clock (5.46 ms
//! with clean transfers; longer with retransmissions); each is checked against the 19.2 ms
//! per-image budget (10.4 Hz x 5 images).

use std::collections::VecDeque;

use quant::Tensor3;
use quant::golden::Fmap;
use sim::{Accelerator, SimError};

use crate::inference::FingerResult;
use crate::mcu::Loader;

/// One image waiting in its camera bank.
#[derive(Clone, Debug)]
pub struct Job {
    pub finger: usize,
    pub seq: u32,
    /// Mid-exposure time, us.
    pub capture_us: f64,
    /// Readout done: the image is in the bank, us.
    pub ready_us: f64,
    pub image: Tensor3<u8>,
}

/// The FPGA unit.
pub struct Fpga {
    acc: Accelerator,
    clock_mhz: f64,
    budget_us: f64,
    queue: VecDeque<Job>,
    running: Option<FingerResult>,
    /// When the accelerator finished its last image, us.
    free_at_us: f64,
}

impl Fpga {
    pub fn new(acc: Accelerator, budget_us: f64) -> Self {
        let clock_mhz = acc.hw().config().clock_mhz;
        Self {
            acc,
            clock_mhz,
            budget_us,
            queue: VecDeque::new(),
            running: None,
            free_at_us: 0.0,
        }
    }

    /// Advance to `now_us`: take the images read out in this tick, start the next image when
    /// idle (its whole inference is simulated at its start, its result released when its
    /// cycles have elapsed), and return a result that completed.
    pub fn tick(
        &mut self,
        now_us: f64,
        arrivals: Vec<Job>,
        loader: &mut Loader,
    ) -> Option<FingerResult> {
        self.queue.extend(arrivals);
        let mut out = None;
        if let Some(r) = &self.running
            && r.done_us <= now_us
        {
            out = self.running.take();
        }
        if self.running.is_none()
            && let Some(job) = self.queue.pop_front()
        {
            let start = job.ready_us.max(self.free_at_us);
            let r = self.infer(job, start, loader);
            self.free_at_us = r.done_us;
            self.running = Some(r);
        }
        out
    }

    fn infer(&mut self, job: Job, start_us: f64, loader: &mut Loader) -> FingerResult {
        let us = |cycles: u64| cycles as f64 / self.clock_mhz;
        let (positive, cycles, error) = match (loader.begin(), loader.threshold()) {
            (Ok(()), Ok(threshold)) => {
                match self.acc.run_fed(loader, &job.image, job.finger, &mut ()) {
                    Ok(sim) => {
                        let count = match sim.outputs.last() {
                            Some(Fmap::I8(logits)) => {
                                logits.data().iter().filter(|&&v| v > threshold).count() as u32
                            }
                            _ => unreachable!("the program ends with the i8 logit layer"),
                        };
                        (Some(count), sim.stats.cycles, None)
                    }
                    Err(e @ SimError::LinkAborted { cycle, .. }) => {
                        (None, cycle + 1, Some(e.to_string()))
                    }
                    Err(e) => (None, 0, Some(e.to_string())),
                }
            }
            (Err(e), _) | (_, Err(e)) => (None, 0, Some(e.to_string())),
        };
        let done_us = start_us + us(cycles);
        FingerResult {
            finger: job.finger,
            seq: job.seq,
            capture_us: job.capture_us,
            ready_us: job.ready_us,
            start_us,
            done_us,
            positive,
            cycles,
            over_budget: done_us - start_us > self.budget_us,
            error,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mcu::flash::tests::object;
    use crate::mcu::{FlashImage, LoaderConfig};
    use sim::HwConfig;

    #[test]
    fn five_images_one_after_another_at_5_46_ms_each() {
        let flash = FlashImage::build(vec![object("ruler", 1)], 1 << 21).unwrap();
        let mut loader = Loader::new(flash, LoaderConfig::default(), 1);
        loader.select(0).unwrap();
        let mut fpga = Fpga::new(Accelerator::new(&HwConfig::default()).unwrap(), 19_200.0);
        let shape = quant::Shape::new(3, 72, 88);
        let jobs: Vec<Job> = (0..5)
            .map(|f| Job {
                finger: f,
                seq: 0,
                capture_us: 5_000.0,
                ready_us: 18_000.0,
                image: Tensor3::from_vec(shape, vec![(f * 40) as u8; shape.len()]).unwrap(),
            })
            .collect();
        let mut results = Vec::new();
        let mut t = 18_000.0;
        let mut arrivals = jobs;
        while results.len() < 5 {
            if let Some(r) = fpga.tick(t, std::mem::take(&mut arrivals), &mut loader) {
                results.push(r);
            }
            t += 10.0;
        }
        for (k, r) in results.iter().enumerate() {
            assert_eq!(r.finger, k);
            assert_eq!(r.cycles, 273_188);
            assert!((r.inference_us() - 5_463.76).abs() < 1e-6);
            assert!((r.latency_us() - 5_463.76 * (k + 1) as f64).abs() < 1e-6);
            assert!(!r.over_budget);
        }
    }
}
