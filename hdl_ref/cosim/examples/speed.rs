//! Speed comparison: the same inference under Verilator (the RTL test bench)
//! and under `sim`, checked equal first, with both wall times (medians) and their ratio.
//!
//! `cargo run --release -p hdl-cosim --example speed [-- PACKAGE IMAGE]`; defaults: the shipped
//! `weights/example/example.inhand` and `weights/example/calib/000.png`. The Verilator time is
//! the test-bench process: it also reads its input files, writes the camera frame (6,336
//! cycles) and dumps every layer, as a co-simulation run does. On a loaded machine wall times
//! stretch, so the CPU times (Linux `/proc/self/stat`, 10 ms ticks; the simulator's summed
//! over its runs) are printed too.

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
const SIM_RUNS: usize = 20;
/// Linux's user-visible clock tick (`USER_HZ`), the unit of `/proc/<pid>/stat` times.
const TICKS_PER_S: f64 = 100.0;

/// CPU seconds of this process and of its waited-for children, from `/proc/self/stat`.
fn cpu_times() -> Result<(f64, f64)> {
    let stat = std::fs::read_to_string("/proc/self/stat").context("reading /proc/self/stat")?;
    // Fields after the command name in parentheses: state is field 3, utime 14 ... cstime 17.
    let rest = stat
        .rsplit_once(')')
        .context("/proc/self/stat has no command field")?
        .1;
    let f: Vec<f64> = rest
        .split_whitespace()
        .skip(11)
        .take(4)
        .map(|v| v.parse::<f64>().context("a /proc/self/stat time"))
        .collect::<Result<_>>()?;
    if f.len() != 4 {
        bail!("/proc/self/stat has no utime..cstime fields");
    }
    Ok(((f[0] + f[1]) / TICKS_PER_S, (f[2] + f[3]) / TICKS_PER_S))
}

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
    let (_, children0) = cpu_times()?;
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
    let (own0, children1) = cpu_times()?;
    let rtl_cpu = (children1 - children0) / RTL_RUNS as f64;
    let mut sims = Vec::new();
    for _ in 0..SIM_RUNS {
        let t0 = Instant::now();
        let (run, _) = sim::simulate(&config, package.stream(), &image)?;
        sims.push(t0.elapsed());
        if run.stats.cycles != cycles {
            bail!("sim took {} cycles, the RTL {cycles}", run.stats.cycles);
        }
    }
    let (own1, _) = cpu_times()?;
    let sim_cpu = (own1 - own0) / SIM_RUNS as f64;
    let (r, s) = (median(rtl), median(sims));
    let mcps = |d: Duration| cycles as f64 / d.as_secs_f64() / 1e6;
    println!(
        "{}: {cycles} cycles; RTL == sim == golden on every layer, cycles equal per layer",
        package_path.display()
    );
    println!(
        "Verilator (RTL test bench): wall {:>9.3} ms ({:.2} M cycles/s, median of {RTL_RUNS}), CPU {:>9.3} ms",
        r.as_secs_f64() * 1e3,
        mcps(r),
        rtl_cpu * 1e3
    );
    println!(
        "sim::simulate:              wall {:>9.3} ms ({:.2} M cycles/s, median of {SIM_RUNS}), CPU {:>9.3} ms",
        s.as_secs_f64() * 1e3,
        mcps(s),
        sim_cpu * 1e3
    );
    println!(
        "ratio RTL / sim: {:.1}x in wall time, {:.1}x in CPU time",
        r.as_secs_f64() / s.as_secs_f64(),
        rtl_cpu / sim_cpu
    );
    Ok(())
}
