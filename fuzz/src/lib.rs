//! The contracts of the toolchain's parsers, one function per parser, each taking the raw bytes
//! of a file. The cargo-fuzz targets in `fuzz/targets` call them with libFuzzer's inputs; the
//! stable test `tests/replay.rs` calls them with every file of `fuzz/corpus/<target>/` and
//! `fuzz/regressions/<target>/`, so the corpus and every crash found stay tested without nightly.
//!
//! Every contract asserts, and panics (the fuzzer's finding) when it does not hold:
//! - the parser returns (no panic, no hang: libFuzzer's `-timeout`; no unbounded allocation:
//!   `-rss_limit_mb`);
//! - an error is the parser's typed error, not an I/O error of a file that was never opened,
//!   and reads as the CLI prints it (the error and its sources joined by `": "`, as anyhow's
//!   `{:#}` does) in at most [`MAX_MESSAGE`] bytes, with no Rust `Debug` text
//!   ([`debug_text`]), no cause repeated by the error that wraps it, and the file named exactly
//!   once where the parser's error names files;
//! - a decoded value survives its encoder: a record stream re-encodes to the very bytes it came
//!   from; a package or float weights re-encode to bytes that decode to the same value and
//!   re-encode to the same bytes again; a hardware TOML prints as TOML that parses to a
//!   configuration printing the same text and validating the same way; an image or mask encoded
//!   again as PNG decodes to the same pixels.
//!
//! The formats are those of design.md section 4 (record, stream, package and the
//! microcontroller's flash image), the importers of `quant::import`, the images of
//! `quant::image`, the hardware configuration of design.md section 5 (`sim::HwConfig`) and the
//! EtherCAT frames and process data of design.md section 8.3.

use std::error::Error;
use std::io::Cursor;
use std::path::Path;

use inhand_system::ethercat::frame;
use inhand_system::ethercat::pdo::{INPUT_BYTES, Inputs, OUTPUT_BYTES, Outputs};
use inhand_system::mcu::FlashImage;
use quant::QuantError;
use quant::float::FloatWeights;
use quant::image::Resize;
use quant::import::{npz, onnx, safetensors};
use quant::network::{IMAGE_CHANNELS, IMAGE_HEIGHT, IMAGE_WIDTH};
use quant::package::Package;
use quant::record::RecordStream;
use sim::HwConfig;

/// Longest error message accepted, in bytes, the error and all its sources included.
pub const MAX_MESSAGE: usize = 300;

/// A contract with the name of its fuzz target and corpus folder.
pub struct Contract {
    pub name: &'static str,
    pub check: fn(&[u8]),
}

/// Every contract, named as its fuzz target and its folders under `fuzz/corpus` and
/// `fuzz/regressions`.
pub const CONTRACTS: &[Contract] = &[
    Contract {
        name: "package",
        check: package,
    },
    Contract {
        name: "record_stream",
        check: record_stream,
    },
    Contract {
        name: "safetensors_weights",
        check: safetensors_weights,
    },
    Contract {
        name: "npz_weights",
        check: npz_weights,
    },
    Contract {
        name: "onnx_weights",
        check: onnx_weights,
    },
    Contract {
        name: "png_image",
        check: png_image,
    },
    Contract {
        name: "hw_toml",
        check: hw_toml,
    },
    Contract {
        name: "flash_image",
        check: flash_image,
    },
    Contract {
        name: "ethercat_frame",
        check: ethercat_frame,
    },
];

/// The microcontroller's flash image (`inhand_system::mcu::FlashImage::from_bytes`): a verified
/// image re-encodes to its own bytes, and its objects rebuild the same image.
pub fn flash_image(data: &[u8]) {
    match FlashImage::from_bytes(data) {
        Err(e) => check_error(&e, None),
        Ok(image) => {
            assert!(
                image.to_bytes() == data,
                "a flash image does not re-encode to its own bytes"
            );
            let again = FlashImage::build(image.objects().to_vec(), image.size())
                .unwrap_or_else(|e| panic!("the decoded objects fail their own build: {e}"));
            assert!(
                again.to_bytes() == data,
                "the decoded objects build a different image"
            );
        }
    }
}

