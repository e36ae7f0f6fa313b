//! End-to-end tests of the `inhand` CLI on the shipped example model
//! (`weights/example`, written by `cargo run -p quant --example make_example`).

mod common;

use std::path::{Path, PathBuf};

use common::{example, fails, ok, s};

/// Quantize the example into `dir` and return the package path.
fn quantize(dir: &Path) -> PathBuf {
    let pkg = dir.join("example.inhand");
    let weights = example().join("float.safetensors");
    let calib = example().join("calib");
    let table = ok(&[
        "quantize",
        "--weights",
        s(&weights),
        "--calib",
        s(&calib),
        "--out",
        s(&pkg),
        "--object",
        "example",
    ]);
    for needle in [
        "conv1",
        "conv5",
        "f_w",
        "sat w/b/out",
        "float32 vs ground truth",
        "int8    vs ground truth",
    ] {
        assert!(
            table.contains(needle),
            "quantize table lacks `{needle}`:\n{table}"
        );
    }
    pkg
}

/// Shape and dtype string of a `.npy` file.
fn npy_header(path: &Path) -> (Vec<u64>, String) {
    let bytes = std::fs::read(path).expect("read npy");
    let npy = npyz::NpyFile::new(bytes.as_slice()).expect("npy");
    (npy.shape().to_vec(), npy.dtype().descr())
}

