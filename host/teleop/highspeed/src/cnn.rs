//! The fingertip CNN of the high-speed hand paper (Sec. 3.1.1; `docs/teleop/highspeed.md`
//! section 3), its letterbox preprocessing and a plain-Rust forward pass.
//!
//! The paper lists "six Convolution layers and six Max Pooling layers" alternating, 3x3 filters,
//! 32 of them, stride 1, 2x2 pooling, a dropout of 0.1 before the output, ReLU, 128x128x1 in and
//! 12 values out. With `valid` padding the sixth convolution would get a 2x2 map and give
//! nothing (128, 126, 63, 61, 30, 28, 14, 12, 6, 4, 2, 0), so the padding must be `same`; the
//! flattened 2x2x32 = 128 values go straight into the dense 12 (the paper's listing, 48,108
//! parameters) or, as an option, through a hidden dense 64 with ReLU (55,596).
//!
//! Preprocessing (the paper gives none; *assumption*): the 400x300 frame is letterboxed into a
//! 400x400 canvas (50 black rows above and below, invisible on the black background) and
//! area-resized by 0.32 to 128x128, intensities divided by 255. The 12 outputs are the six
//! points (thumb, index, middle, ring, pinky, palm) as (x, y) in [0, 1] of that canvas; they are
//! mapped back to 400x300 pixels for every reported error.
//!
//! Weights are safetensors in PyTorch's layout: `conv{1..6}.weight` `[32, in, 3, 3]`,
//! `conv{k}.bias` `[32]`, `out.weight` `[12, 128]` (`[12, 64]` with the hidden layer,
//! `hidden.weight` `[64, 128]`), `out.bias` `[12]`. The forward pass here is what runs in the
//! live loop (no burn); the trainer checks burn's forward against it on the same weights.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use inhand_teleop::tensors::{self, TensorsError};

use inhand_rng::{Rng, mix};
use safetensors::SafeTensors;
use serde::{Deserialize, Serialize};

use crate::camera::{Frame, PIXELS, Rendered};
use crate::oracle::CnnOracle;
use crate::points::{FRAME_HEIGHT, FRAME_WIDTH, HandPoints, Px};

/// Input side of the network.
pub const INPUT: usize = 128;
/// Filters per convolution.
pub const FILTERS: usize = 32;
/// Convolution + pooling stages.
pub const STAGES: usize = 6;
/// Outputs: (x, y) of six points.
pub const OUTPUTS: usize = 12;
/// Values after the last pooling: 2 x 2 x 32.
pub const FLAT: usize = FILTERS * 4;
/// Hidden width of the optional dense head.
pub const HIDDEN: usize = 64;
/// The canvas side the 400x300 frame is letterboxed into.
pub const CANVAS: f32 = 400.0;
/// Rows of padding above the frame in the canvas.
pub const PAD_TOP: f32 = (CANVAS - FRAME_HEIGHT as f32) / 2.0;
/// Where the shipped weights live, relative to the repository root.
pub const SHIPPED_PATH: &str = "weights/highspeed_cnn.safetensors";

/// Errors of the CNN.
#[derive(Debug, thiserror::Error)]
pub enum CnnError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error(
        "{path}: the trained CNN weights are missing: train them with `inhand teleop highspeed train` (feature `train`) or use `--cnn oracle`"
    )]
    Missing { path: PathBuf },
    #[error("{path}: not safetensors: {reason}")]
    Safetensors { path: PathBuf, reason: String },
    #[error("{path}: tensor {tensor}: found {found}, expected {expected}")]
    Shape {
        path: PathBuf,
        tensor: String,
        found: String,
        expected: String,
    },
    #[error("{path}: tensor {tensor} missing")]
    MissingTensor { path: PathBuf, tensor: String },
    #[error("{path}: tensor {tensor} holds a non-finite value")]
    NonFinite { path: PathBuf, tensor: String },
    #[error("input of {found} values, expected {expected}")]
    Input { found: usize, expected: usize },
}

/// The head after the last pooling.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Head {
    /// The paper's listing: flatten, dropout, dense 12.
    Paper,
    /// Flatten, dense 64 + ReLU, dropout, dense 12 (closer to the Keras model the paper cites).
    Dense64,
}

impl Head {
    /// Parameters of the whole network with this head.
    pub fn parameters(self) -> usize {
        let conv = (9 + 1) * FILTERS + (STAGES - 1) * (9 * FILTERS + 1) * FILTERS;
        conv + match self {
            Head::Paper => (FLAT + 1) * OUTPUTS,
            Head::Dense64 => (FLAT + 1) * HIDDEN + (HIDDEN + 1) * OUTPUTS,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Head::Paper => "paper",
            Head::Dense64 => "dense64",
        }
    }
}

