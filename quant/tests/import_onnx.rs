//! The ONNX importer: every graph shape `export` writes (opsets 11-18, Resize / Upsample, raw or
//! typed data, initializers or Constant nodes, with or without Sigmoid) reads back to the same
//! weights, the weights are found by topology rather than by name, and graphs that compute
//! anything else are refused with an error naming the node.

use std::path::Path;

use onnx_ir::{AttributeProto, AttributeType, Message, ModelProto, NodeProto, TensorProto};
use proptest::prelude::*;
use quant::QuantError;
use quant::float::FloatWeights;
use quant::import::onnx::{
    ConstantStorage, ExportOptions, NoOp, TensorEncoding, UpsampleOp, export, from_bytes,
};

mod common;

use common::uniform_weights;

const PATH: &str = "weights.onnx";

fn load(bytes: &[u8]) -> quant::Result<FloatWeights> {
    from_bytes(Path::new(PATH), bytes)
}

fn model(weights: &FloatWeights, options: &ExportOptions) -> ModelProto {
    ModelProto::parse_from_bytes(&export(weights, options)).expect("export writes valid protobuf")
}

fn load_model(m: &ModelProto) -> quant::Result<FloatWeights> {
    load(&m.write_to_bytes().expect("serialize"))
}

fn graph(m: &mut ModelProto) -> &mut onnx_ir::GraphProto {
    m.graph.as_mut().expect("graph")
}

fn node_mut<'a>(m: &'a mut ModelProto, name: &str) -> &'a mut NodeProto {
    graph(m)
        .node
        .iter_mut()
        .find(|n| n.name == name)
        .unwrap_or_else(|| panic!("no node {name}"))
}

fn set_ints(node: &mut NodeProto, name: &str, v: &[i64]) {
    node.attribute.retain(|a| a.name != name);
    let mut a = AttributeProto::new();
    a.name = name.into();
    a.type_ = AttributeType::INTS.into();
    a.ints = v.to_vec();
    node.attribute.push(a);
}

fn set_int(node: &mut NodeProto, name: &str, v: i64) {
    node.attribute.retain(|a| a.name != name);
    let mut a = AttributeProto::new();
    a.name = name.into();
    a.type_ = AttributeType::INT.into();
    a.i = v;
    node.attribute.push(a);
}

fn set_string(node: &mut NodeProto, name: &str, v: &str) {
    node.attribute.retain(|a| a.name != name);
    let mut a = AttributeProto::new();
    a.name = name.into();
    a.type_ = AttributeType::STRING.into();
    a.s = v.as_bytes().to_vec().into();
    node.attribute.push(a);
}

fn float_init(name: &str, dims: &[i64], data: &[f32]) -> TensorProto {
    let mut t = TensorProto::new();
    t.name = name.into();
    t.data_type = 1;
    t.dims = dims.to_vec();
    t.float_data = data.to_vec();
    t
}

/// Insert `node` before the node named `before` and reroute `value` (consumed by `before`) to
/// the new node's output.
fn insert_before(m: &mut ModelProto, before: &str, mut node: NodeProto) {
    let g = graph(m);
    let at = g.node.iter().position(|n| n.name == before).expect("node");
    let value = g.node[at].input[0].clone();
    node.input.insert(0, value);
    let out = format!("{}_out", node.name);
    node.output = vec![out.clone()];
    g.node[at].input[0] = out;
    g.node.insert(at, node);
}

fn new_node(name: &str, op: &str, extra_inputs: &[&str]) -> NodeProto {
    let mut n = NodeProto::new();
    n.name = name.into();
    n.op_type = op.into();
    n.input = extra_inputs.iter().map(|s| s.to_string()).collect();
    n
}

/// Assert an OnnxNode error naming `node` (with op `op`) whose detail mentions `needle`.
#[track_caller]
fn assert_node_error(r: quant::Result<FloatWeights>, node: &str, op: &str, needle: &str) {
    match r {
        Err(e @ QuantError::OnnxNode { .. }) => {
            let msg = e.to_string();
            let QuantError::OnnxNode {
                node: n,
                op: o,
                detail,
                path,
            } = e
            else {
                unreachable!()
            };
            assert_eq!(n, node, "{msg}");
            assert_eq!(o, op, "{msg}");
            assert_eq!(path, Path::new(PATH));
            assert!(msg.contains(node), "{msg}");
            assert!(detail.contains(needle), "`{needle}` not in: {msg}");
        }
        other => panic!("expected an OnnxNode error for {node}, got {other:?}"),
    }
}

