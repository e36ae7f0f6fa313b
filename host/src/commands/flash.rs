//! `inhand flash`: build and inspect the microcontroller's flash image (one weight stream per
//! object class; see [`crate::mcu::flash`]).

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use quant::package::Package;

use super::print_json;
use crate::mcu::flash::{FlashImage, FlashObject, STM32H753_FLASH_BYTES};

#[derive(clap::Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct Args {
    #[command(subcommand)]
    command: Option<Sub>,
    /// Packages to store, one object class each (named by the package's object).
    #[arg(long = "package", num_args = 1.., value_name = "PKG")]
    packages: Vec<PathBuf>,
    /// The flash image to write.
    #[arg(long, value_name = "FLASH.bin")]
    out: Option<PathBuf>,
    /// Flash size in bytes (STM32H753: 2 MiB).
    #[arg(long, default_value_t = STM32H753_FLASH_BYTES)]
    flash_bytes: usize,
    #[arg(long)]
    json: bool,
}

#[derive(clap::Subcommand)]
enum Sub {
    /// Verify a flash image (header, table and stream CRCs) and print its object table.
    Show {
        file: PathBuf,
        #[arg(long)]
        json: bool,
    },
    /// Segment one image with an object class of a flash image twice: on the simulated FPGA,
    /// its 43 records streamed by the MCU loader, and with the MCU reference (golden model,
    /// design.md section 7 time estimate); the masks must agree.
    Infer {
        file: PathBuf,
        /// The object class (default: the only one in the flash).
        #[arg(long)]
        object: Option<String>,
        /// An 88x72 image (default: the built-in sample).
        #[arg(long)]
        image: Option<PathBuf>,
        #[arg(long)]
        json: bool,
    },
}

#[derive(serde::Serialize)]
struct Inferred {
    object: String,
    fpga_cycles: u64,
    fpga_ms: f64,
    link_transfers: u64,
    fpga_positive_pixels: u32,
    mcu: crate::mcu::reference::Reference,
    masks_equal: bool,
}

fn infer(
    file: &std::path::Path,
    object: Option<String>,
    image: Option<PathBuf>,
    json: bool,
) -> Result<()> {
    let bytes = std::fs::read(file).with_context(|| format!("reading {}", file.display()))?;
    let img = FlashImage::from_bytes(&bytes)
        .with_context(|| format!("{}: not a valid flash image", file.display()))?;
    let object = match object {
        Some(o) => o,
        None if img.objects().len() == 1 => img.objects()[0].name.clone(),
        None => bail!(
            "{}: holds {} classes; pick one with --object",
            file.display(),
            img.objects().len()
        ),
    };
    let id = img
        .id_of(&object)
        .with_context(|| format!("{}: no object class `{object}`", file.display()))?;
    let picture = match &image {
        Some(p) => quant::image::load_image(p, quant::image::Resize::Refuse)?,
        None => crate::defaults::image()?,
    };
    let hw = sim::HwConfig::default();
    let mut loader = crate::mcu::Loader::new(img, crate::mcu::LoaderConfig::default(), 0);
    loader.select(id as u16)?;
    loader.begin()?;
    let threshold = loader.threshold()?;
    let mut acc = sim::Accelerator::new(&hw)?;
    let sim = acc.run_fed(&mut loader, &picture, 0, &mut ())?;
    let fpga_mask: Vec<bool> = match sim.outputs.last() {
        Some(quant::golden::Fmap::I8(l)) => l.data().iter().map(|&v| v > threshold).collect(),
        _ => bail!("the simulation did not end with the logit layer"),
    };
    let mcu = crate::mcu::reference::infer(&hw.mcu, loader.stream()?, threshold, &picture)?;
    let out = Inferred {
        object,
        fpga_cycles: sim.stats.cycles,
        fpga_ms: sim.stats.cycles as f64 / hw.clock_mhz / 1e3,
        link_transfers: loader.stats().transfers,
        fpga_positive_pixels: fpga_mask.iter().filter(|&&m| m).count() as u32,
        masks_equal: fpga_mask == mcu.mask,
        mcu,
    };
    if json {
        return print_json(&out);
    }
    println!(
        "object `{}`: FPGA {} cycles = {:.4} ms ({} record transfers by the MCU loader), {} positive pixels",
        out.object, out.fpga_cycles, out.fpga_ms, out.link_transfers, out.fpga_positive_pixels
    );
    println!(
        "MCU reference: {} positive pixels, {:.1} ms ({}); x{:.0} slower",
        out.mcu.positive_pixels,
        out.mcu.total_ms,
        out.mcu.label,
        out.mcu.total_ms / out.fpga_ms
    );
    for (name, ms) in &out.mcu.layer_ms {
        println!("  {name:<6} {ms:>9.2} ms");
    }
    if !out.masks_equal {
        bail!("the FPGA and MCU masks differ");
    }
    println!("masks identical");
    Ok(())
}

