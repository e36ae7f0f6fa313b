//! Dynamic fixed-point formats (Fast Reactive Grasping section III-B, after its reference [32]) and the
//! quantized network they define: per-layer fractional lengths of weights, biases and
//! activations, the shifts that convert between them, and the f64 evaluation used for the first
//! exact-equality check of design.md section 3.
//!
//! A value with fractional length `f` is `integer * 2^-f`. The input image has `f = 8`
//! (pixel / 256); pooling and upsampling keep the format, so each convolution's input format is
//! the previous convolution's output format.

use serde::{Deserialize, Serialize};

use crate::error::{QuantError, Result};
use crate::float::FloatWeights;
use crate::network::{LayerKind, Network, TAPS};
use crate::record::{MAX_BIAS_SHIFT, MAX_OUT_SHIFT, RecordStream, WeightRecord};
use crate::tensor::{Tensor3, max_pool, upsample};

/// Fractional length of the input image (real = pixel / 256).
pub const F_INPUT: i32 = 8;

/// The formats of one convolution.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConvFormat {
    /// Input activations (u8, or the image for conv1).
    pub f_in: i32,
    /// Weights (i8).
    pub f_w: i32,
    /// Bias (i16).
    pub f_b: i32,
    /// Output (u8 activation, or the i8 logit of conv5).
    pub f_out: i32,
}

impl ConvFormat {
    /// `f_x + f_w - f_b`.
    pub fn bias_shift(&self) -> i32 {
        self.f_in + self.f_w - self.f_b
    }

    /// `f_x + f_w - f_y`.
    pub fn out_shift(&self) -> i32 {
        self.f_in + self.f_w - self.f_out
    }

    /// Check both shifts against the design ranges (`bias_shift` 0..=15, `out_shift` 0..=31).
    pub fn check(&self, layer: &'static str) -> Result<()> {
        let (bs, os) = (self.bias_shift(), self.out_shift());
        if !(0..=MAX_BIAS_SHIFT as i32).contains(&bs) {
            return Err(QuantError::Range {
                layer,
                detail: format!(
                    "bias_shift = f_in {} + f_w {} - f_b {} = {bs}, outside 0..={MAX_BIAS_SHIFT}",
                    self.f_in, self.f_w, self.f_b
                ),
            });
        }
        if !(0..=MAX_OUT_SHIFT as i32).contains(&os) {
            return Err(QuantError::Range {
                layer,
                detail: format!(
                    "out_shift = f_in {} + f_w {} - f_out {} = {os}, outside 0..={MAX_OUT_SHIFT}",
                    self.f_in, self.f_w, self.f_out
                ),
            });
        }
        Ok(())
    }
}

/// Free fractional lengths of the whole network; each convolution's `f_in` follows from the
/// chain (`F_INPUT` for conv1, the previous `f_out` after).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Formats {
    pub f_w: [i32; 5],
    pub f_b: [i32; 5],
    pub f_out: [i32; 5],
}

impl Formats {
    /// The formats of convolution `i`.
    pub fn conv(&self, i: usize) -> ConvFormat {
        ConvFormat {
            f_in: if i == 0 { F_INPUT } else { self.f_out[i - 1] },
            f_w: self.f_w[i],
            f_b: self.f_b[i],
            f_out: self.f_out[i],
        }
    }

    pub fn all(&self) -> [ConvFormat; 5] {
        [0, 1, 2, 3, 4].map(|i| self.conv(i))
    }

    /// Rebuild from per-layer formats, checking that each `f_in` is the previous `f_out`.
    pub fn from_convs(convs: &[ConvFormat]) -> std::result::Result<Self, String> {
        if convs.len() != 5 {
            return Err(format!("{} convolution formats, expected 5", convs.len()));
        }
        let f = Self {
            f_w: [0, 1, 2, 3, 4].map(|i| convs[i].f_w),
            f_b: [0, 1, 2, 3, 4].map(|i| convs[i].f_b),
            f_out: [0, 1, 2, 3, 4].map(|i| convs[i].f_out),
        };
        for (i, c) in convs.iter().enumerate() {
            if c.f_in != f.conv(i).f_in {
                return Err(format!(
                    "conv{} has f_in {} but its input has fractional length {}",
                    i + 1,
                    c.f_in,
                    f.conv(i).f_in
                ));
            }
        }
        Ok(f)
    }
}

/// How many values were clipped when rounding float parameters to their integer formats.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ParamSaturation {
    pub weights: usize,
    pub biases: usize,
}

/// Round `v * 2^f` to the nearest integer (half away from zero) and clip to `lo..=hi`.
fn quantize_value(v: f32, f: i32, lo: i32, hi: i32) -> (i32, bool) {
    let q = (v as f64 * 2f64.powi(f)).round();
    if q < lo as f64 {
        (lo, true)
    } else if q > hi as f64 {
        (hi, true)
    } else {
        (q as i32, false)
    }
}

/// A network in fixed point: its formats, the record stream they produce and the mask threshold.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct QuantizedNetwork {
    pub formats: Formats,
    pub stream: RecordStream,
    /// Mask = logit > threshold (i8; 0 is sigmoid > 0.5).
    pub threshold: i8,
}