#[track_caller]
fn assert_graph_error(r: quant::Result<FloatWeights>, needle: &str) {
    match r {
        Err(QuantError::OnnxGraph { detail, .. }) => {
            assert!(detail.contains(needle), "`{needle}` not in: {detail}")
        }
        other => panic!("expected an OnnxGraph error, got {other:?}"),
    }
}

#[test]
fn every_export_variant_reads_back_the_same_weights() {
    let weights = uniform_weights(1);
    let fp = weights.fingerprint();
    let mut count = 0;
    for opset in [11, 13, 17, 18] {
        for upsample in [
            UpsampleOp::Resize,
            UpsampleOp::Upsample,
            UpsampleOp::UpsampleAttribute,
        ] {
            for encoding in [TensorEncoding::RawData, TensorEncoding::Typed] {
                for sigmoid in [false, true] {
                    for weights_in in [ConstantStorage::Initializer, ConstantStorage::ConstantNode]
                    {
                        for scales in [ConstantStorage::Initializer, ConstantStorage::ConstantNode]
                        {
                            for resize_sizes in [false, true] {
                                if resize_sizes && upsample != UpsampleOp::Resize {
                                    continue;
                                }
                                let options = ExportOptions {
                                    opset,
                                    upsample,
                                    encoding,
                                    sigmoid,
                                    weights: weights_in,
                                    scales,
                                    resize_sizes,
                                    ..ExportOptions::default()
                                };
                                let back = load(&export(&weights, &options))
                                    .unwrap_or_else(|e| panic!("{options:?}: {e}"));
                                assert_eq!(back, weights, "{options:?}");
                                assert_eq!(back.fingerprint(), fp);
                                count += 1;
                            }
                        }
                    }
                }
            }
        }
    }
    assert_eq!(count, 4 * 2 * 2 * 2 * 2 * 4);
}

#[test]
fn export_is_deterministic_and_matches_other_formats() {
    let weights = uniform_weights(2);
    let options = ExportOptions::default();
    assert_eq!(export(&weights, &options), export(&weights, &options));
    let st = quant::import::safetensors::from_bytes(
        Path::new("w.safetensors"),
        &quant::import::safetensors::to_bytes(&weights),
    )
    .unwrap();
    assert_eq!(
        load(&export(&weights, &options)).unwrap().fingerprint(),
        st.fingerprint()
    );
}

#[test]
fn weights_are_found_by_topology_not_by_name() {
    let weights = uniform_weights(3);
    let mut m = model(&weights, &ExportOptions::default());
    // Rename the initializers the way torch does for unnamed parameters, give conv1's weight
    // the name of conv5's, and reverse the initializer order.
    let g = graph(&mut m);
    let renames: Vec<(String, String)> = g
        .initializer
        .iter()
        .enumerate()
        .map(|(i, t)| {
            let new = match t.name.as_str() {
                "conv1.weight" => "conv5.weight".to_owned(),
                "conv5.weight" => "conv1.weight".to_owned(),
                _ => format!("onnx::Conv_{}", 100 + i),
            };
            (t.name.clone(), new)
        })
        .collect();
    for t in &mut g.initializer {
        t.name = renames
            .iter()
            .find(|(o, _)| *o == t.name)
            .unwrap()
            .1
            .clone();
    }
    for n in &mut g.node {
        for input in &mut n.input {
            if let Some((_, new)) = renames.iter().find(|(o, _)| o == input) {
                *input = new.clone();
            }
        }
    }
    g.initializer.reverse();
    // Old exports (keep_initializers_as_inputs) also list every initializer as a graph input.
    let extra: Vec<_> = g
        .initializer
        .iter()
        .map(|t| {
            let mut v = onnx_ir::ValueInfoProto::new();
            v.name = t.name.clone();
            v
        })
        .collect();
    g.input.extend(extra);
    assert_eq!(load_model(&m).unwrap(), weights);
}

