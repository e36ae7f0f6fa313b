//! The same weights through safetensors, NumPy `.npz` and ONNX give byte-identical packages.

use quant::Tensor3;

mod common;
use quant::float::FloatWeights;
use quant::image::Sample;
use quant::import::onnx::{ExportOptions, UpsampleOp};
use quant::network::Shape;
use quant::package::Package;
use quant::quantize::{QuantizeOptions, quantize};

fn weights() -> FloatWeights {
    common::random_weights(0x0123_4567_89ab_cdef, |_| 0.35, 0.05)
}

#[test]
fn three_formats_give_identical_packages() {
    let w = weights();
    let dir = tempfile::tempdir().expect("tempdir");
    let st = dir.path().join("w.safetensors");
    let npz = dir.path().join("w.npz");
    let onnx = dir.path().join("w.onnx");
    let onnx_upsample = dir.path().join("w_upsample.onnx");
    quant::import::safetensors::save(&st, &w).expect("safetensors");
    quant::import::npz::save(&npz, &w).expect("npz");
    std::fs::write(
        &onnx,
        quant::import::onnx::export(&w, &ExportOptions::default()),
    )
    .expect("onnx");
    let old = ExportOptions {
        opset: 11,
        upsample: UpsampleOp::Upsample,
        ..ExportOptions::default()
    };
    std::fs::write(&onnx_upsample, quant::import::onnx::export(&w, &old)).expect("onnx");

    let image = Tensor3::from_vec(
        Shape::new(3, 72, 88),
        (0..3 * 72 * 88).map(|i| (i * 31 % 256) as u8).collect(),
    )
    .unwrap();
    let set = [Sample {
        path: "a.png".into(),
        image,
        mask: None,
    }];
    let packages: Vec<Vec<u8>> = [&st, &npz, &onnx, &onnx_upsample]
        .iter()
        .map(|p| {
            let loaded = quant::import::load(p).expect("imports");
            assert_eq!(loaded, w, "{}", p.display());
            let (q, report) =
                quantize(&loaded, &set, QuantizeOptions::default(), &()).expect("quantizes");
            Package::new("same", q, loaded.fingerprint(), report).to_bytes()
        })
        .collect();
    for (i, p) in packages.iter().enumerate().skip(1) {
        assert!(
            p == &packages[0],
            "package {i} differs from the safetensors one"
        );
    }
}