/// A received EtherCAT frame (`inhand_system::ethercat::frame::decode`): decoded datagrams
/// encode to a frame that decodes to the same datagrams, and process data of the right length
/// decodes and re-encodes to its own bytes where the decoder accepts it.
pub fn ethercat_frame(data: &[u8]) {
    match frame::decode(data) {
        Err(e) => check_error(&e, None),
        Ok(datagrams) => {
            let again = frame::decode(&frame::encode(&datagrams))
                .unwrap_or_else(|e| panic!("an encoded frame does not decode: {e}"));
            assert!(again == datagrams, "a frame re-encodes to other datagrams");
            for d in &datagrams {
                if d.data.len() == INPUT_BYTES
                    && let Some(inputs) = Inputs::from_bytes(&d.data)
                {
                    assert!(
                        Inputs::from_bytes(&inputs.to_bytes()) == Some(inputs),
                        "input process data does not survive its encoder"
                    );
                }
                if d.data.len() == OUTPUT_BYTES
                    && let Some(outputs) = Outputs::from_bytes(&d.data)
                {
                    assert!(
                        Outputs::from_bytes(&outputs.to_bytes()) == Some(outputs),
                        "output process data does not survive its encoder"
                    );
                }
            }
        }
    }
}

/// An inhand package (`quant::package::Package::from_bytes`).
pub fn package(data: &[u8]) {
    let path = Path::new("fuzz-input.inhand");
    match Package::from_bytes(path, data) {
        Err(e) => check_quant_error(&e, path),
        Ok(p) => {
            let bytes = p.to_bytes();
            let again = Package::from_bytes(path, &bytes)
                .unwrap_or_else(|e| panic!("a re-encoded package does not read back: {e}"));
            assert!(again == p, "a re-encoded package reads back differently");
            assert!(
                again.to_bytes() == bytes,
                "re-encoding a package is not stable"
            );
        }
    }
}

/// The 43-record stream of one inference (`quant::record::RecordStream::from_bytes`).
pub fn record_stream(data: &[u8]) {
    match RecordStream::from_bytes(data) {
        Err(e) => check_error(&e, None),
        Ok(s) => {
            assert!(
                s.to_bytes() == data,
                "a record stream does not re-encode to its own bytes"
            );
            let again = RecordStream::new(s.records().to_vec())
                .unwrap_or_else(|e| panic!("the decoded records fail their own check: {e}"));
            assert!(again == s, "the decoded records rebuild a different stream");
        }
    }
}

/// Float weights in safetensors (`quant::import::safetensors::from_bytes`).
pub fn safetensors_weights(data: &[u8]) {
    let path = Path::new("fuzz-input.safetensors");
    match safetensors::from_bytes(path, data) {
        Err(e) => check_quant_error(&e, path),
        Ok(w) => safetensors_round_trip(&w),
    }
}

/// Float weights in NumPy `.npz` (`quant::import::npz::from_bytes`).
pub fn npz_weights(data: &[u8]) {
    let path = Path::new("fuzz-input.npz");
    match npz::from_bytes(path, data) {
        Err(e) => check_quant_error(&e, path),
        Ok(w) => {
            let bytes = npz::to_bytes(&w);
            let again = npz::from_bytes(path, &bytes)
                .unwrap_or_else(|e| panic!("re-encoded npz weights do not read back: {e}"));
            assert!(again == w, "re-encoded npz weights read back differently");
            assert!(npz::to_bytes(&again) == bytes, "npz encoding is not stable");
            safetensors_round_trip(&w);
        }
    }
}

/// Float weights taken from an ONNX graph (`quant::import::onnx::from_bytes`).
pub fn onnx_weights(data: &[u8]) {
    let path = Path::new("fuzz-input.onnx");
    match onnx::from_bytes(path, data) {
        Err(e) => check_quant_error(&e, path),
        Ok(w) => safetensors_round_trip(&w),
    }
}