#[test]
fn conv_without_bias_reads_as_zero_bias() {
    let weights = uniform_weights(4);
    let mut m = model(&weights, &ExportOptions::default());
    node_mut(&mut m, "/conv3/Conv").input.truncate(2);
    // An empty optional input name means the same.
    node_mut(&mut m, "/conv5/Conv").input[2] = String::new();
    let back = load_model(&m).unwrap();
    assert!(back.conv(2).bias.iter().all(|&b| b == 0.0));
    assert!(back.conv(4).bias.iter().all(|&b| b == 0.0));
    assert_eq!(back.conv(2).weight, weights.conv(2).weight);
    assert_eq!(back.conv(3), weights.conv(3));
}

#[test]
fn double_tensors_and_symbolic_batch_are_accepted() {
    let weights = uniform_weights(5);
    let mut m = model(&weights, &ExportOptions::default());
    let g = graph(&mut m);
    for (i, t) in g.initializer.iter_mut().enumerate() {
        let values: Vec<f64> = t
            .raw_data
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes(c.try_into().unwrap()) as f64)
            .collect();
        t.data_type = 11;
        if i % 2 == 0 {
            t.raw_data = values
                .iter()
                .flat_map(|v| v.to_le_bytes())
                .collect::<Vec<u8>>()
                .into();
        } else {
            t.raw_data = Default::default();
            t.double_data = values;
        }
    }
    let dim = &mut g.input[0]
        .type_
        .as_mut()
        .unwrap()
        .mut_tensor_type()
        .shape
        .as_mut()
        .unwrap()
        .dim[0];
    dim.set_dim_param("batch_size".into());
    assert_eq!(load_model(&m).unwrap(), weights);
}

#[test]
fn resize_variants_with_sizes_and_axes() {
    let weights = uniform_weights(6);
    // Opset 18 `axes` with two scales.
    let mut m = model(
        &weights,
        &ExportOptions {
            opset: 18,
            ..ExportOptions::default()
        },
    );
    let g = graph(&mut m);
    for t in &mut g.initializer {
        if t.name.ends_with(".scales") {
            *t = float_init(&t.name, &[2], &[2.0, 2.0]);
        }
    }
    for n in &mut g.node {
        if n.op_type == "Resize" {
            set_ints(n, "axes", &[-2, -1]);
        }
    }
    assert_eq!(load_model(&m).unwrap(), weights);
    // Without axes, two scales are the wrong length.
    for n in &mut graph(&mut m).node {
        n.attribute.retain(|a| a.name != "axes");
    }
    assert_node_error(load_model(&m), "/up1/Resize", "Resize", "expected [4]");

    // Sizes with keep_aspect_ratio_policy: over all four axes the common ratio is 1 (batch and
    // channels), so not_larger does not upsample at all and is refused; on the spatial axes
    // alone it is exactly 2.
    let options = ExportOptions {
        opset: 18,
        resize_sizes: true,
        ..ExportOptions::default()
    };
    let mut m = model(&weights, &options);
    set_string(
        node_mut(&mut m, "/up2/Resize"),
        "keep_aspect_ratio_policy",
        "not_larger",
    );
    assert_node_error(
        load_model(&m),
        "/up2/Resize",
        "Resize",
        "expected exactly twice",
    );
    let g = graph(&mut m);
    for t in &mut g.initializer {
        if t.name == "up2.sizes" {
            t.dims = vec![2];
            t.raw_data = [72i64, 88]
                .iter()
                .flat_map(|v| v.to_le_bytes())
                .collect::<Vec<u8>>()
                .into();
        }
    }
    set_ints(node_mut(&mut m, "/up2/Resize"), "axes", &[2, 3]);
    assert_eq!(load_model(&m).unwrap(), weights);

    // Sizes that are not twice the input.
    let mut m = model(&weights, &options);
    for t in &mut graph(&mut m).initializer {
        if t.name == "up1.sizes" {
            t.raw_data = [1i64, 12, 36, 45]
                .iter()
                .flat_map(|v| v.to_le_bytes())
                .collect::<Vec<u8>>()
                .into();
        }
    }
    assert_node_error(
        load_model(&m),
        "/up1/Resize",
        "Resize",
        "expected exactly twice",
    );
    // `axes` is not an attribute before opset 18.
    let mut m = model(&weights, &ExportOptions::default());
    set_ints(node_mut(&mut m, "/up1/Resize"), "axes", &[2, 3]);
    assert_node_error(
        load_model(&m),
        "/up1/Resize",
        "Resize",
        "`axes` is not supported on Resize in opset 17",
    );
}

