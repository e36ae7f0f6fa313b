//! The golden model (`quant::golden`) against a plain loop-by-loop transcription of design.md
//! section 3, written here independently of it: per output feature, per output pixel,
//! `acc = (bias << bias_shift) + sum over c, ky, kx` with zero padding, round half up, arithmetic
//! shift, clamp; plain 2x2 max pooling and nearest x2 upsampling loops.
//!
//! The reference accumulates in i64 and asserts that |acc| < 2^31, so it also checks the
//! accumulator bound that `RecordStream::new` promises. It counts the corner cases it meets
//! (exact halves of both signs, saturation at 0 / 255 / -128 / 127) so that a test can assert
//! that the random data really exercises them.

use inhand_tests::{ACC_LIMIT, image, make_valid, record, records, small_map, stream};
use proptest::prelude::*;
use proptest::strategy::ValueTree;
use proptest::test_runner::{Config, TestRunner};
use quant::golden::{self, Fmap};
use quant::network::{LANES, LayerKind, Network, Shape, TAPS};
use quant::{RecordStream, Tensor3, WeightRecord};

/// Corner cases the reference met.
#[derive(Clone, Copy, Debug, Default)]
struct Events {
    /// Accumulators exactly half-way between two outputs (`acc mod 2^s == 2^(s-1)`, s > 0),
    /// non-negative and negative: round half up must go up on both.
    half_pos: usize,
    half_neg: usize,
    /// Pre-activations above 255 / below 0 in ReLU layers.
    relu_hi: usize,
    relu_lo: usize,
    /// Pre-activations above 127 / below -128 in the logit layer.
    logit_hi: usize,
    logit_lo: usize,
    /// Pre-activations exactly on a clamp limit (not saturated, but the edge of it).
    on_limit: usize,
    /// Outputs strictly inside the clamp range.
    inside: usize,
}

/// A map as the reference keeps it: i32 values, `[C, H, W]`.
#[derive(Clone, Debug, PartialEq, Eq)]
struct Map {
    shape: Shape,
    v: Vec<i32>,
}

impl Map {
    fn from_u8(t: &Tensor3<u8>) -> Self {
        Self {
            shape: t.shape(),
            v: t.data().iter().map(|&x| x as i32).collect(),
        }
    }

    fn at(&self, c: usize, y: usize, x: usize) -> i32 {
        self.v[(c * self.shape.h + y) * self.shape.w + x]
    }
}

/// design.md section 3 for one record, one output pixel: the pre-activation `acc >> out_shift`.
fn reference_pixel(input: &Map, r: &WeightRecord, y: usize, x: usize, ev: &mut Events) -> i32 {
    let s = input.shape;
    let mut acc: i64 = (r.bias as i64) << r.bias_shift;
    for c in 0..s.c {
        for ky in 0..3 {
            for kx in 0..3 {
                let iy = y as i64 + ky as i64 - 1;
                let ix = x as i64 + kx as i64 - 1;
                if iy < 0 || ix < 0 || iy >= s.h as i64 || ix >= s.w as i64 {
                    continue; // zero padding
                }
                let w = r.weights[c * 9 + ky * 3 + kx] as i64;
                acc += w * input.at(c, iy as usize, ix as usize) as i64;
            }
        }
    }
    let shift = r.out_shift as u32;
    if shift > 0 {
        let m = 1i64 << shift;
        if acc.rem_euclid(m) == m / 2 {
            if acc < 0 {
                ev.half_neg += 1;
            } else {
                ev.half_pos += 1;
            }
        }
        acc += 1i64 << (shift - 1);
    }
    assert!(
        acc.unsigned_abs() < ACC_LIMIT,
        "accumulator {acc} of a valid record leaves i32"
    );
    // Arithmetic shift: floor division by 2^shift.
    (acc.div_euclid(1i64 << shift)) as i32
}

/// One convolution: pre-activations of every record, `[records, H, W]`.
fn reference_conv_pre(input: &Map, records: &[WeightRecord], ev: &mut Events) -> Map {
    let s = input.shape;
    let mut v = Vec::with_capacity(records.len() * s.plane());
    for r in records {
        for y in 0..s.h {
            for x in 0..s.w {
                v.push(reference_pixel(input, r, y, x, ev));
            }
        }
    }
    Map {
        shape: Shape::new(records.len(), s.h, s.w),
        v,
    }
}