fn files_in(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .expect("read dir")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn quantize_show_infer_validate() {
    let dir = tempfile::tempdir().expect("tempdir");
    let pkg = quantize(dir.path());

    let json: serde_json::Value =
        serde_json::from_str(&ok(&["package", "show", s(&pkg), "--json"])).expect("JSON");
    assert_eq!(json["object"], "example");
    assert_eq!(json["layers"].as_array().expect("layers").len(), 5);
    assert_eq!(json["calibration"]["images"], 24);
    assert_eq!(
        json["float_weights_sha256"].as_str().expect("hash").len(),
        64
    );
    let shown = ok(&["package", "show", s(&pkg)]);
    assert!(
        shown.contains("43 records x 112 bytes = 4816 bytes"),
        "{shown}"
    );

    // Infer with the package: mask, logits and every layer.
    let image = example().join("calib/000.png");
    let dump = dir.path().join("dump");
    let mask = dir.path().join("mask.png");
    let logits = dir.path().join("logits.npy");
    let out = ok(&[
        "infer",
        "--model",
        s(&pkg),
        "--image",
        s(&image),
        "--mask-out",
        s(&mask),
        "--logits-out",
        s(&logits),
        "--dump-dir",
        s(&dump),
        "--json",
    ]);
    let summary: serde_json::Value = serde_json::from_str(&out).expect("JSON");
    assert_eq!(summary["pixels"], 6336);
    assert_eq!(
        files_in(&dump),
        [
            "01_conv1.npy",
            "02_conv2.npy",
            "03_pool1.npy",
            "04_pool2.npy",
            "05_conv3.npy",
            "06_up1.npy",
            "07_up2.npy",
            "08_conv4.npy",
            "09_conv5.npy"
        ]
    );
    assert_eq!(
        npy_header(&dump.join("03_pool1.npy")),
        (vec![12, 36, 44], "'|u1'".into())
    );
    assert_eq!(npy_header(&logits), (vec![1, 72, 88], "'|i1'".into()));
    let mask_png = image::open(&mask).expect("mask png").to_luma8();
    let positive = mask_png.pixels().filter(|p| p[0] == 255).count();
    assert_eq!(
        positive as u64,
        summary["positive_pixels"].as_u64().expect("count")
    );

    // Infer with the float weights: f32 dumps.
    let fdump = dir.path().join("fdump");
    ok(&[
        "infer",
        "--model",
        s(&example().join("float.safetensors")),
        "--image",
        s(&image),
        "--dump-dir",
        s(&fdump),
    ]);
    assert_eq!(
        npy_header(&fdump.join("09_conv5.npy")),
        (vec![1, 72, 88], "'<f4'".into())
    );

    let v = ok(&[
        "validate",
        "--package",
        s(&pkg),
        "--images",
        s(&example().join("calib")),
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_str(&v).expect("JSON");
    assert_eq!(v["passed"], true);
    assert_eq!(v["images"], 24);
}

#[test]
fn wrong_image_size_is_refused_and_writes_nothing() {
    let dir = tempfile::tempdir().expect("tempdir");
    let big = dir.path().join("big.png");
    image::RgbImage::new(90, 72).save(&big).expect("save");
    let mask = dir.path().join("mask.png");
    let err = fails(&[
        "infer",
        "--model",
        s(&example().join("float.safetensors")),
        "--image",
        s(&big),
        "--mask-out",
        s(&mask),
    ]);
    assert!(err.contains("90x72") && err.contains("big.png"), "{err}");
    assert!(!mask.exists());
    // An explicit --resize accepts it.
    ok(&[
        "infer",
        "--model",
        s(&example().join("float.safetensors")),
        "--image",
        s(&big),
        "--resize",
        "nearest",
    ]);
}

#[test]
fn bad_weight_files_are_named() {
    let dir = tempfile::tempdir().expect("tempdir");
    let calib = example().join("calib");
    let out = dir.path().join("out.inhand");
    // Truncated safetensors.
    let bytes = std::fs::read(example().join("float.safetensors")).expect("read");
    let cut = dir.path().join("cut.safetensors");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).expect("write");
    let err = fails(&[
        "quantize",
        "--weights",
        s(&cut),
        "--calib",
        s(&calib),
        "--out",
        s(&out),
    ]);
    assert!(
        err.contains("cut.safetensors") && err.contains("not a valid safetensors"),
        "{err}"
    );
    assert!(!out.exists());
    assert_eq!(
        files_in(dir.path()),
        ["cut.safetensors"],
        "no temporary file left behind"
    );
    // Unknown extension.
    let txt = dir.path().join("w.txt");
    std::fs::write(&txt, b"hello").expect("write");
    let err = fails(&[
        "quantize",
        "--weights",
        s(&txt),
        "--calib",
        s(&calib),
        "--out",
        s(&out),
    ]);
    assert!(
        err.contains("w.txt") && err.contains("unknown weight file type"),
        "{err}"
    );
    // Missing file.
    let err = fails(&[
        "infer",
        "--model",
        "/nonexistent/w.safetensors",
        "--image",
        s(&calib.join("000.png")),
    ]);
    assert!(err.contains("/nonexistent/w.safetensors"), "{err}");
}

#[test]
fn bad_calibration_folders_are_named() {
    let dir = tempfile::tempdir().expect("tempdir");
    let weights = example().join("float.safetensors");
    let out = dir.path().join("out.inhand");
    let empty = dir.path().join("empty");
    std::fs::create_dir(&empty).expect("mkdir");
    let err = fails(&[
        "quantize",
        "--weights",
        s(&weights),
        "--calib",
        s(&empty),
        "--out",
        s(&out),
    ]);
    assert!(err.contains("no images") && err.contains("empty"), "{err}");
    // A mask of the wrong size, and a non-binary mask.
    let bad = dir.path().join("bad");
    std::fs::create_dir(&bad).expect("mkdir");
    std::fs::copy(example().join("calib/000.png"), bad.join("a.png")).expect("copy");
    image::GrayImage::new(10, 10)
        .save(bad.join("a_mask.png"))
        .expect("save");
    let err = fails(&[
        "quantize",
        "--weights",
        s(&weights),
        "--calib",
        s(&bad),
        "--out",
        s(&out),
    ]);
    assert!(err.contains("a_mask.png") && err.contains("10x10"), "{err}");
    image::GrayImage::from_pixel(88, 72, image::Luma([7]))
        .save(bad.join("a_mask.png"))
        .expect("save");
    let err = fails(&[
        "quantize",
        "--weights",
        s(&weights),
        "--calib",
        s(&bad),
        "--out",
        s(&out),
    ]);
    assert!(
        err.contains("not binary") && err.contains("value 7"),
        "{err}"
    );
    assert!(!out.exists());
}

#[test]
fn inconsistent_packages_are_refused() {
    let dir = tempfile::tempdir().expect("tempdir");
    let pkg = quantize(dir.path());
    let bytes = std::fs::read(&pkg).expect("read");
    // Change conv1's out_shift in the manifest only.
    let mut p = quant::package::Package::load(&pkg).expect("valid package");
    p.manifest.layers[0].out_shift += 1;
    let bad = dir.path().join("bad.inhand");
    std::fs::write(&bad, p.to_bytes()).expect("write");
    let err = fails(&["package", "show", s(&bad)]);
    assert!(err.contains("bad.inhand") && err.contains("conv1"), "{err}");
    // Truncated package.
    std::fs::write(&bad, &bytes[..100]).expect("write");
    let err = fails(&["package", "show", s(&bad)]);
    assert!(err.contains("bad.inhand"), "{err}");
    let err = fails(&[
        "validate",
        "--package",
        s(&bad),
        "--images",
        s(&example().join("calib")),
    ]);
    assert!(err.contains("bad.inhand"), "{err}");
}

#[test]
fn shipped_example_package_is_current() {
    let dir = tempfile::tempdir().expect("tempdir");
    let pkg = quantize(dir.path());
    let shipped = std::fs::read(example().join("example.inhand")).expect("shipped package");
    assert!(
        std::fs::read(&pkg).expect("read") == shipped,
        "weights/example/example.inhand is stale: re-run the quantize command in weights/example/README.md"
    );
}

#[test]
fn simulate_defaults_reproduce_the_paper_timing() {
    let out = ok(&["simulate"]);
    assert!(
        out.contains("273188") && out.contains("bit-exact with the golden model"),
        "{out}"
    );
    let json: serde_json::Value = serde_json::from_str(&ok(&["simulate", "--json"])).expect("JSON");
    assert_eq!(json["bit_exact_with_golden"], true);
    assert_eq!(json["total"]["cycles"], 273_188);
    let names: Vec<&str> = json["layers"]
        .as_array()
        .expect("layers")
        .iter()
        .map(|l| l["name"].as_str().expect("name"))
        .collect();
    assert_eq!(
        names,
        [
            "conv1", "conv2", "pool1", "pool2", "conv3", "up1", "up2", "conv4", "conv5"
        ]
    );
    let cycles: Vec<u64> = json["layers"]
        .as_array()
        .expect("layers")
        .iter()
        .map(|l| l["cycles"].as_u64().expect("cycles"))
        .collect();
    assert_eq!(
        cycles,
        [
            84_185, 80_004, 6_336, 1_584, 46_490, 1_584, 6_336, 40_002, 6_667
        ]
    );
    for key in [
        "compute_cycles",
        "stall_cycles",
        "ms",
        "dsp_utilisation",
        "gops",
        "bram_reads",
        "bram_writes",
        "energy_mj",
        "mcu_ms",
        "speedup",
    ] {
        assert!(json["layers"][0].get(key).is_some(), "layer field {key}");
    }
    for key in ["mop", "mean_gops", "power_w", "gop_per_j"] {
        assert!(json["total"].get(key).is_some(), "total field {key}");
    }
    // The event-level estimate gives the same cycles.
    let est: serde_json::Value = serde_json::from_str(&ok(&["estimate", "--json"])).expect("JSON");
    assert_eq!(est["total"]["cycles"], 273_188);
    assert_eq!(est["layers"], json["layers"]);
}

#[test]
fn simulate_writes_waveform_trace_and_dumps() {
    let dir = tempfile::tempdir().expect("tempdir");
    let vcd = dir.path().join("run.vcd");
    let trace = dir.path().join("run.json");
    let dump = dir.path().join("dump");
    let pkg = example().join("example.inhand");
    let img = example().join("calib/003.png");
    ok(&[
        "simulate",
        "--package",
        s(&pkg),
        "--image",
        s(&img),
        "--vcd",
        s(&vcd),
        "--trace",
        s(&trace),
        "--dump-dir",
        s(&dump),
    ]);
    let head: String =
        String::from_utf8_lossy(&std::fs::read(&vcd).expect("vcd")[..4096]).into_owned();
    for needle in ["$timescale", "$scope", "$var", "$enddefinitions"] {
        assert!(head.contains(needle), "VCD header lacks {needle}:\n{head}");
    }
    let t: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&trace).expect("trace")).expect("trace JSON");
    assert!(
        t["traceEvents"].as_array().is_some_and(|e| !e.is_empty()),
        "trace has events"
    );
    // The simulator's dumps equal the golden model's (`inhand infer`).
    let gdump = dir.path().join("gdump");
    ok(&[
        "infer",
        "--model",
        s(&pkg),
        "--image",
        s(&img),
        "--dump-dir",
        s(&gdump),
    ]);
    for name in files_in(&gdump) {
        assert!(
            std::fs::read(dump.join(&name)).expect("sim dump")
                == std::fs::read(gdump.join(&name)).expect("golden dump"),
            "{name}"
        );
    }
    // An unwritable output path fails and leaves nothing.
    let bad = dir.path().join("missing/run.vcd");
    let err = fails(&["simulate", "--vcd", s(&bad)]);
    assert!(err.contains("missing/run.vcd"), "{err}");
    assert!(!bad.exists());
}

