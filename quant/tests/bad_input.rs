//! Hostile input to `quant`'s public functions: each gets a clear error, never a panic, an
//! unbounded read or a result computed from non-finite numbers.

use std::path::{Path, PathBuf};

use quant::float::{ConvParams, FloatWeights};
use quant::golden::{self, Fmap};
use quant::image::{Resize, Sample, load_image, load_mask};
use quant::network::{LANES, Shape};
use quant::package::Package;
use quant::quantize::{QuantizeOptions, quantize};
use quant::{QuantError, Tensor3, WeightRecord};

mod common;

use common::{random_image, uniform_weights};

/// `uniform_weights(seed)` with every weight multiplied by `k` (biases too).
fn scaled_weights(seed: u64, k: f32) -> FloatWeights {
    let w = uniform_weights(seed);
    FloatWeights::new(
        w.convs()
            .iter()
            .map(|p| ConvParams {
                weight: p.weight.iter().map(|v| v * k).collect(),
                bias: p.bias.iter().map(|v| v * k).collect(),
            })
            .collect(),
    )
    .expect("finite weights")
}

/// Weights x 1e20 are finite, but conv1's outputs (~1e21) times conv2's weights (~1e20) over
/// 108 taps leave f32: the float reference and the quantizer name conv2.
#[test]
fn activations_that_overflow_f32_are_refused_naming_the_layer() {
    let weights = scaled_weights(3, 1e20);
    let image = random_image(4);
    let e = quant::float::infer(&weights, &image).unwrap_err();
    let QuantError::ActivationOverflow { layer, value, .. } = e else {
        panic!("wrong error: {e}")
    };
    assert_eq!(layer, "conv2");
    assert!(!value.is_finite());
    let msg = e.to_string();
    assert!(
        msg.starts_with("layer conv2: the float activations are not finite ("),
        "{msg}"
    );

    let set = [Sample {
        path: "calib/a.png".into(),
        image,
        mask: None,
    }];
    let e = quantize(&weights, &set, QuantizeOptions::default(), &()).unwrap_err();
    assert!(
        e.to_string()
            .starts_with("calibration image calib/a.png: layer conv2: the float activations"),
        "{e}"
    );

    // x 1e5 stays finite in f32.
    let finite = scaled_weights(3, 1e5);
    quant::float::infer(&finite, &set[0].image).expect("finite activations");
}

/// A symlink named `name` in `dir` to `/dev/zero`: endless content behind a valid extension.
fn endless(dir: &Path, name: &str) -> PathBuf {
    let p = dir.join(name);
    std::os::unix::fs::symlink("/dev/zero", &p).expect("symlink");
    p
}

#[test]
fn every_reader_has_a_size_limit() {
    let dir = tempfile::tempdir().unwrap();
    let limit = |e: QuantError| match e {
        QuantError::TooLarge { limit, what, .. } => (limit, what),
        e => panic!("wrong error: {e}"),
    };
    let p = endless(dir.path(), "w.safetensors");
    let e = quant::import::load(&p).unwrap_err();
    assert!(
        e.to_string()
            .ends_with("w.safetensors: larger than the 67108864-byte limit for float weights"),
        "{e}"
    );
    assert_eq!(limit(e), (quant::io::limits::WEIGHTS, "float weights"));
    for name in ["w.npz", "w.onnx"] {
        let e = quant::import::load(&endless(dir.path(), name)).unwrap_err();
        assert_eq!(limit(e).0, quant::io::limits::WEIGHTS);
    }
    let e = Package::load(&endless(dir.path(), "p.inhand")).unwrap_err();
    assert_eq!(limit(e), (quant::io::limits::PACKAGE, "inhand packages"));
    let e = quant::package::is_package(&endless(dir.path(), "q.safetensors")).unwrap_err();
    assert_eq!(limit(e).0, quant::io::limits::WEIGHTS);
    let e = load_image(&endless(dir.path(), "i.png"), Resize::Refuse).unwrap_err();
    assert_eq!(limit(e), (quant::io::limits::IMAGE, "PNG images"));
    let e = load_mask(&endless(dir.path(), "i_mask.png"), 88, 72).unwrap_err();
    assert_eq!(limit(e).0, quant::io::limits::IMAGE);
}

/// The OS error appears once: in the message, and not again as a `source` that an error
/// chain (`{:#}` in the CLI) would print a second time.
#[test]
fn io_errors_do_not_repeat_their_cause() {
    let e = quant::import::load(Path::new("/nonexistent/w.safetensors")).unwrap_err();
    let msg = e.to_string();
    assert!(msg.starts_with("/nonexistent/w.safetensors: "), "{msg}");
    assert_eq!(msg.matches("No such file").count(), 1, "{msg}");
    assert!(std::error::Error::source(&e).is_none(), "{msg}");
}

fn stream() -> quant::RecordStream {
    inhand_tests::seeded_stream(5)
}