/// Clamp with event counting.
fn clamp(pre: Map, lo: i32, hi: i32, relu: bool, ev: &mut Events) -> Map {
    let v = pre
        .v
        .iter()
        .map(|&p| {
            if p > hi {
                if relu {
                    ev.relu_hi += 1
                } else {
                    ev.logit_hi += 1
                }
            } else if p < lo {
                if relu {
                    ev.relu_lo += 1
                } else {
                    ev.logit_lo += 1
                }
            } else if p == lo || p == hi {
                ev.on_limit += 1;
            } else {
                ev.inside += 1;
            }
            p.clamp(lo, hi)
        })
        .collect();
    Map {
        shape: pre.shape,
        v,
    }
}

fn reference_pool(input: &Map) -> Map {
    let s = input.shape;
    let out = Shape::new(s.c, s.h / 2, s.w / 2);
    let mut v = Vec::with_capacity(out.len());
    for c in 0..out.c {
        for y in 0..out.h {
            for x in 0..out.w {
                let a = input.at(c, 2 * y, 2 * x);
                let b = input.at(c, 2 * y, 2 * x + 1);
                let d = input.at(c, 2 * y + 1, 2 * x);
                let e = input.at(c, 2 * y + 1, 2 * x + 1);
                v.push(a.max(b).max(d).max(e));
            }
        }
    }
    Map { shape: out, v }
}

fn reference_upsample(input: &Map) -> Map {
    let s = input.shape;
    let out = Shape::new(s.c, s.h * 2, s.w * 2);
    let mut v = Vec::with_capacity(out.len());
    for c in 0..out.c {
        for y in 0..out.h {
            for x in 0..out.w {
                v.push(input.at(c, y / 2, x / 2));
            }
        }
    }
    Map { shape: out, v }
}

/// The whole program, every layer's output.
fn reference_infer(stream: &RecordStream, image: &Tensor3<u8>, ev: &mut Events) -> Vec<Map> {
    let mut x = Map::from_u8(image);
    let mut out = Vec::new();
    for layer in Network::inhand().layers() {
        x = match layer.kind {
            LayerKind::Conv { index, relu } => {
                let pre = reference_conv_pre(&x, stream.conv(index), ev);
                if relu {
                    clamp(pre, 0, 255, true, ev)
                } else {
                    clamp(pre, -128, 127, false, ev)
                }
            }
            LayerKind::MaxPool => reference_pool(&x),
            LayerKind::Upsample => reference_upsample(&x),
        };
        assert_eq!(x.shape, layer.output, "{}", layer.name);
        out.push(x.clone());
    }
    out
}

/// Compare golden and reference on every layer; the first difference names layer and pixel.
fn compare_network(stream: &RecordStream, image: &Tensor3<u8>, ev: &mut Events) {
    let want = reference_infer(stream, image, ev);
    let got = golden::infer(stream, image).unwrap();
    assert_eq!(got.layers.len(), want.len());
    for ((layer, g), w) in Network::inhand()
        .layers()
        .iter()
        .zip(&got.layers)
        .zip(&want)
    {
        let logit = matches!(layer.kind, LayerKind::Conv { relu: false, .. });
        assert_eq!(matches!(g, Fmap::I8(_)), logit, "{}: map type", layer.name);
        assert_eq!(g.shape(), w.shape, "{}", layer.name);
        let gv = g.to_i32();
        if let Some(i) = gv.iter().zip(&w.v).position(|(a, b)| a != b) {
            let s = w.shape;
            panic!(
                "{}: feature {} pixel ({}, {}) golden {} reference {}",
                layer.name,
                i / s.plane(),
                (i % s.plane()) / s.w,
                i % s.w,
                gv[i],
                w.v[i]
            );
        }
    }
}

/// Compare `conv_pre_activation` with the reference on one map.
fn compare_conv(input: &Tensor3<u8>, recs: &[WeightRecord], ev: &mut Events) {
    let want = reference_conv_pre(&Map::from_u8(input), recs, ev);
    let got = golden::conv_pre_activation(input, recs).unwrap();
    assert_eq!(got.shape(), want.shape);
    assert_eq!(got.data(), &want.v[..], "input {input:?} records {recs:?}");
}

