//! `inhand simulate`: one inference, cycle by cycle, on the modelled Artix-7 accelerator.
//!
//! Prints the per-layer table of `sim::Report` (cycles, compute vs IO-stall cycles, ms, DSP
//! utilisation, GOPS, BRAM traffic, energy, the microcontroller estimate and the speed-up) and
//! checks that every layer the simulator computed equals the golden model.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use quant::io::{limits, read_limited_text, write_atomic};
use quant::network::Network;
use quant::package::Package;
use serde::Serialize;

use super::infer::dump_fmaps;
use super::{ResizeArg, print_json};
use crate::defaults;

#[derive(clap::Args)]
pub struct Args {
    /// The package to run (default: the built-in trained ruler package).
    #[arg(long)]
    package: Option<PathBuf>,
    /// An 88x72 PNG (default: the built-in sample image); `--hw` must keep the 88x72 image.
    #[arg(long)]
    image: Option<PathBuf>,
    /// Hardware configuration (TOML; any field left out keeps its default).
    #[arg(long)]
    hw: Option<PathBuf>,
    /// Scale an image that is not 88x72 instead of refusing it.
    #[arg(long, value_enum, default_value_t)]
    resize: ResizeArg,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
    /// Write every layer's output as NN_<layer>.npy, as `inhand infer` does.
    #[arg(long)]
    dump_dir: Option<PathBuf>,
    /// Write a VCD waveform (GTKWave).
    #[arg(long)]
    vcd: Option<PathBuf>,
    /// Write a Chrome trace JSON (Perfetto, chrome://tracing).
    #[arg(long)]
    trace: Option<PathBuf>,
}

/// Load `--hw` or the default configuration, size-limited, and check it: every refusal names
/// the TOML file.
pub fn hw_config(path: Option<&Path>) -> Result<sim::HwConfig> {
    let Some(p) = path else {
        return Ok(sim::HwConfig::default());
    };
    let text = read_limited_text(p, limits::CONFIG, "hardware configuration")?;
    let cfg = sim::HwConfig::from_toml(&text).with_context(|| p.display().to_string())?;
    cfg.validate().with_context(|| p.display().to_string())?;
    Ok(cfg)
}

/// Load `--package` or the built-in one; returns it with the name to show.
pub fn load_package(path: Option<&Path>) -> Result<(Package, String)> {
    match path {
        None => Ok((defaults::package()?, defaults::PACKAGE_NAME.into())),
        Some(p) => Ok((super::read_package(p)?, p.display().to_string())),
    }
}

#[derive(Serialize)]
struct JsonOut<'a> {
    package: &'a str,
    image: &'a str,
    bit_exact_with_golden: bool,
    #[serde(flatten)]
    report: &'a sim::Report,
}

pub fn run(a: Args) -> Result<()> {
    let cfg = hw_config(a.hw.as_deref())?;
    let (w, h) = (cfg.image.width, cfg.image.height);
    let (net_w, net_h) = (quant::network::IMAGE_WIDTH, quant::network::IMAGE_HEIGHT);
    if (w, h) != (net_w, net_h) {
        bail!(
            "{}: [image] is {w}x{h}, but `simulate` runs the {net_w}x{net_h} network images (and checks them against the {net_w}x{net_h} golden model); `estimate` takes any image size",
            a.hw.as_deref().unwrap_or(Path::new("--hw")).display()
        );
    }
    let (package, package_name) = load_package(a.package.as_deref())?;
    let (image, image_name) = match &a.image {
        None => (defaults::image()?, defaults::IMAGE_NAME.to_string()),
        Some(p) => (
            quant::image::load_image(p, a.resize.into())?,
            p.display().to_string(),
        ),
    };
    let hw = cfg.validate()?;
    let mut vcd_bytes = Vec::new();
    let mut obs = (
        match a.vcd {
            Some(_) => {
                Some(sim::VcdObserver::new(&mut vcd_bytes, &hw).context("starting the VCD")?)
            }
            None => None,
        },
        a.trace.as_ref().map(|_| sim::TraceObserver::new(&hw)),
    );
    let (run, report) = sim::simulate_observed(&cfg, package.stream(), &image, &mut obs)?;
    let (vcd, trace) = obs;
    if let Some(v) = vcd {
        v.finish(run.stats.cycles).context("finishing the VCD")?;
    }

    // The simulator must equal the golden model on every layer.
    let golden = quant::golden::infer(package.stream(), &image)?;
    for ((layer, s), g) in Network::inhand()
        .layers()
        .iter()
        .zip(&run.outputs)
        .zip(&golden.layers)
    {
        if let Some((c, y, x, sv, gv)) = s.first_difference(g)? {
            bail!(
                "{image_name}: layer {} feature {c} pixel (x {x}, y {y}): simulator {sv} != golden model {gv}",
                layer.name
            );
        }
    }

    if let (Some(path), false) = (&a.vcd, vcd_bytes.is_empty()) {
        write_atomic(path, |w| w.write_all(&vcd_bytes))
            .with_context(|| format!("writing VCD {}", path.display()))?;
    }
    if let (Some(path), Some(t)) = (&a.trace, trace) {
        let mut bytes = Vec::new();
        t.write(&mut bytes).context("rendering the trace")?;
        write_atomic(path, |w| w.write_all(&bytes))
            .with_context(|| format!("writing trace {}", path.display()))?;
    }
    if let Some(dir) = &a.dump_dir {
        dump_fmaps(dir, &run.outputs)?;
    }
    if a.json {
        return print_json(&JsonOut {
            package: &package_name,
            image: &image_name,
            bit_exact_with_golden: true,
            report: &report,
        });
    }
    outln!(
        "{package_name} (object `{}`) on {image_name}, cycle by cycle",
        package.manifest.object
    );
    out!("{report}");
    outln!(
        "every layer bit-exact with the golden model ({} layers)",
        run.outputs.len()
    );
    Ok(())
}
