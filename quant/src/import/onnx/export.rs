//! The exporter of the network's ONNX graph (the `export` feature): the tests write every graph
//! shape the reader must accept or refuse with it, and compare the reader against tract on them.

use onnx_ir::{
    AttributeProto, AttributeType, GraphProto, Message, ModelProto, NodeProto, TensorProto,
    ValueInfoProto,
};

use super::{DT_BOOL, DT_FLOAT, DT_INT64};
use crate::float::{FloatWeights, bias_name, weight_name};
use crate::network::{LayerKind, Network};

/// How the graph upsamples.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum UpsampleOp {
    /// `Resize` (opsets 11+), what current torch writes.
    Resize,
    /// The deprecated `Upsample` with its scales as input 1 (Upsample-9).
    Upsample,
    /// The deprecated `Upsample` with a `scales` attribute (Upsample-7).
    UpsampleAttribute,
}

/// How tensor values are stored.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TensorEncoding {
    /// Little-endian bytes in `raw_data` (torch's choice).
    RawData,
    /// The typed fields `float_data` / `int64_data`.
    Typed,
}

/// Where a constant lives.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ConstantStorage {
    /// A graph initializer.
    Initializer,
    /// The output of a `Constant` node (with a `value` tensor attribute).
    ConstantNode,
}

/// A node that computes nothing, as exporters leave them in graphs (ONNX Runtime and tract run
/// them as the identity).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NoOp {
    Identity,
    /// `Dropout` in inference mode: below opset 12 with a `ratio` attribute; from opset 12 with
    /// a `ratio` input and a `training_mode` input that is a constant `false`.
    Dropout,
    /// `Dropout` without any optional input and with its `mask` output named but unused.
    DropoutWithMask,
}

/// The shape of the graph [`export`] writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ExportOptions {
    /// Default-domain opset imported (written as given, even outside what the reader accepts).
    pub opset: i64,
    pub upsample: UpsampleOp,
    pub encoding: TensorEncoding,
    /// End with a `Sigmoid` (probability output) instead of the raw logit.
    pub sigmoid: bool,
    /// Storage of convolution weights and biases.
    pub weights: ConstantStorage,
    /// Storage of the upsampling scales / sizes (and roi).
    pub scales: ConstantStorage,
    /// Resize: give `sizes` (`[1, 12, 2H, 2W]`) instead of `scales`.
    pub resize_sizes: bool,
    /// Resize `coordinate_transformation_mode`.
    pub coordinate_transformation_mode: &'static str,
    /// Resize `nearest_mode`.
    pub nearest_mode: &'static str,
    /// No-op nodes put after the graph input and after every node of the chain (including the
    /// last), taken from this list in turn; empty puts none.
    pub no_ops: &'static [NoOp],
}

impl Default for ExportOptions {
    /// What `torch.onnx.export(model, x, f, opset_version=17)` writes for the network.
    fn default() -> Self {
        Self {
            opset: 17,
            upsample: UpsampleOp::Resize,
            encoding: TensorEncoding::RawData,
            sigmoid: false,
            weights: ConstantStorage::Initializer,
            scales: ConstantStorage::Initializer,
            resize_sizes: false,
            coordinate_transformation_mode: "asymmetric",
            nearest_mode: "floor",
            no_ops: &[],
        }
    }
}

/// Name of the graph input [`export`] writes.
pub const INPUT_NAME: &str = "image";

fn attr_ints(name: &str, v: &[i64]) -> AttributeProto {
    let mut a = AttributeProto::new();
    a.name = name.into();
    a.type_ = AttributeType::INTS.into();
    a.ints = v.to_vec();
    a
}

fn attr_int(name: &str, v: i64) -> AttributeProto {
    let mut a = AttributeProto::new();
    a.name = name.into();
    a.type_ = AttributeType::INT.into();
    a.i = v;
    a
}

fn attr_float(name: &str, v: f32) -> AttributeProto {
    let mut a = AttributeProto::new();
    a.name = name.into();
    a.type_ = AttributeType::FLOAT.into();
    a.f = v;
    a
}

