//! The gesture network in plain Rust, for the live loop (docs/teleop/go1.md section 5.2): the
//! quadruped-with-arm paper's stacked GRU (Sec. 3.2.3: three GRU layers of 256, 256 and 128
//! units, dense layers of 256, 128 and 64 units with ReLU, dropout 0.2 before the last dense
//! layer, which at inference is the identity, and a 5-way output with softmax, Eq. 16).
//!
//! The cell is PyTorch's `nn.GRU` (gate order r, z, n; "reset-after"):
//! `r = s(W_ir x + b_ir + W_hr h + b_hr)`, `z = s(W_iz x + b_iz + W_hz h + b_hz)`,
//! `n = tanh(W_in x + b_in + r * (W_hn h + b_hn))`, `h' = (1 - z) * n + z * h`. The paper's
//! Eq. 14 resets before the product and its Eq. 15 swaps z and 1 - z; trained from scratch
//! neither matters, and this layout is the one PyTorch users can load.
//!
//! Weights come from safetensors with PyTorch's names (`gru1.weight_ih_l0` `[3H, in]`,
//! `gru1.weight_hh_l0` `[3H, H]`, `gru1.bias_ih_l0`, `gru1.bias_hh_l0`, ..., `fc1.weight`
//! `[out, in]`, `fc1.bias`, ..., `out.weight`, `out.bias`); every shape is checked at load.
//! [`GruNet::logits`] is the fast path (f32, unrolled dot products);
//! [`GruNet::logits_reference`] the plain one (f64, the equations as written); a proptest
//! keeps them together.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use inhand_teleop::tensors::{self, TensorsError};

use serde::{Deserialize, Serialize};

use super::CLASSES;
use super::error::GestureError;
use super::features::{FEATURES, WINDOW};

/// Where the trained weights live in the repository.
pub const SHIPPED_PATH: &str = "weights/gesture_gru.safetensors";
const SHIPPED: &[u8] = include_bytes!("../../../../../weights/gesture_gru.safetensors");

/// Layer sizes of a stacked-GRU classifier.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Architecture {
    pub input: usize,
    /// Hidden sizes of the GRU layers `gru1`, `gru2`, ...
    pub gru: Vec<usize>,
    /// Sizes of the ReLU dense layers `fc1`, `fc2`, ...
    pub dense: Vec<usize>,
    pub classes: usize,
}

impl Architecture {
    /// The paper's network: GRU 256/256/128, dense 256/128/64, 5 classes (864,005 parameters).
    pub fn paper() -> Architecture {
        Architecture {
            input: FEATURES,
            gru: vec![256, 256, 128],
            dense: vec![256, 128, 64],
            classes: CLASSES,
        }
    }

    /// The smaller-GRU baseline: GRU 128/128, dense 64/32.
    pub fn small() -> Architecture {
        Architecture {
            input: FEATURES,
            gru: vec![128, 128],
            dense: vec![64, 32],
            classes: CLASSES,
        }
    }

    /// Every tensor's name and shape, in PyTorch's layout.
    pub fn tensor_shapes(&self) -> Vec<(String, Vec<usize>)> {
        let mut v = Vec::new();
        let mut inp = self.input;
        for (i, &h) in self.gru.iter().enumerate() {
            let n = format!("gru{}", i + 1);
            v.push((format!("{n}.weight_ih_l0"), vec![3 * h, inp]));
            v.push((format!("{n}.weight_hh_l0"), vec![3 * h, h]));
            v.push((format!("{n}.bias_ih_l0"), vec![3 * h]));
            v.push((format!("{n}.bias_hh_l0"), vec![3 * h]));
            inp = h;
        }
        for (i, &o) in self.dense.iter().enumerate() {
            let n = format!("fc{}", i + 1);
            v.push((format!("{n}.weight"), vec![o, inp]));
            v.push((format!("{n}.bias"), vec![o]));
            inp = o;
        }
        v.push(("out.weight".into(), vec![self.classes, inp]));
        v.push(("out.bias".into(), vec![self.classes]));
        v
    }

    pub fn parameters(&self) -> usize {
        self.tensor_shapes()
            .iter()
            .map(|(_, s)| s.iter().product::<usize>())
            .sum()
    }
}

