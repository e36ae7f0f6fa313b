//! Float weights from an ONNX graph, as `torch.onnx.export` writes the network (opsets 11 to
//! 18), and an exporter of the same graph.
//!
//! # What is modelled
//! The reader does not take the weights by name: it walks the graph from its single image input
//! along the chain the network computes (design.md section 2) and checks every step,
//!
//! ```text
//! Conv -> Relu -> Conv -> Relu -> MaxPool -> MaxPool -> Conv -> Relu -> Resize|Upsample
//!      -> Resize|Upsample -> Conv -> Relu -> Conv [-> Sigmoid] -> the graph's only output
//! ```
//!
//! and the five `Conv` nodes in chain order give `conv1` ... `conv5`, whatever their
//! initializers are called. A graph that computes anything else is refused with
//! [`QuantError::OnnxNode`] naming the node (its name, or `#index op` when it has none) or
//! [`QuantError::OnnxGraph`], so weights are never taken from a network that differs from the
//! one the accelerator runs.
//!
//! - **Opset**: the default domain (`""` or `ai.onnx`) must be imported at version 11 to 18
//!   (what `torch.onnx.export` writes for `opset_version` 11-18); nodes of other domains are
//!   refused.
//! - **Conv**: `pads` `[1, 1, 1, 1]` (a Conv without `pads` has no padding and is refused),
//!   `strides`, `dilations` and `group` absent or 1, `kernel_shape` absent or `[3, 3]`,
//!   `auto_pad` absent or `NOTSET` (torch writes explicit pads; `SAME_*` is refused too), weight
//!   `[Cout, Cin, 3, 3]` and optional bias `[Cout]`. A Conv without a bias input has bias zero
//!   (that is the ONNX semantics; torch writes it for `bias=False` layers), and reads as a
//!   `convN.bias` of zeros.
//! - **MaxPool**: `kernel_shape` and `strides` `[2, 2]`, no padding, `ceil_mode` 0, dilations 1,
//!   one output (no `Indices`).
//! - **Resize** (opsets 11+): `mode` `nearest`, and either `scales` `[1, 1, 2, 2]` (f32) or
//!   `sizes` exactly twice the incoming height and width (opset 18 `axes` and
//!   `keep_aspect_ratio_policy` are applied before that check). The output pixel `y` takes the
//!   input pixel `nearest(x_original(y))`, and only some pairs of `coordinate_transformation_mode`
//!   and `nearest_mode` give the exact replication `floor(y / 2)` at scale 2 (input length `n`):
//!
//!   | coordinate mode | `x_original` for `y = 2k`, `2k + 1` | exact with `nearest_mode` |
//!   |---|---|---|
//!   | `asymmetric` (torch's choice) | `k`, `k + 0.5` | `floor`, `round_prefer_floor` |
//!   | `half_pixel`, `pytorch_half_pixel` | `k - 0.25`, `k + 0.25` | `round_prefer_floor`, `round_prefer_ceil` |
//!   | `align_corners` | `y/2 - y/(2(2n-1))`: `k - d`, `k + 0.5 - d'` with `0 <= d < 0.5`, `0 < d' <= 0.5` | `round_prefer_floor`, `round_prefer_ceil` |
//!   | `tf_half_pixel_for_nn` (opsets 11-12) | `k + 0.25`, `k + 0.75` | `floor` |
//!
//!   Every other pair picks a neighbour for half of the rows (e.g. `asymmetric` + `ceil` maps
//!   `y = 2k + 1` to `k + 1`, `half_pixel` + `floor` maps `y = 2k` to `k - 1`) and is refused, as
//!   are `tf_crop_and_resize` (depends on the `roi` input) and `half_pixel_symmetric` (opset 19+).
//!   `roi` is ignored (it only matters for `tf_crop_and_resize`); `cubic_coeff_a`,
//!   `exclude_outside`, `extrapolation_value` and `antialias` have no effect on nearest
//!   upscaling and are accepted with any value.
//! - **Upsample**: deprecated since opset 10 and so not part of opsets 11-18, but older torch
//!   exports carry it; it is accepted with `mode` `nearest` and scales `[1, 1, 2, 2]`, given as
//!   its second input (Upsample-9) or its `scales` attribute (Upsample-7), because its nearest
//!   semantics is exactly `floor(y / 2)`.
//! - **Constants**: weights, biases, scales, sizes and roi come from initializers or `Constant`
//!   nodes (`value`, `value_float(s)`, `value_int(s)`), as f32 (`raw_data` little endian or
//!   `float_data`) or f64 (`raw_data` or `double_data`, rounded to f32); sizes as int64.
//!   Tensors stored as external data are refused (re-export with the weights inside the file).
//!   Unused initializers and `Constant` nodes are ignored; any other node off the chain is
//!   refused.
//! - **Input and output**: one graph input (initializers listed as inputs, as old exports do, are
//!   not counted), a float tensor `[N, 3, 72, 88]` (symbolic dimensions accepted, fixed ones must
//!   match), and one graph output, the end of the chain.
//!
//! Any byte string gives `Ok` or an `Err`; the reader never panics and allocates only what the
//! file's own tensors hold.
//!
//! With the `export` feature, [`export()`] writes this graph in the shapes the tests need
//! (opset, Resize or Upsample, scales as initializer or `Constant`, raw or typed tensor data,
//! optional Sigmoid, no-op nodes between the layers), with the NCHW float input `image` of
//! shape `[1, 3, 72, 88]`.

use std::borrow::Cow;
use std::collections::HashMap;
use std::path::Path;

use onnx_ir::{
    AttributeProto, AttributeType, GraphProto, Message, ModelProto, NodeProto, TensorProto,
    ValueInfoProto,
};

#[cfg(feature = "export")]
mod export;
#[cfg(feature = "export")]
pub use export::{
    ConstantStorage, ExportOptions, INPUT_NAME, NoOp, TensorEncoding, UpsampleOp, export,
};