#[test]
fn resize_coordinate_modes() {
    let weights = uniform_weights(7);
    let accepted = [
        (13, "asymmetric", "floor"),
        (13, "asymmetric", "round_prefer_floor"),
        (17, "half_pixel", "round_prefer_floor"),
        (17, "half_pixel", "round_prefer_ceil"),
        (18, "pytorch_half_pixel", "round_prefer_ceil"),
        (11, "align_corners", "round_prefer_floor"),
        (12, "tf_half_pixel_for_nn", "floor"),
    ];
    for (opset, ctm, nm) in accepted {
        let options = ExportOptions {
            opset,
            coordinate_transformation_mode: ctm,
            nearest_mode: nm,
            ..ExportOptions::default()
        };
        assert_eq!(
            load(&export(&weights, &options)).unwrap(),
            weights,
            "{ctm} {nm}"
        );
    }
    let refused = [
        (13, "asymmetric", "ceil", "does not replicate"),
        (13, "asymmetric", "round_prefer_ceil", "does not replicate"),
        (13, "half_pixel", "floor", "does not replicate"),
        (13, "align_corners", "ceil", "does not replicate"),
        (
            11,
            "tf_half_pixel_for_nn",
            "round_prefer_ceil",
            "does not replicate",
        ),
        (13, "tf_half_pixel_for_nn", "floor", "removed in opset 13"),
        (13, "tf_crop_and_resize", "floor", "roi"),
        (18, "half_pixel_symmetric", "floor", "opset 19"),
        (
            13,
            "sideways",
            "floor",
            "unknown coordinate_transformation_mode",
        ),
        (13, "asymmetric", "nearest_please", "unknown nearest_mode"),
    ];
    for (opset, ctm, nm, needle) in refused {
        let options = ExportOptions {
            opset,
            coordinate_transformation_mode: ctm,
            nearest_mode: nm,
            ..ExportOptions::default()
        };
        assert_node_error(
            load(&export(&weights, &options)),
            "/up1/Resize",
            "Resize",
            needle,
        );
    }
    // Defaults when the attributes are absent: half_pixel + round_prefer_floor, exact.
    let mut m = model(&weights, &ExportOptions::default());
    for n in &mut graph(&mut m).node {
        n.attribute
            .retain(|a| a.name != "coordinate_transformation_mode" && a.name != "nearest_mode");
    }
    assert_eq!(load_model(&m).unwrap(), weights);
}

#[test]
fn unsupported_operators_are_named() {
    let weights = uniform_weights(8);
    let base = model(&weights, &ExportOptions::default());

    let mut m = base.clone();
    graph(&mut m)
        .initializer
        .push(float_init("one", &[1], &[1.0]));
    insert_before(
        &mut m,
        "/conv2/Conv",
        new_node("/extra/Add", "Add", &["one"]),
    );
    assert_node_error(load_model(&m), "/extra/Add", "Add", "needs Conv (conv2)");

    let mut m = base.clone();
    for (n, v) in [("bn.s", 1.0), ("bn.b", 0.0), ("bn.m", 0.0), ("bn.v", 1.0)] {
        graph(&mut m)
            .initializer
            .push(float_init(n, &[12], &[v; 12]));
    }
    insert_before(
        &mut m,
        "/conv2/Relu",
        new_node(
            "/bn2/BatchNormalization",
            "BatchNormalization",
            &["bn.s", "bn.b", "bn.m", "bn.v"],
        ),
    );
    assert_node_error(
        load_model(&m),
        "/bn2/BatchNormalization",
        "BatchNormalization",
        "needs Relu (conv2's ReLU)",
    );

    // An unnamed node is labelled by its index and operator.
    let mut m = base.clone();
    insert_before(&mut m, "/pool1/MaxPool", new_node("", "Neg", &[]));
    let index = graph(&mut m)
        .node
        .iter()
        .position(|n| n.op_type == "Neg")
        .unwrap();
    assert_node_error(
        load_model(&m),
        &format!("#{index} Neg"),
        "Neg",
        "needs MaxPool (pool1)",
    );

    // Something after the logit.
    let mut m = base.clone();
    let g = graph(&mut m);
    let mut tanh = new_node("/Tanh", "Tanh", &["logits"]);
    tanh.output = vec!["t".into()];
    g.node.push(tanh);
    g.output[0].name = "t".into();
    assert_node_error(load_model(&m), "/Tanh", "Tanh", "ends the network");

    // A dangling node off the chain.
    let mut m = base.clone();
    let mut stray = new_node("/stray/Relu", "Relu", &["conv1.bias"]);
    stray.output = vec!["stray".into()];
    graph(&mut m).node.push(stray);
    assert_node_error(
        load_model(&m),
        "/stray/Relu",
        "Relu",
        "not part of the network",
    );

    // A branch: the first ReLU's output feeds two nodes.
    let mut m = base.clone();
    let mut branch = new_node("/branch/Relu", "Relu", &["/conv1/Relu_output_0"]);
    branch.output = vec!["b".into()];
    graph(&mut m).node.push(branch);
    assert_graph_error(load_model(&m), "feeds 2 nodes");

    // A node of another domain.
    let mut m = base.clone();
    node_mut(&mut m, "/conv4/Relu").domain = "com.microsoft".into();
    assert_node_error(
        load_model(&m),
        "/conv4/Relu",
        "Relu",
        "domain `com.microsoft`",
    );
}