/// A small map together with 1-4 records whose Cin is the map's plane count.
fn small_conv() -> impl Strategy<Value = (Tensor3<u8>, Vec<WeightRecord>)> {
    small_map().prop_flat_map(|m| {
        let cin = m.shape().c;
        (Just(m), proptest::collection::vec(record(cin), 1..=4))
    })
}

fn config(cases: u32) -> Config {
    Config {
        cases,
        // Shrunk failures are kept as the named regression tests below, not as files.
        failure_persistence: None,
        ..Config::default()
    }
}

proptest! {
    #![proptest_config(config(24))]

    /// Full 88x72 networks: every layer of the golden model equals the reference.
    #[test]
    fn golden_equals_reference_on_every_layer(s in stream(), img in image()) {
        compare_network(&s, &img, &mut Events::default());
    }
}

proptest! {
    #![proptest_config(config(2000))]

    /// Small maps of 1-12 planes and 1-9 x 1-11 pixels: the border handling of every tap.
    #[test]
    fn conv_pre_activation_equals_reference_on_small_maps((m, recs) in small_conv()) {
        compare_conv(&m, &recs, &mut Events::default());
    }
}

/// The random data really reach the corners: exact halves of both signs and saturation at all
/// four limits, in full networks and in small maps (deterministic seeds, so the counts are
/// stable); the generated records hold the extreme weights, biases and shifts.
#[test]
fn random_data_hit_rounding_and_saturation_edges() {
    let mut runner = TestRunner::deterministic();
    let mut ev = Events::default();
    let (mut w_min, mut w_max, mut b_min, mut b_max) = (0, 0, 0, 0);
    let (mut bs0, mut bs15, mut os0, mut os31) = (0, 0, 0, 0);
    let mut images_0_255 = (0, 0);
    let (st, im) = (stream(), image());
    for _ in 0..16 {
        let s = st.new_tree(&mut runner).unwrap().current();
        let img = im.new_tree(&mut runner).unwrap().current();
        for r in s.records() {
            w_min += r.weights.iter().filter(|&&w| w == i8::MIN).count();
            w_max += r.weights.iter().filter(|&&w| w == i8::MAX).count();
            b_min += (r.bias == i16::MIN) as usize;
            b_max += (r.bias == i16::MAX) as usize;
            bs0 += (r.bias_shift == 0) as usize;
            bs15 += (r.bias_shift == 15) as usize;
            os0 += (r.out_shift == 0) as usize;
            os31 += (r.out_shift == 31) as usize;
        }
        images_0_255.0 += img.data().iter().all(|&p| p == 0) as usize;
        images_0_255.1 += img.data().iter().all(|&p| p == 255) as usize;
        compare_network(&s, &img, &mut ev);
    }
    let sc = small_conv();
    for _ in 0..300 {
        let (m, recs) = sc.new_tree(&mut runner).unwrap().current();
        compare_conv(&m, &recs, &mut ev);
    }
    eprintln!("{ev:?}");
    eprintln!(
        "weights -128 {w_min} 127 {w_max}; biases min {b_min} max {b_max}; \
         bias_shift 0 {bs0} 15 {bs15}; out_shift 0 {os0} 31 {os31}; images {images_0_255:?}"
    );
    assert!(ev.half_pos > 0 && ev.half_neg > 0, "{ev:?}");
    assert!(ev.relu_hi > 0 && ev.relu_lo > 0, "{ev:?}");
    assert!(ev.logit_hi > 0 && ev.logit_lo > 0, "{ev:?}");
    assert!(ev.on_limit > 0 && ev.inside > 0, "{ev:?}");
    assert!(w_min > 0 && w_max > 0 && b_min > 0 && b_max > 0);
    assert!(bs0 > 0 && bs15 > 0 && os0 > 0 && os31 > 0);
}

/// The full-network comparison also sees all-0 and all-255 images (the strategy's constants).
#[test]
fn constant_images() {
    let mut runner = TestRunner::deterministic();
    let s = stream().new_tree(&mut runner).unwrap().current();
    let shape = Network::inhand().input();
    for v in [0u8, 255] {
        compare_network(
            &s,
            &Tensor3::from_vec(shape, vec![v; shape.len()]).unwrap(),
            &mut Events::default(),
        );
    }
}

