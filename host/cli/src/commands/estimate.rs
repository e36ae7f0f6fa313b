//! `inhand estimate`: the per-layer table from the event-level model, which skips pixel data
//! and gives the same cycle counts as `inhand simulate` for any valid configuration.

use std::path::PathBuf;

use anyhow::{Context, Result};
use quant::io::write_atomic;

use super::print_json;
use super::simulate::{hw_config, load_package};

#[derive(clap::Args)]
pub struct Args {
    /// A package to check against the configuration (timing does not depend on its values).
    #[arg(long)]
    package: Option<PathBuf>,
    /// Hardware configuration (TOML; any field left out keeps its default).
    #[arg(long)]
    hw: Option<PathBuf>,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
    /// Also write the table as CSV.
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Also draw the per-layer timeline (compute and stall time) as .svg or .png.
    #[arg(long)]
    plot: Option<PathBuf>,
}

pub fn run(a: Args) -> Result<()> {
    let (package, package_name) = load_package(a.package.as_deref())?;
    let hw = hw_config(a.hw.as_deref())?.validate()?;
    let report = sim::estimate(&hw);
    if let Some(path) = &a.csv {
        let csv = report.to_csv();
        write_atomic(path, |w| w.write_all(csv.as_bytes()))
            .with_context(|| format!("writing {}", path.display()))?;
    }
    if let Some(path) = &a.plot {
        inhand_plot::timeline(&report, path)?;
    }
    if a.json {
        return print_json(&report);
    }
    outln!(
        "{package_name} (object `{}`), event-level estimate",
        package.manifest.object
    );
    out!("{report}");
    Ok(())
}
