//! The golden integer model: exactly the arithmetic of design.md section 3, which is what the FPGA,
//! the simulator and the microcontroller reference compute (CMSIS-NN legacy q7 convention).
//!
//! ```text
//! acc  = (bias << bias_shift) + sum_{c,ky,kx} w[c][ky][kx] * x[c][y+ky-1][x+kx-1]   (zero outside)
//! acc += out_shift > 0 ? 1 << (out_shift - 1) : 0
//! y    = acc >> out_shift                       (arithmetic: floor)
//! out  = clamp(y, 0, 255) after ReLU layers, clamp(y, -128, 127) for the logit
//! ```
//!
//! This is the fast path: each convolution's input is widened once into zero-padded i16 planes
//! holding two input features interleaved per pixel, and a strip of 32 output pixels keeps its
//! i32 accumulators in registers while every (feature pair, tap) is added with one i16
//! multiply-add per pair of products (pmaddwd: SSE2, the x86-64 baseline, or AVX2 when the CPU
//! has it; plain Rust elsewhere). Each tap product fits an i16 (|w| <= 128, x <= 255) and the
//! record's accumulator bound keeps the i32 sum exact, so every path computes the same bits. The
//! integration tests compare it to a plain loop-by-loop reference on random records.

use crate::error::{QuantError, Result};
use crate::network::{IMAGE_CHANNELS, LANES, Layer, LayerKind, Network, Shape, TAPS};
use crate::record::{RecordStream, WeightRecord};
use crate::tensor::{Tensor3, max_pool, upsample};

/// Where two feature maps first differ: `(channel, y, x, left value, right value)`.
pub type Difference = (usize, usize, usize, i32, i32);

/// One layer's output: u8 activations, or the i8 logit of the last layer.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Fmap {
    U8(Tensor3<u8>),
    I8(Tensor3<i8>),
}

impl Fmap {
    pub fn shape(&self) -> Shape {
        match self {
            Fmap::U8(t) => t.shape(),
            Fmap::I8(t) => t.shape(),
        }
    }

    /// Value at `(c, y, x)` widened to i32.
    pub fn get(&self, c: usize, y: usize, x: usize) -> i32 {
        match self {
            Fmap::U8(t) => t.get(c, y, x) as i32,
            Fmap::I8(t) => t.get(c, y, x) as i32,
        }
    }

    /// All values widened to i32, in `[C, H, W]` order.
    pub fn to_i32(&self) -> Vec<i32> {
        match self {
            Fmap::U8(t) => t.data().iter().map(|&v| v as i32).collect(),
            Fmap::I8(t) => t.data().iter().map(|&v| v as i32).collect(),
        }
    }

    /// The first position where `self` and `other` differ; maps of different shapes are an
    /// error naming both.
    pub fn first_difference(&self, other: &Fmap) -> Result<Option<Difference>> {
        let s = self.shape();
        if s != other.shape() {
            return Err(QuantError::Shape {
                what: "compared feature maps",
                detail: format!("{s} against {}", other.shape()),
            });
        }
        let (a, b) = (self.to_i32(), other.to_i32());
        Ok(a.iter()
            .zip(&b)
            .position(|(x, y)| x != y)
            .map(|i| (i / s.plane(), (i % s.plane()) / s.w, i % s.w, a[i], b[i])))
    }
}

/// Every layer's output of one golden inference, in program order.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct GoldenOutputs {
    pub layers: Vec<Fmap>,
}

impl GoldenOutputs {
    /// The i8 logit map (1 x 72 x 88).
    pub fn logits(&self) -> &Tensor3<i8> {
        match self.layers.last() {
            Some(Fmap::I8(t)) => t,
            _ => unreachable!("the last layer is the i8 logit"),
        }
    }

    /// The binary mask: logit > threshold.
    pub fn mask(&self, threshold: i8) -> Vec<bool> {
        self.logits()
            .data()
            .iter()
            .map(|&v| v > threshold)
            .collect()
    }
}

/// Output pixels computed together: the accumulators of one strip stay in registers while
/// every (input-feature pair, tap) is added to them.
const STRIP: usize = 32;

/// Pre-activation integer output of one convolution: `acc >> out_shift` before clamping, for
/// every output feature (the quantizer counts saturation on it). A map of more than
/// [`LANES`] features, more than the records hold, is an error.
pub fn conv_pre_activation(input: &Tensor3<u8>, records: &[WeightRecord]) -> Result<Tensor3<i32>> {
    let s = input.shape();
    if s.c > LANES {
        return Err(QuantError::Shape {
            what: "convolution input",
            detail: format!("{} features, the records hold {LANES}", s.c),
        });
    }
    Ok(conv_with(Kernel::detect(), input, records))
}