/// Hand-computed: round half up goes up for both signs (1.5 -> 2, -1.5 -> -1, -0.5 -> 0),
/// and with `out_shift` 0 there is no rounding constant at all.
#[test]
fn round_half_up_on_both_signs() {
    let one = Tensor3::from_vec(Shape::new(1, 1, 1), vec![3u8]).unwrap();
    let rec = |centre: i8, bias: i16, out_shift: u8| {
        let mut r = WeightRecord {
            bias,
            out_shift,
            ..WeightRecord::default()
        };
        r.weights[4] = centre;
        r
    };
    let cases = [
        (rec(1, 0, 1), 2),   // 3/2 = 1.5 -> 2
        (rec(0, -3, 1), -1), // -1.5 -> -1
        (rec(0, -1, 1), 0),  // -0.5 -> 0
        (rec(0, -2, 2), 0),  // -0.5 -> 0
        (rec(0, -6, 2), -1), // -1.5 -> -1
        (rec(1, -4, 1), 0),  // -0.5 -> 0
        (rec(0, -5, 0), -5), // no rounding at shift 0
        (rec(-1, 0, 0), -3),
        (rec(1, -6, 2), -1), // -0.75 -> -1
    ];
    for (r, want) in cases {
        let got = golden::conv_pre_activation(&one, &[r]).unwrap();
        assert_eq!(got.data(), &[want], "{r:?}");
        compare_conv(&one, &[r], &mut Events::default());
    }
}

/// The largest accumulators a valid record allows, with every tap at 255: no i32 overflow in
/// the golden model (the i16 tap products and the i32 sum).
#[test]
fn accumulator_next_to_the_bound() {
    let input = Tensor3::from_vec(Shape::new(LANES, 3, 3), vec![255u8; LANES * 9]).unwrap();
    // Positive: 108 * 127 * 255 + 32661 << 15 + 2^30 = 2,147,475,052 < 2^31.
    let mut pos = WeightRecord {
        weights: [127; LANES * TAPS],
        bias: 32661,
        bias_shift: 15,
        out_shift: 31,
    };
    assert!(pos.accumulator_bound() < ACC_LIMIT);
    assert_eq!(
        golden::conv_pre_activation(&input, &[pos])
            .unwrap()
            .get(0, 1, 1),
        0
    );
    pos.out_shift = 0;
    pos.bias_shift = 15;
    pos.bias = i16::MAX;
    assert!(pos.accumulator_bound() < ACC_LIMIT);
    assert_eq!(
        golden::conv_pre_activation(&input, &[pos])
            .unwrap()
            .get(0, 1, 1),
        108 * 127 * 255 + (32767 << 15)
    );
    // Negative: -108 * 128 * 255 - 2^30 + 2^29 = -540,396,032, floor(/2^30) = -1.
    let mut neg = WeightRecord {
        weights: [-128; LANES * TAPS],
        bias: i16::MIN,
        bias_shift: 15,
        out_shift: 30,
    };
    assert!(neg.accumulator_bound() < ACC_LIMIT);
    assert_eq!(
        golden::conv_pre_activation(&input, &[neg])
            .unwrap()
            .get(0, 1, 1),
        -1
    );
    neg.out_shift = 0;
    assert_eq!(
        golden::conv_pre_activation(&input, &[neg])
            .unwrap()
            .get(0, 1, 1),
        -108 * 128 * 255 - (1 << 30)
    );
    for r in [pos, neg] {
        compare_conv(&input, &[r], &mut Events::default());
    }
}

/// `make_valid` keeps the worst generated record inside the bound.
#[test]
fn make_valid_repairs_the_worst_record() {
    let r = make_valid(WeightRecord {
        weights: [-128; LANES * TAPS],
        bias: i16::MIN,
        bias_shift: 15,
        out_shift: 31,
    });
    assert!(r.accumulator_bound() < ACC_LIMIT);
    assert_eq!(r.bias, i16::MIN / 2);
    // And the repaired record is accepted in a stream.
    let mut runner = TestRunner::deterministic();
    let mut all: Vec<WeightRecord> = Vec::new();
    for spec in Network::inhand().convs() {
        all.extend(
            records(spec.cin, spec.cout)
                .new_tree(&mut runner)
                .unwrap()
                .current(),
        );
    }
    all[12] = r;
    RecordStream::new(all).expect("repaired record is valid");
}
