//! The shipped trained weights (`weights/ruler`, `weights/drill`, `weights/pencil`, made by
//! `inhand weights build`): each package was quantized from the float weights beside it, the
//! report is what its JSON says, and the package still reaches its reported int8 accuracy on a
//! freshly generated test set (a seed the build never used).

mod common;

use common::{ok, root, s};
use quant::package::Package;

const OBJECTS: [&str; 3] = ["ruler", "drill", "pencil"];

fn report(object: &str) -> serde_json::Value {
    let path = root().join("weights").join(object).join("report.json");
    serde_json::from_slice(&std::fs::read(&path).unwrap_or_else(|e| {
        panic!(
            "{}: {e} (run the command in weights/README.md)",
            path.display()
        )
    }))
    .unwrap()
}

#[test]
fn packages_are_made_from_the_shipped_float_weights() {
    for object in OBJECTS {
        let dir = root().join("weights").join(object);
        let package = Package::load(&dir.join(format!("{object}.inhand"))).unwrap();
        let float = quant::import::load(&dir.join("float.safetensors")).unwrap();
        assert_eq!(package.manifest.object, object);
        assert_eq!(
            package.manifest.float_weights_sha256,
            float.fingerprint(),
            "{object}: the package was not quantized from float.safetensors"
        );
        assert_eq!(report(object)["float_weights_sha256"], float.fingerprint());
        let metrics: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.join("float.metrics.json")).unwrap())
                .unwrap();
        assert_eq!(metrics["weights_sha256"], float.fingerprint());
    }
}

#[test]
fn the_report_is_current_with_the_json_files() {
    let tmp = tempfile::tempdir().unwrap();
    for object in OBJECTS {
        let d = tmp.path().join(object);
        std::fs::create_dir(&d).unwrap();
        std::fs::copy(
            root().join("weights").join(object).join("report.json"),
            d.join("report.json"),
        )
        .unwrap();
    }
    ok(&["weights", "report", "--out", s(tmp.path())]);
    let fresh = std::fs::read_to_string(tmp.path().join("REPORT.md")).unwrap();
    let shipped = std::fs::read_to_string(root().join("weights/REPORT.md")).unwrap();
    assert_eq!(
        fresh, shipped,
        "weights/REPORT.md is stale: run `inhand weights report`"
    );
}

/// Margin between the reported test-split accuracy and a fresh set of 150 images, in points:
/// the spread of the int8 accuracy over fresh sets measured when the weights were built (see
/// weights/README.md) is well inside it.
const FRESH_MARGIN: f64 = 2.0;

#[test]
fn packages_reach_the_reported_accuracy_on_a_fresh_test_set() {
    for object in OBJECTS {
        let tmp = tempfile::tempdir().unwrap();
        let data = tmp.path().join("fresh");
        ok(&[
            "dataset",
            "--object",
            object,
            "--count",
            "150",
            "--seed",
            "424242",
            "--split",
            "1",
            "--out",
            s(&data),
        ]);
        let pkg = root()
            .join("weights")
            .join(object)
            .join(format!("{object}.inhand"));
        let e: serde_json::Value = serde_json::from_str(&ok(&[
            "evaluate",
            "--model",
            s(&pkg),
            "--data",
            s(&data.join("train")),
            "--json",
        ]))
        .unwrap();
        let fresh = e["pixel_accuracy"].as_f64().unwrap();
        let reported = report(object)["test_int8"]["pixel_accuracy"]
            .as_f64()
            .unwrap();
        assert!(
            fresh >= reported - FRESH_MARGIN,
            "{object}: int8 accuracy {fresh:.2} % on a fresh set, reported {reported:.2} %"
        );
    }
}