impl QuantizedNetwork {
    /// Quantize `weights` to `formats`; refuses formats whose shifts or accumulator bound break
    /// design.md section 3, naming the layer. Also returns the per-layer parameter saturation.
    pub fn from_float(
        weights: &FloatWeights,
        formats: Formats,
        threshold: i8,
    ) -> Result<(Self, [ParamSaturation; 5])> {
        let mut records = Vec::with_capacity(43);
        let mut sat = [ParamSaturation::default(); 5];
        for (i, spec) in Network::inhand().convs().into_iter().enumerate() {
            let fmt = formats.conv(i);
            fmt.check(spec.name)?;
            let p = weights.conv(i);
            for o in 0..spec.cout {
                let mut r = WeightRecord {
                    bias_shift: fmt.bias_shift() as u8,
                    out_shift: fmt.out_shift() as u8,
                    ..WeightRecord::default()
                };
                for c in 0..spec.cin {
                    for t in 0..TAPS {
                        let (q, s) =
                            quantize_value(p.w(spec.cin, o, c, t / 3, t % 3), fmt.f_w, -128, 127);
                        r.weights[c * TAPS + t] = q as i8;
                        sat[i].weights += s as usize;
                    }
                }
                let (b, s) = quantize_value(p.bias[o], fmt.f_b, i16::MIN as i32, i16::MAX as i32);
                r.bias = b as i16;
                sat[i].biases += s as usize;
                let bound = r.accumulator_bound();
                if bound >= 1 << 31 {
                    return Err(QuantError::Range {
                        layer: spec.name,
                        detail: format!(
                            "feature {o}: |acc| can reach {bound} >= 2^31 with f_w {} f_b {} (bias_shift {})",
                            fmt.f_w,
                            fmt.f_b,
                            fmt.bias_shift()
                        ),
                    });
                }
                records.push(r);
            }
        }
        Ok((
            Self {
                formats,
                stream: RecordStream::new(records)?,
                threshold,
            },
            sat,
        ))
    }
}

/// Every layer's output of the f64 evaluation, on the integer grid of its format
/// (`value * 2^f_y`), so it compares directly with the golden model.
pub fn evaluate_f64(q: &QuantizedNetwork, image: &Tensor3<u8>) -> Vec<Vec<i32>> {
    let net = Network::inhand();
    let mut x: Tensor3<f64> = image.map(|p| p as f64 / 256.0);
    let mut out = Vec::with_capacity(9);
    let mut f_cur = F_INPUT;
    for layer in net.layers() {
        x = match layer.kind {
            LayerKind::Conv { index, relu } => {
                let fmt = q.formats.conv(index);
                let records = q.stream.conv(index);
                let sw = 2f64.powi(-fmt.f_w);
                let sb = 2f64.powi(-fmt.f_b);
                let y = crate::float::conv3x3(
                    &x,
                    layer.output.c,
                    |o, c, t| records[o].weight(c, t) as f64 * sw,
                    |o| records[o].bias as f64 * sb,
                );
                let (lo, hi) = if relu { (0.0, 255.0) } else { (-128.0, 127.0) };
                let scale = 2f64.powi(fmt.f_out);
                f_cur = fmt.f_out;
                y.map(|v| (v * scale + 0.5).floor().clamp(lo, hi) / scale)
            }
            LayerKind::MaxPool => max_pool(&x),
            LayerKind::Upsample => upsample(&x),
        };
        let scale = 2f64.powi(f_cur);
        out.push(x.data().iter().map(|&v| (v * scale) as i32).collect());
    }
    out
}

/// The first value where two implementations disagree.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Mismatch {
    pub layer: &'static str,
    pub feature: usize,
    pub x: usize,
    pub y: usize,
    pub expected: i32,
    pub found: i32,
}

impl std::fmt::Display for Mismatch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "layer {} feature {} pixel (x {}, y {}): {} != {}",
            self.layer, self.feature, self.x, self.y, self.expected, self.found
        )
    }
}

/// Compare two per-layer outputs (program order, values on each layer's integer grid) and
/// return the first difference.
pub fn first_mismatch(expected: &[Vec<i32>], found: &[Vec<i32>]) -> Option<Mismatch> {
    let layers = Network::inhand().layers();
    assert_eq!(expected.len(), layers.len(), "one output per layer");
    assert_eq!(found.len(), layers.len(), "one output per layer");
    for ((layer, e), f) in layers.iter().zip(expected).zip(found) {
        let s = layer.output;
        assert_eq!(
            (e.len(), f.len()),
            (s.len(), s.len()),
            "{} output size",
            layer.name
        );
        if let Some(k) = e.iter().zip(f).position(|(a, b)| a != b) {
            return Some(Mismatch {
                layer: layer.name,
                feature: k / s.plane(),
                x: k % s.w,
                y: (k % s.plane()) / s.w,
                expected: e[k],
                found: f[k],
            });
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::network::Network;

    #[test]
    fn first_mismatch_names_layer_feature_and_pixel() {
        let layers = Network::inhand().layers();
        let a: Vec<Vec<i32>> = layers.iter().map(|l| vec![0; l.output.len()]).collect();
        let mut b = a.clone();
        assert_eq!(first_mismatch(&a, &b), None);
        // conv4 (layer 7, 6 x 72 x 88): feature 2, y 5, x 9.
        b[7][(2 * 72 + 5) * 88 + 9] = 3;
        // A later layer differs too; the first one is reported.
        b[8][0] = 1;
        let m = first_mismatch(&a, &b).expect("differs");
        assert_eq!(
            m,
            Mismatch {
                layer: "conv4",
                feature: 2,
                x: 9,
                y: 5,
                expected: 0,
                found: 3
            }
        );
        assert_eq!(
            m.to_string(),
            "layer conv4 feature 2 pixel (x 9, y 5): 0 != 3"
        );
    }
}