use crate::error::{DETAIL_ECHO, QuantError, Result, clip, clip_name};
use crate::float::{FloatWeights, NamedTensor, bias_name, weight_name};
use crate::network::{ConvSpec, LayerKind, Network, Shape};

/// Lowest default-domain opset the reader accepts.
pub const MIN_OPSET: i64 = 11;
/// Highest default-domain opset the reader accepts.
pub const MAX_OPSET: i64 = 18;

const FORMAT: &str = "ONNX";

// TensorProto.DataType values used here.
const DT_FLOAT: i32 = 1;
const DT_INT32: i32 = 6;
const DT_INT64: i32 = 7;
const DT_BOOL: i32 = 9;
const DT_DOUBLE: i32 = 11;

/// Name of an ONNX element type for messages.
fn dtype_name(t: i32) -> String {
    let name = match t {
        0 => "UNDEFINED",
        1 => "FLOAT",
        2 => "UINT8",
        3 => "INT8",
        4 => "UINT16",
        5 => "INT16",
        6 => "INT32",
        7 => "INT64",
        8 => "STRING",
        9 => "BOOL",
        10 => "FLOAT16",
        11 => "DOUBLE",
        12 => "UINT32",
        13 => "UINT64",
        14 => "COMPLEX64",
        15 => "COMPLEX128",
        16 => "BFLOAT16",
        17..=20 => "FLOAT8",
        21 => "UINT4",
        22 => "INT4",
        _ => return format!("data type {t}"),
    };
    name.into()
}

/// Parse ONNX bytes read from `path` and take the five convolutions' weights from the graph.
pub fn from_bytes(path: &Path, bytes: &[u8]) -> Result<FloatWeights> {
    parse(path, bytes).map_err(QuantError::bounded)
}

fn parse(path: &Path, bytes: &[u8]) -> Result<FloatWeights> {
    let model = ModelProto::parse_from_bytes(bytes).map_err(|e| QuantError::Corrupt {
        path: path.into(),
        format: FORMAT,
        detail: e.to_string(),
    })?;
    let tensors = Reader::new(path, &model)?.read()?;
    FloatWeights::from_named(path, tensors)
}

/// A decoded constant tensor.
#[derive(Debug)]
struct Const {
    dims: Vec<usize>,
    data: ConstData,
}

#[derive(Debug)]
enum ConstData {
    F32(Vec<f32>),
    I64(Vec<i64>),
}

/// Where a constant value comes from.
#[derive(Clone, Copy, Debug)]
enum Origin {
    Initializer,
    Node(usize),
}

/// Decode a constant tensor; the error text names neither the tensor nor the node (the caller
/// adds them).
fn decode(t: &TensorProto) -> Result<Const, String> {
    if t.data_location.value() != 0 || !t.external_data.is_empty() {
        let location = t
            .external_data
            .iter()
            .find(|e| e.key == "location")
            .map(|e| format!(" (`{}`)", e.value))
            .unwrap_or_default();
        return Err(format!(
            "is stored as external data{location}; re-export with the weights inside the file"
        ));
    }
    if t.segment.is_some() {
        return Err("is a segment of a larger tensor, which is not supported".into());
    }
    let mut dims = Vec::with_capacity(t.dims.len());
    let mut n: usize = 1;
    for &d in &t.dims {
        let d = usize::try_from(d).map_err(|_| format!("has the dimension {d}"))?;
        n = n
            .checked_mul(d)
            .ok_or_else(|| format!("has dimensions {:?} too large", t.dims))?;
        dims.push(d);
    }
    let raw = &t.raw_data[..];
    let typed_lens = [
        t.float_data.len(),
        t.int32_data.len(),
        t.string_data.len(),
        t.int64_data.len(),
        t.double_data.len(),
        t.uint64_data.len(),
    ];
    let typed = typed_lens.iter().filter(|&&l| l > 0).count();
    if !raw.is_empty() && typed > 0 {
        return Err("holds both raw_data and typed data".into());
    }
    let count_mismatch = |found: usize, unit: &str| {
        format!("holds {found} {unit} for {n} elements of shape {dims:?}")
    };
    let data = match t.data_type {
        DT_FLOAT | DT_DOUBLE => {
            let size = if t.data_type == DT_FLOAT { 4 } else { 8 };
            let values: Vec<f32> = if !raw.is_empty() || typed == 0 {
                if raw.len() != n.saturating_mul(size) {
                    return Err(count_mismatch(raw.len(), "raw bytes"));
                }
                if size == 4 {
                    raw.chunks_exact(4)
                        .map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes")))
                        .collect()
                } else {
                    raw.chunks_exact(8)
                        .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")) as f32)
                        .collect()
                }
            } else if size == 4 {
                if t.float_data.len() != n || typed != 1 {
                    return Err(count_mismatch(t.float_data.len(), "float_data values"));
                }
                t.float_data.clone()
            } else {
                if t.double_data.len() != n || typed != 1 {
                    return Err(count_mismatch(t.double_data.len(), "double_data values"));
                }
                t.double_data.iter().map(|&v| v as f32).collect()
            };
            ConstData::F32(values)
        }
        DT_INT64 | DT_INT32 => {
            let size = if t.data_type == DT_INT64 { 8 } else { 4 };
            let values: Vec<i64> = if !raw.is_empty() || typed == 0 {
                if raw.len() != n.saturating_mul(size) {
                    return Err(count_mismatch(raw.len(), "raw bytes"));
                }
                if size == 8 {
                    raw.chunks_exact(8)
                        .map(|c| i64::from_le_bytes(c.try_into().expect("8 bytes")))
                        .collect()
                } else {
                    raw.chunks_exact(4)
                        .map(|c| i32::from_le_bytes(c.try_into().expect("4 bytes")) as i64)
                        .collect()
                }
            } else if size == 8 {
                if t.int64_data.len() != n || typed != 1 {
                    return Err(count_mismatch(t.int64_data.len(), "int64_data values"));
                }
                t.int64_data.clone()
            } else {
                if t.int32_data.len() != n || typed != 1 {
                    return Err(count_mismatch(t.int32_data.len(), "int32_data values"));
                }
                t.int32_data.iter().map(|&v| v as i64).collect()
            };
            ConstData::I64(values)
        }
        DT_BOOL => {
            // One byte per value in raw_data, or int32_data (the ONNX convention for bool).
            let values: Vec<i64> = if !raw.is_empty() || typed == 0 {
                if raw.len() != n {
                    return Err(count_mismatch(raw.len(), "raw bytes"));
                }
                raw.iter().map(|&b| (b != 0) as i64).collect()
            } else {
                if t.int32_data.len() != n || typed != 1 {
                    return Err(count_mismatch(t.int32_data.len(), "int32_data values"));
                }
                t.int32_data.iter().map(|&v| (v != 0) as i64).collect()
            };
            ConstData::I64(values)
        }
        other => return Err(format!("has element type {}", dtype_name(other))),
    };
    Ok(Const { dims, data })
}