/// One named tensor of the weights (the core's, shared by the pipelines' networks).
pub use inhand_teleop::tensors::Tensor;

/// The network's weights and its forward pass.
#[derive(Clone, Debug, PartialEq)]
pub struct Cnn {
    head: Head,
    /// Per stage: weights `[out][in][3][3]` flat, biases `[out]`.
    conv_w: Vec<Vec<f32>>,
    conv_b: Vec<Vec<f32>>,
    /// Hidden dense `[HIDDEN][FLAT]` and bias (the `Dense64` head only).
    hidden: Option<(Vec<f32>, Vec<f32>)>,
    /// Output dense `[OUTPUTS][in]` and bias.
    out_w: Vec<f32>,
    out_b: Vec<f32>,
}

fn in_channels(stage: usize) -> usize {
    if stage == 0 { 1 } else { FILTERS }
}

/// The expected shapes of every tensor of `head`, by name.
pub fn expected_shapes(head: Head) -> BTreeMap<String, Vec<usize>> {
    let mut m = BTreeMap::new();
    for s in 0..STAGES {
        m.insert(
            format!("conv{}.weight", s + 1),
            vec![FILTERS, in_channels(s), 3, 3],
        );
        m.insert(format!("conv{}.bias", s + 1), vec![FILTERS]);
    }
    let out_in = match head {
        Head::Paper => FLAT,
        Head::Dense64 => {
            m.insert("hidden.weight".into(), vec![HIDDEN, FLAT]);
            m.insert("hidden.bias".into(), vec![HIDDEN]);
            HIDDEN
        }
    };
    m.insert("out.weight".into(), vec![OUTPUTS, out_in]);
    m.insert("out.bias".into(), vec![OUTPUTS]);
    m
}

impl Cnn {
    /// He-uniform weights (limit sqrt(6 / fan_in)), zero biases, from `seed`: the trainer's
    /// initialisation and the tests' random networks.
    pub fn he_uniform(head: Head, seed: u64) -> Cnn {
        let mut rng = Rng::new(mix(seed, 0xc0de));
        let mut uniform = |n: usize, fan_in: usize| -> Vec<f32> {
            let limit = (6.0 / fan_in as f64).sqrt() as f32;
            (0..n).map(|_| rng.range(-limit, limit)).collect()
        };
        let mut conv_w = Vec::new();
        for s in 0..STAGES {
            let fan = in_channels(s) * 9;
            conv_w.push(uniform(FILTERS * fan, fan));
        }
        let hidden = match head {
            Head::Paper => None,
            Head::Dense64 => Some((uniform(HIDDEN * FLAT, FLAT), vec![0.0; HIDDEN])),
        };
        let out_in = if hidden.is_some() { HIDDEN } else { FLAT };
        Cnn {
            head,
            conv_w,
            conv_b: vec![vec![0.0; FILTERS]; STAGES],
            hidden,
            out_w: uniform(OUTPUTS * out_in, out_in),
            out_b: vec![0.0; OUTPUTS],
        }
    }

    pub fn head(&self) -> Head {
        self.head
    }

    /// The number of parameters.
    pub fn parameters(&self) -> usize {
        self.tensors().values().map(|t| t.data.len()).sum()
    }

    /// From named tensors; every expected tensor present with its shape, finite, nothing else.
    pub fn from_tensors(
        head: Head,
        mut tensors: BTreeMap<String, Tensor>,
        origin: &Path,
    ) -> Result<Cnn, CnnError> {
        let shapes = expected_shapes(head);
        let mut take = |name: &str| -> Result<Vec<f32>, CnnError> {
            let t = tensors
                .remove(name)
                .ok_or_else(|| CnnError::MissingTensor {
                    path: origin.to_path_buf(),
                    tensor: name.into(),
                })?;
            let want = &shapes[name];
            if &t.shape != want || t.data.len() != want.iter().product::<usize>() {
                return Err(CnnError::Shape {
                    path: origin.to_path_buf(),
                    tensor: name.into(),
                    found: format!("{:?}", t.shape),
                    expected: format!("{want:?}"),
                });
            }
            if !t.data.iter().all(|v| v.is_finite()) {
                return Err(CnnError::NonFinite {
                    path: origin.to_path_buf(),
                    tensor: name.into(),
                });
            }
            Ok(t.data)
        };
        let mut conv_w = Vec::new();
        let mut conv_b = Vec::new();
        for s in 1..=STAGES {
            conv_w.push(take(&format!("conv{s}.weight"))?);
            conv_b.push(take(&format!("conv{s}.bias"))?);
        }
        let hidden = match head {
            Head::Paper => None,
            Head::Dense64 => Some((take("hidden.weight")?, take("hidden.bias")?)),
        };
        let out_w = take("out.weight")?;
        let out_b = take("out.bias")?;
        if let Some(extra) = tensors.keys().next() {
            return Err(CnnError::Shape {
                path: origin.to_path_buf(),
                tensor: extra.clone(),
                found: "an extra tensor".into(),
                expected: format!("only {:?}", shapes.keys().collect::<Vec<_>>()),
            });
        }
        Ok(Cnn {
            head,
            conv_w,
            conv_b,
            hidden,
            out_w,
            out_b,
        })
    }

