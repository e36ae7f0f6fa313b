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
//! This is the fast path (design.md section 12.1): each convolution's input is widened once
//! into zero-padded planes of 32-bit words, each holding two input features as i16 halves, and a
//! strip of 16 output positions keeps the i32 accumulators of six output features in registers
//! while every (feature pair, tap) is added with one i16 multiply-add per pair of products
//! (AVX2 `vpmaddwd` when the CPU has it; plain Rust elsewhere). Each tap product fits an i16
//! (|w| <= 128, x <= 255) and the record's accumulator bound keeps the i32 sum exact, so every
//! path computes the same bits; the layers' outputs leave the kernel already shifted and
//! clamped (saturating packs). [`Golden`] keeps the maps and the scratch between inferences.
//! The unit tests compare the kernels to a plain loop-by-loop reference on random records.

use crate::error::{QuantError, Result};
use crate::network::{IMAGE_CHANNELS, LANES, Layer, LayerKind, Network, Shape, TAPS};
use crate::record::{RecordStream, WeightRecord};
use crate::tensor::{Tensor3, max_pool_u8_into, upsample_into};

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

/// Output positions of one strip: two vectors of eight i32 accumulators per output feature.
const STRIP: usize = 16;

/// Output features computed together over one strip: each (feature pair, tap) window is
/// loaded once and multiplied by the weights of all of them.
const BLOCK: usize = 6;

/// Pre-activation integer output of one convolution: `acc >> out_shift` before clamping, for
/// every output feature (the quantizer counts saturation on it). A map of more than
/// [`LANES`] features, more than the records hold, is an error.
pub fn conv_pre_activation(input: &Tensor3<u8>, records: &[WeightRecord]) -> Result<Tensor3<i32>> {
    check_lanes(input)?;
    let s = input.shape();
    let mut out = Tensor3::zeros(Shape::new(records.len(), s.h, s.w));
    conv_into(
        Kernel::detect(),
        &mut Scratch::default(),
        input,
        records,
        &mut out,
    );
    Ok(out)
}

/// [`conv_pre_activation`] computed literally, one output value at a time, as design.md
/// section 3 writes it (i64 sums, zero padding by bounds tests): the reference the fast path is
/// tested against.
pub fn conv_pre_activation_reference(
    input: &Tensor3<u8>,
    records: &[WeightRecord],
) -> Result<Tensor3<i32>> {
    check_lanes(input)?;
    let s = input.shape();
    let mut out = Tensor3::zeros(Shape::new(records.len(), s.h, s.w));
    for (o, r) in records.iter().enumerate() {
        let round = if r.out_shift > 0 {
            1i64 << (r.out_shift - 1)
        } else {
            0
        };
        for y in 0..s.h {
            for x in 0..s.w {
                let mut acc = ((r.bias as i64) << r.bias_shift) + round;
                for c in 0..s.c {
                    for t in 0..TAPS {
                        let (iy, ix) = (y + t / 3, x + t % 3);
                        if (1..=s.h).contains(&iy) && (1..=s.w).contains(&ix) {
                            acc += r.weight(c, t) as i64 * input.get(c, iy - 1, ix - 1) as i64;
                        }
                    }
                }
                out.set(o, y, x, (acc >> r.out_shift) as i32);
            }
        }
    }
    Ok(out)
}

fn check_lanes(input: &Tensor3<u8>) -> Result<()> {
    let c = input.shape().c;
    if c > LANES {
        return Err(QuantError::Shape {
            what: "convolution input",
            detail: format!("{c} features, the records hold {LANES}"),
        });
    }
    Ok(())
}

/// The kernels' flat output planes of one convolution, `n` positions each: the shifted sums
/// `acc >> out_shift` themselves (pre-activations), or clamped into the layer's output range
/// (u8 after the ReLU layers, i8 for the logit) and stored as bytes.
enum Flat<'a> {
    I32(&'a mut [i32]),
    U8(&'a mut [u8]),
    I8(&'a mut [u8]),
}

impl Flat<'_> {
    /// Planes `o0..` of the same kind.
    fn planes_from(&mut self, o0: usize, n: usize) -> Flat<'_> {
        match self {
            Flat::I32(v) => Flat::I32(&mut v[o0 * n..]),
            Flat::U8(v) => Flat::U8(&mut v[o0 * n..]),
            Flat::I8(v) => Flat::I8(&mut v[o0 * n..]),
        }
    }

    fn len(&self) -> usize {
        match self {
            Flat::I32(v) => v.len(),
            Flat::U8(v) | Flat::I8(v) => v.len(),
        }
    }

    /// The values of one strip of plane `o` starting at position `i`, clamped as this kind
    /// says (the portable kernel's store).
    fn store(&mut self, o: usize, n: usize, i: usize, v: &[i32; STRIP]) {
        match self {
            Flat::I32(d) => d[o * n + i..][..STRIP].copy_from_slice(v),
            Flat::U8(d) => {
                for (d, &v) in d[o * n + i..][..STRIP].iter_mut().zip(v) {
                    *d = v.clamp(0, 255) as u8;
                }
            }
            Flat::I8(d) => {
                for (d, &v) in d[o * n + i..][..STRIP].iter_mut().zip(v) {
                    *d = v.clamp(-128, 127) as i8 as u8;
                }
            }
        }
    }
}