#[test]
fn the_models_refuse_bad_shapes() {
    let s = stream();
    let small = inhand_tests::seeded_image(1, 8, 12);
    let e = golden::infer(&s, &small).unwrap_err();
    assert_eq!(
        e.to_string(),
        "golden model input: image is 8x12x3, the network takes 72x88x3"
    );
    let e = quant::float::infer(&uniform_weights(1), &small).unwrap_err();
    assert_eq!(
        e.to_string(),
        "float reference input: image is 8x12x3, the network takes 72x88x3"
    );
    // The shape-generic entry point runs sizes the layers take and refuses the others.
    assert_eq!(golden::infer_any(&s, &small).unwrap().layers.len(), 9);
    for (c, h, w) in [(3, 6, 8), (3, 8, 10), (3, 0, 8), (1, 8, 8), (4, 8, 8)] {
        let img = Tensor3::zeros(Shape::new(c, h, w));
        let e = golden::infer_any(&s, &img).unwrap_err();
        assert!(e.to_string().contains("non-zero multiples of 4"), "{e}");
    }
    let full = inhand_tests::seeded_image(1, 72, 88);
    assert_eq!(
        golden::infer_any(&s, &full).unwrap(),
        golden::infer(&s, &full).unwrap()
    );

    let e = golden::infer_from(&s, 9, &full).unwrap_err();
    assert_eq!(
        e.to_string(),
        "golden model start layer: layer 9 of a program of 9 layers"
    );
    let e = golden::infer_from(&s, 1, &full).unwrap_err();
    assert_eq!(
        e.to_string(),
        "golden model input: conv2 takes 72x88x12, the input is 72x88x3"
    );
    let wide = Tensor3::zeros(Shape::new(LANES + 1, 2, 2));
    let e = golden::conv_pre_activation(&wide, &[WeightRecord::default()]).unwrap_err();
    assert_eq!(
        e.to_string(),
        "convolution input: 13 features, the records hold 12"
    );

    let a = Fmap::U8(Tensor3::zeros(Shape::new(1, 2, 2)));
    let b = Fmap::U8(Tensor3::zeros(Shape::new(1, 2, 3)));
    let e = a.first_difference(&b).unwrap_err();
    assert_eq!(e.to_string(), "compared feature maps: 2x2x1 against 2x3x1");
    assert_eq!(a.first_difference(&a).unwrap(), None);

    let e = quant::image::save_mask(Path::new("m.png"), &[true; 5], 2, 2).unwrap_err();
    assert_eq!(e.to_string(), "mask: 5 pixels for a 2x2 image");
}

/// Write a PNG of `w x h` with `color` / `depth`, `frames` frames (more than one makes an
/// APNG) and optionally a palette.
fn png_file(
    path: &Path,
    (w, h): (u32, u32),
    color: png::ColorType,
    depth: png::BitDepth,
    frames: u32,
    palette: Option<Vec<u8>>,
    data: &[u8],
) {
    let file = std::fs::File::create(path).unwrap();
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), w, h);
    enc.set_color(color);
    enc.set_depth(depth);
    if let Some(p) = palette {
        enc.set_palette(p);
    }
    if frames > 1 {
        enc.set_animated(frames, 0).unwrap();
    }
    let mut writer = enc.write_header().unwrap();
    for _ in 0..frames {
        writer.write_image_data(data).unwrap();
    }
    writer.finish().unwrap();
}

