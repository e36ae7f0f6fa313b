//! `inhand train`, `inhand evaluate` and `inhand weights` end to end. The trainer is behind the
//! `train` feature; the README's test command enables it (`--all-features`), and without it the
//! commands must say how to get it.

mod common;

use common::{example, fails, ok, s};

/// `inhand evaluate` measures what `inhand quantize` reported on the same images: the example
/// package's int8 and float32 accuracy on its calibration folder.
#[test]
fn evaluate_agrees_with_the_quantizer_report() {
    let pkg = example().join("example.inhand");
    let calib = example().join("calib");
    let show: serde_json::Value =
        serde_json::from_str(&ok(&["package", "show", s(&pkg), "--json"])).unwrap();
    let cal = &show["calibration"];
    let dir = tempfile::tempdir().unwrap();
    let sheet = dir.path().join("sheet.png");
    let int8: serde_json::Value = serde_json::from_str(&ok(&[
        "evaluate",
        "--model",
        s(&pkg),
        "--data",
        s(&calib),
        "--json",
        "--sheet",
        s(&sheet),
    ]))
    .unwrap();
    assert_eq!(int8["kind"], "int8");
    assert_eq!(int8["images"], 24);
    let reported = cal["fixed"]["pixel_accuracy"].as_f64().unwrap() * 100.0;
    assert!(
        (int8["pixel_accuracy"].as_f64().unwrap() - reported).abs() < 1e-9,
        "{int8} vs {cal}"
    );
    let float_weights = example().join("float.safetensors");
    let float: serde_json::Value = serde_json::from_str(&ok(&[
        "evaluate",
        "--model",
        s(&float_weights),
        "--data",
        s(&calib),
        "--json",
    ]))
    .unwrap();
    let reported = cal["float"]["pixel_accuracy"].as_f64().unwrap() * 100.0;
    assert!(
        (float["pixel_accuracy"].as_f64().unwrap() - reported).abs() < 1e-9,
        "{float} vs {cal}"
    );
    let png = image::open(&sheet).unwrap();
    assert_eq!(png.height(), 4 * 144 + 5 * 4, "12 images in rows of 3");
}

#[test]
fn evaluate_needs_masks() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(example().join("calib/000.png"), dir.path().join("a.png")).unwrap();
    let pkg = example().join("example.inhand");
    let err = fails(&["evaluate", "--model", s(&pkg), "--data", s(dir.path())]);
    assert!(err.contains("a.png") && err.contains("a_mask.png"), "{err}");
}

#[cfg(not(feature = "train"))]
#[test]
fn without_the_feature_train_says_how_to_get_it() {
    let dir = tempfile::tempdir().unwrap();
    let err = fails(&["train", "--data", s(dir.path()), "--out", "x.safetensors"]);
    assert!(err.contains("--features train"), "{err}");
    let err = fails(&["weights", "build", "--out", s(dir.path())]);
    assert!(err.contains("--features train"), "{err}");
}

#[cfg(feature = "train")]
mod with_trainer {
    use super::common::{fails, ok, s};

    fn dataset(dir: &std::path::Path, count: &str) {
        ok(&[
            "dataset",
            "--object",
            "pencil",
            "--count",
            count,
            "--out",
            s(dir),
            "--seed",
            "5",
        ]);
    }

    #[test]
    fn train_writes_weights_and_metrics_and_keeps_existing_files() {
        let tmp = tempfile::tempdir().unwrap();
        let data = tmp.path().join("data");
        dataset(&data, "20");
        let out = tmp.path().join("pencil.safetensors");
        let args = [
            "train",
            "--data",
            s(&data),
            "--out",
            s(&out),
            "--epochs",
            "2",
            "--max-steps",
            "3",
            "--json",
        ];
        let m: serde_json::Value = serde_json::from_str(&ok(&args)).unwrap();
        assert_eq!(
            (m["steps"].as_u64(), m["train_images"].as_u64()),
            (Some(3), Some(18))
        );
        assert_eq!(m["test"]["images"], 2);
        let on_disk: serde_json::Value =
            serde_json::from_slice(&std::fs::read(tmp.path().join("pencil.metrics.json")).unwrap())
                .unwrap();
        assert_eq!(on_disk, m);
        // The weights are what `inhand quantize` and `inhand evaluate` read.
        let e: serde_json::Value = serde_json::from_str(&ok(&[
            "evaluate",
            "--model",
            s(&out),
            "--data",
            s(&data.join("test")),
            "--json",
        ]))
        .unwrap();
        assert_eq!(e["pixel_accuracy"], m["test"]["pixel_accuracy"]);
        let before = std::fs::read(&out).unwrap();
        let err = fails(&args);
        assert!(err.contains("exists") && err.contains("--force"), "{err}");
        assert_eq!(
            std::fs::read(&out).unwrap(),
            before,
            "a refused run leaves the file alone"
        );
    }