fn attr_floats(name: &str, v: &[f32]) -> AttributeProto {
    let mut a = AttributeProto::new();
    a.name = name.into();
    a.type_ = AttributeType::FLOATS.into();
    a.floats = v.to_vec();
    a
}

fn attr_string(name: &str, v: &str) -> AttributeProto {
    let mut a = AttributeProto::new();
    a.name = name.into();
    a.type_ = AttributeType::STRING.into();
    a.s = v.as_bytes().to_vec().into();
    a
}

fn float_tensor(name: &str, dims: &[usize], data: &[f32], encoding: TensorEncoding) -> TensorProto {
    let mut t = TensorProto::new();
    t.name = name.into();
    t.data_type = DT_FLOAT;
    t.dims = dims.iter().map(|&d| d as i64).collect();
    match encoding {
        TensorEncoding::RawData => {
            t.raw_data = data
                .iter()
                .flat_map(|v| v.to_le_bytes())
                .collect::<Vec<u8>>()
                .into();
        }
        TensorEncoding::Typed => t.float_data = data.to_vec(),
    }
    t
}

fn int64_tensor(name: &str, data: &[i64], encoding: TensorEncoding) -> TensorProto {
    let mut t = TensorProto::new();
    t.name = name.into();
    t.data_type = DT_INT64;
    t.dims = vec![data.len() as i64];
    match encoding {
        TensorEncoding::RawData => {
            t.raw_data = data
                .iter()
                .flat_map(|v| v.to_le_bytes())
                .collect::<Vec<u8>>()
                .into();
        }
        TensorEncoding::Typed => t.int64_data = data.to_vec(),
    }
    t
}

fn value_info(name: &str, dims: &[usize]) -> ValueInfoProto {
    let mut v = ValueInfoProto::new();
    v.name = name.into();
    let tt = v.type_.mut_or_insert_default().mut_tensor_type();
    tt.elem_type = DT_FLOAT;
    let shape = tt.shape.mut_or_insert_default();
    for &d in dims {
        shape.dim.push(Default::default());
        shape
            .dim
            .last_mut()
            .expect("just pushed")
            .set_dim_value(d as i64);
    }
    v
}

fn node(
    name: &str,
    op: &str,
    inputs: &[&str],
    output: &str,
    attrs: Vec<AttributeProto>,
) -> NodeProto {
    let mut n = NodeProto::new();
    n.name = name.into();
    n.op_type = op.into();
    n.input = inputs.iter().map(|s| s.to_string()).collect();
    n.output = vec![output.into()];
    n.attribute = attrs;
    n
}

/// The IR version an exporter of that era wrote with the opset.
fn ir_version(opset: i64) -> i64 {
    match opset {
        ..=8 => 3,
        9 => 4,
        10 => 5,
        11 => 6,
        12..=14 => 7,
        15..=18 => 8,
        19..=20 => 9,
        _ => 10,
    }
}

/// Graph under construction: constants go to initializers or Constant nodes.
struct Builder {
    graph: GraphProto,
    no_ops: &'static [NoOp],
    /// No-op nodes written so far.
    written: usize,
    opset: i64,
    encoding: TensorEncoding,
}