    /// The weights by name, PyTorch layout.
    pub fn tensors(&self) -> BTreeMap<String, Tensor> {
        let shapes = expected_shapes(self.head);
        let mut m = BTreeMap::new();
        let mut put = |name: String, data: &[f32]| {
            let shape = shapes[&name].clone();
            m.insert(
                name,
                Tensor {
                    shape,
                    data: data.to_vec(),
                },
            );
        };
        for s in 0..STAGES {
            put(format!("conv{}.weight", s + 1), &self.conv_w[s]);
            put(format!("conv{}.bias", s + 1), &self.conv_b[s]);
        }
        if let Some((w, b)) = &self.hidden {
            put("hidden.weight".into(), w);
            put("hidden.bias".into(), b);
        }
        put("out.weight".into(), &self.out_w);
        put("out.bias".into(), &self.out_b);
        m
    }

    /// The safetensors bytes, with `metadata` (and the head) in the header.
    pub fn to_safetensors(&self, mut metadata: BTreeMap<String, String>) -> Vec<u8> {
        metadata.insert("head".into(), self.head.name().into());
        tensors::encode(self.tensors(), metadata)
    }

    /// Parse safetensors bytes; the head comes from the header's `head` (default the paper's).
    pub fn from_safetensors(bytes: &[u8], origin: &Path) -> Result<Cnn, CnnError> {
        let bad = |reason: String| CnnError::Safetensors {
            path: origin.to_path_buf(),
            reason,
        };
        let (_, meta) = SafeTensors::read_metadata(bytes).map_err(|e| bad(e.to_string()))?;
        let head = match meta
            .metadata()
            .as_ref()
            .and_then(|m| m.get("head"))
            .map(String::as_str)
        {
            None | Some("paper") => Head::Paper,
            Some("dense64") => Head::Dense64,
            Some(other) => return Err(bad(format!("unknown head {other:?}"))),
        };
        let map = tensors::decode(bytes).map_err(|e| match e {
            TensorsError::Format(reason) => bad(reason),
            TensorsError::NotF32 { tensor, dtype, .. } => CnnError::Shape {
                path: origin.to_path_buf(),
                tensor,
                found: dtype,
                expected: "F32".into(),
            },
        })?;
        Cnn::from_tensors(head, map, origin)
    }

    /// Read a safetensors file; a missing file is [`CnnError::Missing`], naming it.
    pub fn load(path: &Path) -> Result<Cnn, CnnError> {
        let bytes = std::fs::read(path).map_err(|source| {
            if source.kind() == std::io::ErrorKind::NotFound {
                CnnError::Missing {
                    path: path.to_path_buf(),
                }
            } else {
                CnnError::Io {
                    path: path.to_path_buf(),
                    source,
                }
            }
        })?;
        Cnn::from_safetensors(&bytes, path)
    }

    /// The shipped weights (`weights/highspeed_cnn.safetensors` of the source tree).
    pub fn shipped() -> Result<Cnn, CnnError> {
        Cnn::load(&shipped_path())
    }

    /// The forward pass on a 128x128 input (row-major, intensities / 255): the 12 outputs.
    pub fn forward(
        &self,
        input: &[f32],
        scratch: &mut Scratch,
    ) -> Result<[f32; OUTPUTS], CnnError> {
        if input.len() != INPUT * INPUT {
            return Err(CnnError::Input {
                found: input.len(),
                expected: INPUT * INPUT,
            });
        }
        let mut side = INPUT;
        scratch.act.clear();
        scratch.act.extend_from_slice(input);
        for s in 0..STAGES {
            let cin = in_channels(s);
            pad(&scratch.act, cin, side, &mut scratch.padded);
            conv3x3_same(
                &scratch.padded,
                cin,
                side,
                &self.conv_w[s],
                &self.conv_b[s],
                &mut scratch.packed,
                &mut scratch.conv,
            );
            relu_pool(&scratch.conv, FILTERS, side, &mut scratch.act);
            side /= 2;
        }
        Ok(self.dense(&scratch.act))
    }