/// Display name of node `index`: its name, or `#index op` when unnamed.
fn node_label(index: usize, node: &NodeProto) -> String {
    if node.name.is_empty() {
        format!("#{index} {}", clip_name(&node.op_type))
    } else {
        clip_name(&node.name).into_owned()
    }
}

fn is_default_domain(domain: &str) -> bool {
    domain.is_empty() || domain == "ai.onnx"
}

/// The attribute value kinds read here.
enum AttrKind {
    Int,
    Ints,
    Float,
    Floats,
    String,
}

impl AttrKind {
    fn ty(&self) -> AttributeType {
        match self {
            AttrKind::Int => AttributeType::INT,
            AttrKind::Ints => AttributeType::INTS,
            AttrKind::Float => AttributeType::FLOAT,
            AttrKind::Floats => AttributeType::FLOATS,
            AttrKind::String => AttributeType::STRING,
        }
    }
}

/// Attribute access on one node, with errors that name it.
struct NodeCheck<'a> {
    path: &'a Path,
    index: usize,
    node: &'a NodeProto,
    /// Default-domain opset of the graph, for messages.
    opset: i64,
}

impl<'a> NodeCheck<'a> {
    fn err(&self, detail: impl Into<String>) -> QuantError {
        let detail: String = detail.into();
        QuantError::OnnxNode {
            path: self.path.into(),
            node: node_label(self.index, self.node),
            op: clip_name(&self.node.op_type).into_owned(),
            detail: clip(&detail, DETAIL_ECHO).into_owned(),
        }
    }

    /// Refuse attributes outside `allowed`, duplicated ones and mistyped ones.
    fn attributes(&self, allowed: &[(&str, AttrKind)]) -> Result<()> {
        for (i, a) in self.node.attribute.iter().enumerate() {
            let Some((_, kind)) = allowed.iter().find(|(n, _)| *n == a.name) else {
                return Err(self.err(format!(
                    "attribute `{}` is not supported on {} in opset {}",
                    a.name, self.node.op_type, self.opset
                )));
            };
            if self.node.attribute[..i].iter().any(|b| b.name == a.name) {
                return Err(self.err(format!("attribute `{}` is given twice", a.name)));
            }
            if !a.ref_attr_name.is_empty() {
                return Err(self.err(format!(
                    "attribute `{}` refers to a function attribute",
                    a.name
                )));
            }
            match a.type_.enum_value() {
                Ok(t) if t == kind.ty() => {}
                Ok(AttributeType::UNDEFINED) => {}
                Ok(t) => {
                    return Err(self.err(format!(
                        "attribute `{}` has type {t:?}, expected {:?}",
                        a.name,
                        kind.ty()
                    )));
                }
                Err(v) => {
                    return Err(
                        self.err(format!("attribute `{}` has the unknown type {v}", a.name))
                    );
                }
            }
        }
        Ok(())
    }

    fn attr(&self, name: &str) -> Option<&'a AttributeProto> {
        self.node.attribute.iter().find(|a| a.name == name)
    }

    fn ints(&self, name: &str) -> Option<&'a [i64]> {
        self.attr(name).map(|a| &a.ints[..])
    }

    fn int(&self, name: &str) -> Option<i64> {
        self.attr(name).map(|a| a.i)
    }

    fn floats(&self, name: &str) -> Option<&'a [f32]> {
        self.attr(name).map(|a| &a.floats[..])
    }

    fn string(&self, name: &str) -> Result<Option<String>> {
        match self.attr(name) {
            None => Ok(None),
            Some(a) => std::str::from_utf8(&a.s)
                .map(|s| Some(s.to_owned()))
                .map_err(|_| self.err(format!("attribute `{name}` is not UTF-8 text"))),
        }
    }

    /// An ints attribute that must be absent or equal to `want` (absent means `default_ok`).
    fn ints_eq(&self, name: &str, want: &[i64], default_ok: bool, why: &str) -> Result<()> {
        match self.ints(name) {
            Some(v) if v == want => Ok(()),
            Some(v) => Err(self.err(format!(
                "{name} {v:?} is not supported: the network needs {want:?} ({why})"
            ))),
            None if default_ok => Ok(()),
            None => Err(self.err(format!(
                "has no `{name}` attribute, whose default differs from {want:?} ({why})"
            ))),
        }
    }

    fn auto_pad_notset(&self) -> Result<()> {
        match self.string("auto_pad")?.as_deref() {
            None | Some("NOTSET") => Ok(()),
            Some(other) => Err(self.err(format!(
                "auto_pad `{other}` is not supported: the network needs explicit pads \
                 (auto_pad NOTSET), as torch.onnx.export writes them"
            ))),
        }
    }

    /// Exactly `n` inputs (not counting trailing empty names), one non-empty output.
    fn arity(&self, min_inputs: usize, max_inputs: usize) -> Result<()> {
        let inputs = self
            .node
            .input
            .iter()
            .rposition(|i| !i.is_empty())
            .map_or(0, |p| p + 1);
        if inputs < min_inputs || inputs > max_inputs {
            let want = if min_inputs == max_inputs {
                format!("{min_inputs}")
            } else {
                format!("{min_inputs} to {max_inputs}")
            };
            return Err(self.err(format!("has {inputs} inputs, expected {want}")));
        }
        if self.node.output.len() != 1 || self.node.output[0].is_empty() {
            return Err(self.err(format!(
                "has {} outputs {:?}, expected exactly one",
                self.node.output.len(),
                self.node.output
            )));
        }
        Ok(())
    }
}