#[test]
fn conv_attributes_are_checked() {
    let weights = uniform_weights(9);
    let base = model(&weights, &ExportOptions::default());
    type Change = Box<dyn Fn(&mut NodeProto)>;
    let cases: [(&str, Change, &str); 8] = [
        (
            "/conv2/Conv",
            Box::new(|n| set_ints(n, "pads", &[0, 0, 0, 0])),
            "pads [0, 0, 0, 0]",
        ),
        (
            "/conv2/Conv",
            Box::new(|n| n.attribute.retain(|a| a.name != "pads")),
            "no `pads`",
        ),
        (
            "/conv1/Conv",
            Box::new(|n| set_ints(n, "strides", &[2, 2])),
            "strides",
        ),
        (
            "/conv3/Conv",
            Box::new(|n| set_int(n, "group", 2)),
            "group 2",
        ),
        (
            "/conv4/Conv",
            Box::new(|n| set_ints(n, "dilations", &[2, 2])),
            "dilations",
        ),
        (
            "/conv5/Conv",
            Box::new(|n| {
                n.attribute.retain(|a| a.name != "pads");
                set_string(n, "auto_pad", "SAME_UPPER")
            }),
            "auto_pad `SAME_UPPER`",
        ),
        (
            "/conv1/Conv",
            Box::new(|n| set_ints(n, "kernel_shape", &[5, 5])),
            "kernel_shape",
        ),
        (
            "/conv1/Conv",
            Box::new(|n| set_int(n, "pads", 1)),
            "has type INT",
        ),
    ];
    for (name, change, needle) in cases {
        let mut m = base.clone();
        change(node_mut(&mut m, name));
        assert_node_error(load_model(&m), name, "Conv", needle);
    }
}