/// One named tensor of the weights (the core's, shared by the pipelines' networks).
pub use inhand_teleop::tensors::Tensor;

#[derive(Clone, Debug, PartialEq)]
struct GruLayer {
    hidden: usize,
    input: usize,
    w_ih: Vec<f32>,
    w_hh: Vec<f32>,
    b_ih: Vec<f32>,
    b_hh: Vec<f32>,
}

#[derive(Clone, Debug, PartialEq)]
struct Dense {
    out: usize,
    input: usize,
    w: Vec<f32>,
    b: Vec<f32>,
}

/// The network with its weights.
#[derive(Clone, Debug, PartialEq)]
pub struct GruNet {
    arch: Architecture,
    gru: Vec<GruLayer>,
    dense: Vec<Dense>,
    out: Dense,
}

/// Dot product with eight partial sums (vectorises).
fn dot(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0.0f32; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for k in 0..8 {
            acc[k] += x[k] * y[k];
        }
    }
    let mut s = acc.iter().sum::<f32>();
    for (x, y) in ra.iter().zip(rb) {
        s += x * y;
    }
    s
}

fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

/// Softmax of logits (shifted by the maximum).
pub fn softmax(logits: &[f32]) -> Vec<f32> {
    let m = logits.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let e: Vec<f32> = logits.iter().map(|v| (v - m).exp()).collect();
    let s: f32 = e.iter().sum();
    e.iter().map(|v| v / s).collect()
}

impl GruNet {
    /// The network of `arch` from named tensors; every tensor must be there with its shape,
    /// finite, and nothing else. `origin` names the source in errors.
    pub fn from_tensors(
        arch: &Architecture,
        mut tensors: BTreeMap<String, Tensor>,
        origin: &Path,
    ) -> Result<GruNet, GestureError> {
        let mut take = |name: &str, shape: &[usize]| -> Result<Vec<f32>, GestureError> {
            let t = tensors
                .remove(name)
                .ok_or_else(|| GestureError::MissingTensor {
                    path: origin.to_path_buf(),
                    tensor: name.into(),
                })?;
            if t.shape != shape || t.data.len() != shape.iter().product::<usize>() {
                return Err(GestureError::Shape {
                    path: origin.to_path_buf(),
                    tensor: name.into(),
                    found: format!("{:?} F32 ({} values)", t.shape, t.data.len()),
                    expected: format!("{shape:?} F32"),
                });
            }
            if let Some(index) = t.data.iter().position(|v| !v.is_finite()) {
                return Err(GestureError::NonFinite {
                    path: origin.to_path_buf(),
                    tensor: name.into(),
                    index,
                });
            }
            Ok(t.data)
        };
        let mut gru = Vec::new();
        let mut inp = arch.input;
        for (i, &h) in arch.gru.iter().enumerate() {
            let n = format!("gru{}", i + 1);
            gru.push(GruLayer {
                hidden: h,
                input: inp,
                w_ih: take(&format!("{n}.weight_ih_l0"), &[3 * h, inp])?,
                w_hh: take(&format!("{n}.weight_hh_l0"), &[3 * h, h])?,
                b_ih: take(&format!("{n}.bias_ih_l0"), &[3 * h])?,
                b_hh: take(&format!("{n}.bias_hh_l0"), &[3 * h])?,
            });
            inp = h;
        }
        let mut dense = Vec::new();
        for (i, &o) in arch.dense.iter().enumerate() {
            let n = format!("fc{}", i + 1);
            dense.push(Dense {
                out: o,
                input: inp,
                w: take(&format!("{n}.weight"), &[o, inp])?,
                b: take(&format!("{n}.bias"), &[o])?,
            });
            inp = o;
        }
        let out = Dense {
            out: arch.classes,
            input: inp,
            w: take("out.weight", &[arch.classes, inp])?,
            b: take("out.bias", &[arch.classes])?,
        };
        if let Some(extra) = tensors.keys().next() {
            return Err(GestureError::UnexpectedTensor {
                path: origin.to_path_buf(),
                tensor: extra.clone(),
            });
        }
        Ok(GruNet {
            arch: arch.clone(),
            gru,
            dense,
            out,
        })
    }

