//! `inhand package ...`: inspect packages.

use std::path::PathBuf;

use anyhow::Result;

use super::print_json;
use super::quantize::format_report;

#[derive(clap::Subcommand)]
pub enum Command {
    /// Verify a package and print its manifest: formats, shifts, accuracy, origin.
    Show {
        /// The package file.
        package: PathBuf,
        #[arg(long)]
        json: bool,
    },
}

pub fn run(c: Command) -> Result<()> {
    match c {
        Command::Show { package, json } => {
            let p = super::read_package(&package)?;
            if json {
                return print_json(&p.manifest);
            }
            let m = &p.manifest;
            outln!(
                "{}: object `{}`, network {}, format version {}",
                package.display(),
                m.object,
                m.network,
                m.format_version
            );
            outln!("float weights sha256 {}", m.float_weights_sha256);
            outln!(
                "{} records x 112 bytes = {} bytes per inference, mask = logit > {}",
                p.stream().records().len(),
                p.stream().to_bytes().len(),
                m.mask_threshold
            );
            outln!("{}", format_report(&m.calibration));
            Ok(())
        }
    }
}
