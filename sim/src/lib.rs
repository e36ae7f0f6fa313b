//! `sim`: cycle-accurate model of the in-hand accelerator of Fast Reactive Grasping (section III-C, Fig. 4 and
//! Fig. 5), bit-exact with `quant`'s golden model, with the timing, energy and microcontroller
//! comparison of design.md sections 5-7.
//!
//! - Units, each with private registered state and a `tick`: [`bram::BramBank`],
//!   [`linebuf::LineBuffers`], [`conv::ConvUnit`], [`pool::PoolUnit`], [`pool::UpsampleUnit`],
//!   [`weights::WeightRegs`], [`link::McuLink`], [`control::ProgramControl`]; the top level
//!   [`Accelerator`] owns them and ticks them in the order its module documents.
//! - [`HwConfig`] (TOML) -> [`HwConfig::validate`] -> [`config::Validated`], which cannot
//!   hold a value outside the bounds of [`config::limits`]; refusals are [`SimError`]s that
//!   name the field and its bound.
//! - [`Stats`] (activity counters) -> [`Report`] (cycles, ms, GOPS, energy, MCU estimate).
//! - [`estimate()`]: the event-level model, closed-form per pass and record, equal in cycles
//!   to the simulation.
//! - [`explore`]: design-space sweeps of the estimator over a grid of hardware fields, with
//!   the built-in Artix-7 parts and the Pareto fronts of `inhand explore`.
//! - [`Kernel`]: the plain or vector form of the inner operations
//!   ([`Accelerator::with_kernel`]); all forms give the same results.
//! - [`vcd_out::VcdObserver`] and [`trace::TraceObserver`]: waveforms and Chrome traces.
//!
//! # Use from a command line
//! ```no_run
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! # let package = quant::package::Package::load("example.inhand".as_ref())?;
//! # let stream = package.stream();
//! # let image = quant::image::load_image("frame.png".as_ref(), quant::image::Resize::Refuse)?;
//! let cfg = sim::HwConfig::from_toml(&std::fs::read_to_string("hw.toml")?)?;
//! let hw = cfg.validate()?; // typed refusal: what is over, by how much
//! println!("{}", sim::estimate(&hw)); // `inhand estimate`: no pixel data
//! let mut vcd_file = std::io::BufWriter::new(std::fs::File::create("run.vcd.tmp")?);
//! let mut obs = (
//!     Some(sim::VcdObserver::new(&mut vcd_file, &hw)?),
//!     Some(sim::TraceObserver::new(&hw)),
//! );
//! let (run, report) = sim::simulate_observed(&cfg, stream, &image, &mut obs)?;
//! obs.0.unwrap().finish(run.stats.cycles)?;
//! obs.1.unwrap().write(std::fs::File::create("run.trace.json")?)?;
//! println!("{}", report.to_json()); // `--json`; `run.outputs` are the layers for `--dump-dir`
//! # Ok(()) }
//! ```
//! Batches: [`simulate_batch`] runs one accelerator per rayon worker. [`Stepping`] says how the
//! cycle loop advances: in quiet spans (the default) or cycle by cycle (the reference, and
//! always when an observer takes per-cycle probes).

pub mod accel;
pub mod bram;
pub mod config;
pub mod control;
pub mod conv;
pub mod energy;
pub mod error;
pub mod estimate;
pub mod explore;
pub mod kernel;
pub mod linebuf;
pub mod link;
pub mod mcu;
pub mod observe;
pub mod pool;
pub mod program;
pub mod report;
pub mod stats;
pub mod trace;
pub mod vcd_out;
pub mod weights;

pub use accel::{Accelerator, Simulation, Stepping};
pub use config::HwConfig;
pub use error::{Result, SimError};
pub use estimate::{estimate, estimate_stats};
pub use kernel::Kernel;
pub use observe::{Event, Observer, Probe};
pub use report::Report;
pub use stats::{LayerStats, Stats};
pub use trace::TraceObserver;
pub use vcd_out::VcdObserver;

use quant::record::RecordStream;
use quant::tensor::Tensor3;
use rayon::prelude::*;

/// Simulate one inference of `image` (camera bank 0) under `config`.
pub fn simulate(
    config: &HwConfig,
    stream: &RecordStream,
    image: &Tensor3<u8>,
) -> Result<(Simulation, Report)> {
    simulate_observed(config, stream, image, &mut ())
}

/// Simulate one inference, reporting events and probes to `obs` (VCD, trace).
pub fn simulate_observed<O: Observer>(
    config: &HwConfig,
    stream: &RecordStream,
    image: &Tensor3<u8>,
    obs: &mut O,
) -> Result<(Simulation, Report)> {
    let mut acc = Accelerator::new(config)?;
    let sim = acc.run_observed(stream, image, 0, obs)?;
    let report = Report::new(acc.hw(), &sim.stats);
    Ok((sim, report))
}

/// Simulate a batch of images in parallel (one accelerator per worker thread).
pub fn simulate_batch(
    config: &HwConfig,
    stream: &RecordStream,
    images: &[Tensor3<u8>],
) -> Result<Vec<Simulation>> {
    let hw = config.validate()?;
    images
        .par_iter()
        .map_init(
            || Accelerator::from_validated(hw.clone()),
            |acc, image| acc.run(stream, image),
        )
        .collect()
}
