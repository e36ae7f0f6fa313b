//! The in-hand FPGA as the system sees it (Fast Reactive Grasping section III-A: "parallelization of frame
//! processing is not intended"; design.md sections 5 and 8): the five images of a camera period
//! wait in their camera banks and are segmented one after another, in finger order, by the
//! accelerator, whose weight link is driven by the microcontroller's [`Loader`]. An
//! inference's time is its cycle count at the FPGA clock (5.46 ms with clean transfers; longer
//! with retransmissions); each is checked against the 19.2 ms per-image budget (10.4 Hz x 5
//! images).
//!
//! Two engines ([`Engine`]) compute an inference:
//!
//! - [`Engine::Cycle`]: the cycle-accurate accelerator of `sim`, fed byte by byte by the
//!   loader (the reference);
//! - [`Engine::Estimate`]: the event-level choice. The loader is driven through the same
//!   [`LinkFeed`] calls, record by record, so it draws the same link faults and counts the
//!   same transfers; the mask is the golden model's (`quant::golden`, bit-exact with the
//!   simulator) on the class's verified stream; the time is the event-level cycle count of
//!   `sim::estimate_stats` (equal to the simulator's on clean transfers) plus one record's
//!   link time for every retransmission. That sum is an upper bound: the simulator hides part
//!   of a retransmission behind a pass that is still running, so with retransmissions the
//!   estimate is later by at most one record time per retransmission (design.md section 5's
//!   record timing). An aborted inference is released at that same bound instead of at the
//!   cycle of the abort; it carries no count either way.

use std::collections::VecDeque;

use serde::Serialize;

use quant::Tensor3;
use quant::golden::{self, Fmap};
use quant::network::RECORD_BYTES;
use sim::config::Validated;
use sim::link::{LinkFeed, Verdict};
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

/// Which engine the FPGA runs on (the command line's `--accelerator cycle|estimate`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EngineKind {
    /// The cycle-accurate simulator.
    #[default]
    Cycle,
    /// The golden model's mask with the event-level cycle count.
    Estimate,
}

impl EngineKind {
    /// The engine of this kind for `hw`.
    pub fn build(self, hw: &sim::HwConfig) -> Result<Engine, SimError> {
        Ok(match self {
            EngineKind::Cycle => Engine::Cycle(Accelerator::new(hw)?),
            EngineKind::Estimate => Engine::Estimate(Estimator::new(hw.validate()?)),
        })
    }
}

/// How an inference is computed (see the module documentation).
#[allow(clippy::large_enum_variant)]
pub enum Engine {
    /// The cycle-accurate simulator.
    Cycle(Accelerator),
    /// The golden model's mask and the event-level cycle count.
    Estimate(Estimator),
}

/// The event-level engine: the hardware it stands for, its clean-transfer cycle count and one
/// record's link time.
#[derive(Clone, Debug)]
pub struct Estimator {
    hw: Validated,
    clean_cycles: u64,
    record_cycles: u64,
}

impl Estimator {
    pub fn new(hw: Validated) -> Self {
        Self {
            clean_cycles: sim::estimate_stats(&hw).cycles,
            record_cycles: hw.timing().record_cycles,
            hw,
        }
    }

    /// Cycles of an inference on clean transfers.
    pub fn clean_cycles(&self) -> u64 {
        self.clean_cycles
    }

    /// One record's link time, cycles: the most a retransmission adds.
    pub fn record_cycles(&self) -> u64 {
        self.record_cycles
    }

    /// Send every record of one inference through `loader` as the link would (bytes, then
    /// the check; a retransmission sends the record again); returns the retransmissions and
    /// whether a record was aborted.
    fn transfer(&self, loader: &mut Loader) -> (u64, Option<u16>) {
        let mut received = [0u8; RECORD_BYTES];
        let mut retransmissions = 0;
        for record in 0..self.hw.program().records() as u16 {
            loop {
                for (i, b) in received.iter_mut().enumerate() {
                    *b = loader.byte(record, i as u8);
                }
                match loader.check(record, &received) {
                    Verdict::Accept => break,
                    Verdict::Retransmit => retransmissions += 1,
                    Verdict::Abort => return (retransmissions, Some(record)),
                }
            }
        }
        (retransmissions, None)
    }

    /// One inference: positive pixels (or the error), cycles.
    fn infer(
        &self,
        loader: &mut Loader,
        image: &Tensor3<u8>,
        threshold: i8,
    ) -> (Option<u32>, u64, Option<String>) {
        let (retransmissions, aborted) = self.transfer(loader);
        let cycles = self.clean_cycles + retransmissions * self.record_cycles;
        if let Some(record) = aborted {
            return (
                None,
                cycles,
                Some(format!(
                    "link aborted: record {record} failed its check on every retry"
                )),
            );
        }
        let stream = match loader.stream() {
            Ok(s) => s,
            Err(e) => return (None, 0, Some(e.to_string())),
        };
        match golden::infer_any(stream, image) {
            Ok(out) => {
                let count = out
                    .logits()
                    .data()
                    .iter()
                    .filter(|&&v| v > threshold)
                    .count() as u32;
                (Some(count), cycles, None)
            }
            Err(e) => (None, 0, Some(e.to_string())),
        }
    }
}

/// The FPGA unit.
pub struct Fpga {
    engine: Engine,
    clock_mhz: f64,
    budget_us: f64,
    queue: VecDeque<Job>,
    running: Option<FingerResult>,
    /// When the accelerator finished its last image, us.
    free_at_us: f64,
}