/// A map element a convolution writes: the pre-activation (i32), a ReLU layer's u8 or the
/// logit's i8.
trait OutValue: Copy + Default {
    /// The flat planes of this kind in `scratch`, `len` values of stale contents (the kernels
    /// write every one).
    fn flat(scratch: &mut Scratch, len: usize) -> Flat<'_>;
    /// Copy plane `o` out of `flat` (rows of `pw` positions, the first `dst.len() / h` of
    /// them pixels) into `dst`.
    fn compact(flat: &Flat, o: usize, n: usize, pw: usize, dst: &mut [Self]);
}

/// The first `len` values of `v`, grown with zeros when it is shorter; the values already
/// there stay (whoever takes the slice writes all of it).
fn grown<T: Copy + Default>(v: &mut Vec<T>, len: usize) -> &mut [T] {
    if v.len() < len {
        v.resize(len, T::default());
    }
    &mut v[..len]
}

fn compact_rows<S: Copy, T>(src: &[S], pw: usize, dst: &mut [T], f: impl Fn(S) -> T) {
    let w = pw - 2;
    for (row, src) in dst.chunks_exact_mut(w).zip(src.chunks(pw)) {
        for (d, &v) in row.iter_mut().zip(src) {
            *d = f(v);
        }
    }
}

impl OutValue for i32 {
    fn flat(scratch: &mut Scratch, len: usize) -> Flat<'_> {
        Flat::I32(grown(&mut scratch.words, len))
    }

    fn compact(flat: &Flat, o: usize, n: usize, pw: usize, dst: &mut [Self]) {
        if let Flat::I32(v) = flat {
            compact_rows(&v[o * n..(o + 1) * n], pw, dst, |v| v);
        }
    }
}

impl OutValue for u8 {
    fn flat(scratch: &mut Scratch, len: usize) -> Flat<'_> {
        Flat::U8(grown(&mut scratch.bytes, len))
    }

    fn compact(flat: &Flat, o: usize, n: usize, pw: usize, dst: &mut [Self]) {
        if let Flat::U8(v) = flat {
            compact_rows(&v[o * n..(o + 1) * n], pw, dst, |v| v);
        }
    }
}

impl OutValue for i8 {
    fn flat(scratch: &mut Scratch, len: usize) -> Flat<'_> {
        Flat::I8(grown(&mut scratch.bytes, len))
    }

    fn compact(flat: &Flat, o: usize, n: usize, pw: usize, dst: &mut [Self]) {
        if let Flat::I8(v) = flat {
            compact_rows(&v[o * n..(o + 1) * n], pw, dst, |v| v as i8);
        }
    }
}

/// The buffers a convolution works in, kept across the layers of one inference so that each
/// layer reuses the memory of the one before instead of asking the allocator (and the kernel,
/// for fresh pages) again.
#[derive(Default)]
struct Scratch {
    /// The paired input of one band (see [`PairedInput`]).
    pairs: Vec<u32>,
    /// Flat pre-activation planes of one band.
    words: Vec<i32>,
    /// Flat clamped planes of one band.
    bytes: Vec<u8>,
}

/// Output rows of one band: a convolution is computed band by band, like the accelerator's
/// line buffers, so its scratch holds `BAND + 2` widened input rows and `BAND` output rows
/// (some 30 kB for the network's widest layers, reused by every band and layer) instead of
/// whole widened maps.
const BAND: usize = 8;

