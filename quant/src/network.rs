//! The layer program of the in-hand segmentation network (Fast Reactive Grasping, section III-B, Fig. 3 and
//! Table I; design.md section 2).
//!
//! The network is fixed: the FPGA's program control walks exactly this list, so it is data here
//! rather than something a user configures. Everything else (record counts, workloads, the
//! microcontroller stream order) is derived from it.
//!
//! # The workload discrepancy
//! The paper's Table I prints 2.05 MOP for convolution 3 and a 16.77 MOP total. Its own runtime,
//! OPS columns and the 3.58 GOPS mean only agree with convolution 3 running at 18x22 with 12 input
//! and 12 output features, i.e. 0.513 MOP, which gives the true total of 15,225,408
//! multiplications that [`Network::multiplications`] computes. We report 15.23 MOP.

use std::fmt;

/// Width of a finger-camera image (OV2640 configured to 88x72, RGB888).
pub const IMAGE_WIDTH: usize = 88;
/// Height of a finger-camera image.
pub const IMAGE_HEIGHT: usize = 72;
/// Colour planes of a camera image.
pub const IMAGE_CHANNELS: usize = 3;
/// Input lanes of the convolution unit: no layer may have more input features.
pub const LANES: usize = 12;
/// Kernel taps per lane (3x3).
pub const TAPS: usize = 9;
/// Bytes of one weight record (design.md section 4).
pub const RECORD_BYTES: usize = 112;

/// Height, width and channel count of a feature map.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Shape {
    pub c: usize,
    pub h: usize,
    pub w: usize,
}

impl Shape {
    pub const fn new(c: usize, h: usize, w: usize) -> Self {
        Self { c, h, w }
    }

    /// Number of values in the map.
    pub const fn len(&self) -> usize {
        self.c * self.h * self.w
    }

    /// Pixels of one plane.
    pub const fn plane(&self) -> usize {
        self.h * self.w
    }

    pub const fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

impl fmt::Display for Shape {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}x{}x{}", self.h, self.w, self.c)
    }
}

/// What a layer computes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LayerKind {
    /// 3x3 convolution, stride 1, zero padding 1, with bias. `relu` layers produce u8
    /// activations; the last convolution (no ReLU) produces the i8 logit.
    Conv {
        /// Index among the convolutions (0 for conv1 ... 4 for conv5).
        index: usize,
        relu: bool,
    },
    /// 2x2 max pooling with stride 2.
    MaxPool,
    /// Nearest-neighbour upsampling by 2.
    Upsample,
}

/// One step of the layer program.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Layer {
    /// Name used in tables, dumps and error messages (`conv1`, `pool1`, `up1`, ...).
    pub name: &'static str,
    pub kind: LayerKind,
    pub input: Shape,
    pub output: Shape,
}

impl Layer {
    /// Multiplications this layer performs (0 for pooling and upsampling).
    pub fn multiplications(&self) -> u64 {
        match self.kind {
            LayerKind::Conv { .. } => (self.output.len() * self.input.c * TAPS) as u64,
            LayerKind::MaxPool | LayerKind::Upsample => 0,
        }
    }

    /// The convolution index of a conv layer.
    pub fn conv_index(&self) -> Option<usize> {
        match self.kind {
            LayerKind::Conv { index, .. } => Some(index),
            _ => None,
        }
    }
}

/// A convolution of the program, as the weight records and importers see it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ConvSpec {
    /// Tensor-name stem in PyTorch `state_dict`s: `conv1` ... `conv5`.
    pub name: &'static str,
    /// Position of the layer in the program.
    pub layer: usize,
    pub cin: usize,
    pub cout: usize,
    pub relu: bool,
    /// Index of this convolution's first record in the stream.
    pub first_record: usize,
}

const H: usize = IMAGE_HEIGHT;
const W: usize = IMAGE_WIDTH;

