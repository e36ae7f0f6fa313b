//! `inhand flash`: build and inspect the microcontroller's flash image (one weight stream per
//! object class; see [`inhand_system::mcu::flash`]).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use quant::package::Package;

use super::print_json;
use inhand_system::mcu::flash::{FlashImage, FlashObject, STM32H753_FLASH_BYTES};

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
    mcu: inhand_system::mcu::reference::Reference,
    masks_equal: bool,
}

fn infer(file: &Path, object: Option<String>, image: Option<PathBuf>, json: bool) -> Result<()> {
    let img = read(file)?;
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
    let mut loader =
        inhand_system::mcu::Loader::new(img, inhand_system::mcu::LoaderConfig::default(), 0);
    loader.select(id as u16)?;
    loader.begin()?;
    let threshold = loader.threshold()?;
    let mut acc = sim::Accelerator::new(&hw)?;
    let sim = acc.run_fed(&mut loader, &picture, 0, &mut ())?;
    let fpga_mask: Vec<bool> = match sim.outputs.last() {
        Some(quant::golden::Fmap::I8(l)) => l.data().iter().map(|&v| v > threshold).collect(),
        _ => bail!("the simulation did not end with the logit layer"),
    };
    let mcu = inhand_system::mcu::reference::infer(&hw.mcu, loader.stream()?, threshold, &picture)?;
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
    outln!(
        "object `{}`: FPGA {} cycles = {:.4} ms ({} record transfers by the MCU loader), {} positive pixels",
        out.object,
        out.fpga_cycles,
        out.fpga_ms,
        out.link_transfers,
        out.fpga_positive_pixels
    );
    outln!(
        "MCU reference: {} positive pixels, {:.1} ms ({}); x{:.0} slower",
        out.mcu.positive_pixels,
        out.mcu.total_ms,
        out.mcu.label,
        out.mcu.total_ms / out.fpga_ms
    );
    for (name, ms) in &out.mcu.layer_ms {
        outln!("  {name:<6} {ms:>9.2} ms");
    }
    if !out.masks_equal {
        bail!("the FPGA and MCU masks differ");
    }
    outln!("masks identical");
    Ok(())
}

#[derive(serde::Serialize)]
struct Shown<'a> {
    file: String,
    bytes: usize,
    flash_bytes: usize,
    objects: &'a [inhand_system::mcu::flash::EntryInfo],
}

/// Read and verify a flash image (size-limited to the flash).
pub fn read(path: &Path) -> Result<FlashImage> {
    let bytes = quant::io::read_limited(path, quant::io::limits::FLASH, "flash image")?;
    FlashImage::from_bytes(&bytes)
        .with_context(|| format!("{}: not a valid flash image", path.display()))
}

/// Load packages, each with the name shown for it (its path).
pub fn packages(paths: &[PathBuf]) -> Result<Vec<(String, Package)>> {
    paths
        .iter()
        .map(|p| Ok((p.display().to_string(), super::read_package(p)?)))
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
    outln!(
        "{file}: inhand flash image v{}, {} object classes, {} bytes ({:.2} % of {} bytes of flash)",
        inhand_system::mcu::flash::VERSION,
        entries.len(),
        img.size(),
        100.0 * img.size() as f64 / flash_bytes as f64,
        flash_bytes
    );
    outln!(
        "{:>3}  {:<32} {:>8} {:>6} {:>8} {:>10}  threshold",
        "id",
        "object",
        "offset",
        "bytes",
        "records",
        "crc32"
    );
    for e in &entries {
        outln!(
            "{:>3}  {:<32} {:>8} {:>6} {:>8} {:#010x}  logit > {}",
            e.id,
            e.name,
            e.offset,
            e.bytes,
            e.records,
            e.crc32,
            e.mask_threshold
        );
    }
    outln!("all CRCs check");
    Ok(())
}

pub fn run(a: Args) -> Result<()> {
    match a.command {
        Some(Sub::Show { file, json }) => {
            let img = read(&file)?;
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
    let objects = packages(&a.packages)?
        .iter()
        .map(|(_, p)| FlashObject::from_package(p))
        .collect();
    let img = FlashImage::build(objects, a.flash_bytes)
        .with_context(|| format!("{}: cannot build the flash image", out.display()))?;
    let bytes = img.to_bytes();
    quant::io::write_atomic(&out, |w| w.write_all(&bytes))?;
    print(&out.display().to_string(), &img, a.flash_bytes, a.json)
}