    /// The dense head on the 128 flattened values (channel-major: c, then row, then column).
    fn dense(&self, flat: &[f32]) -> [f32; OUTPUTS] {
        let mut hidden = [0.0f32; HIDDEN];
        let x: &[f32] = match &self.hidden {
            None => flat,
            Some((w, b)) => {
                for (o, h) in hidden.iter_mut().enumerate() {
                    let row = &w[o * FLAT..(o + 1) * FLAT];
                    *h = (b[o] + dot(row, flat)).max(0.0);
                }
                &hidden
            }
        };
        let n = x.len();
        std::array::from_fn(|o| self.out_b[o] + dot(&self.out_w[o * n..(o + 1) * n], x))
    }

    /// The reference forward pass: every convolution output computed by its definition (zero
    /// outside the map), no padding buffer; slow, for the proptests.
    pub fn forward_reference(&self, input: &[f32]) -> [f32; OUTPUTS] {
        let mut act = input.to_vec();
        let mut side = INPUT;
        for s in 0..STAGES {
            let conv = conv_reference(&act, in_channels(s), side, &self.conv_w[s], &self.conv_b[s]);
            act = pool_reference(&conv, FILTERS, side);
            side /= 2;
        }
        self.dense(&act)
    }

    /// The six points of a frame in 400x300 pixels.
    pub fn infer(&self, frame: &Frame, scratch: &mut Scratch) -> HandPoints {
        letterbox(frame.pixels(), &mut scratch.input);
        let input = std::mem::take(&mut scratch.input);
        let out = self
            .forward(&input, scratch)
            .expect("the letterbox is 128x128");
        scratch.input = input;
        outputs_to_points(&out)
    }
}

/// The CNN a pipeline runs: the trained network or the oracle.
#[derive(Clone, Debug)]
pub enum CnnEngine {
    Trained { net: Box<Cnn>, scratch: Scratch },
    Oracle(CnnOracle),
}

impl CnnEngine {
    pub fn trained(net: Cnn) -> CnnEngine {
        CnnEngine::Trained {
            net: Box::new(net),
            scratch: Scratch::default(),
        }
    }

    /// `trained` or `oracle`.
    pub fn name(&self) -> &'static str {
        match self {
            CnnEngine::Trained { .. } => "trained",
            CnnEngine::Oracle(_) => "oracle",
        }
    }

    /// The six points of a rendered frame: the network sees the pixels only, the oracle the
    /// truth only.
    pub fn infer(&mut self, r: &Rendered) -> HandPoints {
        match self {
            CnnEngine::Trained { net, scratch } => net.infer(&r.frame, scratch),
            CnnEngine::Oracle(o) => o.infer(&r.truth),
        }
    }
}

/// Where the shipped weights are in the source tree this crate was built from.
pub fn shipped_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../..")
        .join(SHIPPED_PATH)
}

