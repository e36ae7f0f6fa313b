//! The design.md section 2 network as a burn module (Fast Reactive Grasping Fig. 3): five 3x3 convolutions with zero
//! padding 1 and bias, ReLU after conv1-conv4, two 2x2/2 max pools after conv2 and two nearest x2
//! upsamplings before conv4; conv5 gives the logit. It converts to and from `quant`'s
//! [`FloatWeights`] so training starts from, and ends in, the tensors `inhand quantize` reads.

use burn::module::Param;
use burn::nn::PaddingConfig2d;
use burn::nn::conv::Conv2d;
use burn::prelude::*;
use burn::tensor::activation::relu;
use burn::tensor::module::max_pool2d;
use burn::tensor::ops::MaxPoolOptions;

use quant::FloatWeights;
use quant::float::ConvParams;
use quant::network::Network;

/// The trainable network.
#[derive(Module, Debug)]
pub struct InhandNet {
    conv1: Conv2d,
    conv2: Conv2d,
    conv3: Conv2d,
    conv4: Conv2d,
    conv5: Conv2d,
}

fn conv(params: &ConvParams, cin: usize, cout: usize, device: &Device) -> Conv2d {
    let weight = Tensor::<4>::from_data(
        TensorData::new(params.weight.clone(), [cout, cin, 3, 3]),
        device,
    );
    let bias = Tensor::<1>::from_data(TensorData::new(params.bias.clone(), [cout]), device);
    Conv2d {
        weight: Param::from_tensor(weight),
        bias: Some(Param::from_tensor(bias)),
        stride: [1, 1],
        kernel_size: [3, 3],
        dilation: [1, 1],
        groups: 1,
        padding: PaddingConfig2d::Explicit(1, 1, 1, 1),
    }
}

fn params(conv: &Conv2d) -> ConvParams {
    let weight = conv.weight.val().into_data();
    let bias = conv
        .bias
        .as_ref()
        .expect("every convolution of the network has a bias")
        .val()
        .into_data();
    ConvParams {
        weight: weight.try_to_vec::<f32>().expect("float32 weights"),
        bias: bias.try_to_vec::<f32>().expect("float32 bias"),
    }
}

/// Nearest-neighbour x2 upsampling as broadcast copies (`[n,c,h,w] -> [n,c,2h,2w]`), the same
/// mapping as `quant::tensor::upsample`; its gradient sums the four copies.
fn upsample2(x: Tensor<4>) -> Tensor<4> {
    let [n, c, h, w] = x.dims();
    x.reshape([n, c, h, 1, w, 1])
        .expand([n, c, h, 2, w, 2])
        .reshape([n, c, 2 * h, 2 * w])
}

impl InhandNet {
    /// A network holding `weights`, on `device`.
    pub fn from_weights(weights: &FloatWeights, device: &Device) -> Self {
        let specs = Network::inhand().convs();
        let mut c = weights
            .convs()
            .iter()
            .zip(&specs)
            .map(|(p, s)| conv(p, s.cin, s.cout, device));
        let mut next = || c.next().expect("FloatWeights holds the five convolutions");
        Self {
            conv1: next(),
            conv2: next(),
            conv3: next(),
            conv4: next(),
            conv5: next(),
        }
    }

    /// The current parameters as `quant` float weights (PyTorch names `conv1.weight`, ...);
    /// refused when a parameter is not finite.
    pub fn to_weights(&self) -> quant::Result<FloatWeights> {
        FloatWeights::new(
            [
                &self.conv1,
                &self.conv2,
                &self.conv3,
                &self.conv4,
                &self.conv5,
            ]
            .into_iter()
            .map(params)
            .collect(),
        )
    }

    /// Logits `[n, 1, 72, 88]` of images `[n, 3, 72, 88]` (values `pixel / 256`).
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let pool = || MaxPoolOptions::new([2, 2]);
        let x = relu(self.conv1.forward(x));
        let x = relu(self.conv2.forward(x));
        let x = max_pool2d(x, pool());
        let x = max_pool2d(x, pool());
        let x = relu(self.conv3.forward(x));
        let x = upsample2(upsample2(x));
        let x = relu(self.conv4.forward(x));
        self.conv5.forward(x)
    }
}