#[test]
fn what_if_configurations() {
    let dir = tempfile::tempdir().expect("tempdir");
    let fast = dir.path().join("fast.toml");
    std::fs::write(&fast, "clock_mhz = 100.0\n").expect("write");
    let json: serde_json::Value =
        serde_json::from_str(&ok(&["estimate", "--hw", s(&fast), "--json"])).expect("JSON");
    let ms = json["total"]["ms"].as_f64().expect("ms");
    assert!(ms < 5.4638, "a faster clock is faster: {ms}");
    let sim: serde_json::Value =
        serde_json::from_str(&ok(&["simulate", "--hw", s(&fast), "--json"])).expect("JSON");
    assert_eq!(sim["total"]["cycles"], json["total"]["cycles"]);

    let six = dir.path().join("six.toml");
    std::fs::write(&six, "lanes = 6\n").expect("write");
    let err = fails(&["estimate", "--hw", s(&six)]);
    assert!(err.contains("lanes") && err.contains("over by 6"), "{err}");
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "clock_mhz = \"fast\"\n").expect("write");
    let err = fails(&["simulate", "--hw", s(&bad)]);
    assert!(
        err.contains("bad.toml") && err.contains("clock_mhz"),
        "{err}"
    );

    let csv = dir.path().join("t.csv");
    let svg = dir.path().join("t.svg");
    ok(&["estimate", "--csv", s(&csv), "--plot", s(&svg)]);
    let plot = std::fs::read_to_string(&svg).expect("svg");
    assert!(plot.starts_with("<svg") && plot.contains("conv3"), "plot");
    let text = std::fs::read_to_string(&csv).expect("csv");
    assert!(
        text.lines().count() >= 10 && text.contains("conv3"),
        "{text}"
    );
}

