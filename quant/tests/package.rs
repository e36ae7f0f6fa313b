//! The package file: round trip, and verification of everything a reader relies on.

use std::collections::HashMap;
use std::path::Path;

use quant::image::Sample;
use quant::network::Shape;
use quant::package::{MANIFEST_KEY, Package};
use quant::quantize::{QuantizeOptions, quantize};
use quant::{QuantError, Tensor3};
use safetensors::Dtype;

mod common;

fn package() -> Package {
    let w = common::random_weights(0x9e37_79b9_7f4a_7c15, |_| 0.4, 0.05);
    let image = Tensor3::from_vec(
        Shape::new(3, 72, 88),
        (0..3 * 72 * 88).map(|i| (i * 7 % 251) as u8).collect(),
    )
    .unwrap();
    let set = [Sample {
        path: "a.png".into(),
        image,
        mask: None,
    }];
    let (q, report) = quantize(
        &w,
        &set,
        QuantizeOptions {
            threshold: 0,
            refine: false,
        },
        &(),
    )
    .expect("quantizes");
    Package::new("test", q, w.fingerprint(), report)
}

fn write_raw(
    stream: &[u8],
    shape: Vec<usize>,
    dtype: Dtype,
    manifest: Option<String>,
    extra: bool,
) -> Vec<u8> {
    let mut tensors = vec![(
        "stream".to_string(),
        safetensors::tensor::TensorView::new(dtype, shape, stream).expect("view"),
    )];
    let extra_data = [0u8; 4];
    if extra {
        tensors.push((
            "other".into(),
            safetensors::tensor::TensorView::new(Dtype::U8, vec![4], &extra_data).expect("view"),
        ));
    }
    let meta = manifest.map(|m| HashMap::from([(MANIFEST_KEY.to_string(), m)]));
    safetensors::serialize(tensors, meta).expect("serialize")
}

fn err(bytes: &[u8]) -> String {
    let e = Package::from_bytes(Path::new("p.inhand"), bytes).expect_err("must be refused");
    assert!(
        matches!(e, QuantError::Package { .. } | QuantError::Corrupt { .. }),
        "{e:?}"
    );
    let msg = e.to_string();
    assert!(msg.starts_with("p.inhand:"), "{msg}");
    msg
}

#[test]
fn round_trip_is_exact() {
    let p = package();
    let bytes = p.to_bytes();
    let back = Package::from_bytes(Path::new("p.inhand"), &bytes).expect("reads back");
    assert_eq!(back, p);
    assert_eq!(back.to_bytes(), bytes);
    assert_eq!(p.stream().to_bytes().len(), 4816);
}

/// The error for a well-formed `[43, 112]` U8 stream with this manifest text.
fn refused(stream: &[u8], manifest: &str) -> String {
    err(&write_raw(
        stream,
        vec![43, 112],
        Dtype::U8,
        Some(manifest.to_string()),
        false,
    ))
}

#[test]
fn verification_catches_every_inconsistency() {
    let p = package();
    let manifest = serde_json::to_string(&p.manifest).expect("json");
    let stream = p.stream().to_bytes();

    let m = err(&write_raw(
        &stream,
        vec![4816],
        Dtype::U8,
        Some(manifest.clone()),
        false,
    ));
    assert!(m.contains("[43, 112]"), "{m}");
    let m = err(&write_raw(
        &stream,
        vec![43, 112],
        Dtype::I8,
        Some(manifest.clone()),
        false,
    ));
    assert!(m.contains("I8"), "{m}");
    let m = err(&write_raw(&stream, vec![43, 112], Dtype::U8, None, false));
    assert!(m.contains("inhand.manifest"), "{m}");
    let m = err(&write_raw(
        &stream,
        vec![43, 112],
        Dtype::U8,
        Some(manifest.clone()),
        true,
    ));
    assert!(m.contains("other"), "{m}");
    let m = refused(&stream, "{not json");
    assert!(m.contains("manifest JSON"), "{m}");

    // A non-zero weight for input feature 5 of conv1 (Cin = 3), record 2.
    let mut bad = stream.clone();
    bad[2 * 112 + 5 * 9] = 1;
    let m = refused(&bad, &manifest);
    assert!(
        m.contains("record 2") && m.contains("conv1") && m.contains("input feature 5"),
        "{m}"
    );

    // A record's out_shift that disagrees with the manifest (record 13 = conv2 feature 1).
    let mut bad = stream.clone();
    bad[13 * 112 + 111] ^= 1;
    let m = refused(&bad, &manifest);
    assert!(
        m.contains("record 13") && m.contains("conv2 feature 1"),
        "{m}"
    );

    // A manifest whose formats do not chain.
    let mut man = p.manifest.clone();
    man.layers[2].format.f_in += 1;
    man.layers[2].bias_shift += 1;
    man.layers[2].out_shift += 1;
    let m = refused(&stream, &serde_json::to_string(&man).expect("json"));
    assert!(m.contains("conv3"), "{m}");

    // Another format version.
    let mut man = p.manifest.clone();
    man.format_version = 99;
    let m = refused(&stream, &serde_json::to_string(&man).expect("json"));
    assert!(m.contains("format_version 99"), "{m}");

    // Truncation anywhere.
    let bytes = p.to_bytes();
    for cut in [0, 7, 8, 100, bytes.len() - 1] {
        err(&bytes[..cut]);
    }
}