/// The graph walk.
struct Reader<'a> {
    path: &'a Path,
    graph: &'a GraphProto,
    opset: i64,
    /// Constant values by name: initializers and `Constant` node outputs.
    consts: HashMap<&'a str, (Cow<'a, TensorProto>, Origin)>,
    /// Consumers of every value: (node index, input slot), `Constant` nodes excluded.
    consumers: HashMap<&'a str, Vec<(usize, usize)>>,
    visited: Vec<bool>,
}

impl<'a> Reader<'a> {
    fn graph_err(path: &Path, detail: impl Into<String>) -> QuantError {
        let detail: String = detail.into();
        QuantError::OnnxGraph {
            path: path.into(),
            detail: clip(&detail, DETAIL_ECHO).into_owned(),
        }
    }

    fn new(path: &'a Path, model: &'a ModelProto) -> Result<Self> {
        let mut opset = None;
        for o in &model.opset_import {
            if is_default_domain(&o.domain) && opset.replace(o.version).is_some() {
                return Err(Self::graph_err(
                    path,
                    "imports the default ONNX domain twice",
                ));
            }
        }
        let Some(opset) = opset else {
            return Err(Self::graph_err(
                path,
                "imports no opset of the default ONNX domain",
            ));
        };
        if !(MIN_OPSET..=MAX_OPSET).contains(&opset) {
            return Err(Self::graph_err(
                path,
                format!(
                    "opset {opset} of the default domain is not supported: this importer reads \
                     opsets {MIN_OPSET} to {MAX_OPSET} (export with \
                     torch.onnx.export(..., opset_version=17))"
                ),
            ));
        }
        let Some(graph) = model.graph.as_ref() else {
            return Err(Self::graph_err(path, "the model has no graph"));
        };
        let mut consts: HashMap<&str, (Cow<'a, TensorProto>, Origin)> = HashMap::new();
        for t in &graph.initializer {
            if t.name.is_empty() {
                return Err(Self::graph_err(path, "an initializer has no name"));
            }
            if consts
                .insert(&t.name, (Cow::Borrowed(t), Origin::Initializer))
                .is_some()
            {
                return Err(Self::graph_err(
                    path,
                    format!("initializer `{}` is defined twice", t.name),
                ));
            }
        }
        let mut consumers: HashMap<&str, Vec<(usize, usize)>> = HashMap::new();
        let mut produced: HashMap<&str, usize> = HashMap::new();
        for (index, node) in graph.node.iter().enumerate() {
            let check = NodeCheck {
                path,
                index,
                node,
                opset,
            };
            if !is_default_domain(&node.domain) {
                return Err(check.err(format!(
                    "operators of the domain `{}` are not supported",
                    node.domain
                )));
            }
            for out in node.output.iter().filter(|o| !o.is_empty()) {
                if produced.insert(out, index).is_some() || consts.contains_key(out.as_str()) {
                    return Err(check.err(format!("value `{out}` is defined more than once")));
                }
            }
            if node.op_type == "Constant" {
                let tensor = constant_value(&check)?;
                consts.insert(&node.output[0], (tensor, Origin::Node(index)));
            } else {
                for (slot, input) in node.input.iter().enumerate() {
                    if !input.is_empty() {
                        consumers.entry(input).or_default().push((index, slot));
                    }
                }
            }
        }
        Ok(Self {
            path,
            graph,
            opset,
            consts,
            consumers,
            visited: vec![false; graph.node.len()],
        })
    }

    fn check(&self, index: usize) -> NodeCheck<'a> {
        NodeCheck {
            path: self.path,
            index,
            node: &self.graph.node[index],
            opset: self.opset,
        }
    }

    fn graph_error(&self, detail: impl Into<String>) -> QuantError {
        Self::graph_err(self.path, detail)
    }