/// [`conv_pre_activation`] with a chosen kernel (the unit tests run every available one); the
/// input has at most [`LANES`] features.
fn conv_with(kernel: Kernel, input: &Tensor3<u8>, records: &[WeightRecord]) -> Tensor3<i32> {
    let s = input.shape();
    let mut out = Tensor3::zeros(Shape::new(records.len(), s.h, s.w));
    if out.data().is_empty() {
        return out;
    }
    let pairs = PairedInput::new(input);
    let mut weights = vec![0u32; pairs.np * TAPS];
    for (o, r) in records.iter().enumerate() {
        // Weight pairs: `w(2p, t)` in the low half, `w(2p + 1, t)` in the high half (0 for the
        // odd feature past the map's last one), the operand of one pmaddwd.
        for p in 0..pairs.np {
            for t in 0..TAPS {
                let lo = r.weight(2 * p, t) as i16 as u16 as u32;
                let hi = if 2 * p + 1 < s.c {
                    r.weight(2 * p + 1, t) as i16 as u16 as u32
                } else {
                    0
                };
                weights[p * TAPS + t] = lo | hi << 16;
            }
        }
        let round = if r.out_shift > 0 {
            1i32 << (r.out_shift - 1)
        } else {
            0
        };
        let feature = Feature {
            weights: &weights,
            init: ((r.bias as i32) << r.bias_shift) + round,
            shift: r.out_shift as u32,
        };
        kernel.run(&pairs, &feature, out.plane_mut(o));
    }
    out
}

/// One output feature as the kernels take it.
struct Feature<'a> {
    /// Packed weight pair of each (pair, tap), index `p * 9 + t`.
    weights: &'a [u32],
    /// `(bias << bias_shift) + rounding constant`.
    init: i32,
    shift: u32,
}

/// The input of one convolution as i16 feature pairs interleaved per pixel:
/// `data[((p * (h + 2) + y) * pw + x) * 2 + j]` is feature `2p + j` at padded position `(y, x)`.
/// Rows have one zero pixel of padding on each side and more on the right up to a whole number
/// of strips, so every tap of every strip reads inside the buffer and the padding supplies the
/// zeros of design.md section 3.
struct PairedInput {
    data: Vec<i16>,
    h: usize,
    w: usize,
    /// Feature pairs (`ceil(C / 2)`).
    np: usize,
    /// Padded row length in pixels.
    pw: usize,
    /// i16 values of one pair's padded plane.
    plane: usize,
}

impl PairedInput {
    fn new(input: &Tensor3<u8>) -> Self {
        let s = input.shape();
        let (h, w) = (s.h, s.w);
        let np = s.c.div_ceil(2);
        let pw = w.div_ceil(STRIP) * STRIP + 2;
        let plane = (h + 2) * pw * 2;
        let mut data = vec![0i16; np * plane];
        for c in 0..s.c {
            let src = input.plane(c);
            for y in 0..h {
                let dst = (c / 2) * plane + ((y + 1) * pw + 1) * 2 + c % 2;
                for (x, &v) in src[y * w..(y + 1) * w].iter().enumerate() {
                    data[dst + 2 * x] = v as i16;
                }
            }
        }
        Self {
            data,
            h,
            w,
            np,
            pw,
            plane,
        }
    }

    /// The `2 * STRIP` interleaved values under tap `t` of pair `p` for the strip at `(y, x0)`.
    #[inline(always)]
    fn window(&self, p: usize, t: usize, y: usize, x0: usize) -> &[i16; 2 * STRIP] {
        let at = p * self.plane + ((y + t / 3) * self.pw + x0 + t % 3) * 2;
        self.data[at..at + 2 * STRIP]
            .try_into()
            .expect("padded rows hold every strip")
    }

    /// Offset (in i16) of tap `t`'s window from the strip's own position, `(ky * pw + kx) * 2`.
    #[cfg(target_arch = "x86_64")]
    fn tap_offsets(&self) -> [usize; TAPS] {
        std::array::from_fn(|t| ((t / 3) * self.pw + t % 3) * 2)
    }

    /// Offset (in i16) of the strip at `(y, x0)` in pair 0: its tap (0, 0) window starts there.
    #[cfg(target_arch = "x86_64")]
    fn strip_offset(&self, y: usize, x0: usize) -> usize {
        (y * self.pw + x0) * 2
    }

