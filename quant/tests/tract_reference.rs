//! The ONNX graph `quant::import::onnx::export` writes, run by an independent runtime
//! (tract-onnx), computes the same network as the float32 reference `quant::float::infer`:
//! every layer within 1e-4 absolute on random weights and images. This ties the exporter, the
//! importer's reading of the graph and the reference to one another, and checks the table of
//! exact Resize coordinate modes the importer accepts against tract's implementation of Resize.

use onnx_ir::{Message, ModelProto, ValueInfoProto};
use quant::float::{FloatWeights, infer};
use quant::import::onnx::{ExportOptions, export};
use quant::network::Network;
use quant::tensor::Tensor3;
use tract_onnx::prelude::*;

mod common;

use common::{he_weights, random_image};

/// Largest absolute difference allowed between tract and the reference.
const TOLERANCE: f32 = 1e-4;

/// The name of every layer's output in the exported graph (logit map last).
fn layer_outputs(sigmoid: bool) -> Vec<String> {
    let net = Network::inhand();
    let mut names: Vec<String> = net
        .layers()
        .iter()
        .map(|l| match l.kind {
            quant::LayerKind::Conv { relu: true, .. } => format!("/{}/Relu_output_0", l.name),
            quant::LayerKind::Conv { relu: false, .. } => "logits".to_owned(),
            quant::LayerKind::MaxPool => format!("/{}/MaxPool_output_0", l.name),
            quant::LayerKind::Upsample => format!("/{}/Resize_output_0", l.name),
        })
        .collect();
    if sigmoid {
        *names.last_mut().expect("nine layers") = "/conv5/Conv_output_0".to_owned();
    }
    names
}

/// Export, then expose every layer's output as a graph output so tract returns them all.
fn model_with_all_outputs(weights: &FloatWeights, options: &ExportOptions) -> Vec<u8> {
    let mut model = ModelProto::parse_from_bytes(&export(weights, options)).expect("valid");
    let graph = model.graph.as_mut().expect("graph");
    let net = Network::inhand();
    graph.output.clear();
    for (name, layer) in layer_outputs(options.sigmoid).iter().zip(net.layers()) {
        let mut v = ValueInfoProto::new();
        v.name = name.clone();
        let tt = v.type_.mut_or_insert_default().mut_tensor_type();
        tt.elem_type = 1;
        let shape = tt.shape.mut_or_insert_default();
        for d in [1, layer.output.c, layer.output.h, layer.output.w] {
            shape.dim.push(Default::default());
            shape
                .dim
                .last_mut()
                .expect("pushed")
                .set_dim_value(d as i64);
        }
        graph.output.push(v);
    }
    model.write_to_bytes().expect("serialize")
}

type Runnable = std::sync::Arc<TypedRunnableModel>;

fn load(bytes: &[u8]) -> Runnable {
    tract_onnx::onnx()
        .model_for_read(&mut &bytes[..])
        .expect("tract reads the exported graph")
        .into_optimized()
        .expect("tract optimizes it")
        .into_runnable()
        .expect("tract plans it")
}

/// Run tract on an image (input = pixel / 256, NCHW); returns every output flattened.
fn run(model: &Runnable, image: &Tensor3<u8>) -> Vec<Vec<f32>> {
    let s = image.shape();
    let data: Vec<f32> = image.data().iter().map(|&p| p as f32 / 256.0).collect();
    let input = Tensor::from_shape(&[1, s.c, s.h, s.w], &data).expect("input tensor");
    model
        .run(tvec!(input.into()))
        .expect("tract runs")
        .iter()
        .map(|t| {
            t.to_plain_array_view::<f32>()
                .expect("f32 output")
                .iter()
                .copied()
                .collect()
        })
        .collect()
}

fn max_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

#[test]
fn tract_matches_float_reference_every_layer() {
    let net = Network::inhand();
    let mut worst = 0.0f32;
    for seed in 1..=2u64 {
        let weights = he_weights(0x9e37_79b9_7f4a_7c15 ^ seed);
        let model = load(&model_with_all_outputs(&weights, &ExportOptions::default()));
        for img in 0..2u64 {
            let image = random_image(seed * 1000 + img + 1);
            let reference = infer(&weights, &image).unwrap();
            let outputs = run(&model, &image);
            assert_eq!(outputs.len(), 9);
            for ((layer, ours), theirs) in net.layers().iter().zip(&reference.layers).zip(&outputs)
            {
                let d = max_diff(ours.data(), theirs);
                assert!(
                    d <= TOLERANCE,
                    "seed {seed} image {img} layer {}: max |tract - reference| = {d:e}",
                    layer.name
                );
                worst = worst.max(d);
            }
            let logits = reference.logits().data();
            assert!(
                logits.iter().any(|&v| v > 0.0) && logits.iter().any(|&v| v < 0.0),
                "the test weights should give a mixed mask"
            );
        }
    }
    println!("max |tract - float reference| over all layers: {worst:e}");
}