fn dot(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Reusable buffers of the forward pass (no allocation after the first frame).
#[derive(Clone, Debug, Default)]
pub struct Scratch {
    input: Vec<f32>,
    act: Vec<f32>,
    padded: Vec<f32>,
    packed: Vec<f32>,
    conv: Vec<f32>,
}

/// Copy `c` maps of `side` x `side` into maps of `side + 2` with a zero border.
fn pad(src: &[f32], c: usize, side: usize, out: &mut Vec<f32>) {
    let p = side + 2;
    out.clear();
    out.resize(c * p * p, 0.0);
    for ch in 0..c {
        for y in 0..side {
            let s = &src[(ch * side + y) * side..(ch * side + y + 1) * side];
            let d = (ch * p + y + 1) * p + 1;
            out[d..d + side].copy_from_slice(s);
        }
    }
}

/// Output channels computed together by one tile of [`conv3x3_same`].
const OB: usize = 8;

/// The weights `[out][in][3][3]` repacked as `[out / OB][in][tap][out % OB]`: the eight
/// weights one input value meets in a tile lie side by side.
fn pack_weights(w: &[f32], cin: usize, out: &mut Vec<f32>) {
    out.clear();
    out.resize(FILTERS * cin * 9, 0.0);
    for o in 0..FILTERS {
        for i in 0..cin {
            for t in 0..9 {
                out[((o / OB * cin + i) * 9 + t) * OB + o % OB] = w[(o * cin + i) * 9 + t];
            }
        }
    }
}

/// A same-padded 3x3 convolution of padded maps into `FILTERS` maps, register-blocked: a tile
/// of 8 output channels by `XB` (8, 4 or 1) neighbouring pixels of one row keeps its 64
/// sums in registers while every input channel and tap is added (each input value loaded once
/// per tile for 8 channels, each weight once for 8 pixels), in the definition's order (bias,
/// then input channel, row and column of the tap). On a CPU with AVX2 and FMA (checked at run
/// time) the 8-pixel tiles run on their intrinsics (fused multiply-adds: each sum rounded once
/// instead of twice, within 1e-4 of the definition, proptest); otherwise the portable tiles.
fn conv3x3_same(
    padded: &[f32],
    cin: usize,
    side: usize,
    w: &[f32],
    b: &[f32],
    packed: &mut Vec<f32>,
    out: &mut Vec<f32>,
) {
    pack_weights(w, cin, packed);
    out.clear();
    out.resize(FILTERS * side * side, 0.0);
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU has AVX2 and FMA, checked just above.
        unsafe { conv_blocks_avx2_fma(padded, cin, side, packed, b, out) };
        return;
    }
    conv_blocks::<false>(padded, cin, side, packed, b, out);
}

/// [`conv_blocks`] with AVX2 and FMA: the 8-pixel tiles in eight 256-bit registers, one per
/// output channel, each tap one broadcast weight times the 8 input values fused into them;
/// the row's tail by the portable tiles compiled for these instructions.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn conv_blocks_avx2_fma(
    padded: &[f32],
    cin: usize,
    side: usize,
    packed: &[f32],
    b: &[f32],
    out: &mut [f32],
) {
    use std::arch::x86_64::{
        __m256, _mm256_fmadd_ps, _mm256_loadu_ps, _mm256_set1_ps, _mm256_storeu_ps,
    };
    let p = side + 2;
    let block = cin * 9 * OB;
    for ob in 0..FILTERS / OB {
        let wb = &packed[ob * block..(ob + 1) * block];
        let bias: &[f32; OB] = b[ob * OB..(ob + 1) * OB].try_into().expect("OB biases");
        for y in 0..side {
            let mut x = 0;
            while x + 8 <= side {
                let mut acc: [__m256; OB] = [_mm256_set1_ps(0.0); OB];
                for (a, &bv) in acc.iter_mut().zip(bias) {
                    *a = _mm256_set1_ps(bv);
                }
                for i in 0..cin {
                    let map = &padded[i * p * p..(i + 1) * p * p];
                    let wi = &wb[i * 9 * OB..(i + 1) * 9 * OB];
                    for ky in 0..3 {
                        let at = (y + ky) * p + x;
                        let line = &map[at..at + 10];
                        for kx in 0..3 {
                            let v8 = &line[kx..kx + 8];
                            // SAFETY: `v8` is a slice of 8 floats, the load's width.
                            let v = unsafe { _mm256_loadu_ps(v8.as_ptr()) };
                            let wt = &wi[(ky * 3 + kx) * OB..(ky * 3 + kx + 1) * OB];
                            for (a, &wk) in acc.iter_mut().zip(wt) {
                                *a = _mm256_fmadd_ps(_mm256_set1_ps(wk), v, *a);
                            }
                        }
                    }
                }
                for (o, a) in acc.iter().enumerate() {
                    let at = ((ob * OB + o) * side + y) * side + x;
                    let dst = &mut out[at..at + 8];
                    // SAFETY: `dst` is a slice of 8 floats, the store's width.
                    unsafe { _mm256_storeu_ps(dst.as_mut_ptr(), *a) };
                }
                x += 8;
            }
            conv_row_tail::<true>(padded, cin, side, y, x, wb, bias, ob, out);
        }
    }
}

#[inline(always)]
fn conv_blocks<const FMA: bool>(
    padded: &[f32],
    cin: usize,
    side: usize,
    packed: &[f32],
    b: &[f32],
    out: &mut [f32],
) {
    let block = cin * 9 * OB;
    for ob in 0..FILTERS / OB {
        let wb = &packed[ob * block..(ob + 1) * block];
        let bias: &[f32; OB] = b[ob * OB..(ob + 1) * OB].try_into().expect("OB biases");
        for y in 0..side {
            let mut x = 0;
            while x + 8 <= side {
                conv_tile::<8, FMA>(padded, cin, side, y, x, wb, bias, ob, out);
                x += 8;
            }
            conv_row_tail::<FMA>(padded, cin, side, y, x, wb, bias, ob, out);
        }
    }
}

