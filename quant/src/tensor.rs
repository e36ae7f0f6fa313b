//! A plain `[C, H, W]` feature map, the layout every layer of the network reads and writes
//! (and that `--dump-dir` writes as `.npy`).

use crate::error::{QuantError, Result};
use crate::network::Shape;

/// A feature map stored plane by plane, row by row: index `(c * h + y) * w + x`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Tensor3<T> {
    shape: Shape,
    data: Vec<T>,
}

impl<T: Copy + Default> Tensor3<T> {
    /// A map of `shape` filled with `T::default()`.
    pub fn zeros(shape: Shape) -> Self {
        Self {
            shape,
            data: vec![T::default(); shape.len()],
        }
    }
}

impl<T: Copy> Tensor3<T> {
    /// Wrap `data`, which holds `shape.c * shape.h * shape.w` values; any other length is an
    /// error naming both.
    pub fn from_vec(shape: Shape, data: Vec<T>) -> Result<Self> {
        let want = shape
            .c
            .checked_mul(shape.h)
            .and_then(|n| n.checked_mul(shape.w));
        if want != Some(data.len()) {
            return Err(QuantError::Shape {
                what: "tensor data",
                detail: match want {
                    Some(n) => format!("{} values for shape {shape}, which holds {n}", data.len()),
                    None => format!("shape {shape} holds more values than memory can"),
                },
            });
        }
        Ok(Self { shape, data })
    }

    pub fn shape(&self) -> Shape {
        self.shape
    }

    pub fn data(&self) -> &[T] {
        &self.data
    }

    pub fn data_mut(&mut self) -> &mut [T] {
        &mut self.data
    }

    pub fn into_vec(self) -> Vec<T> {
        self.data
    }

    /// Value at feature `c`, row `y`, column `x`.
    #[inline]
    pub fn get(&self, c: usize, y: usize, x: usize) -> T {
        self.data[(c * self.shape.h + y) * self.shape.w + x]
    }

    #[inline]
    pub fn set(&mut self, c: usize, y: usize, x: usize, v: T) {
        let i = (c * self.shape.h + y) * self.shape.w + x;
        self.data[i] = v;
    }

    /// One feature plane.
    pub fn plane(&self, c: usize) -> &[T] {
        let n = self.shape.plane();
        &self.data[c * n..(c + 1) * n]
    }

    pub fn plane_mut(&mut self, c: usize) -> &mut [T] {
        let n = self.shape.plane();
        &mut self.data[c * n..(c + 1) * n]
    }

    /// Apply `f` to every value.
    pub fn map<U: Copy>(&self, f: impl Fn(T) -> U) -> Tensor3<U> {
        Tensor3 {
            shape: self.shape,
            data: self.data.iter().map(|&v| f(v)).collect(),
        }
    }
}

/// 2x2 max pooling, stride 2, on every plane: the same comparisons as [`max_pool_reference`]
/// in the same order (the top-left value, then top-right, bottom-left, bottom-right, each kept
/// only when greater), walked over whole rows so the compiler vectorises them.
pub fn max_pool<T: Copy + Default + PartialOrd>(input: &Tensor3<T>) -> Tensor3<T> {
    let s = input.shape();
    let mut out = Tensor3::zeros(Shape::new(s.c, s.h / 2, s.w / 2));
    max_pool_into(input, &mut out);
    out
}

/// [`max_pool`] into `out`, whose shape must be the pooled one.
pub(crate) fn max_pool_into<T: Copy + PartialOrd>(input: &Tensor3<T>, out: &mut Tensor3<T>) {
    let s = input.shape();
    let out_shape = Shape::new(s.c, s.h / 2, s.w / 2);
    assert_eq!(out.shape, out_shape, "the pooled shape");
    let (ow, w) = (out_shape.w, s.w);
    if ow == 0 {
        return;
    }
    let mut outs = out.data.chunks_exact_mut(ow);
    for c in 0..s.c {
        let plane = input.plane(c);
        for y in 0..out_shape.h {
            let top = &plane[2 * y * w..][..2 * ow];
            let bottom = &plane[(2 * y + 1) * w..][..2 * ow];
            let dst = outs.next().expect("one output row per pair of input rows");
            for ((d, t), b) in dst
                .iter_mut()
                .zip(top.chunks_exact(2))
                .zip(bottom.chunks_exact(2))
            {
                let mut m = t[0];
                for v in [t[1], b[0], b[1]] {
                    if v > m {
                        m = v;
                    }
                }
                *d = m;
            }
        }
    }
}

/// [`max_pool_into`] for u8 maps, whose maximum does not depend on the order of the
/// comparisons: the larger of the two rows first (a whole row at a time, which vectorises),
/// then the larger of each pair of columns.
pub(crate) fn max_pool_u8_into(input: &Tensor3<u8>, out: &mut Tensor3<u8>) {
    let s = input.shape();
    let out_shape = Shape::new(s.c, s.h / 2, s.w / 2);
    assert_eq!(out.shape, out_shape, "the pooled shape");
    let (ow, w) = (out_shape.w, s.w);
    if ow == 0 {
        return;
    }
    let mut rows = vec![0u8; 2 * ow];
    let mut outs = out.data.chunks_exact_mut(ow);
    for c in 0..s.c {
        let plane = input.plane(c);
        for y in 0..out_shape.h {
            let top = &plane[2 * y * w..][..2 * ow];
            let bottom = &plane[(2 * y + 1) * w..][..2 * ow];
            for ((m, &t), &b) in rows.iter_mut().zip(top).zip(bottom) {
                *m = t.max(b);
            }
            let dst = outs.next().expect("one output row per pair of input rows");
            for (d, pair) in dst.iter_mut().zip(rows.chunks_exact(2)) {
                *d = pair[0].max(pair[1]);
            }
        }
    }
}