impl Builder {
    /// Put the next no-op of the list after `value`; returns the value the chain continues with.
    fn no_op(&mut self, value: String) -> String {
        let Some(&op) = self.no_ops.get(self.written % self.no_ops.len().max(1)) else {
            return value;
        };
        let k = self.written;
        self.written += 1;
        let out = format!("/noop{k}/output_0");
        let name = format!("/noop{k}/{op:?}");
        let n = match op {
            NoOp::Identity => node(&name, "Identity", &[&value], &out, vec![]),
            NoOp::Dropout if self.opset < 12 => node(
                &name,
                "Dropout",
                &[&value],
                &out,
                vec![attr_float("ratio", 0.5)],
            ),
            NoOp::Dropout => {
                let ratio = self.constant(
                    ConstantStorage::Initializer,
                    float_tensor(&format!("noop{k}.ratio"), &[], &[0.5], self.encoding),
                );
                let mut training = TensorProto::new();
                training.name = format!("noop{k}.training_mode");
                training.data_type = DT_BOOL;
                match self.encoding {
                    TensorEncoding::RawData => training.raw_data = vec![0u8].into(),
                    TensorEncoding::Typed => training.int32_data = vec![0],
                }
                let training = self.constant(ConstantStorage::Initializer, training);
                node(&name, "Dropout", &[&value, &ratio, &training], &out, vec![])
            }
            NoOp::DropoutWithMask => {
                let mut n = node(&name, "Dropout", &[&value], &out, vec![]);
                n.output.push(format!("/noop{k}/mask"));
                n
            }
        };
        self.graph.node.push(n);
        out
    }

    fn constant(&mut self, storage: ConstantStorage, tensor: TensorProto) -> String {
        let name = tensor.name.clone();
        match storage {
            ConstantStorage::Initializer => self.graph.initializer.push(tensor),
            ConstantStorage::ConstantNode => {
                let mut a = AttributeProto::new();
                a.name = "value".into();
                a.type_ = AttributeType::TENSOR.into();
                let mut t = tensor;
                t.name = String::new();
                a.t = Some(t).into();
                let n = node(&format!("{name}/Constant"), "Constant", &[], &name, vec![a]);
                self.graph.node.push(n);
            }
        }
        name
    }
}