    /// Shift the strip at `(y, x0)` and store its pixels inside the map.
    #[inline(always)]
    fn store(&self, plane: &mut [i32], y: usize, x0: usize, acc: [i32; STRIP], shift: u32) {
        let n = STRIP.min(self.w - x0);
        let row = &mut plane[y * self.w + x0..y * self.w + x0 + n];
        for (d, a) in row.iter_mut().zip(acc) {
            *d = a >> shift;
        }
    }
}

/// The strip kernels: the same sums, in plain Rust or with x86 multiply-add instructions.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kernel {
    #[cfg_attr(target_arch = "x86_64", allow(dead_code))]
    Portable,
    #[cfg(target_arch = "x86_64")]
    Sse2,
    #[cfg(target_arch = "x86_64")]
    Avx2,
}

impl Kernel {
    /// The fastest kernel this CPU runs.
    fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                Kernel::Avx2
            } else {
                Kernel::Sse2
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        Kernel::Portable
    }

    fn run(self, x: &PairedInput, f: &Feature, plane: &mut [i32]) {
        match self {
            Kernel::Portable => plane_portable(x, f, plane),
            // SAFETY: SSE2 is part of the x86-64 baseline.
            #[cfg(target_arch = "x86_64")]
            Kernel::Sse2 => unsafe { x86::plane_sse2(x, f, plane) },
            // SAFETY: `detect` (or the test that chose it) saw AVX2 on this CPU.
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx2 => unsafe { x86::plane_avx2(x, f, plane) },
        }
    }
}

/// One output feature in plain Rust.
fn plane_portable(x: &PairedInput, f: &Feature, plane: &mut [i32]) {
    for y in 0..x.h {
        for x0 in (0..x.w).step_by(STRIP) {
            let mut acc = [f.init; STRIP];
            for p in 0..x.np {
                for t in 0..TAPS {
                    let k = f.weights[p * TAPS + t];
                    let (k0, k1) = (k as u16 as i16 as i32, (k >> 16) as u16 as i16 as i32);
                    let src = x.window(p, t, y, x0);
                    for (i, a) in acc.iter_mut().enumerate() {
                        *a += src[2 * i] as i32 * k0 + src[2 * i + 1] as i32 * k1;
                    }
                }
            }
            x.store(plane, y, x0, acc, f.shift);
        }
    }
}

/// pmaddwd multiplies i16 pairs and adds both products into one i32 lane. Each product fits an
/// i16 (|w| <= 128, x <= 255), so the lane is exact, and the record's accumulator bound
/// (< 2^31) keeps every i32 sum exact: the results are those of design.md section 3 bit for bit.
#[cfg(target_arch = "x86_64")]
mod x86 {
    use std::arch::x86_64::*;

    use super::{Feature, PairedInput, STRIP, TAPS};

    /// Check once per feature what the raw loads below rely on: every window of every strip
    /// (last pair, last row, last strip, tap (2, 2), all `2 * STRIP` values) lies inside the
    /// buffer. By construction it does: rows `y + ky <= h + 1` of `h + 2`, columns
    /// `x0 + kx + STRIP - 1 <= pw - 1`.
    fn check_bounds(x: &PairedInput, f: &Feature) {
        if x.np == 0 {
            return; // no input features: no loads
        }
        let last_strip = (x.w - 1) / STRIP * STRIP;
        let end = (x.np - 1) * x.plane
            + x.strip_offset(x.h - 1, last_strip)
            + x.tap_offsets()[TAPS - 1]
            + 2 * STRIP;
        assert!(end <= x.data.len() && f.weights.len() >= x.np * TAPS);
    }

    /// One output feature, a strip of 32 pixels in eight SSE2 accumulators.
    #[target_feature(enable = "sse2")]
    pub(super) fn plane_sse2(x: &PairedInput, f: &Feature, plane: &mut [i32]) {
        const N: usize = STRIP / 4;
        check_bounds(x, f);
        let taps = x.tap_offsets();
        for y in 0..x.h {
            for x0 in (0..x.w).step_by(STRIP) {
                let mut a = [_mm_set1_epi32(f.init); N];
                let strip = x.strip_offset(y, x0);
                for p in 0..x.np {
                    let k: &[u32; TAPS] = f.weights[p * TAPS..][..TAPS].try_into().unwrap();
                    // SAFETY: inside `data` (see `check_bounds`).
                    let base = unsafe { x.data.as_ptr().add(p * x.plane + strip) };
                    for (&off, &k) in taps.iter().zip(k) {
                        let k = _mm_set1_epi32(k as i32);
                        for (i, a) in a.iter_mut().enumerate() {
                            // SAFETY: the window of `2 * STRIP` i16 at `base + off` is inside
                            // `data` (see `check_bounds`); load i reads 8 of them.
                            let v = unsafe { _mm_loadu_si128(base.add(off + 8 * i).cast()) };
                            *a = _mm_add_epi32(*a, _mm_madd_epi16(v, k));
                        }
                    }
                }
                let mut acc = [0i32; STRIP];
                for (i, a) in a.into_iter().enumerate() {
                    // SAFETY: `acc` holds STRIP i32; store i writes 4 of them.
                    unsafe { _mm_storeu_si128(acc.as_mut_ptr().add(4 * i).cast(), a) };
                }
                x.store(plane, y, x0, acc, f.shift);
            }
        }
    }