#[test]
fn tract_logits_for_graph_outputs_as_exported() {
    // The plain export (logit output, opset 13, Constant-node scales) run as it is.
    let weights = he_weights(77);
    let options = ExportOptions {
        opset: 13,
        scales: quant::import::onnx::ConstantStorage::ConstantNode,
        ..ExportOptions::default()
    };
    let model = load(&export(&weights, &options));
    let image = random_image(5);
    let outputs = run(&model, &image);
    assert_eq!(outputs.len(), 1);
    let d = max_diff(
        infer(&weights, &image).unwrap().logits().data(),
        &outputs[0],
    );
    println!("max |tract - float reference| on the logits: {d:e}");
    assert!(d <= TOLERANCE, "{d:e}");
    // With the Sigmoid the output is the probability of the logit.
    let options = ExportOptions {
        sigmoid: true,
        ..options
    };
    let model = load(&export(&weights, &options));
    let probability = &run(&model, &image)[0];
    let expected: Vec<f32> = infer(&weights, &image)
        .unwrap()
        .logits()
        .data()
        .iter()
        .map(|&v| 1.0 / (1.0 + (-v).exp()))
        .collect();
    assert!(max_diff(&expected, probability) <= TOLERANCE);
}

/// The pairs of Resize `coordinate_transformation_mode` and `nearest_mode` the importer accepts
/// are exactly nearest x2 in tract too; two it refuses are not.
#[test]
fn accepted_resize_modes_are_exact_nearest_in_tract() {
    let weights = he_weights(4242);
    let image = random_image(99);
    let reference = infer(&weights, &image).unwrap();
    let accepted = [
        (13, "asymmetric", "floor"),
        (13, "asymmetric", "round_prefer_floor"),
        (13, "half_pixel", "round_prefer_floor"),
        (13, "half_pixel", "round_prefer_ceil"),
        (13, "pytorch_half_pixel", "round_prefer_floor"),
        (13, "align_corners", "round_prefer_floor"),
        (13, "align_corners", "round_prefer_ceil"),
        (11, "tf_half_pixel_for_nn", "floor"),
    ];
    let refused = [
        (13, "asymmetric", "ceil"),
        (13, "asymmetric", "round_prefer_ceil"),
        (13, "half_pixel", "floor"),
        (13, "half_pixel", "ceil"),
        (13, "align_corners", "floor"),
        (11, "tf_half_pixel_for_nn", "round_prefer_floor"),
    ];
    for (opset, ctm, nearest) in accepted.into_iter().chain(refused) {
        let options = ExportOptions {
            opset,
            coordinate_transformation_mode: ctm,
            nearest_mode: nearest,
            ..ExportOptions::default()
        };
        let bytes = model_with_all_outputs(&weights, &options);
        let outputs = run(&load(&bytes), &image);
        // Layer 6 (up2) is the output of the second Resize.
        let d = max_diff(reference.layers[6].data(), &outputs[6]);
        let exact_in_tract = d <= TOLERANCE;
        let plain = export(&weights, &options);
        let imported = quant::import::onnx::from_bytes(std::path::Path::new("m.onnx"), &plain);
        assert_eq!(
            exact_in_tract,
            imported.is_ok(),
            "{ctm} + {nearest}: tract difference {d:e}, importer {imported:?}"
        );
    }
}

/// Graphs with Identity and inference-mode Dropout nodes before, between and after every
/// layer (and after the Sigmoid): tract runs them as the identity, the importer reads the same
/// weights from them, and tract's output equals the float reference.
#[test]
fn no_op_graphs_run_in_tract_as_the_reference() {
    use quant::import::onnx::NoOp;
    let weights = he_weights(777);
    let image = random_image(31);
    let reference = infer(&weights, &image).unwrap();
    let lists: [&'static [NoOp]; 3] = [
        &[NoOp::Identity],
        &[NoOp::Dropout, NoOp::Identity],
        &[NoOp::DropoutWithMask, NoOp::Dropout],
    ];
    for opset in [11, 13, 17] {
        for no_ops in lists {
            for sigmoid in [false, true] {
                let options = ExportOptions {
                    opset,
                    no_ops,
                    sigmoid,
                    ..ExportOptions::default()
                };
                let bytes = export(&weights, &options);
                let imported =
                    quant::import::onnx::from_bytes(std::path::Path::new("m.onnx"), &bytes)
                        .unwrap_or_else(|e| panic!("opset {opset} {no_ops:?}: {e}"));
                assert_eq!(imported, weights);
                let out = &run(&load(&bytes), &image)[0];
                let want: Vec<f32> = if sigmoid {
                    reference
                        .logits()
                        .data()
                        .iter()
                        .map(|&v| 1.0 / (1.0 + (-v).exp()))
                        .collect()
                } else {
                    reference.logits().data().to_vec()
                };
                let d = max_diff(&want, out);
                assert!(
                    d <= TOLERANCE,
                    "opset {opset} {no_ops:?} sigmoid {sigmoid}: {d:e}"
                );
            }
        }
    }
}