/// Write the network with these weights as an ONNX model (see [`ExportOptions`]).
pub fn export(weights: &FloatWeights, options: &ExportOptions) -> Vec<u8> {
    let net = Network::inhand();
    let specs = net.convs();
    let mut b = Builder {
        graph: GraphProto::new(),
        no_ops: options.no_ops,
        written: 0,
        opset: options.opset,
        encoding: options.encoding,
    };
    b.graph.name = "inhand".into();
    let s = net.input();
    b.graph
        .input
        .push(value_info(INPUT_NAME, &[1, s.c, s.h, s.w]));
    let enc = options.encoding;
    let mut cur = b.no_op(INPUT_NAME.to_owned());
    for layer in net.layers() {
        match layer.kind {
            LayerKind::Conv { index, relu } => {
                let spec = &specs[index];
                let p = weights.conv(index);
                let w = b.constant(
                    options.weights,
                    float_tensor(
                        &weight_name(spec),
                        &[spec.cout, spec.cin, 3, 3],
                        &p.weight,
                        enc,
                    ),
                );
                let bias = b.constant(
                    options.weights,
                    float_tensor(&bias_name(spec), &[spec.cout], &p.bias, enc),
                );
                let out = format!("/{}/Conv_output_0", spec.name);
                b.graph.node.push(node(
                    &format!("/{}/Conv", spec.name),
                    "Conv",
                    &[&cur, &w, &bias],
                    &out,
                    vec![
                        attr_ints("dilations", &[1, 1]),
                        attr_int("group", 1),
                        attr_ints("kernel_shape", &[3, 3]),
                        attr_ints("pads", &[1, 1, 1, 1]),
                        attr_ints("strides", &[1, 1]),
                    ],
                ));
                cur = b.no_op(out);
                if relu {
                    let out = format!("/{}/Relu_output_0", spec.name);
                    b.graph.node.push(node(
                        &format!("/{}/Relu", spec.name),
                        "Relu",
                        &[&cur],
                        &out,
                        vec![],
                    ));
                    cur = b.no_op(out);
                }
            }
            LayerKind::MaxPool => {
                let out = format!("/{}/MaxPool_output_0", layer.name);
                b.graph.node.push(node(
                    &format!("/{}/MaxPool", layer.name),
                    "MaxPool",
                    &[&cur],
                    &out,
                    vec![
                        attr_int("ceil_mode", 0),
                        attr_ints("kernel_shape", &[2, 2]),
                        attr_ints("pads", &[0, 0, 0, 0]),
                        attr_ints("strides", &[2, 2]),
                    ],
                ));
                cur = b.no_op(out);
            }
            LayerKind::Upsample => {
                let scales = [1.0f32, 1.0, 2.0, 2.0];
                let o = layer.output;
                match options.upsample {
                    UpsampleOp::Resize => {
                        let out = format!("/{}/Resize_output_0", layer.name);
                        let roi = if options.opset <= 12 {
                            b.constant(
                                options.scales,
                                float_tensor(&format!("{}.roi", layer.name), &[0], &[], enc),
                            )
                        } else {
                            String::new()
                        };
                        let mut inputs = vec![cur.clone(), roi];
                        if options.resize_sizes {
                            let sizes = [1, o.c, o.h, o.w].map(|d| d as i64);
                            let name = b.constant(
                                options.scales,
                                int64_tensor(&format!("{}.sizes", layer.name), &sizes, enc),
                            );
                            let empty = if options.opset <= 12 {
                                b.constant(
                                    options.scales,
                                    float_tensor(&format!("{}.scales", layer.name), &[0], &[], enc),
                                )
                            } else {
                                String::new()
                            };
                            inputs.extend([empty, name]);
                        } else {
                            inputs.push(b.constant(
                                options.scales,
                                float_tensor(&format!("{}.scales", layer.name), &[4], &scales, enc),
                            ));
                        }
                        let inputs: Vec<&str> = inputs.iter().map(String::as_str).collect();
                        b.graph.node.push(node(
                            &format!("/{}/Resize", layer.name),
                            "Resize",
                            &inputs,
                            &out,
                            vec![
                                attr_string(
                                    "coordinate_transformation_mode",
                                    options.coordinate_transformation_mode,
                                ),
                                attr_float("cubic_coeff_a", -0.75),
                                attr_string("mode", "nearest"),
                                attr_string("nearest_mode", options.nearest_mode),
                            ],
                        ));
                        cur = b.no_op(out);
                    }
                    UpsampleOp::Upsample | UpsampleOp::UpsampleAttribute => {
                        let out = format!("/{}/Upsample_output_0", layer.name);
                        let mut attrs = vec![attr_string("mode", "nearest")];
                        let mut inputs = vec![cur.clone()];
                        if options.upsample == UpsampleOp::Upsample {
                            inputs.push(b.constant(
                                options.scales,
                                float_tensor(&format!("{}.scales", layer.name), &[4], &scales, enc),
                            ));
                        } else {
                            attrs.push(attr_floats("scales", &scales));
                        }
                        let inputs: Vec<&str> = inputs.iter().map(String::as_str).collect();
                        b.graph.node.push(node(
                            &format!("/{}/Upsample", layer.name),
                            "Upsample",
                            &inputs,
                            &out,
                            attrs,
                        ));
                        cur = b.no_op(out);
                    }
                }
            }
        }
    }
    let output = if options.sigmoid {
        let out = "/Sigmoid_output_0".to_owned();
        b.graph
            .node
            .push(node("/Sigmoid", "Sigmoid", &[&cur], &out, vec![]));
        b.no_op(out);
        "probability"
    } else {
        "logits"
    };
    // The chain's last node (Constant nodes come before their consumers) gives the graph output.
    let last = b.graph.node.last_mut().expect("the network has nodes");
    last.output[0] = output.into();
    b.graph.output.push(value_info(output, &[1, 1, s.h, s.w]));
    let mut model = ModelProto::new();
    model.ir_version = ir_version(options.opset);
    model.producer_name = "inhand-quant".into();
    model.producer_version = env!("CARGO_PKG_VERSION").into();
    model.opset_import.push(Default::default());
    let o = model.opset_import.last_mut().expect("just pushed");
    o.domain = String::new();
    o.version = options.opset;
    model.graph = Some(b.graph).into();
    model
        .write_to_bytes()
        .expect("serializing an in-memory ONNX model")
}
