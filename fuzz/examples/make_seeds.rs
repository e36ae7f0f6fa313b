//! Writes the seed files of every fuzz target into `OUT/<target>/` from the repository's own
//! files: the shipped packages and float weights under `weights/`, their record streams, the
//! same weights written by quant's npz and ONNX exporters (several ONNX graph shapes), the
//! sample images and masks, hardware TOMLs (the defaults and the README's faster link), the
//! flash image of the shipped packages and the EtherCAT frames of one bus cycle.
//! `fuzz/README.md` says how the seeds become the minimised corpus. Run from the workspace root:
//! `cargo run -p inhand-fuzz --example make_seeds -- OUT`.

use std::path::{Path, PathBuf};

use inhand_system::ethercat::frame::{self, Command, Datagram};
use inhand_system::ethercat::pdo::{INPUT_BYTES, Inputs, Outputs};
use inhand_system::ethercat::{INPUT_ADDRESS, OUTPUT_ADDRESS};
use inhand_system::mcu::FlashImage;
use inhand_system::mcu::flash::{FlashObject, STM32H753_FLASH_BYTES};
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
    let mut flash_objects = Vec::new();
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
            flash_objects.push(FlashObject::from_package(&p));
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
    // The flash image of every shipped package, and of the first alone.
    let all = FlashImage::build(flash_objects.clone(), STM32H753_FLASH_BYTES)?;
    write("flash_image", "shipped.bin", &all.to_bytes())?;
    let one = FlashImage::build(flash_objects[..1].to_vec(), STM32H753_FLASH_BYTES)?;
    write("flash_image", "one.bin", &one.to_bytes())?;
    // The PC's cyclic frame (inputs read, outputs written) before and after the hand's slave
    // controller filled it in, and a frame of one datagram.
    let outputs = Outputs::default();
    let sent = frame::encode(&[
        Datagram {
            command: Command::Lrd,
            index: 2,
            address: INPUT_ADDRESS,
            data: vec![0; INPUT_BYTES],
            wkc: 0,
        },
        Datagram {
            command: Command::Lwr,
            index: 3,
            address: OUTPUT_ADDRESS,
            data: outputs.to_bytes().to_vec(),
            wkc: 0,
        },
    ]);
    write("ethercat_frame", "cycle-sent.bin", &sent)?;
    let inputs = Inputs::default();
    let answered = frame::encode(&[
        Datagram {
            command: Command::Lrd,
            index: 2,
            address: INPUT_ADDRESS,
            data: inputs.to_bytes().to_vec(),
            wkc: 1,
        },
        Datagram {
            command: Command::Lwr,
            index: 3,
            address: OUTPUT_ADDRESS,
            data: outputs.to_bytes().to_vec(),
            wkc: 1,
        },
    ]);
    write("ethercat_frame", "cycle-answered.bin", &answered)?;
    let single = frame::encode(&[Datagram {
        command: Command::Lwr,
        index: 9,
        address: OUTPUT_ADDRESS,
        data: outputs.to_bytes().to_vec(),
        wkc: 1,
    }]);
    write("ethercat_frame", "one-datagram.bin", &single)?;
    Ok(())
}