    #[test]
    fn train_refuses_bad_input_and_writes_nothing() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("w.safetensors");
        let missing = tmp.path().join("nothing-here");
        let err = fails(&["train", "--data", s(&missing), "--out", s(&out)]);
        assert!(
            err.contains("nothing-here") && err.contains("train"),
            "{err}"
        );
        let data = tmp.path().join("data");
        dataset(&data, "4");
        let err = fails(&[
            "train",
            "--data",
            s(&data),
            "--out",
            s(&tmp.path().join("w.bin")),
        ]);
        assert!(err.contains(".safetensors"), "{err}");
        let first_mask = std::fs::read_dir(data.join("train"))
            .unwrap()
            .map(|e| e.unwrap().path())
            .find(|p| p.to_string_lossy().ends_with("_mask.png"))
            .unwrap();
        std::fs::remove_file(first_mask).unwrap();
        let err = fails(&["train", "--data", s(&data), "--out", s(&out)]);
        assert!(err.contains("_mask.png"), "{err}");
        let left: Vec<_> = std::fs::read_dir(tmp.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(
            left,
            vec![std::ffi::OsString::from("data")],
            "nothing written"
        );
    }

    /// A run killed mid-way (Ctrl-C, OOM, a lost session) leaves neither weights nor metrics
    /// nor a temporary file behind.
    #[test]
    fn an_interrupted_run_writes_nothing() {
        let tmp = tempfile::tempdir().unwrap();
        let data = tmp.path().join("data");
        dataset(&data, "12");
        let out = tmp.path().join("w.safetensors");
        let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_inhand"))
            .args([
                "train",
                "--data",
                s(&data),
                "--out",
                s(&out),
                "--epochs",
                "100000",
            ])
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        // Wait until the first epoch has been reported, so the kill lands inside training.
        let mut stderr = std::io::BufReader::new(child.stderr.take().unwrap());
        let mut line = String::new();
        while !line.starts_with("epoch") {
            line.clear();
            let n = std::io::BufRead::read_line(&mut stderr, &mut line).unwrap();
            assert!(n > 0, "inhand train ended before its first epoch");
        }
        child.kill().unwrap();
        child.wait().unwrap();
        let left: Vec<_> = std::fs::read_dir(tmp.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(
            left,
            vec![std::ffi::OsString::from("data")],
            "nothing written"
        );
    }

    /// The whole `weights build` pipeline on a tiny set: every file it promises, a report that
    /// `weights report` reproduces from the JSON alone.
    #[test]
    fn weights_build_writes_the_object_folder_and_the_report() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("w");
        ok(&[
            "weights",
            "build",
            "--object",
            "drill",
            "--out",
            s(&out),
            "--count",
            "20",
            "--epochs",
            "1",
        ]);
        for f in [
            "float.safetensors",
            "float.metrics.json",
            "drill.inhand",
            "sheet.png",
            "report.json",
            "sample.png",
            "sample_mask.png",
        ] {
            assert!(out.join("drill").join(f).is_file(), "missing {f}");
        }
        let report = std::fs::read_to_string(out.join("REPORT.md")).unwrap();
        assert!(report.contains("| drill | 2 |"), "{report}");
        std::fs::remove_file(out.join("REPORT.md")).unwrap();
        ok(&["weights", "report", "--out", s(&out)]);
        assert_eq!(
            std::fs::read_to_string(out.join("REPORT.md")).unwrap(),
            report
        );
    }
}