/// The rest of row `y` from column `x`, in tiles of 4 columns and then single columns.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn conv_row_tail<const FMA: bool>(
    padded: &[f32],
    cin: usize,
    side: usize,
    y: usize,
    mut x: usize,
    wb: &[f32],
    bias: &[f32; OB],
    ob: usize,
    out: &mut [f32],
) {
    while x + 4 <= side {
        conv_tile::<4, FMA>(padded, cin, side, y, x, wb, bias, ob, out);
        x += 4;
    }
    while x < side {
        conv_tile::<1, FMA>(padded, cin, side, y, x, wb, bias, ob, out);
        x += 1;
    }
}

/// One tile: output channels `ob * OB ..` at row `y`, columns `x .. x + XB`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn conv_tile<const XB: usize, const FMA: bool>(
    padded: &[f32],
    cin: usize,
    side: usize,
    y: usize,
    x: usize,
    wb: &[f32],
    bias: &[f32; OB],
    ob: usize,
    out: &mut [f32],
) {
    let p = side + 2;
    let mut acc = [[0.0f32; XB]; OB];
    for (a, &b) in acc.iter_mut().zip(bias) {
        *a = [b; XB];
    }
    for i in 0..cin {
        let map = &padded[i * p * p..(i + 1) * p * p];
        let wi = &wb[i * 9 * OB..(i + 1) * 9 * OB];
        for ky in 0..3 {
            let at = (y + ky) * p + x;
            let line = &map[at..at + XB + 2];
            for kx in 0..3 {
                let v: &[f32; XB] = line[kx..kx + XB].try_into().expect("XB values");
                let wt: &[f32; OB] = wi[(ky * 3 + kx) * OB..(ky * 3 + kx + 1) * OB]
                    .try_into()
                    .expect("OB weights");
                for (a, &wk) in acc.iter_mut().zip(wt) {
                    for (s, &vj) in a.iter_mut().zip(v) {
                        *s = if FMA {
                            wk.mul_add(vj, *s)
                        } else {
                            *s + wk * vj
                        };
                    }
                }
            }
        }
    }
    for (o, a) in acc.iter().enumerate() {
        let at = ((ob * OB + o) * side + y) * side + x;
        out[at..at + XB].copy_from_slice(a);
    }
}

/// ReLU then 2x2 max pooling, stride 2.
fn relu_pool(src: &[f32], c: usize, side: usize, out: &mut Vec<f32>) {
    let h = side / 2;
    out.clear();
    out.resize(c * h * h, 0.0);
    for ch in 0..c {
        for y in 0..h {
            for x in 0..h {
                let at = |yy: usize, xx: usize| src[(ch * side + yy) * side + xx];
                let m = at(2 * y, 2 * x)
                    .max(at(2 * y, 2 * x + 1))
                    .max(at(2 * y + 1, 2 * x))
                    .max(at(2 * y + 1, 2 * x + 1));
                out[(ch * h + y) * h + x] = m.max(0.0);
            }
        }
    }
}

/// The definition of a same-padded 3x3 convolution plus ReLU.
fn conv_reference(src: &[f32], cin: usize, side: usize, w: &[f32], b: &[f32]) -> Vec<f32> {
    let mut out = vec![0.0; FILTERS * side * side];
    for o in 0..FILTERS {
        for y in 0..side {
            for x in 0..side {
                let mut acc = b[o];
                for i in 0..cin {
                    for ky in 0..3 {
                        for kx in 0..3 {
                            let (yy, xx) =
                                (y as isize + ky as isize - 1, x as isize + kx as isize - 1);
                            if yy < 0 || xx < 0 || yy >= side as isize || xx >= side as isize {
                                continue;
                            }
                            let v = src[(i * side + yy as usize) * side + xx as usize];
                            acc += w[((o * cin + i) * 3 + ky) * 3 + kx] * v;
                        }
                    }
                }
                out[(o * side + y) * side + x] = acc.max(0.0);
            }
        }
    }
    out
}

fn pool_reference(src: &[f32], c: usize, side: usize) -> Vec<f32> {
    let h = side / 2;
    let mut out = vec![f32::NEG_INFINITY; c * h * h];
    for ch in 0..c {
        for y in 0..side {
            for x in 0..side {
                let o = &mut out[(ch * h + y / 2) * h + x / 2];
                *o = o.max(src[(ch * side + y) * side + x]);
            }
        }
    }
    out
}