/// Run one convolution with `kernel` (the unit tests run every available one) on an input of
/// at most [`LANES`] features into `out` (`records.len()` planes of the input's size): the
/// shifted sums, clamped into `T`'s range (none for i32), band of [`BAND`] rows by band.
fn conv_into<T: OutValue>(
    kernel: Kernel,
    scratch: &mut Scratch,
    input: &Tensor3<u8>,
    records: &[WeightRecord],
    out: &mut Tensor3<T>,
) {
    let s = input.shape();
    if records.is_empty() || s.h == 0 || s.w == 0 {
        return;
    }
    let w = PackedWeights::new(records, s.c, s.c.div_ceil(2));
    let mut pairs = std::mem::take(&mut scratch.pairs);
    for y0 in (0..s.h).step_by(BAND) {
        let rows = BAND.min(s.h - y0);
        let x = PairedInput::band(input, y0, rows, &mut pairs);
        let mut flat = T::flat(scratch, records.len() * x.n);
        let mut o0 = 0;
        while o0 < records.len() {
            let o = BLOCK.min(records.len() - o0);
            kernel.run(&x, &w, o0, o, &mut flat.planes_from(o0, x.n));
            o0 += o;
        }
        for o in 0..records.len() {
            let dst = &mut out.plane_mut(o)[y0 * s.w..(y0 + rows) * s.w];
            T::compact(&flat, o, x.n, x.pw, dst);
        }
    }
    scratch.pairs = pairs;
}

/// The records of one convolution as the kernels take them.
struct PackedWeights {
    /// Weight pair of each (input pair, tap, output feature) at `(p * 9 + t) * cout + o`:
    /// `w(2p, t)` in the low half, `w(2p + 1, t)` in the high half (0 for the odd feature past
    /// the map's last one), the operand of one pmaddwd.
    pairs: Vec<u32>,
    cout: usize,
    /// `(bias << bias_shift) + rounding constant` per output feature.
    init: Vec<i32>,
    /// `out_shift` per output feature.
    shift: Vec<u32>,
}

impl PackedWeights {
    fn new(records: &[WeightRecord], cin: usize, np: usize) -> Self {
        let cout = records.len();
        let mut pairs = vec![0u32; np * TAPS * cout];
        for (o, r) in records.iter().enumerate() {
            for p in 0..np {
                for t in 0..TAPS {
                    let lo = r.weight(2 * p, t) as i16 as u16 as u32;
                    let hi = if 2 * p + 1 < cin {
                        r.weight(2 * p + 1, t) as i16 as u16 as u32
                    } else {
                        0
                    };
                    pairs[(p * TAPS + t) * cout + o] = lo | hi << 16;
                }
            }
        }
        let init = records
            .iter()
            .map(|r| {
                let round = if r.out_shift > 0 {
                    1i32 << (r.out_shift - 1)
                } else {
                    0
                };
                ((r.bias as i32) << r.bias_shift) + round
            })
            .collect();
        Self {
            pairs,
            cout,
            init,
            shift: records.iter().map(|r| r.out_shift as u32).collect(),
        }
    }
}

/// One band of the input of a convolution as i16 feature pairs interleaved per position, each
/// pair one 32-bit word (feature `2p` in the low half, `2p + 1` in the high half, 0 past the
/// map's last feature) and each pair's zero-padded `(rows + 2) x pw` plane flattened:
/// `data[p * plane + (r + 1) * pw + x + 1]` is pair `p` at pixel `(y0 + r, x)`, with
/// `pw = w + 2`; row 0 is the input row above the band and row `rows + 1` the one below (zero
/// past the map's edges). Output position `i = r * pw + x` then reads tap `(ky, kx)` at
/// `i + ky * pw + kx` of every plane, so the band is one run of `n` positions (`rows * pw`
/// rounded up to whole strips); the positions over the padding columns compute values nobody
/// reads. Each plane has room for the last strip's farthest tap, and the zeros around the image
/// are the zero padding of design.md section 3.
struct PairedInput<'a> {
    data: &'a [u32],
    /// Feature pairs (`ceil(C / 2)`).
    np: usize,
    /// Padded row length in positions.
    pw: usize,
    /// Positions of one pair's plane.
    plane: usize,
    /// Output positions computed: `rows * pw` rounded up to a whole number of strips.
    n: usize,
}