#[derive(serde::Serialize)]
struct Shown<'a> {
    file: String,
    bytes: usize,
    flash_bytes: usize,
    objects: &'a [crate::mcu::flash::EntryInfo],
}

/// Load the packages as flash objects.
pub fn objects(packages: &[PathBuf]) -> Result<Vec<FlashObject>> {
    packages
        .iter()
        .map(|p| {
            let pkg = Package::load(p)?;
            Ok(FlashObject {
                name: pkg.manifest.object.clone(),
                threshold: pkg.manifest.mask_threshold,
                stream: pkg.stream().clone(),
            })
        })
        .collect()
}

fn print(file: &str, img: &FlashImage, flash_bytes: usize, json: bool) -> Result<()> {
    let entries = img.entries();
    if json {
        return print_json(&Shown {
            file: file.into(),
            bytes: img.size(),
            flash_bytes,
            objects: &entries,
        });
    }
    println!(
        "{file}: inhand flash image v{}, {} object classes, {} bytes ({:.2} % of {} bytes of flash)",
        crate::mcu::flash::VERSION,
        entries.len(),
        img.size(),
        100.0 * img.size() as f64 / flash_bytes as f64,
        flash_bytes
    );
    println!(
        "{:>3}  {:<32} {:>8} {:>6} {:>8} {:>10}  threshold",
        "id", "object", "offset", "bytes", "records", "crc32"
    );
    for e in &entries {
        println!(
            "{:>3}  {:<32} {:>8} {:>6} {:>8} {:#010x}  logit > {}",
            e.id, e.name, e.offset, e.bytes, e.records, e.crc32, e.mask_threshold
        );
    }
    println!("all CRCs check");
    Ok(())
}

pub fn run(a: Args) -> Result<()> {
    match a.command {
        Some(Sub::Show { file, json }) => {
            let bytes =
                std::fs::read(&file).with_context(|| format!("reading {}", file.display()))?;
            let img = FlashImage::from_bytes(&bytes)
                .with_context(|| format!("{}: not a valid flash image", file.display()))?;
            return print(
                &file.display().to_string(),
                &img,
                STM32H753_FLASH_BYTES,
                json,
            );
        }
        Some(Sub::Infer {
            file,
            object,
            image,
            json,
        }) => return infer(&file, object, image, json),
        None => {}
    }
    let Some(out) = a.out else {
        bail!("give --out FLASH.bin (and --package PKG...), or `inhand flash show FILE`");
    };
    if a.packages.is_empty() {
        bail!("give at least one --package PKG");
    }
    let img = FlashImage::build(objects(&a.packages)?, a.flash_bytes)
        .with_context(|| format!("{}: cannot build the flash image", out.display()))?;
    let bytes = img.to_bytes();
    quant::io::write_atomic(&out, |w| w.write_all(&bytes))?;
    print(&out.display().to_string(), &img, a.flash_bytes, a.json)
}