    /// Walk the chain; returns the ten named tensors.
    fn read(mut self) -> Result<Vec<NamedTensor>> {
        let input = self.image_input()?;
        let net = Network::inhand();
        let specs = net.convs();
        let mut cur: String = input.to_owned();
        let mut shape = net.input();
        let mut after = "the graph input".to_owned();
        let mut tensors = Vec::with_capacity(10);
        for layer in net.layers() {
            match layer.kind {
                LayerKind::Conv { index, relu } => {
                    let spec = &specs[index];
                    let i = self.next(&cur, "Conv", &after, spec.name)?;
                    let (w, b) = self.conv(i, spec, shape)?;
                    tensors.push(w);
                    tensors.push(b);
                    cur.clone_from(&self.graph.node[i].output[0]);
                    after = format!("{} ({})", node_label(i, &self.graph.node[i]), spec.name);
                    if relu {
                        let i =
                            self.next(&cur, "Relu", &after, &format!("{}'s ReLU", spec.name))?;
                        let check = self.check(i);
                        check.arity(1, 1)?;
                        check.attributes(&[])?;
                        cur.clone_from(&self.graph.node[i].output[0]);
                        after = format!("{} ({}'s ReLU)", node_label(i, check.node), spec.name);
                    }
                }
                LayerKind::MaxPool => {
                    let i = self.next(&cur, "MaxPool", &after, layer.name)?;
                    self.max_pool(i)?;
                    cur.clone_from(&self.graph.node[i].output[0]);
                    after = format!("{} ({})", node_label(i, &self.graph.node[i]), layer.name);
                }
                LayerKind::Upsample => {
                    let i = self.next(&cur, "Resize", &after, layer.name)?;
                    match self.graph.node[i].op_type.as_str() {
                        "Resize" => self.resize(i, shape)?,
                        _ => self.upsample(i)?,
                    }
                    cur.clone_from(&self.graph.node[i].output[0]);
                    after = format!("{} ({})", node_label(i, &self.graph.node[i]), layer.name);
                }
            }
            shape = layer.output;
        }
        // An optional Sigmoid turns the logit into a probability; the weights are the same.
        (cur, after) = self.skip_no_ops(&cur, &after)?;
        if let Some(cons) = self.consumers.get(cur.as_str())
            && let [(i, 0)] = cons[..]
            && self.graph.node[i].op_type == "Sigmoid"
        {
            let i = self.next(&cur, "Sigmoid", &after, "the optional Sigmoid")?;
            let check = self.check(i);
            check.arity(1, 1)?;
            check.attributes(&[])?;
            cur.clone_from(&self.graph.node[i].output[0]);
            after = format!("{} (Sigmoid)", node_label(i, check.node));
            (cur, after) = self.skip_no_ops(&cur, &after)?;
        }
        if let Some(cons) = self.consumers.get(cur.as_str()) {
            let (i, _) = cons[0];
            return Err(self.check(i).err(format!(
                "follows {after}, which ends the network (conv5's logit or its Sigmoid); \
                 this operator is not part of it"
            )));
        }
        let outputs: Vec<&str> = self.graph.output.iter().map(|o| o.name.as_str()).collect();
        if outputs != [cur.as_str()] {
            return Err(self.graph_error(format!(
                "graph outputs are {outputs:?}; expected only `{cur}`, the output of {after}"
            )));
        }
        if let Some(i) = self
            .visited
            .iter()
            .enumerate()
            .position(|(i, v)| !v && self.graph.node[i].op_type != "Constant")
        {
            return Err(self.check(i).err(
                "is not part of the network's chain Conv-Relu-...-Conv (unsupported operator \
                 or dangling node)",
            ));
        }
        Ok(tensors)
    }

    /// Follow `cur` through the no-op nodes exporters leave in graphs (`Identity`, `Dropout`
    /// in inference mode) that are its only consumer; returns the value the chain continues
    /// with and the description of where it comes from.
    fn skip_no_ops(&mut self, cur: &str, after: &str) -> Result<(String, String)> {
        let (mut cur, mut after) = (cur.to_owned(), after.to_owned());
        loop {
            if self.graph.output.iter().any(|o| o.name == cur) {
                return Ok((cur, after));
            }
            let Some(&[(i, 0)]) = self.consumers.get(cur.as_str()).map(Vec::as_slice) else {
                return Ok((cur, after));
            };
            let node = &self.graph.node[i];
            let check = self.check(i);
            match node.op_type.as_str() {
                "Identity" => {
                    check.arity(1, 1)?;
                    check.attributes(&[])?;
                }
                "Dropout" => self.dropout(i)?,
                _ => return Ok((cur, after)),
            }
            if self.visited[i] {
                return Err(check.err("is reached twice: the graph has a cycle"));
            }
            self.visited[i] = true;
            cur.clone_from(&node.output[0]);
            after = format!("{} ({}, a no-op)", node_label(i, node), node.op_type);
        }
    }

    /// A `Dropout` that is the identity: inference mode (no `training_mode` input, or a
    /// constant false one; before opset 12 Dropout has no such input and always is) with its
    /// optional `mask` output unused. The ratio does not matter in inference mode.
    fn dropout(&self, i: usize) -> Result<()> {
        let check = self.check(i);
        let node = check.node;
        use AttrKind::*;
        if self.opset < 12 {
            check.attributes(&[("ratio", Float)])?;
        } else {
            check.attributes(&[("seed", Int)])?;
        }
        let max_inputs = if self.opset < 12 { 1 } else { 3 };
        let inputs = node
            .input
            .iter()
            .rposition(|n| !n.is_empty())
            .map_or(0, |p| p + 1);
        if inputs == 0 || inputs > max_inputs {
            return Err(check.err(format!(
                "has {inputs} inputs, expected 1 to {max_inputs} in opset {}",
                self.opset
            )));
        }
        match node.output.as_slice() {
            [out] | [out, _] if !out.is_empty() => {}
            outs => {
                return Err(check.err(format!(
                    "has {} outputs, expected the output and an optional mask",
                    outs.len()
                )));
            }
        }
        if let Some(mask) = node.output.get(1).filter(|m| !m.is_empty())
            && (self.consumers.contains_key(mask.as_str())
                || self.graph.output.iter().any(|o| o.name == *mask))
        {
            return Err(check.err(format!(
                "its mask output `{}` is used, so the Dropout is not a no-op",
                clip_name(mask)
            )));
        }
        self.constant(i, 1, "ratio")?;
        if let Some((from, c)) = self.constant(i, 2, "training_mode")? {
            let ConstData::I64(v) = &c.data else {
                return Err(check.err(format!("training_mode {from} is not a boolean")));
            };
            if !c.dims.is_empty() || v.len() != 1 {
                return Err(check.err(format!(
                    "training_mode {from} has shape {:?}, expected a scalar",
                    c.dims
                )));
            }
            if v[0] != 0 {
                return Err(check.err(format!(
                    "training_mode {from} is true: a training-mode Dropout drops activations \
                     at random"
                )));
            }
        }
        Ok(())
    }