impl<'a> PairedInput<'a> {
    /// Widen rows `y0..y0 + rows` of `input` (and the rows around them) into `buf`, whose old
    /// contents are overwritten, and describe them.
    fn band(input: &Tensor3<u8>, y0: usize, rows: usize, buf: &'a mut Vec<u32>) -> Self {
        let s = input.shape();
        let (h, w) = (s.h, s.w);
        let np = s.c.div_ceil(2);
        let pw = w + 2;
        let n = (rows * pw).div_ceil(STRIP) * STRIP;
        let plane = n + 2 * pw + 2;
        let data = grown(buf, np * plane);
        // Every word of the band's planes is written: image rows with their zero padding
        // columns, zero rows past the map's edges, and the zero tail.
        for (p, dst) in data.chunks_exact_mut(plane).enumerate() {
            let lo = input.plane(2 * p);
            let hi = (2 * p + 1 < s.c).then(|| input.plane(2 * p + 1));
            let (body, tail) = dst.split_at_mut((rows + 2) * pw);
            tail.fill(0);
            for (r, row) in body.chunks_exact_mut(pw).enumerate() {
                let Some(y) = (y0 + r).checked_sub(1).filter(|&y| y < h) else {
                    row.fill(0);
                    continue;
                };
                row[0] = 0;
                row[pw - 1] = 0;
                let dst = &mut row[1..pw - 1];
                let a = &lo[y * w..][..w];
                match hi {
                    Some(hi) => {
                        for ((d, &a), &b) in dst.iter_mut().zip(a).zip(&hi[y * w..][..w]) {
                            *d = a as u32 | (b as u32) << 16;
                        }
                    }
                    None => {
                        for (d, &a) in dst.iter_mut().zip(a) {
                            *d = a as u32;
                        }
                    }
                }
            }
        }
        Self {
            data,
            np,
            pw,
            plane,
            n,
        }
    }

    /// Offset (in positions) of tap `t` from the output position, `ky * pw + kx`.
    fn tap_offsets(&self) -> [usize; TAPS] {
        std::array::from_fn(|t| (t / 3) * self.pw + t % 3)
    }
}

/// The block kernels: the same sums, in plain Rust or with AVX2 multiply-adds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kernel {
    Portable,
    #[cfg(target_arch = "x86_64")]
    Avx2,
}

impl Kernel {
    /// The fastest kernel this CPU runs.
    fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            return Kernel::Avx2;
        }
        Kernel::Portable
    }

    /// Output features `o0..o0 + o` (`o <= BLOCK`) into `out`, their flat planes of `x.n`.
    fn run(self, x: &PairedInput, w: &PackedWeights, o0: usize, o: usize, out: &mut Flat) {
        macro_rules! dispatch {
            ($f:ident) => {
                match o {
                    1 => $f::<1>(x, w, o0, out),
                    2 => $f::<2>(x, w, o0, out),
                    3 => $f::<3>(x, w, o0, out),
                    4 => $f::<4>(x, w, o0, out),
                    5 => $f::<5>(x, w, o0, out),
                    _ => $f::<BLOCK>(x, w, o0, out),
                }
            };
        }
        match self {
            Kernel::Portable => dispatch!(block_portable),
            // SAFETY: `detect` (or the test that chose it) saw AVX2 on this CPU.
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx2 => {
                use x86::block_avx2;
                unsafe { dispatch!(block_avx2) }
            }
        }
    }
}

/// `O` output features over every strip, in plain Rust.
fn block_portable<const O: usize>(x: &PairedInput, w: &PackedWeights, o0: usize, out: &mut Flat) {
    let taps = x.tap_offsets();
    for i0 in (0..x.n).step_by(STRIP) {
        let mut acc: [[i32; STRIP]; O] = std::array::from_fn(|o| [w.init[o0 + o]; STRIP]);
        for p in 0..x.np {
            for (t, &off) in taps.iter().enumerate() {
                let src = &x.data[p * x.plane + i0 + off..][..STRIP];
                let k = &w.pairs[(p * TAPS + t) * w.cout + o0..][..O];
                for (acc, &k) in acc.iter_mut().zip(k) {
                    let (k0, k1) = (k as u16 as i16 as i32, (k >> 16) as u16 as i16 as i32);
                    for (a, &v) in acc.iter_mut().zip(src) {
                        *a += (v & 0xffff) as i32 * k0 + (v >> 16) as i32 * k1;
                    }
                }
            }
        }
        for (o, acc) in acc.iter().enumerate() {
            let v = acc.map(|a| a >> w.shift[o0 + o]);
            out.store(o, x.n, i0, &v);
        }
    }
}

/// pmaddwd multiplies i16 pairs and adds both products into one i32 lane. Each product fits an
/// i16 (|w| <= 128, x <= 255), so the lane is exact, and the record's accumulator bound
/// (< 2^31) keeps every i32 sum exact: the results are those of design.md section 3 bit for bit.
/// The clamped stores pack with signed saturation to i16 and then to u8 (unsigned) or i8
/// (signed): two monotone clamps whose composition is `clamp(v, 0, 255)` or
/// `clamp(v, -128, 127)` exactly.
#[cfg(target_arch = "x86_64")]
mod x86 {
    use std::arch::x86_64::*;