/// 2x2 max pooling computed value by value: the reference [`max_pool`] is tested against.
pub fn max_pool_reference<T: Copy + PartialOrd>(input: &Tensor3<T>) -> Tensor3<T> {
    let s = input.shape();
    let out_shape = Shape::new(s.c, s.h / 2, s.w / 2);
    let mut out = Vec::with_capacity(out_shape.len());
    for c in 0..s.c {
        for y in 0..out_shape.h {
            for x in 0..out_shape.w {
                let mut m = input.get(c, 2 * y, 2 * x);
                for (dy, dx) in [(0, 1), (1, 0), (1, 1)] {
                    let v = input.get(c, 2 * y + dy, 2 * x + dx);
                    if v > m {
                        m = v;
                    }
                }
                out.push(m);
            }
        }
    }
    Tensor3 {
        shape: out_shape,
        data: out,
    }
}

/// Nearest-neighbour upsampling by 2 on every plane: each input row is doubled once and
/// copied into both output rows.
pub fn upsample<T: Copy + Default>(input: &Tensor3<T>) -> Tensor3<T> {
    let s = input.shape();
    let mut out = Tensor3::zeros(Shape::new(s.c, s.h * 2, s.w * 2));
    upsample_into(input, &mut out);
    out
}

/// [`upsample`] into `out`, whose shape must be the upsampled one.
pub(crate) fn upsample_into<T: Copy>(input: &Tensor3<T>, out: &mut Tensor3<T>) {
    let s = input.shape();
    let out_shape = Shape::new(s.c, s.h * 2, s.w * 2);
    assert_eq!(out.shape, out_shape, "the upsampled shape");
    if s.w == 0 {
        return;
    }
    let ow = out_shape.w;
    for (src, dst) in input
        .data
        .chunks_exact(s.w)
        .zip(out.data.chunks_exact_mut(2 * ow))
    {
        let (first, second) = dst.split_at_mut(ow);
        for (d, &v) in first.chunks_exact_mut(2).zip(src) {
            d[0] = v;
            d[1] = v;
        }
        second.copy_from_slice(first);
    }
}

/// Nearest-neighbour upsampling computed value by value: output `(y, x)` is input
/// `(y / 2, x / 2)`, the reference [`upsample`] is tested against.
pub fn upsample_reference<T: Copy>(input: &Tensor3<T>) -> Tensor3<T> {
    let s = input.shape();
    let out_shape = Shape::new(s.c, s.h * 2, s.w * 2);
    let mut out = Vec::with_capacity(out_shape.len());
    for c in 0..s.c {
        for y in 0..out_shape.h {
            for x in 0..out_shape.w {
                out.push(input.get(c, y / 2, x / 2));
            }
        }
    }
    Tensor3 {
        shape: out_shape,
        data: out,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pool_and_upsample() {
        let t = Tensor3::from_vec(Shape::new(1, 2, 4), vec![1u8, 5, 2, 2, 3, 4, 9, 0]).unwrap();
        assert_eq!(max_pool(&t).data(), &[5, 9]);
        let u = upsample(&Tensor3::from_vec(Shape::new(1, 1, 2), vec![7i8, -3]).unwrap());
        assert_eq!(u.data(), &[7, 7, -3, -3, 7, 7, -3, -3]);
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig {
            cases: 300,
            rng_seed: proptest::test_runner::RngSeed::Fixed(0x9001),
            ..proptest::prelude::ProptestConfig::default()
        })]

        /// The row-wise pooling (generic and u8) and upsampling equal the value-by-value
        /// references on any shape (odd heights and widths, empty maps), for u8 and for f32
        /// with signed zeros (compared as bits: which of two equal values is kept counts).
        #[test]
        fn pool_and_upsample_equal_the_references(
            c in 0usize..4,
            h in 0usize..9,
            w in 0usize..13,
            seed in proptest::prelude::any::<u64>(),
        ) {
            let shape = Shape::new(c, h, w);
            let mut rng = inhand_tests::SplitMix(seed);
            let u: Vec<u8> = (0..shape.len()).map(|_| (rng.next_u64() % 5) as u8 * 60).collect();
            let f: Vec<f32> = u
                .iter()
                .map(|&v| match v {
                    0 => 0.0,
                    60 => -0.0,
                    v => v as f32 - 130.0,
                })
                .collect();
            let u = Tensor3::from_vec(shape, u).unwrap();
            let f = Tensor3::from_vec(shape, f).unwrap();
            let bits = |t: &Tensor3<f32>| t.data().iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            proptest::prop_assert_eq!(max_pool(&u), max_pool_reference(&u));
            let mut fast = Tensor3::zeros(Shape::new(c, h / 2, w / 2));
            max_pool_u8_into(&u, &mut fast);
            proptest::prop_assert_eq!(fast, max_pool_reference(&u));
            proptest::prop_assert_eq!(upsample(&u), upsample_reference(&u));
            proptest::prop_assert_eq!(bits(&max_pool(&f)), bits(&max_pool_reference(&f)));
            proptest::prop_assert_eq!(bits(&upsample(&f)), bits(&upsample_reference(&f)));
        }
    }

    #[test]
    fn from_vec_refuses_a_wrong_length() {
        let e = Tensor3::from_vec(Shape::new(3, 2, 2), vec![0u8; 11]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "tensor data: 11 values for shape 2x2x3, which holds 12"
        );
        let huge = Shape::new(usize::MAX, 2, 1);
        let e = Tensor3::from_vec(huge, vec![0u8; 4]).unwrap_err();
        assert!(e.to_string().contains("more values than memory can"), "{e}");
    }
}