#[test]
fn pool_and_upsample_attributes_are_checked() {
    let weights = uniform_weights(10);
    let base = model(&weights, &ExportOptions::default());
    let mut m = base.clone();
    let n = node_mut(&mut m, "/pool1/MaxPool");
    set_ints(n, "kernel_shape", &[3, 3]);
    assert_node_error(
        load_model(&m),
        "/pool1/MaxPool",
        "MaxPool",
        "kernel_shape [3, 3]",
    );
    let mut m = base.clone();
    node_mut(&mut m, "/pool2/MaxPool")
        .attribute
        .retain(|a| a.name != "strides");
    assert_node_error(load_model(&m), "/pool2/MaxPool", "MaxPool", "no `strides`");
    let mut m = base.clone();
    set_ints(node_mut(&mut m, "/pool2/MaxPool"), "pads", &[1, 1, 1, 1]);
    assert_node_error(load_model(&m), "/pool2/MaxPool", "MaxPool", "pads");
    let mut m = base.clone();
    set_int(node_mut(&mut m, "/pool1/MaxPool"), "ceil_mode", 1);
    assert_node_error(load_model(&m), "/pool1/MaxPool", "MaxPool", "ceil_mode 1");
    let mut m = base.clone();
    node_mut(&mut m, "/pool1/MaxPool")
        .output
        .push("indices".into());
    assert_node_error(load_model(&m), "/pool1/MaxPool", "MaxPool", "outputs");

    let mut m = base.clone();
    set_string(node_mut(&mut m, "/up2/Resize"), "mode", "linear");
    assert_node_error(load_model(&m), "/up2/Resize", "Resize", "mode `linear`");
    let mut m = base.clone();
    for t in &mut graph(&mut m).initializer {
        if t.name == "up1.scales" {
            *t = float_init("up1.scales", &[4], &[1.0, 1.0, 3.0, 3.0]);
        }
    }
    assert_node_error(
        load_model(&m),
        "/up1/Resize",
        "Resize",
        "[1.0, 1.0, 3.0, 3.0]",
    );
    // Scales computed at run time instead of a constant.
    let mut m = base.clone();
    let mut computed = new_node("/scales/Identity", "Identity", &["up1.scales"]);
    computed.output = vec!["computed_scales".into()];
    graph(&mut m).node.push(computed);
    node_mut(&mut m, "/up1/Resize").input[2] = "computed_scales".into();
    assert_node_error(
        load_model(&m),
        "/up1/Resize",
        "Resize",
        "`computed_scales` is neither an initializer",
    );

    let up = ExportOptions {
        upsample: UpsampleOp::UpsampleAttribute,
        ..ExportOptions::default()
    };
    let mut m = model(&weights, &up);
    set_string(node_mut(&mut m, "/up1/Upsample"), "mode", "bilinear");
    assert_node_error(
        load_model(&m),
        "/up1/Upsample",
        "Upsample",
        "mode `bilinear`",
    );
    let mut m = model(&weights, &up);
    node_mut(&mut m, "/up2/Upsample")
        .attribute
        .retain(|a| a.name != "scales");
    assert_node_error(load_model(&m), "/up2/Upsample", "Upsample", "no scales");
}

#[test]
fn constants_and_shapes_are_checked() {
    let weights = uniform_weights(11);
    let base = model(&weights, &ExportOptions::default());

    let mut m = base.clone();
    graph(&mut m)
        .initializer
        .retain(|t| t.name != "conv4.weight");
    assert_node_error(
        load_model(&m),
        "/conv4/Conv",
        "Conv",
        "`conv4.weight` is neither",
    );

    let mut m = base.clone();
    for t in &mut graph(&mut m).initializer {
        if t.name == "conv2.weight" {
            t.dims = vec![12, 12, 9, 1];
        }
    }
    assert_node_error(
        load_model(&m),
        "/conv2/Conv",
        "Conv",
        "shape [12, 12, 9, 1]",
    );

    let mut m = base.clone();
    for t in &mut graph(&mut m).initializer {
        if t.name == "conv5.bias" {
            t.data_type = 10;
            t.raw_data = vec![0, 0].into();
        }
    }
    assert_node_error(load_model(&m), "/conv5/Conv", "Conv", "FLOAT16");

    let mut m = base.clone();
    for t in &mut graph(&mut m).initializer {
        if t.name == "conv3.weight" {
            t.raw_data = t.raw_data.slice(..t.raw_data.len() - 4);
        }
    }
    assert_node_error(load_model(&m), "/conv3/Conv", "Conv", "raw bytes");

    let mut m = base.clone();
    for t in &mut graph(&mut m).initializer {
        if t.name == "conv1.weight" {
            t.raw_data = Default::default();
            t.external_data.push(Default::default());
            let entry = t.external_data.last_mut().unwrap();
            entry.key = "location".into();
            entry.value = "weights.bin".into();
        }
    }
    assert_node_error(load_model(&m), "/conv1/Conv", "Conv", "external data");

    // NaN in a weight passes the graph walk and is refused by the common validation.
    let mut m = base.clone();
    for t in &mut graph(&mut m).initializer {
        if t.name == "conv2.bias" {
            let mut raw = t.raw_data.to_vec();
            raw[4..8].copy_from_slice(&f32::NAN.to_le_bytes());
            t.raw_data = raw.into();
        }
    }
    match load_model(&m) {
        Err(QuantError::NonFinite { name, index, .. }) => {
            assert_eq!((name.as_str(), index), ("conv2.bias", 1))
        }
        other => panic!("{other:?}"),
    }

    // Input shape and type.
    let mut m = base.clone();
    let input = &mut graph(&mut m).input[0];
    let dims = &mut input
        .type_
        .as_mut()
        .unwrap()
        .mut_tensor_type()
        .shape
        .as_mut()
        .unwrap()
        .dim;
    dims[2].set_dim_value(64);
    assert_graph_error(load_model(&m), "shape [1, 3, 64, 88]");

    // Two outputs.
    let mut m = base.clone();
    let extra = graph(&mut m).output[0].clone();
    let mut extra = extra;
    extra.name = "/conv4/Relu_output_0".into();
    graph(&mut m).output.push(extra);
    assert_graph_error(load_model(&m), "graph output");

    // Two image inputs.
    let mut m = base.clone();
    let mut second = graph(&mut m).input[0].clone();
    second.name = "depth".into();
    graph(&mut m).input.push(second);
    assert_graph_error(load_model(&m), "2 inputs");
}

