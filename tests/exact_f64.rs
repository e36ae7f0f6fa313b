//! The first exact-equality check of design.md section 3: random float weights quantized to random
//! valid formats (`QuantizedNetwork::from_float`), then the integer golden model
//! (`quant::golden::infer`) and the f64 evaluation of the same quantized network
//! (`quant::fixed::evaluate_f64`: dequantized weights and activations, `floor(v * 2^f_y + 0.5)`
//! then clamp at each layer) must agree exactly on every layer. Every value involved is a
//! dyadic rational of at most 31 significant bits, which f64 holds exactly, so any difference
//! is a bug in one of the two.

use inhand_tests::{float_network, image};
use proptest::prelude::*;
use proptest::strategy::ValueTree;
use proptest::test_runner::{Config, TestRunner};
use quant::fixed::{ParamSaturation, evaluate_f64};
use quant::float::FloatWeights;
use quant::golden::{self, Fmap, GoldenOutputs};
use quant::network::{LayerKind, Network};
use quant::{Formats, QuantError, QuantizedNetwork, Tensor3};

/// Quantize, or `None` when the formats break the accumulator bound (the quantizer must then
/// say which layer).
fn quantize(
    formats: Formats,
    weights: &FloatWeights,
) -> Option<(QuantizedNetwork, [ParamSaturation; 5])> {
    match QuantizedNetwork::from_float(weights, formats, 0) {
        Ok(q) => Some(q),
        Err(QuantError::Range { layer, detail }) => {
            assert!(detail.contains("2^31"), "{layer}: {detail}");
            None
        }
        Err(e) => panic!("valid formats {formats:?} refused: {e}"),
    }
}

/// Golden and f64 must agree on every layer; returns the golden outputs.
fn check_exact(q: &QuantizedNetwork, image: &Tensor3<u8>) -> GoldenOutputs {
    let golden = golden::infer(&q.stream, image).unwrap();
    let f64_layers = evaluate_f64(q, image);
    assert_eq!(golden.layers.len(), f64_layers.len());
    for ((layer, g), f) in Network::inhand()
        .layers()
        .iter()
        .zip(&golden.layers)
        .zip(&f64_layers)
    {
        let gv = g.to_i32();
        assert_eq!(gv.len(), f.len(), "{}", layer.name);
        if let Some(i) = gv.iter().zip(f).position(|(a, b)| a != b) {
            let s = layer.output;
            panic!(
                "{}: feature {} pixel ({}, {}): golden {} f64 {} (formats {:?})",
                layer.name,
                i / s.plane(),
                (i % s.plane()) / s.w,
                i % s.w,
                gv[i],
                f[i],
                q.formats
            );
        }
    }
    golden
}

proptest! {
    #![proptest_config(Config {
        cases: 24,
        failure_persistence: None,
        ..Config::default()
    })]

    #[test]
    fn golden_equals_f64_on_every_layer((formats, weights) in float_network(), img in image()) {
        let q = quantize(formats, &weights);
        prop_assume!(q.is_some());
        let (q, _) = q.unwrap();
        check_exact(&q, &img);
    }
}

/// Saturation the deterministic random cases reach: parameter clipping in the quantizer, and
/// activations / logits beyond their clamp limits (pre-activations from the golden model's own
/// layer inputs).
#[derive(Debug, Default)]
struct Saturation {
    weights: usize,
    biases: usize,
    relu_hi: usize,
    relu_lo: usize,
    logit_hi: usize,
    logit_lo: usize,
}

fn count_saturation(
    q: &QuantizedNetwork,
    image: &Tensor3<u8>,
    out: &GoldenOutputs,
    s: &mut Saturation,
) {
    for (i, layer) in Network::inhand().layers().iter().enumerate() {
        let LayerKind::Conv { index, relu } = layer.kind else {
            continue;
        };
        let input = match i {
            0 => image,
            _ => match &out.layers[i - 1] {
                Fmap::U8(t) => t,
                Fmap::I8(_) => unreachable!(),
            },
        };
        let pre = golden::conv_pre_activation(input, q.stream.conv(index)).unwrap();
        let (lo, hi) = if relu { (0, 255) } else { (-128, 127) };
        let above = pre.data().iter().filter(|&&v| v > hi).count();
        let below = pre.data().iter().filter(|&&v| v < lo).count();
        if relu {
            s.relu_hi += above;
            s.relu_lo += below;
        } else {
            s.logit_hi += above;
            s.logit_lo += below;
        }
    }
}

/// Deterministic cases that must include saturating formats: the exact check holds there too.
#[test]
fn exact_with_saturation() {
    let mut runner = TestRunner::deterministic();
    let (nets, images) = (float_network(), image());
    let mut sat = Saturation::default();
    let mut checked = 0;
    while checked < 10 {
        let (formats, weights) = nets.new_tree(&mut runner).unwrap().current();
        let img = images.new_tree(&mut runner).unwrap().current();
        let Some((q, params)) = quantize(formats, &weights) else {
            continue;
        };
        let out = check_exact(&q, &img);
        sat.weights += params.iter().map(|p| p.weights).sum::<usize>();
        sat.biases += params.iter().map(|p| p.biases).sum::<usize>();
        count_saturation(&q, &img, &out, &mut sat);
        checked += 1;
    }
    eprintln!("{sat:?}");
    assert!(sat.weights > 0 && sat.biases > 0, "{sat:?}");
    assert!(sat.relu_hi > 0 && sat.relu_lo > 0, "{sat:?}");
    assert!(sat.logit_hi > 0 && sat.logit_lo > 0, "{sat:?}");
}

/// Formats at the ends of both shift ranges (bias_shift 0 and 15, out_shift 0 and 31) on every
/// convolution, with the same random weights.
#[test]
fn exact_at_extreme_shifts() {
    let mut runner = TestRunner::deterministic();
    let images = image();
    for (bs, os) in [(0, 0), (15, 0), (0, 31), (15, 31), (7, 1)] {
        let mut f = Formats {
            f_w: [7, 5, 6, 4, 3],
            f_b: [0; 5],
            f_out: [0; 5],
        };
        let mut f_in = quant::fixed::F_INPUT;
        for i in 0..5 {
            f.f_b[i] = f_in + f.f_w[i] - bs;
            f.f_out[i] = f_in + f.f_w[i] - os;
            f_in = f.f_out[i];
        }
        let weights = inhand_tests::float_weights(f)
            .new_tree(&mut runner)
            .unwrap()
            .current();
        let img = images.new_tree(&mut runner).unwrap().current();
        // A refused bound is fine (bias_shift 15 with out_shift 31 can reach 2^31), but then
        // halving every bias must make it acceptable.
        let q = match quantize(f, &weights) {
            Some((q, _)) => q,
            None => {
                let halved = FloatWeights::new(
                    weights
                        .convs()
                        .iter()
                        .map(|c| quant::float::ConvParams {
                            weight: c.weight.clone(),
                            bias: c.bias.iter().map(|b| b / 4.0).collect(),
                        })
                        .collect(),
                )
                .unwrap();
                quantize(f, &halved)
                    .expect("smaller biases fit the bound")
                    .0
            }
        };
        check_exact(&q, &img);
    }
}