/// Each kind of PNG gets the treatment the module documents.
#[test]
fn png_kinds_are_read_or_refused_on_purpose() {
    use png::{BitDepth, ColorType};
    let dir = tempfile::tempdir().unwrap();
    let at = |n: &str| dir.path().join(n);
    let size = (88, 72);
    let n: usize = 88 * 72;
    let rgb: Vec<u8> = (0..3 * n).map(|i| (i * 7 % 256) as u8).collect();
    let reference = {
        png_file(
            &at("rgb.png"),
            size,
            ColorType::Rgb,
            BitDepth::Eight,
            1,
            None,
            &rgb,
        );
        load_image(&at("rgb.png"), Resize::Refuse).unwrap()
    };
    let rgba: Vec<u8> = rgb
        .chunks(3)
        .flat_map(|p| [p[0], p[1], p[2], (p[0] / 2)])
        .collect();
    png_file(
        &at("rgba.png"),
        size,
        ColorType::Rgba,
        BitDepth::Eight,
        1,
        None,
        &rgba,
    );
    assert_eq!(
        load_image(&at("rgba.png"), Resize::Refuse).unwrap(),
        reference
    );

    // Palette: expanded to the same RGB pixels.
    let palette: Vec<u8> = (0..=255u8).flat_map(|i| [i, 255 - i, i / 3]).collect();
    let index: Vec<u8> = (0..n).map(|i| (i * 5 % 256) as u8).collect();
    png_file(
        &at("palette.png"),
        size,
        ColorType::Indexed,
        BitDepth::Eight,
        1,
        Some(palette.clone()),
        &index,
    );
    let img = load_image(&at("palette.png"), Resize::Refuse).unwrap();
    for (k, &i) in index.iter().enumerate() {
        let (y, x) = (k / 88, k % 88);
        for c in 0..3 {
            assert_eq!(img.get(c, y, x), palette[3 * i as usize + c]);
        }
    }

    let grey: Vec<u8> = (0..n).map(|i| if i % 3 == 0 { 255 } else { 0 }).collect();
    png_file(
        &at("grey.png"),
        size,
        ColorType::Grayscale,
        BitDepth::Eight,
        1,
        None,
        &grey,
    );
    let e = load_image(&at("grey.png"), Resize::Refuse).unwrap_err();
    assert!(
        e.to_string()
            .contains("a greyscale PNG; the network takes RGB"),
        "{e}"
    );
    // ... which is what a mask is.
    let mask = load_mask(&at("grey.png"), 88, 72).unwrap();
    assert_eq!(mask.iter().filter(|&&m| m).count(), n.div_ceil(3));
    let grey_alpha: Vec<u8> = grey.iter().flat_map(|&g| [g, 255]).collect();
    png_file(
        &at("grey_alpha.png"),
        size,
        ColorType::GrayscaleAlpha,
        BitDepth::Eight,
        1,
        None,
        &grey_alpha,
    );
    let e = load_image(&at("grey_alpha.png"), Resize::Refuse).unwrap_err();
    assert!(e.to_string().contains("greyscale"), "{e}");
    assert_eq!(load_mask(&at("grey_alpha.png"), 88, 72).unwrap(), mask);

    let rgb16: Vec<u8> = rgb.iter().flat_map(|&v| [v, 0]).collect();
    png_file(
        &at("rgb16.png"),
        size,
        ColorType::Rgb,
        BitDepth::Sixteen,
        1,
        None,
        &rgb16,
    );
    let e = load_image(&at("rgb16.png"), Resize::Refuse).unwrap_err();
    assert_eq!(
        e.to_string(),
        format!(
            "{}: cannot decode image: 16 bits per sample; the network takes 8-bit pixels \
             (convert the PNG to 8 bits explicitly)",
            at("rgb16.png").display()
        )
    );
    let grey16: Vec<u8> = grey.iter().flat_map(|&v| [v, v]).collect();
    png_file(
        &at("m16.png"),
        size,
        ColorType::Grayscale,
        BitDepth::Sixteen,
        1,
        None,
        &grey16,
    );
    let e = load_mask(&at("m16.png"), 88, 72).unwrap_err();
    assert!(e.to_string().contains("16 bits per sample"), "{e}");

    png_file(
        &at("anim.png"),
        size,
        ColorType::Rgb,
        BitDepth::Eight,
        2,
        None,
        &rgb,
    );
    let e = load_image(&at("anim.png"), Resize::Refuse).unwrap_err();
    assert!(
        e.to_string()
            .ends_with("an animated PNG of 2 frames; the network takes one still image"),
        "{e}"
    );
    let e = load_mask(&at("anim.png"), 88, 72).unwrap_err();
    assert!(e.to_string().contains("animated"), "{e}");
}

/// A damaged PNG is reported in words: the decoder's chunk structs become chunk names, and
/// nothing of Rust's `Debug` output remains.
#[test]
fn png_decoder_errors_name_chunks_in_words() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bad.png");
    let rgb = vec![9u8; 3 * 88 * 72];
    png_file(
        &p,
        (88, 72),
        png::ColorType::Rgb,
        png::BitDepth::Eight,
        1,
        None,
        &rgb,
    );
    let mut bytes = std::fs::read(&p).unwrap();
    // The IHDR chunk's CRC (signature 8 + length 4 + type 4 + data 13).
    bytes[8 + 4 + 4 + 13] ^= 0xff;
    std::fs::write(&p, &bytes).unwrap();
    let msg = load_image(&p, Resize::Refuse).unwrap_err().to_string();
    assert!(msg.contains("IHDR"), "{msg}");
    for debug in ["ChunkType", "critical", "{", "}"] {
        assert!(!msg.contains(debug), "{debug} in {msg}");
    }
    // A chunk before IHDR.
    let mut bytes = std::fs::read(&p).unwrap();
    let idat = [0, 0, 0, 0, b'I', b'D', b'A', b'T', 0x35, 0xaf, 0x06, 0x1e];
    bytes.splice(8..8, idat);
    std::fs::write(&p, &bytes).unwrap();
    let msg = load_image(&p, Resize::Refuse).unwrap_err().to_string();
    assert!(msg.contains("IDAT"), "{msg}");
    assert!(!msg.contains("ChunkType") && !msg.contains('{'), "{msg}");
}

/// Names taken from a file are cut in messages.
#[test]
fn long_names_from_files_are_cut() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("w.safetensors");
    let name = "t".repeat(50_000);
    let data = [0u8; 4];
    let view =
        safetensors::tensor::TensorView::new(safetensors::Dtype::F32, vec![1], &data).unwrap();
    std::fs::write(
        &p,
        safetensors::serialize([(name.as_str(), view)], None).unwrap(),
    )
    .unwrap();
    let msg = quant::import::load(&p).unwrap_err().to_string();
    assert!(
        msg.contains(&format!("`{}...`", "t".repeat(quant::error::NAME_ECHO - 3))),
        "{}",
        &msg[..300.min(msg.len())]
    );
    assert!(
        msg.len() < p.display().to_string().len() + 200,
        "{} bytes",
        msg.len()
    );
}
