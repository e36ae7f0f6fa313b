//! The quantizer on small synthetic calibration sets: formats follow the ranges, the design.md
//! section 3 limits hold, and impossible layers are refused by name.

use quant::fixed::{ConvFormat, Formats, QuantizedNetwork};
use quant::float::{ConvParams, FloatWeights};
use quant::image::Sample;
use quant::network::Shape;
use quant::quantize::{MaskReference, QuantizeOptions, quantize};
use quant::{QuantError, Tensor3};

mod common;

use inhand_tests::XorShift64 as XorShift;

fn random_weights(seed: u64, scale: f32) -> FloatWeights {
    common::random_weights(seed, |s| scale * 1.7 / ((s.cin * 9) as f32).sqrt(), 0.05)
}

fn samples(seed: u64, n: usize) -> Vec<Sample> {
    let mut rng = XorShift(seed);
    (0..n)
        .map(|i| {
            let data = (0..3 * 72 * 88)
                .map(|_| (rng.next_u64() >> 56) as u8)
                .collect();
            Sample {
                path: format!("img{i}.png").into(),
                image: Tensor3::from_vec(Shape::new(3, 72, 88), data).unwrap(),
                mask: None,
            }
        })
        .collect()
}

#[test]
fn formats_follow_ranges_and_limits() {
    let w = random_weights(7, 1.0);
    let set = samples(1, 3);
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
    assert_eq!(report.reference, MaskReference::Float);
    assert!(report.float.is_none());
    assert!(report.refinement.is_empty());
    for (i, l) in report.layers.iter().enumerate() {
        let f = q.formats.conv(i);
        assert_eq!(l.format, f);
        // Weights: 8 bits with a sign bit, integer length ceil(log2(max|w|)).
        let wmax = l.weight_range[0].abs().max(l.weight_range[1].abs()) as f64;
        assert_eq!(f.f_w, 7 - wmax.log2().ceil() as i32, "{}", l.name);
        assert!(
            (0..=15).contains(&f.bias_shift()) && (0..=31).contains(&f.out_shift()),
            "{}",
            l.name
        );
        assert!(l.accumulator_bound < 1 << 31);
    }
    assert_eq!(q.formats.conv(0).f_in, 8);
    for i in 1..5 {
        assert_eq!(q.formats.conv(i).f_in, q.formats.conv(i - 1).f_out);
    }
}

#[test]
fn refinement_never_lowers_calibration_accuracy() {
    let w = random_weights(11, 1.0);
    let set = samples(2, 3);
    let (_, report) = quantize(&w, &set, QuantizeOptions::default(), &()).expect("quantizes");
    assert!(report.fixed.pixel_accuracy >= report.initial_pixel_accuracy);
    let mut last = report.initial_pixel_accuracy;
    for step in &report.refinement {
        assert!(step.pixel_accuracy >= last, "{step:?}");
        assert_ne!(step.from, step.to);
        last = step.pixel_accuracy;
    }
    // Without ground truth, the reference is the float model, so "fixed" is the agreement.
    assert_eq!(report.fixed, report.fixed_vs_float);
}

#[test]
fn out_of_range_formats_name_the_layer() {
    let w = random_weights(3, 1.0);
    let mut f = Formats {
        f_w: [7; 5],
        f_b: [15; 5],
        f_out: [6; 5],
    };
    // conv3: f_in 6 + f_w 7 - f_b 15 = -2.
    f.f_b[2] = 15;
    f.f_b[0] = 10;
    f.f_b[1] = 10;
    let err = QuantizedNetwork::from_float(&w, f, 0).expect_err("bias_shift -2");
    match err {
        QuantError::Range { layer, detail } => {
            assert_eq!(layer, "conv3");
            assert!(detail.contains("bias_shift"), "{detail}");
        }
        other => panic!("unexpected {other}"),
    }
    let c = ConvFormat {
        f_in: 8,
        f_w: 7,
        f_b: 10,
        f_out: 16,
    };
    let err = c.check("conv4").expect_err("out_shift -1");
    assert!(
        err.to_string().contains("conv4") && err.to_string().contains("out_shift"),
        "{err}"
    );
}

#[test]
fn accumulator_overflow_is_refused_by_layer() {
    // Tiny weights and a huge bias force bias_shift 15 and out_shift 31: the rounding constant
    // plus the shifted bias reach 2^31.
    let mut convs: Vec<ConvParams> = random_weights(5, 1.0).convs().to_vec();
    convs[0].weight.iter_mut().for_each(|v| *v = 1e-3);
    convs[0].bias.iter_mut().for_each(|v| *v = 30000.0);
    let w = FloatWeights::new(convs).expect("valid");
    let err = quantize(&w, &samples(4, 1), QuantizeOptions::default(), &()).expect_err("overflow");
    let msg = err.to_string();
    assert!(
        msg.starts_with("layer conv1:") && msg.contains("2^31"),
        "{msg}"
    );
}

#[test]
fn empty_calibration_set_is_refused() {
    let err = quantize(
        &random_weights(1, 1.0),
        &[],
        QuantizeOptions::default(),
        &(),
    )
    .expect_err("empty");
    assert!(matches!(err, QuantError::EmptyImageFolder { .. }), "{err}");
}

#[test]
fn nan_weights_are_refused_by_name() {
    let mut convs: Vec<ConvParams> = random_weights(5, 1.0).convs().to_vec();
    convs[3].bias[2] = f32::NAN;
    let err = FloatWeights::new(convs).expect_err("NaN");
    let msg = err.to_string();
    assert!(
        msg.contains("conv4.bias") && msg.contains("index 2"),
        "{msg}"
    );
}