/// A camera image or mask PNG (`quant::image::decode_image`, `quant::image::decode_mask`), as
/// `infer`, `evaluate` and `quantize` load them: at 88x72 only, scaled by nearest neighbour and
/// bilinearly, and as a binary mask.
pub fn png_image(data: &[u8]) {
    let path = Path::new("fuzz-input.png");
    let shape = |t: &quant::Tensor3<u8>| {
        let s = t.shape();
        assert!(
            (s.c, s.h, s.w) == (IMAGE_CHANNELS, IMAGE_HEIGHT, IMAGE_WIDTH),
            "an image loads as {s}"
        );
    };
    match quant::image::decode_image(path, data, Resize::Refuse) {
        Err(e) => check_quant_error(&e, path),
        Ok(t) => {
            shape(&t);
            let rgb = quant::image::planes_to_rgb(&t);
            assert!(
                quant::image::rgb_to_planes(&rgb) == t,
                "planes -> RGB -> planes changes the image"
            );
            let png = encode_png(image::DynamicImage::ImageRgb8(rgb));
            let again = quant::image::decode_image(path, &png, Resize::Refuse)
                .unwrap_or_else(|e| panic!("the image written again as PNG does not load: {e}"));
            assert!(
                again == t,
                "the image written again as PNG loads differently"
            );
        }
    }
    for resize in [Resize::Nearest, Resize::Bilinear] {
        match quant::image::decode_image(path, data, resize) {
            Err(e) => check_quant_error(&e, path),
            Ok(t) => shape(&t),
        }
    }
    let (w, h) = (IMAGE_WIDTH as u32, IMAGE_HEIGHT as u32);
    match quant::image::decode_mask(path, data, w, h) {
        Err(e) => check_quant_error(&e, path),
        Ok(mask) => {
            assert!(
                mask.len() == IMAGE_WIDTH * IMAGE_HEIGHT,
                "a mask of {} pixels",
                mask.len()
            );
            let grey = image::GrayImage::from_fn(w, h, |x, y| {
                image::Luma([if mask[(y * w + x) as usize] { 255 } else { 0 }])
            });
            let png = encode_png(image::DynamicImage::ImageLuma8(grey));
            let again = quant::image::decode_mask(path, &png, w, h)
                .unwrap_or_else(|e| panic!("the mask written again as PNG does not load: {e}"));
            assert!(
                again == mask,
                "the mask written again as PNG loads differently"
            );
        }
    }
}

/// A hardware configuration TOML (`sim::HwConfig::from_toml` and `validate`). The CLI reads it
/// as UTF-8 text, refusing other bytes before the parser sees them, so only text is parsed.
pub fn hw_toml(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let config = match HwConfig::from_toml(text) {
        Err(e) => return check_error(&e, None),
        Ok(c) => c,
    };
    let printed = config.to_toml();
    let again = HwConfig::from_toml(&printed)
        .unwrap_or_else(|e| panic!("a configuration's own TOML does not parse: {e}\n{printed}"));
    assert!(
        again.to_toml() == printed,
        "TOML -> config -> TOML -> config -> TOML is not stable:\n{printed}"
    );
    // NaN is the one value that is not equal to itself.
    assert!(
        again == config || printed.contains("nan"),
        "a configuration's own TOML parses to another configuration:\n{printed}"
    );
    match (config.validate(), again.validate()) {
        (Ok(a), Ok(b)) => assert!(
            (a.timing(), a.geometry(), a.program()) == (b.timing(), b.geometry(), b.program()),
            "the printed configuration validates to other timing or geometry"
        ),
        (Err(a), Err(b)) => {
            check_error(&a, None);
            assert!(
                a.to_string() == b.to_string(),
                "the printed configuration is refused differently"
            );
        }
        (a, b) => panic!(
            "a configuration and its printed TOML validate differently: {:?} / {:?}",
            a.err().map(|e| e.to_string()),
            b.err().map(|e| e.to_string())
        ),
    }
}

/// Float weights through the safetensors writer and reader give the same weights, and writing
/// them again gives the same bytes.
fn safetensors_round_trip(w: &FloatWeights) {
    let path = Path::new("fuzz-round-trip.safetensors");
    let bytes = safetensors::to_bytes(w);
    let again = safetensors::from_bytes(path, &bytes)
        .unwrap_or_else(|e| panic!("weights written as safetensors do not read back: {e}"));
    assert!(
        again == *w,
        "weights written as safetensors read back differently"
    );
    assert!(
        safetensors::to_bytes(&again) == bytes,
        "safetensors encoding is not stable"
    );
}

