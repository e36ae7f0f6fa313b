//! The deterministic inputs of the `inference` bench, shared with the `bench_onnx` example
//! that hands the same float network and image to ONNX Runtime (`tools/ort_bench.py`).

use inhand_tests::SplitMix;
use quant::float::{ConvParams, FloatWeights};
use quant::network::{LANES, Network, TAPS};
use quant::{RecordStream, Tensor3, WeightRecord};

/// The generator, seeded as the bench always was; draw the image, then the records, then the
/// float weights.
pub fn rng() -> SplitMix {
    SplitMix(0x1a2b_3c4d_5e6f_7788)
}

/// A camera-like image: smooth gradients plus noise in every plane.
pub fn image(rng: &mut SplitMix) -> Tensor3<u8> {
    let shape = Network::inhand().input();
    let mut t = Tensor3::zeros(shape);
    for c in 0..shape.c {
        for y in 0..shape.h {
            for x in 0..shape.w {
                let v = (x * 2 + y * (c + 1)) as i64 + rng.range(-20, 20);
                t.set(c, y, x, v.clamp(0, 255) as u8);
            }
        }
    }
    t
}

/// Dense random records whose shifts keep the activations in range, like a quantizer's.
pub fn records(rng: &mut SplitMix) -> RecordStream {
    let mut out = Vec::new();
    for spec in Network::inhand().convs() {
        for _ in 0..spec.cout {
            let mut r = WeightRecord {
                bias: rng.range(-2000, 2000) as i16,
                bias_shift: rng.range(0, 4) as u8,
                out_shift: rng.range(8, 11) as u8,
                ..WeightRecord::default()
            };
            for w in &mut r.weights[..spec.cin * TAPS] {
                *w = rng.range(-128, 127) as i8;
            }
            debug_assert!(spec.cin <= LANES);
            out.push(r);
        }
    }
    RecordStream::new(out).expect("benchmark records are valid")
}

/// Random float weights in He-like ranges.
pub fn float_weights(rng: &mut SplitMix) -> FloatWeights {
    let convs = Network::inhand()
        .convs()
        .iter()
        .map(|s| {
            let scale = (2.0 / (s.cin * TAPS) as f32).sqrt();
            ConvParams {
                weight: (0..s.cout * s.cin * TAPS)
                    .map(|_| rng.unit() * scale)
                    .collect(),
                bias: (0..s.cout).map(|_| rng.unit() * 0.1).collect(),
            }
        })
        .collect();
    FloatWeights::new(convs).expect("benchmark weights are valid")
}