    /// One output feature, a strip of 32 pixels in four AVX2 accumulators.
    #[target_feature(enable = "avx2")]
    pub(super) fn plane_avx2(x: &PairedInput, f: &Feature, plane: &mut [i32]) {
        const N: usize = STRIP / 8;
        check_bounds(x, f);
        let taps = x.tap_offsets();
        for y in 0..x.h {
            for x0 in (0..x.w).step_by(STRIP) {
                let mut a = [_mm256_set1_epi32(f.init); N];
                let strip = x.strip_offset(y, x0);
                for p in 0..x.np {
                    let k: &[u32; TAPS] = f.weights[p * TAPS..][..TAPS].try_into().unwrap();
                    // SAFETY: inside `data` (see `check_bounds`).
                    let base = unsafe { x.data.as_ptr().add(p * x.plane + strip) };
                    for (&off, &k) in taps.iter().zip(k) {
                        let k = _mm256_set1_epi32(k as i32);
                        for (i, a) in a.iter_mut().enumerate() {
                            // SAFETY: the window of `2 * STRIP` i16 at `base + off` is inside
                            // `data` (see `check_bounds`); load i reads 16 of them.
                            let v = unsafe { _mm256_loadu_si256(base.add(off + 16 * i).cast()) };
                            *a = _mm256_add_epi32(*a, _mm256_madd_epi16(v, k));
                        }
                    }
                }
                let mut acc = [0i32; STRIP];
                for (i, a) in a.into_iter().enumerate() {
                    // SAFETY: `acc` holds STRIP i32; store i writes 8 of them.
                    unsafe { _mm256_storeu_si256(acc.as_mut_ptr().add(8 * i).cast(), a) };
                }
                x.store(plane, y, x0, acc, f.shift);
            }
        }
    }
}

/// Run the golden model on a `[3, 72, 88]` image; any other shape is an error naming it.
pub fn infer(stream: &RecordStream, image: &Tensor3<u8>) -> Result<GoldenOutputs> {
    let want = Network::inhand().input();
    if image.shape() != want {
        return Err(QuantError::Shape {
            what: "golden model input",
            detail: format!("image is {}, the network takes {want}", image.shape()),
        });
    }
    Ok(GoldenOutputs {
        layers: run(stream, Network::inhand().layers(), image),
    })
}

/// Run the network's layer program on an RGB image of any height and width the layers allow:
/// both multiples of 4 (two 2x2 poolings, then two x2 upsamplings back to the image size) and
/// not 0. The simulator runs configurable image sizes; this is their golden model. Each layer
/// keeps its features; only the planes change size.
pub fn infer_any(stream: &RecordStream, image: &Tensor3<u8>) -> Result<GoldenOutputs> {
    let s = image.shape();
    if s.c != IMAGE_CHANNELS
        || s.h == 0
        || s.w == 0
        || !s.h.is_multiple_of(4)
        || !s.w.is_multiple_of(4)
    {
        return Err(QuantError::Shape {
            what: "golden model input",
            detail: format!(
                "image is {s}; the layers take {IMAGE_CHANNELS} planes whose height and width \
                 are non-zero multiples of 4"
            ),
        });
    }
    Ok(GoldenOutputs {
        layers: run(stream, Network::inhand().layers(), image),
    })
}