fn encode_png(img: image::DynamicImage) -> Vec<u8> {
    let mut bytes = Vec::new();
    img.write_to(&mut Cursor::new(&mut bytes), image::ImageFormat::Png)
        .unwrap_or_else(|e| panic!("encoding a PNG in memory: {e}"));
    bytes
}

/// [`check_error`] for a reader of `path` that was handed the bytes: it never opened a file,
/// so an I/O or size-limit error is a broken contract, and every other error names `path`.
pub fn check_quant_error(e: &QuantError, path: &Path) {
    assert!(
        !matches!(e, QuantError::Io { .. } | QuantError::TooLarge { .. }),
        "an in-memory parser reports a file error: {e}"
    );
    check_error(e, Some(path));
}

/// Check an error as the CLI prints it: the error and its sources joined by `": "`. Panics when
/// the text is longer than [`MAX_MESSAGE`], holds Rust `Debug` text, repeats a source's text in
/// the error that wraps it, or (for `file = Some(path)`) does not name `path` exactly once.
pub fn check_error(e: &(dyn Error + 'static), file: Option<&Path>) {
    let mut levels = vec![e.to_string()];
    let mut source = e.source();
    while let Some(s) = source {
        levels.push(s.to_string());
        source = s.source();
    }
    let text = levels.join(": ");
    assert!(
        text.len() <= MAX_MESSAGE,
        "error message of {} bytes, above {MAX_MESSAGE}: {}",
        text.len(),
        excerpt(&text)
    );
    if let Some(found) = debug_text(&text) {
        panic!("error message holds Debug text `{found}`: {text}");
    }
    for (i, outer) in levels.iter().enumerate() {
        for inner in &levels[i + 1..] {
            assert!(
                inner.is_empty() || !outer.contains(inner.as_str()),
                "error message repeats its cause `{inner}`: {text}"
            );
        }
    }
    if let Some(path) = file {
        let name = path.display().to_string();
        let times = text.matches(name.as_str()).count();
        assert!(
            times == 1,
            "error message names `{name}` {times} times: {text}"
        );
    }
}

/// The first 200 bytes of `text` (at a character boundary), for panic messages.
fn excerpt(text: &str) -> &str {
    let mut end = text.len().min(200);
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    &text[..end]
}

/// The first piece of Rust `Debug` output in `text`, if any: a struct (`Name { field: `), an
/// `Option` or `Result` wrapper (`Some(`, `Ok(`, `Err(`), or a tuple variant of a CamelCase
/// name (`InvalidHeader(`). Text quoted in backticks is input echoed on purpose and is skipped.
pub fn debug_text(text: &str) -> Option<String> {
    let plain: String = text
        .split('`')
        .enumerate()
        .map(|(i, part)| if i % 2 == 0 { part } else { "" })
        .collect::<Vec<_>>()
        .join("``");
    let is_ident = |c: char| c.is_ascii_alphanumeric() || c == '_';
    let word_before = |i: usize| {
        let start = plain[..i]
            .rfind(|c: char| !is_ident(c))
            .map_or(0, |p| p + 1);
        &plain[start..i]
    };
    for (i, _) in plain.match_indices('(') {
        let word = word_before(i);
        let camel = word.starts_with(|c: char| c.is_ascii_uppercase())
            && word.chars().any(|c| c.is_ascii_lowercase())
            && word.chars().skip(1).any(|c| c.is_ascii_uppercase());
        if matches!(word, "Some" | "Ok" | "Err") || camel {
            return Some(format!("{word}("));
        }
    }
    for (i, _) in plain.match_indices(" { ") {
        let word = word_before(i);
        let rest = &plain[i + 3..];
        let field = rest.split(|c: char| !is_ident(c)).next().unwrap_or("");
        if word.starts_with(|c: char| c.is_ascii_uppercase())
            && !field.is_empty()
            && field.starts_with(|c: char| c.is_ascii_lowercase() || c == '_')
            && rest[field.len()..].starts_with(": ")
        {
            return Some(format!("{word} {{ {field}: "));
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug)]
    struct Plain(&'static str, Option<Box<Plain>>);

    impl std::fmt::Display for Plain {
        fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            f.write_str(self.0)
        }
    }

    impl Error for Plain {
        fn source(&self) -> Option<&(dyn Error + 'static)> {
            self.1.as_deref().map(|s| s as &(dyn Error + 'static))
        }
    }

    fn leaf(text: &'static str) -> Plain {
        Plain(text, None)
    }

    #[test]
    fn debug_text_finds_structs_wrappers_and_variants() {
        for (text, found) in [
            (
                "x.png: Format error decoding Png: ChunkType { type: IHDR, critical: true }",
                "ChunkType { type: ",
            ),
            ("a: Os { code: 2, kind: NotFound }", "Os { code: "),
            ("value Some(3) is odd", "Some("),
            ("got Err(5)", "Err("),
            (
                "header: InvalidHeaderDeserialization(Error)",
                "InvalidHeaderDeserialization(",
            ),
        ] {
            assert_eq!(debug_text(text).as_deref(), Some(found), "{text}");
        }
        for text in [
            "f.onnx: ONNX node `Some(x)` (Conv): weight has shape [12, 3, 3, 3], expected [12, 3]",
            "f.npz: tensor `conv1.weight` holds a non-finite value NaN at flat index 0",
            "record 3 (conv1 feature 3): bias_shift 16 is above 15",
            "tensor of type F16 and shape (2, 3) can't be created from 3 bytes",
            "a map { b: c }",
            "node `Weird { x: 1 }` is not used",
        ] {
            assert_eq!(debug_text(text), None, "{text}");
        }
    }

    #[test]
    fn check_error_accepts_a_plain_message() {
        check_error(
            &leaf("f.inhand: package is inconsistent: no manifest"),
            Some(Path::new("f.inhand")),
        );
        check_error(
            &Plain(
                "f.npz: not a valid npz file",
                Some(Box::new(leaf("zip: bad header"))),
            ),
            None,
        );
    }

    #[test]
    #[should_panic(expected = "above 300")]
    fn check_error_refuses_a_long_message() {
        check_error(&leaf("x".repeat(301).leak()), None);
    }

    #[test]
    #[should_panic(expected = "Debug text")]
    fn check_error_refuses_debug_text() {
        check_error(&leaf("f.png: cannot decode image: Foo { bar: 1 }"), None);
    }

    #[test]
    #[should_panic(expected = "repeats its cause")]
    fn check_error_refuses_a_repeated_cause() {
        check_error(
            &Plain(
                "f: No such file (os error 2)",
                Some(Box::new(leaf("No such file (os error 2)"))),
            ),
            None,
        );
    }

    #[test]
    #[should_panic(expected = "names `f.inhand` 2 times")]
    fn check_error_refuses_a_path_named_twice() {
        check_error(
            &leaf("f.inhand: f.inhand: bad"),
            Some(Path::new("f.inhand")),
        );
    }

    #[test]
    #[should_panic(expected = "names `f.inhand` 0 times")]
    fn check_error_refuses_a_missing_path() {
        check_error(
            &leaf("package is inconsistent"),
            Some(Path::new("f.inhand")),
        );
    }

    #[test]
    #[should_panic(expected = "in-memory parser reports a file error")]
    fn check_quant_error_refuses_io_errors() {
        let e = QuantError::TooLarge {
            path: "f.inhand".into(),
            what: "package",
            limit: 1,
        };
        check_quant_error(&e, Path::new("f.inhand"));
    }

    #[test]
    fn contracts_hold_on_the_shipped_files() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let example = std::fs::read(root.join("weights/example/example.inhand")).unwrap();
        package(&example);
        let p = Package::from_bytes(Path::new("example.inhand"), &example).unwrap();
        record_stream(&p.stream().to_bytes());
        safetensors_weights(
            &std::fs::read(root.join("weights/example/float.safetensors")).unwrap(),
        );
        png_image(&std::fs::read(root.join("weights/drill/sample.png")).unwrap());
        png_image(&std::fs::read(root.join("weights/drill/sample_mask.png")).unwrap());
        hw_toml(HwConfig::default().to_toml().as_bytes());
    }
}