/// Per output index of a 400 -> 128 area resize: the first source pixel and the weights of the
/// source pixels it covers (3.125 source pixels per output pixel).
fn area_weights() -> Vec<(usize, [f32; 5])> {
    let step = CANVAS / INPUT as f32;
    (0..INPUT)
        .map(|o| {
            let (lo, hi) = (o as f32 * step, (o + 1) as f32 * step);
            let first = lo.floor() as usize;
            let w = std::array::from_fn(|k| {
                let (a, b) = ((first + k) as f32, (first + k + 1) as f32);
                (b.min(hi) - a.max(lo)).max(0.0) / step
            });
            (first, w)
        })
        .collect()
}

/// Letterbox a 400x300 frame into the network's 128x128 input (intensities / 255): pad to
/// 400x400 with black rows above and below, area-resize by 0.32.
pub fn letterbox(pixels: &[u8], out: &mut Vec<f32>) {
    debug_assert_eq!(pixels.len(), PIXELS);
    let weights = area_weights();
    let (w, h) = (FRAME_WIDTH as usize, FRAME_HEIGHT as usize);
    let mut rows = vec![0.0f32; h * INPUT];
    for y in 0..h {
        let src = &pixels[y * w..(y + 1) * w];
        for (o, (first, wt)) in weights.iter().enumerate() {
            let mut acc = 0.0;
            for (k, wk) in wt.iter().enumerate() {
                if let Some(&v) = src.get(first + k) {
                    acc += wk * f32::from(v);
                }
            }
            rows[y * INPUT + o] = acc;
        }
    }
    out.clear();
    out.resize(INPUT * INPUT, 0.0);
    let pad = PAD_TOP as usize;
    for (oy, (first, wt)) in weights.iter().enumerate() {
        for (k, wk) in wt.iter().enumerate() {
            let cy = first + k;
            if *wk == 0.0 || cy < pad || cy >= pad + h {
                continue;
            }
            let row = &rows[(cy - pad) * INPUT..(cy - pad + 1) * INPUT];
            let dst = &mut out[oy * INPUT..(oy + 1) * INPUT];
            for (d, v) in dst.iter_mut().zip(row) {
                *d += wk * v / 255.0;
            }
        }
    }
}

/// The network's 12 outputs (canvas-normalised x, y per point) as points in 400x300 pixels.
pub fn outputs_to_points(out: &[f32; OUTPUTS]) -> HandPoints {
    HandPoints(std::array::from_fn(|i| {
        Px::new(out[2 * i] * CANVAS, out[2 * i + 1] * CANVAS - PAD_TOP)
    }))
}