    /// Parse safetensors bytes (every tensor F32).
    pub fn from_safetensors(
        arch: &Architecture,
        bytes: &[u8],
        origin: &Path,
    ) -> Result<GruNet, GestureError> {
        let map = tensors::decode(bytes).map_err(|e| match e {
            TensorsError::Format(reason) => GestureError::Safetensors {
                path: origin.to_path_buf(),
                reason,
            },
            TensorsError::NotF32 {
                tensor,
                shape,
                dtype,
            } => GestureError::Shape {
                path: origin.to_path_buf(),
                tensor,
                found: format!("{shape:?} {dtype}"),
                expected: format!("{shape:?} F32"),
            },
        })?;
        GruNet::from_tensors(arch, map, origin)
    }

    /// The trained weights shipped in `weights/gesture_gru.safetensors` (built into the
    /// crate), the paper's architecture.
    pub fn shipped() -> Result<GruNet, GestureError> {
        GruNet::from_safetensors(&Architecture::paper(), SHIPPED, Path::new(SHIPPED_PATH))
    }

    /// Read a safetensors file.
    pub fn load(arch: &Architecture, path: &Path) -> Result<GruNet, GestureError> {
        let bytes = std::fs::read(path).map_err(|source| GestureError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        GruNet::from_safetensors(arch, &bytes, path)
    }

    /// The weights by PyTorch name.
    pub fn tensors(&self) -> BTreeMap<String, Tensor> {
        let mut m = BTreeMap::new();
        let mut put = |n: String, shape: Vec<usize>, data: &[f32]| {
            m.insert(
                n,
                Tensor {
                    shape,
                    data: data.to_vec(),
                },
            );
        };
        for (i, l) in self.gru.iter().enumerate() {
            let n = format!("gru{}", i + 1);
            let h = l.hidden;
            put(format!("{n}.weight_ih_l0"), vec![3 * h, l.input], &l.w_ih);
            put(format!("{n}.weight_hh_l0"), vec![3 * h, h], &l.w_hh);
            put(format!("{n}.bias_ih_l0"), vec![3 * h], &l.b_ih);
            put(format!("{n}.bias_hh_l0"), vec![3 * h], &l.b_hh);
        }
        for (i, d) in self.dense.iter().enumerate() {
            let n = format!("fc{}", i + 1);
            put(format!("{n}.weight"), vec![d.out, d.input], &d.w);
            put(format!("{n}.bias"), vec![d.out], &d.b);
        }
        put(
            "out.weight".into(),
            vec![self.out.out, self.out.input],
            &self.out.w,
        );
        put("out.bias".into(), vec![self.out.out], &self.out.b);
        m
    }

    /// The safetensors bytes of the weights, with `metadata` in the header.
    pub fn to_safetensors(&self, metadata: BTreeMap<String, String>) -> Vec<u8> {
        tensors::encode(self.tensors(), metadata)
    }

    /// Write the weights to `path` (through a temporary file).
    pub fn save(
        &self,
        path: &Path,
        metadata: BTreeMap<String, String>,
    ) -> Result<(), GestureError> {
        super::dataset::write_atomic(path, &self.to_safetensors(metadata))
    }

    pub fn architecture(&self) -> &Architecture {
        &self.arch
    }

    fn check_window(window: &[f32]) {
        assert_eq!(
            window.len(),
            WINDOW * FEATURES,
            "a window is 30 x 63 values"
        );
    }

    /// The output logits of one window (30 x 63, row-major): the fast path.
    pub fn logits(&self, window: &[f32]) -> Vec<f32> {
        Self::check_window(window);
        let mut seq: Vec<f32> = window.to_vec();
        let mut width = self.arch.input;
        let mut last = Vec::new();
        for l in &self.gru {
            let h3 = 3 * l.hidden;
            let hs = l.hidden;
            let mut out = vec![0.0f32; WINDOW * hs];
            let mut h = vec![0.0f32; hs];
            let mut gi = vec![0.0f32; h3];
            let mut gh = vec![0.0f32; h3];
            for t in 0..WINDOW {
                let x = &seq[t * width..(t + 1) * width];
                for (j, g) in gi.iter_mut().enumerate() {
                    *g = dot(&l.w_ih[j * width..(j + 1) * width], x) + l.b_ih[j];
                }
                for (j, g) in gh.iter_mut().enumerate() {
                    *g = dot(&l.w_hh[j * hs..(j + 1) * hs], &h) + l.b_hh[j];
                }
                for k in 0..hs {
                    let r = sigmoid(gi[k] + gh[k]);
                    let z = sigmoid(gi[hs + k] + gh[hs + k]);
                    let n = (gi[2 * hs + k] + r * gh[2 * hs + k]).tanh();
                    h[k] = (1.0 - z) * n + z * h[k];
                }
                out[t * hs..(t + 1) * hs].copy_from_slice(&h);
            }
            last = h;
            seq = out;
            width = hs;
        }
        let mut v = last;
        for d in &self.dense {
            v = (0..d.out)
                .map(|j| (dot(&d.w[j * d.input..(j + 1) * d.input], &v) + d.b[j]).max(0.0))
                .collect();
        }
        (0..self.out.out)
            .map(|j| {
                dot(
                    &self.out.w[j * self.out.input..(j + 1) * self.out.input],
                    &v,
                ) + self.out.b[j]
            })
            .collect()
    }

    /// Class probabilities of one window (softmax of [`GruNet::logits`]).
    pub fn probabilities(&self, window: &[f32]) -> Vec<f32> {
        softmax(&self.logits(window))
    }

    /// The plain reference: the cell's equations in f64, one unit and one gate at a time.
    pub fn logits_reference(&self, window: &[f32]) -> Vec<f64> {
        Self::check_window(window);
        let mut seq: Vec<Vec<f64>> = (0..WINDOW)
            .map(|t| {
                window[t * FEATURES..(t + 1) * FEATURES]
                    .iter()
                    .map(|&v| v as f64)
                    .collect()
            })
            .collect();
        let sig = |x: f64| 1.0 / (1.0 + (-x).exp());
        for l in &self.gru {
            let hs = l.hidden;
            let row = |w: &[f32], j: usize, n: usize, x: &[f64]| -> f64 {
                (0..n).map(|i| w[j * n + i] as f64 * x[i]).sum()
            };
            let mut h = vec![0.0f64; hs];
            let mut out = Vec::with_capacity(WINDOW);
            for x in &seq {
                let mut next = vec![0.0f64; hs];
                for k in 0..hs {
                    let (ir, iz, inn) = (k, hs + k, 2 * hs + k);
                    let r = sig(row(&l.w_ih, ir, l.input, x)
                        + l.b_ih[ir] as f64
                        + row(&l.w_hh, ir, hs, &h)
                        + l.b_hh[ir] as f64);
                    let z = sig(row(&l.w_ih, iz, l.input, x)
                        + l.b_ih[iz] as f64
                        + row(&l.w_hh, iz, hs, &h)
                        + l.b_hh[iz] as f64);
                    let n = (row(&l.w_ih, inn, l.input, x)
                        + l.b_ih[inn] as f64
                        + r * (row(&l.w_hh, inn, hs, &h) + l.b_hh[inn] as f64))
                        .tanh();
                    next[k] = (1.0 - z) * n + z * h[k];
                }
                h = next;
                out.push(h.clone());
            }
            seq = out;
        }
        let mut v = seq.pop().expect("30 frames");
        let lin = |d: &Dense, v: &[f64]| -> Vec<f64> {
            (0..d.out)
                .map(|j| {
                    (0..d.input)
                        .map(|i| d.w[j * d.input + i] as f64 * v[i])
                        .sum::<f64>()
                        + d.b[j] as f64
                })
                .collect()
        };
        for d in &self.dense {
            v = lin(d, &v).into_iter().map(|x| x.max(0.0)).collect();
        }
        lin(&self.out, &v)
    }

    /// Weights drawn uniformly in +-1/sqrt(k) from `seed`, PyTorch's default initialisation
    /// (k: the hidden size for a GRU, the input width for a dense layer), for tests.
    pub fn random(arch: &Architecture, seed: u64) -> GruNet {
        let mut r = inhand_rng::Rng::new(seed);
        let shapes = arch.tensor_shapes();
        let width: BTreeMap<String, usize> = shapes
            .iter()
            .map(|(n, s)| {
                let prefix = n.split('.').next().unwrap_or_default().to_string();
                let k = if prefix.starts_with("gru") {
                    s[0] / 3
                } else if n.ends_with("weight") {
                    s[1]
                } else {
                    0
                };
                (prefix, k)
            })
            .filter(|(_, k)| *k > 0)
            .collect();
        let m = shapes
            .into_iter()
            .map(|(name, shape)| {
                let prefix = name.split('.').next().unwrap_or_default();
                let k = 1.0 / (width[prefix] as f64).sqrt();
                let n = shape.iter().product();
                let data = (0..n).map(|_| r.range_f64(-k, k) as f32).collect();
                (name, Tensor { shape, data })
            })
            .collect();
        GruNet::from_tensors(arch, m, &PathBuf::from("<random>"))
            .expect("the architecture's own shapes")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn the_paper_network_has_864005_parameters() {
        assert_eq!(Architecture::paper().parameters(), 864_005);
    }

    fn tiny() -> Architecture {
        Architecture {
            input: FEATURES,
            gru: vec![9, 7],
            dense: vec![6, 4],
            classes: CLASSES,
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]
        #[test]
        fn fast_path_equals_the_reference(
            seed in any::<u64>(),
            window in proptest::collection::vec(-3.0f32..3.0, WINDOW * FEATURES),
            gain in 0.5f32..4.0,
        ) {
            for arch in [tiny(), Architecture::small()] {
                let mut net = GruNet::random(&arch, seed);
                // Larger weights drive the gates into saturation as trained nets do.
                for l in &mut net.gru {
                    l.w_hh.iter_mut().for_each(|v| *v *= gain);
                }
                let fast = net.logits(&window);
                let slow = net.logits_reference(&window);
                for (a, b) in fast.iter().zip(slow.iter()) {
                    prop_assert!((*a as f64 - b).abs() <= 1e-4 * (1.0 + b.abs()), "{a} vs {b}");
                }
            }
        }
    }

    #[test]
    fn paper_net_fast_equals_reference_on_one_window() {
        let net = GruNet::random(&Architecture::paper(), 11);
        let mut r = inhand_rng::Rng::new(2);
        let w: Vec<f32> = (0..WINDOW * FEATURES).map(|_| r.range(-2.0, 2.0)).collect();
        let p = net.probabilities(&w);
        let q = softmax(
            &net.logits_reference(&w)
                .iter()
                .map(|&v| v as f32)
                .collect::<Vec<_>>(),
        );
        for (a, b) in p.iter().zip(q.iter()) {
            assert!((a - b).abs() < 1e-5);
        }
        assert!((p.iter().sum::<f32>() - 1.0).abs() < 1e-5);
    }

    #[test]
    fn safetensors_round_trip_and_named_shape_errors() {
        let arch = Architecture::small();
        let net = GruNet::random(&arch, 4);
        let bytes = net.to_safetensors(BTreeMap::new());
        let p = Path::new("w.safetensors");
        assert_eq!(GruNet::from_safetensors(&arch, &bytes, p).unwrap(), net);
        // Loaded as the paper's network, the first wrong tensor is named.
        let e = GruNet::from_safetensors(&Architecture::paper(), &bytes, p)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("gru1.weight_ih_l0") && e.contains("[384, 63]") && e.contains("[768, 63]"),
            "{e}"
        );
        let mut t = net.tensors();
        t.remove("fc2.bias");
        let e = GruNet::from_tensors(&arch, t, p).unwrap_err().to_string();
        assert!(e.contains("fc2.bias") && e.contains("missing"), "{e}");
        let mut t = net.tensors();
        t.insert(
            "extra".into(),
            Tensor {
                shape: vec![1],
                data: vec![0.0],
            },
        );
        let e = GruNet::from_tensors(&arch, t, p).unwrap_err().to_string();
        assert!(e.contains("extra"), "{e}");
        let mut t = net.tensors();
        t.get_mut("out.weight").unwrap().data[3] = f32::NAN;
        let e = GruNet::from_tensors(&arch, t, p).unwrap_err().to_string();
        assert!(e.contains("out.weight") && e.contains("index 3"), "{e}");
        let e = GruNet::from_safetensors(&arch, b"junk", p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("w.safetensors"), "{e}");
    }
}
