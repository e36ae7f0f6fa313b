//! Writes `weights/example/`: a hand-designed float model that segments red objects and a
//! small calibration set of synthetic 88x72 images with exact masks.
//!
//! It exists so the toolchain can be run end to end before any trained weights are at hand;
//! it is not a trained model. Run from the workspace root:
//! `cargo run -p quant --example make_example -- weights/example` (seed 2026 is fixed below,
//! so the output is the same bytes every time).
//!
//! The model: conv1 feature 0 computes "redness" `R - 0.6 G - 0.6 B - 0.1` at the centre tap,
//! the other features copy the colour planes; conv2 smooths feature 0 over 3x3 and passes the
//! rest; conv3 and conv4 pass feature 0 through the pooled/upsampled path; conv5 gives the logit
//! `6 x redness - 1`. Small deterministic offsets on every other weight give each layer a
//! realistic spread of values for the quantizer.

use std::path::PathBuf;

use inhand_tests::XorShift64Star as Rng;
use quant::float::{ConvParams, FloatWeights};
use quant::network::{IMAGE_HEIGHT, IMAGE_WIDTH, Network};

const SEED: u64 = 2026;
const IMAGES: usize = 24;

fn weights(rng: &mut Rng) -> FloatWeights {
    let convs = Network::inhand().convs();
    let mut params: Vec<ConvParams> = convs
        .iter()
        .map(|s| ConvParams {
            weight: (0..s.cout * s.cin * 9)
                .map(|_| rng.range_f32(-0.002, 0.002))
                .collect(),
            bias: (0..s.cout).map(|_| rng.range_f32(-0.002, 0.002)).collect(),
        })
        .collect();
    let idx =
        |cin: usize, o: usize, c: usize, ky: usize, kx: usize| ((o * cin + c) * 3 + ky) * 3 + kx;
    // conv1: redness in feature 0, colour copies in 1..=3.
    let p = &mut params[0];
    for (c, w) in [1.0, -0.6, -0.6].into_iter().enumerate() {
        p.weight[idx(3, 0, c, 1, 1)] = w;
    }
    p.bias[0] = -0.1;
    for c in 0..3 {
        p.weight[idx(3, 1 + c, c, 1, 1)] = 1.0;
    }
    // conv2: 3x3 mean of feature 0; identity for the others.
    let p = &mut params[1];
    for ky in 0..3 {
        for kx in 0..3 {
            p.weight[idx(12, 0, 0, ky, kx)] = 1.0 / 9.0;
        }
    }
    p.bias[0] = 0.0;
    for o in 1..12 {
        p.weight[idx(12, o, o, 1, 1)] = 1.0;
    }
    // conv3, conv4: pass feature 0 through.
    params[2].weight[idx(12, 0, 0, 1, 1)] = 1.0;
    params[2].bias[0] = 0.0;
    params[3].weight[idx(12, 0, 0, 1, 1)] = 1.0;
    params[3].bias[0] = 0.0;
    // conv5: the logit.
    params[4].weight[idx(6, 0, 0, 1, 1)] = 6.0;
    params[4].bias[0] = -1.0;
    FloatWeights::new(params).expect("hand-built weights have the network's shapes")
}

/// One image with a red disc or bar over a lab-like background, and its mask.
fn sample(rng: &mut Rng) -> (image::RgbImage, Vec<bool>) {
    let (w, h) = (IMAGE_WIDTH as u32, IMAGE_HEIGHT as u32);
    let bg = [
        rng.range_f32(60.0, 200.0),
        rng.range_f32(60.0, 200.0),
        rng.range_f32(60.0, 200.0),
    ];
    let paper_edge = rng.range_f32(0.0, w as f32 * 1.5);
    let obj = [
        rng.range_f32(170.0, 250.0),
        rng.range_f32(10.0, 70.0),
        rng.range_f32(10.0, 70.0),
    ];
    let (cx, cy) = (rng.range_f32(0.0, w as f32), rng.range_f32(0.0, h as f32));
    let disc = rng.unit() < 0.5;
    let (r, angle, half_len, half_wid) = (
        rng.range_f32(6.0, 20.0),
        rng.range_f32(0.0, std::f32::consts::PI),
        rng.range_f32(10.0, 40.0),
        rng.range_f32(2.0, 7.0),
    );
    let present = rng.unit() < 0.85;
    let mut mask = vec![false; (w * h) as usize];
    let mut img = image::RgbImage::new(w, h);
    for y in 0..h {
        for x in 0..w {
            let (dx, dy) = (x as f32 + 0.5 - cx, y as f32 + 0.5 - cy);
            let inside = present
                && if disc {
                    dx * dx + dy * dy < r * r
                } else {
                    let (u, v) = (
                        dx * angle.cos() + dy * angle.sin(),
                        -dx * angle.sin() + dy * angle.cos(),
                    );
                    u.abs() < half_len && v.abs() < half_wid
                };
            mask[(y * w + x) as usize] = inside;
            let base = if inside {
                obj
            } else if (x as f32) > paper_edge {
                [235.0, 235.0, 230.0]
            } else {
                bg
            };
            let px = base.map(|v| (v + rng.range_f32(-12.0, 12.0)).clamp(0.0, 255.0) as u8);
            img.put_pixel(x, y, image::Rgb(px));
        }
    }
    (img, mask)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = PathBuf::from(
        std::env::args()
            .nth(1)
            .unwrap_or_else(|| "weights/example".into()),
    );
    let calib = out.join("calib");
    std::fs::create_dir_all(&calib)?;
    let mut rng = Rng(SEED);
    let w = weights(&mut rng);
    quant::import::safetensors::save(&out.join("float.safetensors"), &w)?;
    for i in 0..IMAGES {
        let (img, mask) = sample(&mut rng);
        let path = calib.join(format!("{i:03}.png"));
        quant::image::save_png(&path, &image::DynamicImage::ImageRgb8(img))?;
        quant::image::save_mask(
            &quant::image::mask_path(&path),
            &mask,
            IMAGE_WIDTH as u32,
            IMAGE_HEIGHT as u32,
        )?;
    }
    println!(
        "wrote {} and {IMAGES} calibration images in {} (seed {SEED})",
        out.join("float.safetensors").display(),
        calib.display()
    );
    Ok(())
}