#[test]
fn opsets_outside_11_to_18_are_refused() {
    let weights = uniform_weights(12);
    for opset in [7, 9, 10, 19, 21] {
        let options = ExportOptions {
            opset,
            ..ExportOptions::default()
        };
        assert_graph_error(load(&export(&weights, &options)), &format!("opset {opset}"));
    }
    let mut m = model(&weights, &ExportOptions::default());
    m.opset_import.clear();
    assert_graph_error(load_model(&m), "no opset");
    let mut m = model(&weights, &ExportOptions::default());
    m.opset_import[0].domain = "ai.onnx".into();
    assert_eq!(load_model(&m).unwrap(), weights);
}

#[test]
fn garbage_is_corrupt_or_refused() {
    for bytes in [&b""[..], b"\x08", b"not an onnx file at all", &[0xff; 64]] {
        match load(bytes) {
            Err(QuantError::Corrupt { format, .. }) => assert_eq!(format, "ONNX"),
            Err(QuantError::OnnxGraph { .. }) => {}
            other => panic!("{bytes:?}: {other:?}"),
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    /// Truncations and bit flips of a valid file give Ok or Err, never a panic.
    #[test]
    fn damaged_files_never_panic(
        cut in 0.0f64..=1.0,
        flips in proptest::collection::vec((0.0f64..1.0, 0u8..8), 0..8),
        variant in 0usize..4,
    ) {
        let weights = uniform_weights(13);
        let options = ExportOptions {
            upsample: [
                UpsampleOp::Resize,
                UpsampleOp::Upsample,
                UpsampleOp::Resize,
                UpsampleOp::UpsampleAttribute,
            ][variant],
            encoding: [TensorEncoding::RawData, TensorEncoding::Typed][variant % 2],
            scales: [ConstantStorage::Initializer, ConstantStorage::ConstantNode][variant / 2],
            resize_sizes: variant == 2,
            ..ExportOptions::default()
        };
        let mut bytes = export(&weights, &options);
        for (at, bit) in flips {
            let i = ((bytes.len() as f64) * at) as usize;
            bytes[i] ^= 1 << bit;
        }
        let len = ((bytes.len() as f64) * cut) as usize;
        let _ = load(&bytes[..len]);
    }

    /// Arbitrary bytes (often valid protobuf of some other shape) never panic either.
    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..512)) {
        let _ = load(&bytes);
    }
}