/// Points in 400x300 pixels as the network's 12 targets.
pub fn points_to_targets(p: &HandPoints) -> [f32; OUTPUTS] {
    std::array::from_fn(|k| {
        let q = p.0[k / 2];
        if k % 2 == 0 {
            q.x / CANVAS
        } else {
            (q.y + PAD_TOP) / CANVAS
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn parameter_counts_are_the_paper_listing_and_the_dense64_variant() {
        assert_eq!(Head::Paper.parameters(), 48_108);
        assert_eq!(Head::Dense64.parameters(), 55_596);
        assert_eq!(Cnn::he_uniform(Head::Paper, 1).parameters(), 48_108);
        assert_eq!(Cnn::he_uniform(Head::Dense64, 1).parameters(), 55_596);
    }

    #[test]
    fn valid_padding_would_leave_nothing_after_the_sixth_convolution() {
        // 128 -> conv (valid) -> pool, six times: the sixth convolution sees a 2x2 map.
        let mut side: i64 = INPUT as i64;
        let mut sides = vec![];
        for _ in 0..STAGES {
            side -= 2;
            sides.push(side);
            side = side.max(0) / 2;
        }
        assert_eq!(sides, vec![126, 61, 28, 12, 4, 0]);
        // Same padding keeps 2x2x32 = 128 values for the dense layer.
        assert_eq!(INPUT >> STAGES, 2);
        assert_eq!(FLAT, 128);
    }

    #[test]
    fn safetensors_round_trip_and_bad_files() {
        for head in [Head::Paper, Head::Dense64] {
            let net = Cnn::he_uniform(head, 4);
            let bytes = net.to_safetensors(BTreeMap::new());
            let back = Cnn::from_safetensors(&bytes, Path::new("x.safetensors")).unwrap();
            assert_eq!(back, net);
        }
        let e = Cnn::from_safetensors(b"garbage", Path::new("g.safetensors")).unwrap_err();
        assert!(
            e.to_string().starts_with("g.safetensors: not safetensors"),
            "{e}"
        );
        let mut t = Cnn::he_uniform(Head::Paper, 4).tensors();
        t.get_mut("out.bias").unwrap().data[0] = f32::NAN;
        let e = Cnn::from_tensors(Head::Paper, t, Path::new("n")).unwrap_err();
        assert!(e.to_string().contains("out.bias holds a non-finite"), "{e}");
        let mut t = Cnn::he_uniform(Head::Paper, 4).tensors();
        t.remove("conv3.weight");
        assert!(Cnn::from_tensors(Head::Paper, t, Path::new("m")).is_err());
        let dir = tempfile::tempdir().unwrap();
        let missing = dir.path().join("none.safetensors");
        let e = Cnn::load(&missing).unwrap_err();
        assert!(matches!(e, CnnError::Missing { .. }));
        assert!(e.to_string().contains("none.safetensors"), "{e}");
    }

    #[test]
    fn letterbox_keeps_mean_brightness_and_maps_points_back() {
        let pixels = vec![200u8; PIXELS];
        let mut out = Vec::new();
        letterbox(&pixels, &mut out);
        // Rows 16..112 of the canvas hold the frame (50 / 3.125 = 16 rows of padding).
        assert!(out[..INPUT * 15].iter().all(|&v| v == 0.0));
        let mid = out[64 * INPUT + 64];
        assert!((mid - 200.0 / 255.0).abs() < 1e-5, "{mid}");
        let total: f32 = out.iter().sum();
        let want = 200.0 / 255.0 * (400.0 * 300.0) / (3.125 * 3.125);
        assert!((total - want).abs() / want < 1e-4, "{total} {want}");
        let p = HandPoints(std::array::from_fn(|i| {
            Px::new(10.0 * i as f32, 300.0 - i as f32)
        }));
        let back = outputs_to_points(&points_to_targets(&p));
        for (a, b) in p.0.iter().zip(back.0) {
            assert!(a.dist(b) < 1e-3);
        }
    }

    #[test]
    fn bad_input_length_is_refused() {
        let net = Cnn::he_uniform(Head::Paper, 1);
        assert!(net.forward(&[0.0; 10], &mut Scratch::default()).is_err());
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(12))]
        /// The row-wise convolution equals its definition for any map size and weights.
        #[test]
        fn fast_convolution_matches_the_definition(
            side in 1usize..20, cin in 1usize..5, seed in 0u64..1000,
        ) {
            let mut rng = inhand_rng::Rng::new(seed);
            let src: Vec<f32> = (0..cin * side * side).map(|_| rng.range(-1.0, 1.0)).collect();
            let w: Vec<f32> = (0..FILTERS * cin * 9).map(|_| rng.range(-1.0, 1.0)).collect();
            let b: Vec<f32> = (0..FILTERS).map(|_| rng.range(-0.5, 0.5)).collect();
            let (mut padded, mut packed, mut conv) = (Vec::new(), Vec::new(), Vec::new());
            pad(&src, cin, side, &mut padded);
            conv3x3_same(&padded, cin, side, &w, &b, &mut packed, &mut conv);
            let want = conv_reference(&src, cin, side, &w, &b);
            for (a, e) in conv.iter().zip(&want) {
                prop_assert!((a.max(0.0) - e).abs() < 1e-4);
            }
            if side % 2 == 0 && side > 0 {
                let mut pooled = Vec::new();
                relu_pool(&conv, FILTERS, side, &mut pooled);
                let want_pool = pool_reference(&want, FILTERS, side);
                for (a, e) in pooled.iter().zip(&want_pool) {
                    prop_assert!((a - e).abs() < 1e-4);
                }
            }
        }

        /// The whole fast forward pass equals the reference on random networks and inputs.
        #[test]
        fn fast_forward_matches_the_reference(seed in 0u64..1000, dense in any::<bool>()) {
            let head = if dense { Head::Dense64 } else { Head::Paper };
            let net = Cnn::he_uniform(head, seed);
            let mut rng = inhand_rng::Rng::new(seed ^ 7);
            let input: Vec<f32> = (0..INPUT * INPUT).map(|_| rng.f32()).collect();
            let fast = net.forward(&input, &mut Scratch::default()).unwrap();
            let slow = net.forward_reference(&input);
            for (a, b) in fast.iter().zip(&slow) {
                prop_assert!((a - b).abs() <= 1e-4 * (1.0 + b.abs()), "{a} {b}");
            }
        }
    }
}