    /// The single image input and its type.
    fn image_input(&self) -> Result<&'a str> {
        let inputs: Vec<&ValueInfoProto> = self
            .graph
            .input
            .iter()
            .filter(|i| !self.consts.contains_key(i.name.as_str()))
            .collect();
        let [input] = inputs[..] else {
            let names: Vec<&str> = inputs.iter().map(|i| i.name.as_str()).collect();
            return Err(self.graph_error(format!(
                "has {} inputs {names:?} besides the initializers; expected one image input",
                names.len()
            )));
        };
        if let Some(ty) = input.type_.as_ref() {
            if !ty.has_tensor_type() {
                return Err(self.graph_error(format!("input `{}` is not a tensor", input.name)));
            }
            let tt = ty.tensor_type();
            if tt.elem_type != DT_FLOAT {
                return Err(self.graph_error(format!(
                    "input `{}` has element type {}, expected FLOAT",
                    input.name,
                    dtype_name(tt.elem_type)
                )));
            }
            if let Some(shape) = tt.shape.as_ref() {
                let s = Network::inhand().input();
                let want = [None, Some(s.c), Some(s.h), Some(s.w)];
                let found: Vec<String> = shape
                    .dim
                    .iter()
                    .map(|d| {
                        if d.has_dim_value() {
                            d.dim_value().to_string()
                        } else if d.has_dim_param() {
                            d.dim_param().to_owned()
                        } else {
                            "?".to_owned()
                        }
                    })
                    .collect();
                let ok = shape.dim.len() == 4
                    && shape.dim.iter().zip(want).all(|(d, w)| {
                        !d.has_dim_value()
                            || match w {
                                Some(w) => d.dim_value() == w as i64,
                                None => d.dim_value() >= 1,
                            }
                    });
                if !ok {
                    return Err(self.graph_error(format!(
                        "input `{}` has shape [{}], expected [N, {}, {}, {}] (NCHW)",
                        input.name,
                        found.join(", "),
                        s.c,
                        s.h,
                        s.w
                    )));
                }
            }
        }
        Ok(&input.name)
    }

    /// The node that consumes `cur`, which must be its only consumer, take it as its first
    /// input and be of type `op` (`Resize` also admits `Upsample`).
    fn next(&mut self, cur: &str, op: &str, after: &str, role: &str) -> Result<usize> {
        let (cur, after) = self.skip_no_ops(cur, after)?;
        let (cur, after) = (cur.as_str(), after.as_str());
        let cons = self.consumers.get(cur).map(Vec::as_slice).unwrap_or(&[]);
        if self.graph.output.iter().any(|o| o.name == cur) {
            return Err(self.graph_error(format!(
                "the output `{cur}` of {after} is a graph output, but the network continues \
                 with {op} ({role})"
            )));
        }
        let (i, slot) = match cons {
            [] => {
                return Err(self.graph_error(format!(
                    "the output `{cur}` of {after} is not used; expected {op} ({role}) next"
                )));
            }
            [one] => *one,
            many => {
                let names: Vec<String> = many
                    .iter()
                    .map(|&(i, _)| node_label(i, &self.graph.node[i]))
                    .collect();
                return Err(self.graph_error(format!(
                    "the output `{cur}` of {after} feeds {} nodes {names:?}; the network is a \
                     single chain",
                    many.len()
                )));
            }
        };
        let node = &self.graph.node[i];
        let check = self.check(i);
        let op_ok = node.op_type == op || (op == "Resize" && node.op_type == "Upsample");
        if !op_ok {
            let want = if op == "Resize" {
                "Resize or Upsample"
            } else {
                op
            };
            return Err(check.err(format!(
                "operator not supported here: after {after} the network needs {want} ({role})"
            )));
        }
        if slot != 0 {
            return Err(check.err(format!(
                "takes `{cur}` as input {slot}; expected it as the data input 0"
            )));
        }
        if self.visited[i] {
            return Err(check.err("is reached twice: the graph has a cycle"));
        }
        self.visited[i] = true;
        Ok(i)
    }

    /// The constant feeding input `slot` of node `i`, if that input is given.
    fn constant(&self, i: usize, slot: usize, what: &str) -> Result<Option<(String, Const)>> {
        let node = &self.graph.node[i];
        let Some(name) = node.input.get(slot).filter(|n| !n.is_empty()) else {
            return Ok(None);
        };
        let check = self.check(i);
        let Some((tensor, origin)) = self.consts.get(name.as_str()) else {
            let sparse = self
                .graph
                .sparse_initializer
                .iter()
                .any(|s| s.values.as_ref().is_some_and(|v| v.name == *name));
            let detail = if sparse {
                format!("{what} `{name}` is a sparse initializer, which is not supported")
            } else {
                format!(
                    "{what} (input {slot}) `{name}` is neither an initializer nor the output \
                     of a Constant node"
                )
            };
            return Err(check.err(detail));
        };
        let from = match origin {
            Origin::Initializer => format!("initializer `{name}`"),
            Origin::Node(k) => format!(
                "`{name}` (Constant node {})",
                node_label(*k, &self.graph.node[*k])
            ),
        };
        let c = decode(tensor).map_err(|e| check.err(format!("{what} {from} {e}")))?;
        Ok(Some((from, c)))
    }

    fn conv(&self, i: usize, spec: &ConvSpec, input: Shape) -> Result<(NamedTensor, NamedTensor)> {
        let check = self.check(i);
        use AttrKind::*;
        check.attributes(&[
            ("auto_pad", String),
            ("dilations", Ints),
            ("group", Int),
            ("kernel_shape", Ints),
            ("pads", Ints),
            ("strides", Ints),
        ])?;
        check.arity(2, 3)?;
        check.auto_pad_notset()?;
        check.ints_eq("kernel_shape", &[3, 3], true, "3x3 kernels")?;
        check.ints_eq("pads", &[1, 1, 1, 1], false, "zero padding 1 on every side")?;
        check.ints_eq("strides", &[1, 1], true, "stride 1")?;
        check.ints_eq("dilations", &[1, 1], true, "no dilation")?;
        match check.int("group") {
            None | Some(1) => {}
            Some(g) => {
                return Err(check.err(format!(
                    "group {g} is not supported: the network's convolutions are dense (group 1)"
                )));
            }
        }
        let want_w = vec![spec.cout, input.c, 3, 3];
        let (from, w) = self
            .constant(i, 1, "weight")?
            .ok_or_else(|| check.err("has no weight input"))?;
        let ConstData::F32(w_data) = w.data else {
            return Err(check.err(format!(
                "weight {from} is an integer tensor, expected FLOAT"
            )));
        };
        if w.dims != want_w {
            return Err(check.err(format!(
                "weight {from} has shape {:?}, expected {want_w:?} for {}",
                w.dims, spec.name
            )));
        }
        let bias = match self.constant(i, 2, "bias")? {
            None => vec![0.0; spec.cout],
            Some((from, b)) => {
                let ConstData::F32(b_data) = b.data else {
                    return Err(
                        check.err(format!("bias {from} is an integer tensor, expected FLOAT"))
                    );
                };
                if b.dims != [spec.cout] {
                    return Err(check.err(format!(
                        "bias {from} has shape {:?}, expected [{}] for {}",
                        b.dims, spec.cout, spec.name
                    )));
                }
                b_data
            }
        };
        Ok((
            NamedTensor {
                name: weight_name(spec),
                shape: want_w,
                data: w_data,
            },
            NamedTensor {
                name: bias_name(spec),
                shape: vec![spec.cout],
                data: bias,
            },
        ))
    }

    fn max_pool(&self, i: usize) -> Result<()> {
        let check = self.check(i);
        use AttrKind::*;
        check.attributes(&[
            ("auto_pad", String),
            ("ceil_mode", Int),
            ("dilations", Ints),
            ("kernel_shape", Ints),
            ("pads", Ints),
            ("storage_order", Int),
            ("strides", Ints),
        ])?;
        check.arity(1, 1)?;
        check.auto_pad_notset()?;
        check.ints_eq("kernel_shape", &[2, 2], false, "2x2 pooling windows")?;
        check.ints_eq("strides", &[2, 2], false, "stride 2")?;
        check.ints_eq("pads", &[0, 0, 0, 0], true, "no padding")?;
        check.ints_eq("dilations", &[1, 1], true, "no dilation")?;
        match check.int("ceil_mode") {
            None | Some(0) => {}
            Some(c) => return Err(check.err(format!("ceil_mode {c} is not supported, expected 0"))),
        }
        match check.int("storage_order") {
            None | Some(0) | Some(1) => Ok(()),
            Some(s) => Err(check.err(format!("storage_order {s} is not 0 or 1"))),
        }
    }

    fn nearest_only(&self, i: usize) -> Result<()> {
        let check = self.check(i);
        match check.string("mode")?.as_deref() {
            None | Some("nearest") => Ok(()),
            Some(other) => Err(check.err(format!(
                "mode `{other}` interpolates; the network upsamples by nearest-neighbour \
                 replication (mode `nearest`)"
            ))),
        }
    }

    fn scales_x2(&self, i: usize, scales: &[f32], from: &str) -> Result<()> {
        if scales == [1.0, 1.0, 2.0, 2.0] {
            Ok(())
        } else {
            Err(self.check(i).err(format!(
                "scales {from} are {scales:?}, expected [1.0, 1.0, 2.0, 2.0]"
            )))
        }
    }

    fn upsample(&self, i: usize) -> Result<()> {
        let check = self.check(i);
        use AttrKind::*;
        check.attributes(&[("mode", String), ("scales", Floats)])?;
        check.arity(1, 2)?;
        self.nearest_only(i)?;
        match (check.floats("scales"), self.constant(i, 1, "scales")?) {
            (Some(s), None) => self.scales_x2(i, s, "attribute"),
            (None, Some((from, c))) => match c.data {
                ConstData::F32(s) if c.dims.len() == 1 => self.scales_x2(i, &s, &from),
                _ => Err(check.err(format!("scales {from} are not a 1-D FLOAT tensor"))),
            },
            (Some(_), Some(_)) => Err(check.err("has scales both as attribute and as input")),
            (None, None) => Err(check.err("has no scales (neither attribute nor input 1)")),
        }
    }

    fn resize(&self, i: usize, input: Shape) -> Result<()> {
        let check = self.check(i);
        use AttrKind::*;
        let mut allowed = vec![
            ("coordinate_transformation_mode", String),
            ("cubic_coeff_a", Float),
            ("exclude_outside", Int),
            ("extrapolation_value", Float),
            ("mode", String),
            ("nearest_mode", String),
        ];
        if self.opset >= 18 {
            allowed.extend([
                ("antialias", Int),
                ("axes", Ints),
                ("keep_aspect_ratio_policy", String),
            ]);
        }
        check.attributes(&allowed)?;
        check.arity(if self.opset <= 12 { 3 } else { 1 }, 4)?;
        self.nearest_only(i)?;
        let ctm = check
            .string("coordinate_transformation_mode")?
            .unwrap_or_else(|| "half_pixel".into());
        let nearest = check
            .string("nearest_mode")?
            .unwrap_or_else(|| "round_prefer_floor".into());
        let exact: &[&str] = match ctm.as_str() {
            "asymmetric" => &["floor", "round_prefer_floor"],
            "half_pixel" | "pytorch_half_pixel" | "align_corners" => {
                &["round_prefer_floor", "round_prefer_ceil"]
            }
            "tf_half_pixel_for_nn" if self.opset <= 12 => &["floor"],
            "tf_half_pixel_for_nn" => {
                return Err(check.err(format!(
                    "coordinate_transformation_mode `tf_half_pixel_for_nn` was removed in \
                     opset 13 (this graph is opset {})",
                    self.opset
                )));
            }
            "tf_crop_and_resize" => {
                return Err(check.err(
                    "coordinate_transformation_mode `tf_crop_and_resize` crops to the roi input; \
                     the network upsamples the whole map",
                ));
            }
            "half_pixel_symmetric" => {
                return Err(check.err(
                    "coordinate_transformation_mode `half_pixel_symmetric` only exists from \
                     opset 19",
                ));
            }
            other => {
                return Err(check.err(format!("unknown coordinate_transformation_mode `{other}`")));
            }
        };
        if !["floor", "ceil", "round_prefer_floor", "round_prefer_ceil"].contains(&nearest.as_str())
        {
            return Err(check.err(format!("unknown nearest_mode `{nearest}`")));
        }
        if !exact.contains(&nearest.as_str()) {
            return Err(check.err(format!(
                "coordinate_transformation_mode `{ctm}` with nearest_mode `{nearest}` does not \
                 replicate pixel floor(y/2) into output row/column y at scale 2 (it shifts half \
                 of them by one); exact pairs for `{ctm}` use nearest_mode {exact:?}"
            )));
        }
        let policy = check
            .string("keep_aspect_ratio_policy")?
            .unwrap_or_else(|| "stretch".into());
        if !["stretch", "not_larger", "not_smaller"].contains(&policy.as_str()) {
            return Err(check.err(format!("unknown keep_aspect_ratio_policy `{policy}`")));
        }
        let axes: Vec<usize> = match check.ints("axes") {
            None => (0..4).collect(),
            Some(a) => {
                let mut axes = Vec::with_capacity(a.len());
                for &x in a {
                    let n = if x < 0 { x + 4 } else { x };
                    if !(0..4).contains(&n) || axes.contains(&(n as usize)) {
                        return Err(
                            check.err(format!("axes {a:?} are not distinct axes of a 4-D tensor"))
                        );
                    }
                    axes.push(n as usize);
                }
                axes
            }
        };
        // Input 1 (roi) only matters for tf_crop_and_resize, refused above; it must still be a
        // constant so the graph is the plain chain.
        self.constant(i, 1, "roi")?;
        let scales = self
            .constant(i, 2, "scales")?
            .filter(|(_, c)| c.dims.iter().product::<usize>() > 0);
        let sizes = self
            .constant(i, 3, "sizes")?
            .filter(|(_, c)| c.dims.iter().product::<usize>() > 0);
        let in_dims = [1usize, input.c, input.h, input.w];
        let want_out = [1usize, input.c, 2 * input.h, 2 * input.w];
        match (scales, sizes) {
            (Some((from, c)), None) => {
                let ConstData::F32(s) = c.data else {
                    return Err(check.err(format!("scales {from} are not FLOAT")));
                };
                if c.dims.len() != 1 || s.len() != axes.len() {
                    return Err(check.err(format!(
                        "scales {from} have shape {:?}, expected [{}]",
                        c.dims,
                        axes.len()
                    )));
                }
                let mut full = [1.0f32; 4];
                for (&a, &v) in axes.iter().zip(&s) {
                    full[a] = v;
                }
                let shown = if axes.len() == 4 { s } else { full.to_vec() };
                self.scales_x2(i, &shown, &from)
            }
            (None, Some((from, c))) => {
                let ConstData::I64(s) = c.data else {
                    return Err(check.err(format!("sizes {from} are not INT64")));
                };
                if c.dims.len() != 1 || s.len() != axes.len() {
                    return Err(check.err(format!(
                        "sizes {from} have shape {:?}, expected [{}]",
                        c.dims,
                        axes.len()
                    )));
                }
                let mut scale = [1.0f64; 4];
                let mut out = in_dims;
                let ratios: Vec<f64> = axes
                    .iter()
                    .zip(&s)
                    .map(|(&a, &v)| v as f64 / in_dims[a] as f64)
                    .collect();
                let common = match policy.as_str() {
                    "not_larger" => Some(ratios.iter().copied().fold(f64::INFINITY, f64::min)),
                    "not_smaller" => Some(ratios.iter().copied().fold(f64::NEG_INFINITY, f64::max)),
                    _ => None,
                };
                for (k, &a) in axes.iter().enumerate() {
                    match common {
                        None => {
                            scale[a] = ratios[k];
                            out[a] = usize::try_from(s[k]).unwrap_or(usize::MAX);
                        }
                        Some(r) => {
                            scale[a] = r;
                            out[a] = (r * in_dims[a] as f64).round() as usize;
                        }
                    }
                }
                if out != want_out || scale != [1.0, 1.0, 2.0, 2.0] {
                    return Err(check.err(format!(
                        "sizes {from} {s:?} (keep_aspect_ratio_policy `{policy}`) resize \
                         {in_dims:?} to {out:?}, expected exactly twice the height and width \
                         {want_out:?}"
                    )));
                }
                Ok(())
            }
            (Some(_), Some(_)) => {
                Err(check.err("has both scales and sizes; exactly one may be given"))
            }
            (None, None) => Err(check.err("has neither scales nor sizes")),
        }
    }
}