/// Run layers `first..` of the program on `input` (the output of layer `first - 1`, or the
/// image when `first` is 0) and return their outputs. The quantizer uses it to re-run only the
/// layers a format change affects. A `first` past the program or an input of another shape
/// than that layer's is an error.
pub fn infer_from(stream: &RecordStream, first: usize, input: &Tensor3<u8>) -> Result<Vec<Fmap>> {
    let all = Network::inhand().layers();
    let Some(layers) = all.get(first..).filter(|l| !l.is_empty()) else {
        return Err(QuantError::Shape {
            what: "golden model start layer",
            detail: format!("layer {first} of a program of {} layers", all.len()),
        });
    };
    if input.shape() != layers[0].input {
        return Err(QuantError::Shape {
            what: "golden model input",
            detail: format!(
                "{} takes {}, the input is {}",
                layers[0].name,
                layers[0].input,
                input.shape()
            ),
        });
    }
    Ok(run(stream, layers, input))
}

/// The layers on `input`, whose planes are the first layer's or scaled alike; its features
/// are the first layer's.
fn run(stream: &RecordStream, layers: &[Layer], input: &Tensor3<u8>) -> Vec<Fmap> {
    let mut out: Vec<Fmap> = Vec::with_capacity(layers.len());
    for layer in layers {
        let x = match out.last() {
            None => input,
            Some(Fmap::U8(t)) => t,
            Some(Fmap::I8(_)) => unreachable!("only the last layer produces logits"),
        };
        let y = match layer.kind {
            LayerKind::Conv { index, relu } => {
                let pre = conv_with(Kernel::detect(), x, stream.conv(index));
                if relu {
                    Fmap::U8(pre.map(|v| v.clamp(0, 255) as u8))
                } else {
                    Fmap::I8(pre.map(|v| v.clamp(-128, 127) as i8))
                }
            }
            LayerKind::MaxPool => Fmap::U8(max_pool(x)),
            LayerKind::Upsample => Fmap::U8(upsample(x)),
        };
        out.push(y);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    use inhand_tests::SplitMix as Rng;

    fn kernels() -> Vec<Kernel> {
        #[allow(unused_mut)]
        let mut k = vec![Kernel::Portable];
        #[cfg(target_arch = "x86_64")]
        {
            k.push(Kernel::Sse2);
            if std::arch::is_x86_feature_detected!("avx2") {
                k.push(Kernel::Avx2);
            }
        }
        k
    }

    /// Every kernel gives the same pre-activations on maps around the strip width, with
    /// extreme weights, biases and shifts; and the plain loop of design.md section 3 agrees on a
    /// sample of pixels.
    #[test]
    fn kernels_agree() {
        let mut rng = Rng(7);
        for (c, h, w) in [
            (0, 2, 3),
            (1, 1, 1),
            (3, 4, 31),
            (4, 3, 32),
            (5, 2, 33),
            (12, 3, 64),
            (6, 2, 88),
            (12, 5, 90),
            (11, 1, 7),
        ] {
            let shape = Shape::new(c, h, w);
            let data = (0..shape.len())
                .map(|_| match rng.next_u64() % 4 {
                    0 => 0,
                    1 => 255,
                    _ => rng.next_u64() as u8,
                })
                .collect();
            let input = Tensor3::from_vec(shape, data).unwrap();
            let records: Vec<WeightRecord> = (0..5)
                .map(|_| {
                    let mut r = WeightRecord {
                        bias: rng.next_u64() as i16 / 4,
                        bias_shift: (rng.next_u64() % 13) as u8,
                        out_shift: (rng.next_u64() % 31) as u8,
                        ..WeightRecord::default()
                    };
                    for wt in &mut r.weights[..c * TAPS] {
                        *wt = match rng.next_u64() % 4 {
                            0 => -128,
                            1 => 127,
                            _ => rng.next_u64() as i8,
                        };
                    }
                    r
                })
                .collect();
            let want = conv_with(Kernel::Portable, &input, &records);
            for k in kernels() {
                assert_eq!(conv_with(k, &input, &records), want, "{k:?} at {shape}");
            }
            for (o, r) in records.iter().enumerate() {
                for (y, x) in [(0, 0), (h - 1, w - 1), (h / 2, w / 2)] {
                    let mut acc = ((r.bias as i64) << r.bias_shift)
                        + if r.out_shift > 0 {
                            1 << (r.out_shift - 1)
                        } else {
                            0
                        };
                    for ch in 0..c {
                        for t in 0..TAPS {
                            let (iy, ix) = (y + t / 3, x + t % 3);
                            if (1..=h).contains(&iy) && (1..=w).contains(&ix) {
                                acc +=
                                    r.weight(ch, t) as i64 * input.get(ch, iy - 1, ix - 1) as i64;
                            }
                        }
                    }
                    assert_eq!(want.get(o, y, x) as i64, acc >> r.out_shift);
                }
            }
        }
    }
}