/// Identity and inference-mode Dropout nodes, as exporters leave them, are accepted before,
/// between and after every layer (and after the Sigmoid), in every opset and storage.
#[test]
fn no_op_nodes_are_accepted_wherever_they_stand() {
    let weights = uniform_weights(21);
    let lists: [&'static [NoOp]; 4] = [
        &[NoOp::Identity],
        &[NoOp::Dropout],
        &[NoOp::DropoutWithMask],
        &[
            NoOp::Identity,
            NoOp::Dropout,
            NoOp::Identity,
            NoOp::DropoutWithMask,
        ],
    ];
    for opset in 11..=18 {
        for (k, no_ops) in lists.into_iter().enumerate() {
            let options = ExportOptions {
                opset,
                no_ops,
                sigmoid: k % 2 == 1,
                encoding: if opset % 2 == 0 {
                    TensorEncoding::RawData
                } else {
                    TensorEncoding::Typed
                },
                ..ExportOptions::default()
            };
            let m = model(&weights, &options);
            let count = graph_ref(&m)
                .node
                .iter()
                .filter(|n| matches!(n.op_type.as_str(), "Identity" | "Dropout"))
                .count();
            // After the input and after each of the 13 (14 with Sigmoid) chain nodes.
            assert_eq!(
                count,
                14 + options.sigmoid as usize,
                "opset {opset} {no_ops:?}"
            );
            assert_eq!(
                load_model(&m).unwrap_or_else(|e| panic!("opset {opset} {no_ops:?}: {e}")),
                weights
            );
        }
    }
    // Several no-ops in a row, and an Identity straight into the graph output.
    let options = ExportOptions {
        no_ops: &[NoOp::Identity],
        ..ExportOptions::default()
    };
    let mut m = model(&weights, &options);
    for before in ["/conv2/Conv", "/up1/Resize"] {
        insert_before(
            &mut m,
            before,
            new_node(&format!("{before}/extra"), "Identity", &[]),
        );
    }
    assert_eq!(load_model(&m).unwrap(), weights);
}

#[test]
fn dropouts_that_do_something_are_refused() {
    let weights = uniform_weights(22);
    let base = model(&weights, &ExportOptions::default());

    // training_mode true.
    let mut m = base.clone();
    let mut t = TensorProto::new();
    t.name = "train".into();
    t.data_type = 9;
    t.raw_data = vec![1u8].into();
    graph(&mut m).initializer.push(t);
    insert_before(
        &mut m,
        "/conv3/Conv",
        new_node("/drop", "Dropout", &["", "train"]),
    );
    assert_node_error(
        load_model(&m),
        "/drop",
        "Dropout",
        "training_mode initializer `train` is true",
    );

    // training_mode computed at run time.
    let mut m = base.clone();
    insert_before(
        &mut m,
        "/conv3/Conv",
        new_node("/drop", "Dropout", &["", "nowhere"]),
    );
    assert_node_error(
        load_model(&m),
        "/drop",
        "Dropout",
        "training_mode (input 2) `nowhere` is neither an initializer",
    );

    // The mask is used.
    let mut m = base.clone();
    insert_before(&mut m, "/conv3/Conv", new_node("/drop", "Dropout", &[]));
    node_mut(&mut m, "/drop").output.push("mask".into());
    let mut mask = graph(&mut m).output[0].clone();
    mask.name = "mask".into();
    graph(&mut m).output.push(mask);
    assert_node_error(
        load_model(&m),
        "/drop",
        "Dropout",
        "mask output `mask` is used",
    );

    // Before opset 12 Dropout has no training_mode input.
    let mut m = model(
        &weights,
        &ExportOptions {
            opset: 11,
            ..ExportOptions::default()
        },
    );
    insert_before(
        &mut m,
        "/conv3/Conv",
        new_node("/drop", "Dropout", &["", "x"]),
    );
    assert_node_error(
        load_model(&m),
        "/drop",
        "Dropout",
        "expected 1 to 1 in opset 11",
    );

    // An Identity with two inputs is not the identity.
    let mut m = base.clone();
    insert_before(
        &mut m,
        "/conv3/Conv",
        new_node("/id", "Identity", &["nowhere"]),
    );
    assert_node_error(
        load_model(&m),
        "/id",
        "Identity",
        "has 2 inputs, expected 1",
    );
}

fn graph_ref(m: &ModelProto) -> &onnx_ir::GraphProto {
    m.graph.as_ref().expect("graph")
}

/// Names and details taken from the graph are cut in messages.
#[test]
fn long_names_in_graphs_are_cut() {
    let weights = uniform_weights(23);
    let mut m = model(&weights, &ExportOptions::default());
    let name = "n".repeat(20_000);
    insert_before(&mut m, "/pool1/MaxPool", new_node(&name, "Tanh", &[]));
    let msg = load_model(&m).unwrap_err().to_string();
    assert!(msg.len() < 400, "{} bytes: {}", msg.len(), &msg[..400]);
    assert!(
        msg.contains(&format!("`{}...`", "n".repeat(quant::error::NAME_ECHO - 3))),
        "{msg}"
    );
}