const LAYERS: [Layer; 9] = [
    Layer {
        name: "conv1",
        kind: LayerKind::Conv {
            index: 0,
            relu: true,
        },
        input: Shape::new(3, H, W),
        output: Shape::new(12, H, W),
    },
    Layer {
        name: "conv2",
        kind: LayerKind::Conv {
            index: 1,
            relu: true,
        },
        input: Shape::new(12, H, W),
        output: Shape::new(12, H, W),
    },
    Layer {
        name: "pool1",
        kind: LayerKind::MaxPool,
        input: Shape::new(12, H, W),
        output: Shape::new(12, H / 2, W / 2),
    },
    Layer {
        name: "pool2",
        kind: LayerKind::MaxPool,
        input: Shape::new(12, H / 2, W / 2),
        output: Shape::new(12, H / 4, W / 4),
    },
    Layer {
        name: "conv3",
        kind: LayerKind::Conv {
            index: 2,
            relu: true,
        },
        input: Shape::new(12, H / 4, W / 4),
        output: Shape::new(12, H / 4, W / 4),
    },
    Layer {
        name: "up1",
        kind: LayerKind::Upsample,
        input: Shape::new(12, H / 4, W / 4),
        output: Shape::new(12, H / 2, W / 2),
    },
    Layer {
        name: "up2",
        kind: LayerKind::Upsample,
        input: Shape::new(12, H / 2, W / 2),
        output: Shape::new(12, H, W),
    },
    Layer {
        name: "conv4",
        kind: LayerKind::Conv {
            index: 3,
            relu: true,
        },
        input: Shape::new(12, H, W),
        output: Shape::new(6, H, W),
    },
    Layer {
        name: "conv5",
        kind: LayerKind::Conv {
            index: 4,
            relu: false,
        },
        input: Shape::new(6, H, W),
        output: Shape::new(1, H, W),
    },
];

/// The fixed encoder-decoder program of design.md section 2.
#[derive(Clone, Copy, Debug, Default)]
pub struct Network;

impl Network {
    /// The network of Fast Reactive Grasping.
    pub const fn inhand() -> Self {
        Network
    }

    /// All nine layers in program order.
    pub fn layers(&self) -> &'static [Layer] {
        &LAYERS
    }

    /// The input image shape (3 x 72 x 88).
    pub fn input(&self) -> Shape {
        LAYERS[0].input
    }

    /// The five convolutions in stream order.
    pub fn convs(&self) -> [ConvSpec; 5] {
        const NAMES: [&str; 5] = ["conv1", "conv2", "conv3", "conv4", "conv5"];
        let mut out = [ConvSpec {
            name: "",
            layer: 0,
            cin: 0,
            cout: 0,
            relu: false,
            first_record: 0,
        }; 5];
        let mut first = 0;
        for (layer, l) in LAYERS.iter().enumerate() {
            if let LayerKind::Conv { index, relu } = l.kind {
                out[index] = ConvSpec {
                    name: NAMES[index],
                    layer,
                    cin: l.input.c,
                    cout: l.output.c,
                    relu,
                    first_record: first,
                };
                first += l.output.c;
            }
        }
        out
    }

    /// Records in one inference's stream (one per output feature of every convolution): 43.
    pub fn record_count(&self) -> usize {
        self.convs().iter().map(|c| c.cout).sum()
    }

    /// Multiplications of one inference: 15,225,408.
    pub fn multiplications(&self) -> u64 {
        LAYERS.iter().map(Layer::multiplications).sum()
    }

    /// Find a layer by name.
    pub fn layer_index(&self, name: &str) -> Option<usize> {
        LAYERS.iter().position(|l| l.name == name)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn workload_matches_spec() {
        let net = Network::inhand();
        let per_layer: Vec<u64> = net.layers().iter().map(Layer::multiplications).collect();
        assert_eq!(
            per_layer,
            [
                2_052_864, 8_211_456, 0, 0, 513_216, 0, 0, 4_105_728, 342_144
            ]
        );
        assert_eq!(net.multiplications(), 15_225_408);
        assert_eq!(net.record_count(), 43);
        assert_eq!(net.record_count() * RECORD_BYTES, 4_816);
    }

    #[test]
    fn shapes_chain() {
        let layers = Network::inhand().layers();
        for pair in layers.windows(2) {
            assert_eq!(
                pair[0].output, pair[1].input,
                "{} -> {}",
                pair[0].name, pair[1].name
            );
        }
        assert!(layers.iter().all(|l| l.input.c <= LANES));
    }

    #[test]
    fn conv_specs_in_stream_order() {
        let convs = Network::inhand().convs();
        let firsts: Vec<usize> = convs.iter().map(|c| c.first_record).collect();
        assert_eq!(firsts, [0, 12, 24, 36, 42]);
        assert_eq!(
            convs.map(|c| (c.cin, c.cout)),
            [(3, 12), (12, 12), (12, 12), (12, 6), (6, 1)]
        );
        assert!(!convs[4].relu && convs[..4].iter().all(|c| c.relu));
    }
}
