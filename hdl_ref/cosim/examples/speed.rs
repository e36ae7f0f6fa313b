//! Speed comparison (issue 5 item 5): the same inference under Verilator (the RTL test bench)
//! and under `sim`, checked equal first, with both wall times (medians) and their ratio.
//!
//! `cargo run --release -p hdl-cosim --example speed [-- PACKAGE IMAGE]`; defaults: the shipped
//! `weights/example/example.inhand` and `weights/example/calib/000.png`. The Verilator time is
//! the test-bench process: it also reads its input files, writes the camera frame (6,336
//! cycles) and dumps every layer, as a co-simulation run does.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use hdl_cosim::cosim::cosimulate;
use hdl_cosim::model::{Model, Variant};
use hdl_cosim::tools::ensure_tools;
use quant::image::{Resize, load_image};
use quant::package::Package;
use sim::HwConfig;

const RTL_RUNS: usize = 3;
const SIM_RUNS: usize = 7;

fn median(mut v: Vec<Duration>) -> Duration {
    v.sort();
    v[v.len() / 2]
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() > 2 {
        bail!("usage: speed [PACKAGE [IMAGE]]");
    }
    let hdl = hdl_cosim::hdl_dir();
    let repo = hdl.parent().context("hdl_ref has a parent")?;
    let package_path = args
        .first()
        .map(PathBuf::from)
        .unwrap_or_else(|| repo.join("weights/example/example.inhand"));
    let image_path = args
        .get(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| repo.join("weights/example/calib/000.png"));
    let package = Package::load(&package_path)
        .with_context(|| format!("loading {}", package_path.display()))?;
    let image = load_image(&image_path, Resize::Refuse)
        .with_context(|| format!("loading {}", image_path.display()))?;
    // target/<profile>/examples/speed -> target/hdl_ref
    let exe = std::env::current_exe().context("locating this example")?;
    let target = exe
        .ancestors()
        .nth(3)
        .context("the example runs from the cargo target directory")?;
    let work = target.join("hdl_ref");
    let tools = ensure_tools(&work).context("Verilator and Yosys")?;
    let model = Model::build(&work, Variant::Reference, &tools.verilator)
        .context("building the test bench")?;
    if let Some(t) = model.build_time {
        println!("built the Verilated test bench in {:.1} s", t.as_secs_f64());
    }
    let config = HwConfig::default();
    let mut rtl = Vec::new();
    let mut cycles = 0;
    for i in 0..RTL_RUNS {
        let c = cosimulate(
            &model,
            &work.join("runs").join(format!("speed-{i}")),
            &config,
            package.stream(),
            &image,
            None,
        )
        .context("co-simulation")?;
        cycles = c.rtl.cycles;
        rtl.push(c.rtl.wall);
    }
    let mut sims = Vec::new();
    for _ in 0..SIM_RUNS {
        let t0 = Instant::now();
        let (run, _) = sim::simulate(&config, package.stream(), &image)?;
        sims.push(t0.elapsed());
        if run.stats.cycles != cycles {
            bail!("sim took {} cycles, the RTL {cycles}", run.stats.cycles);
        }
    }
    let (r, s) = (median(rtl), median(sims));
    let mcps = |d: Duration| cycles as f64 / d.as_secs_f64() / 1e6;
    println!(
        "{}: {cycles} cycles; RTL == sim == golden on every layer, cycles equal per layer",
        package_path.display()
    );
    println!(
        "Verilator (RTL test bench): {:>9.3} ms  ({:.2} M cycles/s, median of {RTL_RUNS})",
        r.as_secs_f64() * 1e3,
        mcps(r)
    );
    println!(
        "sim::simulate:              {:>9.3} ms  ({:.2} M cycles/s, median of {SIM_RUNS})",
        s.as_secs_f64() * 1e3,
        mcps(s)
    );
    println!(
        "sim is {:.1}x faster than the RTL simulation",
        r.as_secs_f64() / s.as_secs_f64()
    );
    Ok(())
}