    use super::{Flat, PackedWeights, PairedInput, STRIP, TAPS};

    /// `O` output features over every strip of 16 positions: `2 * O` accumulators, two window
    /// loads and `O` weight broadcasts per (pair, tap).
    #[target_feature(enable = "avx2")]
    pub(super) fn block_avx2<const O: usize>(
        x: &PairedInput,
        w: &PackedWeights,
        o0: usize,
        out: &mut Flat,
    ) {
        let taps = x.tap_offsets();
        // What the raw loads and stores rely on, checked once: the farthest window (last pair,
        // last strip, tap (2, 2), STRIP words) is inside `data`, the weights hold every
        // (pair, tap) of the block's features, and `out` holds the block's planes.
        assert!(x.n.is_multiple_of(STRIP) && out.len() >= O * x.n);
        if x.np > 0 {
            let end = (x.np - 1) * x.plane + x.n - STRIP + taps[TAPS - 1] + STRIP;
            assert!(end <= x.data.len());
            assert!(w.pairs.len() >= (x.np * TAPS - 1) * w.cout + o0 + O);
        }
        let init: [__m256i; O] = std::array::from_fn(|o| _mm256_set1_epi32(w.init[o0 + o]));
        let shift: [__m128i; O] =
            std::array::from_fn(|o| _mm_cvtsi32_si128(w.shift[o0 + o] as i32));
        let data = x.data.as_ptr();
        let pairs = w.pairs.as_ptr();
        for i0 in (0..x.n).step_by(STRIP) {
            let mut a0 = init;
            let mut a1 = init;
            for p in 0..x.np {
                // SAFETY: inside `data` (checked above).
                let base = unsafe { data.add(p * x.plane + i0) };
                for (t, &off) in taps.iter().enumerate() {
                    // SAFETY: the window of STRIP words at `base + off` is inside `data`
                    // (checked above); each load reads 8 of them.
                    let (v0, v1) = unsafe {
                        (
                            _mm256_loadu_si256(base.add(off).cast()),
                            _mm256_loadu_si256(base.add(off + 8).cast()),
                        )
                    };
                    // SAFETY: (pair, tap, feature) entries of the block (checked above).
                    let k = unsafe { pairs.add((p * TAPS + t) * w.cout + o0) };
                    for o in 0..O {
                        let k = _mm256_set1_epi32(unsafe { *k.add(o) } as i32);
                        a0[o] = _mm256_add_epi32(a0[o], _mm256_madd_epi16(v0, k));
                        a1[o] = _mm256_add_epi32(a1[o], _mm256_madd_epi16(v1, k));
                    }
                }
            }
            for o in 0..O {
                let (s0, s1) = (
                    _mm256_sra_epi32(a0[o], shift[o]),
                    _mm256_sra_epi32(a1[o], shift[o]),
                );
                let at = o * x.n + i0;
                // SAFETY: positions `at..at + STRIP` are inside `out` (checked above).
                unsafe {
                    match out {
                        Flat::I32(d) => {
                            let dst = d.as_mut_ptr().add(at);
                            _mm256_storeu_si256(dst.cast(), s0);
                            _mm256_storeu_si256(dst.add(8).cast(), s1);
                        }
                        Flat::U8(d) => {
                            let (lo, hi) = words16(s0, s1);
                            _mm_storeu_si128(
                                d.as_mut_ptr().add(at).cast(),
                                _mm_packus_epi16(lo, hi),
                            );
                        }
                        Flat::I8(d) => {
                            let (lo, hi) = words16(s0, s1);
                            _mm_storeu_si128(
                                d.as_mut_ptr().add(at).cast(),
                                _mm_packs_epi16(lo, hi),
                            );
                        }
                    }
                }
            }
        }
    }

    /// The 16 values of `s0` then `s1` saturated to i16, in order, as two vectors of eight.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn words16(s0: __m256i, s1: __m256i) -> (__m128i, __m128i) {
        // packs works per 128-bit lane: s0[0..4], s1[0..4], s0[4..8], s1[4..8].
        let p = _mm256_permute4x64_epi64::<0b11_01_10_00>(_mm256_packs_epi32(s0, s1));
        (_mm256_castsi256_si128(p), _mm256_extracti128_si256::<1>(p))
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
    let layers = program_part(first..Network::inhand().layers().len(), input)?;
    Ok(run(stream, layers, input))
}