/// The tensor a `Constant` node produces, from whichever `value*` attribute it has.
fn constant_value<'a>(check: &NodeCheck<'a>) -> Result<Cow<'a, TensorProto>> {
    let node = check.node;
    if node.output.len() != 1 || node.output[0].is_empty() || !node.input.is_empty() {
        return Err(check.err("a Constant node has no inputs and one output"));
    }
    let [a] = &node.attribute[..] else {
        return Err(check.err(format!(
            "has {} attributes, expected exactly one value",
            node.attribute.len()
        )));
    };
    let mut t = TensorProto::new();
    match a.name.as_str() {
        "value" => {
            return a
                .t
                .as_ref()
                .map(Cow::Borrowed)
                .ok_or_else(|| check.err("attribute `value` holds no tensor"));
        }
        "value_float" => {
            t.data_type = DT_FLOAT;
            t.float_data = vec![a.f];
        }
        "value_floats" => {
            t.data_type = DT_FLOAT;
            t.dims = vec![a.floats.len() as i64];
            t.float_data = a.floats.clone();
        }
        "value_int" => {
            t.data_type = DT_INT64;
            t.int64_data = vec![a.i];
        }
        "value_ints" => {
            t.data_type = DT_INT64;
            t.dims = vec![a.ints.len() as i64];
            t.int64_data = a.ints.clone();
        }
        other => {
            return Err(check.err(format!(
                "Constant attribute `{other}` is not supported (expected value, value_float(s) \
                 or value_int(s))"
            )));
        }
    }
    Ok(Cow::Owned(t))
}