impl Fpga {
    /// The FPGA on the cycle-accurate simulator.
    pub fn new(acc: Accelerator, budget_us: f64) -> Self {
        Self::with_engine(Engine::Cycle(acc), budget_us)
    }

    /// The FPGA on either engine.
    pub fn with_engine(engine: Engine, budget_us: f64) -> Self {
        let clock_mhz = match &engine {
            Engine::Cycle(acc) => acc.hw().config().clock_mhz,
            Engine::Estimate(e) => e.hw.config().clock_mhz,
        };
        Self {
            engine,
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
            (Ok(()), Ok(threshold)) => match &mut self.engine {
                Engine::Estimate(e) => e.infer(loader, &job.image, threshold),
                Engine::Cycle(acc) => match acc.run_fed(loader, &job.image, job.finger, &mut ()) {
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
                },
            },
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

    /// The shipped drill weights (a real mask, not a constant one).
    fn drill_flash() -> FlashImage {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../weights/drill/drill.inhand");
        let package = quant::package::Package::load(&path).unwrap();
        FlashImage::build(
            vec![crate::mcu::flash::FlashObject::from_package(&package)],
            1 << 21,
        )
        .unwrap()
    }

    /// Every result of `images` (finger 0) on `engine` with a loader of `config` and `seed`.
    fn results(
        engine: Engine,
        flash: &FlashImage,
        config: LoaderConfig,
        seed: u64,
        images: &[Tensor3<u8>],
    ) -> (Vec<FingerResult>, crate::mcu::LoaderStats) {
        let mut loader = Loader::new(flash.clone(), config, seed);
        loader.select(0).unwrap();
        let mut fpga = Fpga::with_engine(engine, 19_200.0);
        let mut out = Vec::new();
        for (seq, image) in images.iter().enumerate() {
            let t0 = seq as f64 * 100_000.0;
            let job = Job {
                finger: 0,
                seq: seq as u32,
                capture_us: t0,
                ready_us: t0,
                image: image.clone(),
            };
            assert!(fpga.tick(t0, vec![job], &mut loader).is_none());
            out.push(fpga.tick(t0 + 99_000.0, Vec::new(), &mut loader).unwrap());
        }
        (out, loader.stats())
    }

    fn engines() -> (Engine, Engine) {
        let hw = HwConfig::default();
        (
            EngineKind::Cycle.build(&hw).unwrap(),
            EngineKind::Estimate.build(&hw).unwrap(),
        )
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(6))]

        /// Clean transfers: the two engines give the same counts and the same cycles.
        #[test]
        fn on_clean_transfers_the_estimate_equals_the_simulator(
            seed in proptest::prelude::any::<u64>(),
            level in 0u8..=255,
        ) {
            let shape = quant::Shape::new(3, 72, 88);
            let mut rng = inhand_rng::Rng::new(seed);
            // A red blob on a grey background: a mask with some positives.
            let image = Tensor3::from_vec(
                shape,
                (0..shape.len())
                    .map(|i| {
                        let (c, p) = (i / shape.plane(), i % shape.plane());
                        let (y, x) = (p / 88, p % 88);
                        let inside = (x as i32 - 44).pow(2) + (y as i32 - 36).pow(2) < 400;
                        let base = if inside { [200, 30, 30][c] } else { level };
                        base.saturating_add(rng.below(16) as u8)
                    })
                    .collect(),
            )
            .unwrap();
            let flash = drill_flash();
            let (cycle, estimate) = engines();
            let (a, _) = results(cycle, &flash, LoaderConfig::default(), 1, std::slice::from_ref(&image));
            let (b, _) = results(estimate, &flash, LoaderConfig::default(), 1, &[image]);
            proptest::prop_assert_eq!(a[0].positive, b[0].positive);
            proptest::prop_assert!(a[0].positive.is_some());
            proptest::prop_assert_eq!(a[0].cycles, b[0].cycles);
            proptest::prop_assert_eq!(a[0].done_us, b[0].done_us);
        }
    }

    #[test]
    fn with_link_faults_both_engines_see_the_same_faults_and_the_estimate_bounds_the_time() {
        let flash = drill_flash();
        let shape = quant::Shape::new(3, 72, 88);
        let images: Vec<Tensor3<u8>> = (0..6)
            .map(|k| {
                Tensor3::from_vec(
                    shape,
                    (0..shape.len())
                        .map(|i| (i * (k + 3) % 251) as u8)
                        .collect(),
                )
                .unwrap()
            })
            .collect();
        let config = LoaderConfig {
            record_error_rate: 0.01,
            ..Default::default()
        };
        let (cycle, estimate) = engines();
        let (a, sa) = results(cycle, &flash, config, 7, &images);
        let (b, sb) = results(estimate, &flash, config, 7, &images);
        // The same transfers, corruptions, retransmissions and aborts.
        assert_eq!(sa, sb);
        assert!(sa.retransmissions > 0, "{sa:?}");
        let l = Estimator::new(HwConfig::default().validate().unwrap()).record_cycles();
        let clean = 273_188;
        for (x, y) in a.iter().zip(&b) {
            assert_eq!(x.positive, y.positive);
            if x.positive.is_some() {
                // The estimate is clean + L per retransmission, never below the simulator.
                assert!(x.cycles >= clean && y.cycles >= x.cycles, "{x:?} {y:?}");
                assert!((y.cycles - clean) % l == 0);
                if y.cycles == clean {
                    assert_eq!(x.cycles, clean);
                }
            }
        }
    }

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