#[test]
fn hostile_hardware_files_are_refused_naming_the_file_and_the_bound() {
    let dir = tempfile::tempdir().expect("tempdir");
    let cases = [
        (
            "wide.toml",
            "[image]\nwidth = 4611686018427387904\n",
            "8..=512",
        ),
        (
            "ramb.toml",
            "[bram]\nramb36_bytes = 4294967296\n",
            "1..=4608",
        ),
        ("write.toml", "[pipeline]\nwrite = 4294967295\n", "1..=63"),
        (
            "mcu.toml",
            "[mcu]\ncycles_per_mult = -1.0\n",
            "(0, 1000000]",
        ),
        (
            "header.toml",
            "[link]\nheader_bytes = 3037000500\n",
            "0..=255",
        ),
        ("clock.toml", "clock_mhz = 1e9\n", "[1, 500] MHz"),
    ];
    for (name, text, bound) in cases {
        let path = dir.path().join(name);
        std::fs::write(&path, text).expect("write");
        for command in ["estimate", "simulate"] {
            let err = fails(&[command, "--hw", s(&path)]);
            assert!(
                err.contains(name) && err.contains(bound) && !err.contains("panicked"),
                "{command} {name}: {err}"
            );
        }
    }
    let err = fails(&["estimate", "--hw", "/dev/zero"]);
    assert!(
        err.contains("/dev/zero") && err.contains("1048576-byte limit"),
        "{err}"
    );
}

#[test]
fn simulate_refuses_an_image_size_it_cannot_load_up_front() {
    let dir = tempfile::tempdir().expect("tempdir");
    let small = dir.path().join("small.toml");
    std::fs::write(&small, "[image]\nwidth = 48\nheight = 40\n").expect("write");
    let err = fails(&["simulate", "--hw", s(&small)]);
    assert!(
        err.contains("small.toml") && err.contains("48x40") && err.contains("88x72"),
        "{err}"
    );
    let json: serde_json::Value =
        serde_json::from_str(&ok(&["estimate", "--hw", s(&small), "--json"])).expect("JSON");
    assert!(json["total"]["cycles"].as_u64().expect("cycles") > 0);
}