/// The manifest JSON with `field: 1` added to the object at `pointer` (a JSON pointer).
fn with_unknown_field(p: &Package, pointer: &str, field: &str) -> String {
    let mut v = serde_json::to_value(&p.manifest).expect("json");
    v.pointer_mut(pointer)
        .and_then(|o| o.as_object_mut())
        .unwrap_or_else(|| panic!("no object at {pointer}"))
        .insert(field.into(), 1.into());
    serde_json::to_string(&v).expect("json")
}

#[test]
fn unknown_manifest_fields_are_refused() {
    let p = package();
    let stream = p.stream().to_bytes();
    for (pointer, field) in [
        ("", "extra"),
        ("/layers/2", "f_extra"),
        ("/calibration", "notes"),
        ("/calibration/fixed", "f1"),
        ("/calibration/layers/4", "comment"),
        ("/calibration/layers/0/format", "f_acc"),
    ] {
        let m = refused(&stream, &with_unknown_field(&p, pointer, field));
        assert!(
            m.contains("manifest JSON") && m.contains(&format!("unknown field `{field}`")),
            "{pointer}: {m}"
        );
    }
}

#[test]
fn the_calibration_report_must_agree_with_the_layers() {
    let p = package();
    let stream = p.stream().to_bytes();
    let check = |edit: &dyn Fn(&mut quant::package::Manifest), needle: &str| {
        let mut man = p.manifest.clone();
        edit(&mut man);
        let m = refused(&stream, &serde_json::to_string(&man).expect("json"));
        assert!(m.contains(needle), "{needle}: {m}");
    };
    check(
        &|m| {
            m.calibration.layers.pop();
        },
        "calibration report lists 4 layers, the manifest 5",
    );
    check(
        &|m| m.calibration.layers.swap(1, 2),
        "calibration report layer 1 is `conv3`, the manifest's is `conv2`",
    );
    check(
        &|m| m.calibration.layers[3].format.f_out += 1,
        "calibration report gives conv4 formats",
    );
    check(
        &|m| m.calibration.layers[0].out_shift += 1,
        "calibration report gives conv1 formats",
    );
    check(
        &|m| {
            m.calibration.refinement.push(quant::quantize::RefineStep {
                layer: "conv9".into(),
                tensor: "f_w".into(),
                from: 1,
                to: 2,
                pixel_accuracy: 0.5,
            })
        },
        "refinement step 0 changes `f_w` of `conv9`",
    );
    check(
        &|m| m.calibration.fixed.iou = 1.5,
        "calibration report fixed.iou is 1.5, expected a fraction in 0..=1",
    );
    // A long name taken from the file is cut in the message.
    check(
        &|m| m.calibration.layers[0].name = "x".repeat(10_000),
        "xxx...`, the manifest's is `conv1`",
    );
    let mut man = p.manifest.clone();
    man.network = "n".repeat(100_000);
    let m = refused(&stream, &serde_json::to_string(&man).expect("json"));
    assert!(m.len() < 300, "{} bytes: {}", m.len(), &m[..300]);
}
