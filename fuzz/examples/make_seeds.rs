//! Writes the seed files of every fuzz target into `OUT/<target>/` from the repository's own
//! files: the shipped packages and float weights under `weights/`, their record streams, the
//! same weights written by quant's npz and ONNX exporters (several ONNX graph shapes), the
//! sample images and masks, and hardware TOMLs (the defaults and the README's faster link).
//! `fuzz/README.md` says how the seeds become the minimised corpus. Run from the workspace root:
//! `cargo run -p inhand-fuzz --example make_seeds -- OUT`.

use std::path::{Path, PathBuf};

use quant::import::onnx::{self, ConstantStorage, ExportOptions, TensorEncoding, UpsampleOp};
use quant::import::{npz, safetensors};
use quant::package::Package;
use sim::HwConfig;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = PathBuf::from(std::env::args().nth(1).ok_or("usage: make_seeds OUT")?);
    let weights = Path::new("weights");
    let mut objects: Vec<PathBuf> = std::fs::read_dir(weights)?
        .map(|e| e.map(|e| e.path()))
        .collect::<Result<_, _>>()?;
    objects.retain(|p| p.is_dir());
    objects.sort();
    let write = |target: &str, name: &str, bytes: &[u8]| -> std::io::Result<()> {
        let dir = out.join(target);
        std::fs::create_dir_all(&dir)?;
        std::fs::write(dir.join(name), bytes)
    };
    for dir in &objects {
        let object = dir
            .file_name()
            .ok_or("a folder without a name")?
            .to_string_lossy();
        let package = dir.join(format!("{object}.inhand"));
        if package.exists() {
            let bytes = std::fs::read(&package)?;
            write("package", &format!("{object}.inhand"), &bytes)?;
            let p = Package::from_bytes(&package, &bytes)?;
            write(
                "record_stream",
                &format!("{object}.stream"),
                &p.stream().to_bytes(),
            )?;
        }
        let float = dir.join("float.safetensors");
        if float.exists() {
            let bytes = std::fs::read(&float)?;
            write(
                "safetensors_weights",
                &format!("{object}.safetensors"),
                &bytes,
            )?;
            let w = safetensors::from_bytes(&float, &bytes)?;
            write("npz_weights", &format!("{object}.npz"), &npz::to_bytes(&w))?;
            if object == "example" {
                let graphs = [
                    ("default", ExportOptions::default()),
                    (
                        "upsample9-typed-constants",
                        ExportOptions {
                            opset: 11,
                            upsample: UpsampleOp::Upsample,
                            encoding: TensorEncoding::Typed,
                            weights: ConstantStorage::ConstantNode,
                            scales: ConstantStorage::ConstantNode,
                            ..ExportOptions::default()
                        },
                    ),
                    (
                        "resize-sizes-sigmoid",
                        ExportOptions {
                            opset: 18,
                            resize_sizes: true,
                            sigmoid: true,
                            coordinate_transformation_mode: "half_pixel",
                            nearest_mode: "round_prefer_ceil",
                            ..ExportOptions::default()
                        },
                    ),
                ];
                for (name, options) in graphs {
                    write(
                        "onnx_weights",
                        &format!("{name}.onnx"),
                        &onnx::export(&w, &options),
                    )?;
                }
            }
        }
        for name in ["sample.png", "sample_mask.png"] {
            let png = dir.join(name);
            if png.exists() {
                write(
                    "png_image",
                    &format!("{object}-{name}"),
                    &std::fs::read(png)?,
                )?;
            }
        }
    }
    for name in ["000.png", "000_mask.png"] {
        let png = weights.join("example/calib").join(name);
        write("png_image", &format!("calib-{name}"), &std::fs::read(png)?)?;
    }
    write(
        "hw_toml",
        "default.toml",
        HwConfig::default().to_toml().as_bytes(),
    )?;
    write(
        "hw_toml",
        "fast-link.toml",
        b"clock_mhz = 100.0\n[link]\nbyte_period_ns = 370.0\n",
    )?;
    write(
        "hw_toml",
        "small-image.toml",
        b"[image]\nwidth = 16\nheight = 8\n[bram]\ncamera_banks = 1\nworking_planes = 12\n",
    )?;
    Ok(())
}