/// Layers `range` of the program, which must be non-empty and take `input`'s shape.
fn program_part(range: std::ops::Range<usize>, input: &Tensor3<u8>) -> Result<&'static [Layer]> {
    let all = Network::inhand().layers();
    if range.start >= all.len() {
        return Err(QuantError::Shape {
            what: "golden model start layer",
            detail: format!("layer {} of a program of {} layers", range.start, all.len()),
        });
    }
    let Some(layers) = all.get(range.clone()).filter(|l| !l.is_empty()) else {
        return Err(QuantError::Shape {
            what: "golden model layers",
            detail: format!(
                "layers {}..{} of a program of {} layers",
                range.start,
                range.end,
                all.len()
            ),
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
    Ok(layers)
}

/// The golden model with the buffers it keeps between inferences: [`Golden::infer_into`]
/// writes into the maps of the previous inference and reuses its scratch, so a loop over
/// images asks the allocator (and the operating system, for fresh zeroed pages) for nothing.
/// The results are those of [`infer`].
#[derive(Default)]
pub struct Golden {
    scratch: Scratch,
}

impl Golden {
    pub fn new() -> Self {
        Self::default()
    }

    /// [`infer`] into `out`: every layer's map is written into the one `out` holds at that
    /// place when its kind and shape match (and made afresh otherwise).
    pub fn infer_into(
        &mut self,
        stream: &RecordStream,
        image: &Tensor3<u8>,
        out: &mut GoldenOutputs,
    ) -> Result<()> {
        let want = Network::inhand().input();
        if image.shape() != want {
            return Err(QuantError::Shape {
                what: "golden model input",
                detail: format!("image is {}, the network takes {want}", image.shape()),
            });
        }
        run_into(
            stream,
            Network::inhand().layers(),
            image,
            &mut self.scratch,
            &mut out.layers,
        );
        Ok(())
    }

    /// Layers `range` of the program on `input` (the output of the layer before, or the image
    /// for layer 0) into `out`, one map per layer, reusing its maps where they fit: what
    /// [`infer_from`] computes, stopped at `range.end`. An empty range, one past the program
    /// or an input of another shape than its first layer takes is an error.
    pub fn infer_layers_into(
        &mut self,
        stream: &RecordStream,
        range: std::ops::Range<usize>,
        input: &Tensor3<u8>,
        out: &mut Vec<Fmap>,
    ) -> Result<()> {
        let layers = program_part(range, input)?;
        run_into(stream, layers, input, &mut self.scratch, out);
        Ok(())
    }

    /// [`conv_pre_activation`] into `out` (made afresh when it has not the output's shape),
    /// with the scratch this runner keeps.
    pub fn conv_pre_activation_into(
        &mut self,
        input: &Tensor3<u8>,
        records: &[WeightRecord],
        out: &mut Tensor3<i32>,
    ) -> Result<()> {
        check_lanes(input)?;
        let s = input.shape();
        let shape = Shape::new(records.len(), s.h, s.w);
        if out.shape() != shape {
            *out = Tensor3::zeros(shape);
        }
        conv_into(Kernel::detect(), &mut self.scratch, input, records, out);
        Ok(())
    }
}

/// The layers on `input`, whose planes are the first layer's or scaled alike; its features
/// are the first layer's.
fn run(stream: &RecordStream, layers: &[Layer], input: &Tensor3<u8>) -> Vec<Fmap> {
    let mut out = Vec::with_capacity(layers.len());
    run_into(stream, layers, input, &mut Scratch::default(), &mut out);
    out
}

/// The map `slot` holds when it is a u8 map of `shape`, else a new one put there.
fn u8_slot(slot: &mut Fmap, shape: Shape) -> &mut Tensor3<u8> {
    if !matches!(slot, Fmap::U8(t) if t.shape() == shape) {
        *slot = Fmap::U8(Tensor3::zeros(shape));
    }
    match slot {
        Fmap::U8(t) => t,
        Fmap::I8(_) => unreachable!("made a u8 map above"),
    }
}

/// [`run`] into `out`, reusing its maps where they fit.
fn run_into(
    stream: &RecordStream,
    layers: &[Layer],
    input: &Tensor3<u8>,
    scratch: &mut Scratch,
    out: &mut Vec<Fmap>,
) {
    let kernel = Kernel::detect();
    out.truncate(layers.len());
    for (i, layer) in layers.iter().enumerate() {
        if out.len() == i {
            out.push(Fmap::I8(Tensor3::zeros(Shape::new(0, 0, 0))));
        }
        let (done, rest) = out.split_at_mut(i);
        let x = match done.last() {
            None => input,
            Some(Fmap::U8(t)) => t,
            Some(Fmap::I8(_)) => unreachable!("only the last layer produces logits"),
        };
        let s = x.shape();
        let slot = &mut rest[0];
        match layer.kind {
            LayerKind::Conv { index, relu } => {
                let records = stream.conv(index);
                let shape = Shape::new(records.len(), s.h, s.w);
                if relu {
                    conv_into(kernel, scratch, x, records, u8_slot(slot, shape));
                } else {
                    if !matches!(slot, Fmap::I8(t) if t.shape() == shape) {
                        *slot = Fmap::I8(Tensor3::zeros(shape));
                    }
                    if let Fmap::I8(t) = slot {
                        conv_into(kernel, scratch, x, records, t);
                    }
                }
            }
            LayerKind::MaxPool => {
                max_pool_u8_into(x, u8_slot(slot, Shape::new(s.c, s.h / 2, s.w / 2)));
            }
            LayerKind::Upsample => {
                upsample_into(x, u8_slot(slot, Shape::new(s.c, s.h * 2, s.w * 2)));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use inhand_tests::SplitMix as Rng;
    use proptest::prelude::*;

    fn kernels() -> Vec<Kernel> {
        #[allow(unused_mut)]
        let mut k = vec![Kernel::Portable];
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            k.push(Kernel::Avx2);
        }
        k
    }

    /// One convolution with `kernel` into maps of `T`, through one scratch reused from a
    /// larger convolution (so stale contents would show).
    fn conv_with<T: OutValue>(
        kernel: Kernel,
        input: &Tensor3<u8>,
        records: &[WeightRecord],
    ) -> Tensor3<T> {
        let s = input.shape();
        let mut scratch = Scratch::default();
        let big = Tensor3::from_vec(Shape::new(12, 9, 41), vec![200u8; 12 * 9 * 41]).unwrap();
        let mut big_out = Tensor3::<T>::zeros(Shape::new(13, 9, 41));
        let warm = WeightRecord {
            bias: 77,
            ..WeightRecord::default()
        };
        conv_into(kernel, &mut scratch, &big, &[warm; 13], &mut big_out);
        let mut out = Tensor3::zeros(Shape::new(records.len(), s.h, s.w));
        conv_into(kernel, &mut scratch, input, records, &mut out);
        out
    }

    /// The reference's pre-activations clamped as a layer's output.
    fn clamped<T>(pre: &Tensor3<i32>, f: impl Fn(i32) -> T) -> Tensor3<T>
    where
        T: Copy,
    {
        pre.map(f)
    }

    /// A map of `shape` whose values are often 0 and 255, and records with often extreme
    /// weights (-128, 127), biases and shifts, within the accumulator bound.
    fn case(seed: u64, shape: Shape, cout: usize) -> (Tensor3<u8>, Vec<WeightRecord>) {
        let mut rng = Rng(seed);
        let data = (0..shape.len())
            .map(|_| match rng.next_u64() % 4 {
                0 => 0,
                1 => 255,
                _ => rng.next_u64() as u8,
            })
            .collect();
        let records = (0..cout)
            .map(|_| {
                let mut r = WeightRecord {
                    bias: rng.next_u64() as i16 / 4,
                    bias_shift: (rng.next_u64() % 13) as u8,
                    out_shift: (rng.next_u64() % 32) as u8,
                    ..WeightRecord::default()
                };
                for wt in &mut r.weights[..shape.c * TAPS] {
                    *wt = match rng.next_u64() % 4 {
                        0 => -128,
                        1 => 127,
                        _ => rng.next_u64() as i8,
                    };
                }
                assert!(r.accumulator_bound() < 1 << 31);
                r
            })
            .collect();
        (Tensor3::from_vec(shape, data).unwrap(), records)
    }

    proptest! {
        #![proptest_config(ProptestConfig {
            cases: 200,
            rng_seed: proptest::test_runner::RngSeed::Fixed(0x601d),
            ..ProptestConfig::default()
        })]

        /// Every kernel gives exactly the pre-activations of the literal loops of design.md
        /// section 3, on random shapes (strip and block remainders, odd feature counts, maps
        /// smaller than a strip), weights, biases, shifts and inputs.
        #[test]
        fn kernels_equal_the_reference(
            seed in any::<u64>(),
            c in 0..=LANES,
            h in 1usize..20,
            w in 1usize..40,
            cout in 0usize..14,
        ) {
            let (input, records) = case(seed, Shape::new(c, h, w), cout);
            let want = conv_pre_activation_reference(&input, &records).unwrap();
            let want_u8 = clamped(&want, |v| v.clamp(0, 255) as u8);
            let want_i8 = clamped(&want, |v| v.clamp(-128, 127) as i8);
            for k in kernels() {
                prop_assert_eq!(&conv_with::<i32>(k, &input, &records), &want, "{:?}", k);
                prop_assert_eq!(&conv_with::<u8>(k, &input, &records), &want_u8, "{:?}", k);
                prop_assert_eq!(&conv_with::<i8>(k, &input, &records), &want_i8, "{:?}", k);
            }
            prop_assert_eq!(&conv_pre_activation(&input, &records).unwrap(), &want);
        }
    }

    /// A stream of the network's convolutions with the random records of [`case`].
    fn stream(seed: u64) -> RecordStream {
        let records = Network::inhand()
            .convs()
            .iter()
            .enumerate()
            .flat_map(|(i, spec)| case(seed + i as u64, Shape::new(spec.cin, 1, 1), spec.cout).1)
            .collect();
        RecordStream::new(records).unwrap()
    }

    /// Inferences into the maps of earlier ones (other images, other records, an output of
    /// another shape) give exactly what fresh inferences give, for the whole program and for
    /// every part of it; bad ranges and inputs are refused.
    #[test]
    fn inference_into_reused_maps_equals_a_fresh_one() {
        let input = Network::inhand().input();
        let mut golden = Golden::new();
        let mut out = GoldenOutputs {
            layers: vec![Fmap::I8(Tensor3::zeros(Shape::new(2, 3, 4)))],
        };
        for seed in 0..3 {
            let (image, _) = case(100 + seed, input, 0);
            let stream = stream(10 * seed);
            golden.infer_into(&stream, &image, &mut out).unwrap();
            let fresh = infer(&stream, &image).unwrap();
            assert_eq!(out, fresh, "seed {seed}");
            // Every part of the program from the kept maps, and each convolution's
            // pre-activations, through the same runner and maps.
            let n = fresh.layers.len();
            let mut part = Vec::new();
            for first in 0..n {
                let input = match first {
                    0 => &image,
                    _ => match &fresh.layers[first - 1] {
                        Fmap::U8(t) => t,
                        Fmap::I8(_) => unreachable!("only the last layer is i8"),
                    },
                };
                for end in first + 1..=n {
                    golden
                        .infer_layers_into(&stream, first..end, input, &mut part)
                        .unwrap();
                    assert_eq!(part, fresh.layers[first..end], "layers {first}..{end}");
                }
                assert_eq!(
                    infer_from(&stream, first, input).unwrap(),
                    fresh.layers[first..]
                );
                if let LayerKind::Conv { index, .. } = Network::inhand().layers()[first].kind {
                    let mut pre = Tensor3::zeros(Shape::new(1, 2, 3));
                    let records = stream.conv(index);
                    golden
                        .conv_pre_activation_into(input, records, &mut pre)
                        .unwrap();
                    assert_eq!(pre, conv_pre_activation_reference(input, records).unwrap());
                }
            }
            assert!(
                golden
                    .infer_layers_into(&stream, 3..3, &image, &mut part)
                    .is_err()
            );
            assert!(
                golden
                    .infer_layers_into(&stream, 0..10, &image, &mut part)
                    .is_err()
            );
            assert!(
                golden
                    .infer_layers_into(&stream, 1..2, &image, &mut part)
                    .is_err()
            );
        }
    }

    /// The network's own sizes, both kernels, against the reference.
    #[test]
    fn kernels_equal_the_reference_at_network_sizes() {
        for (seed, (c, h, w, cout)) in [(3, 72, 88, 12), (12, 18, 22, 12), (6, 72, 88, 1)]
            .into_iter()
            .enumerate()
        {
            let (input, records) = case(seed as u64, Shape::new(c, h, w), cout);
            let want = conv_pre_activation_reference(&input, &records).unwrap();
            for k in kernels() {
                assert_eq!(
                    conv_with::<i32>(k, &input, &records),
                    want,
                    "{k:?} at {c}x{h}x{w}"
                );
                let u = clamped(&want, |v| v.clamp(0, 255) as u8);
                assert_eq!(
                    conv_with::<u8>(k, &input, &records),
                    u,
                    "{k:?} at {c}x{h}x{w}"
                );
            }
        }
    }
}
