//! The CNN's training data (`docs/teleop/highspeed.md` section 3.2): the high-speed hand paper
//! annotated 1000 images and augmented them by random scaling (0.7-1.0) and rotation (-60 to 60
//! deg) to 9000 (Sec. 4.1.2). Here the 1000 source images are frames of the three sequences at
//! random instants, each with its own operator seed (tremor and onset offsets differ), rendered
//! by the camera and letterboxed to 128x128; each gives 9 images, the first unchanged and 8
//! scaled and rotated about the image centre (the letterboxed canvas's centre is the frame's
//! centre), the labels transformed with them. Splits: the paper's (70/30 after augmentation,
//! which leaks near-duplicates of training images into validation) and by source image.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use inhand_rng::{Rng, mix};
use safetensors::tensor::{Dtype, SafeTensors, TensorView};

use crate::camera::{CameraConfig, CameraError, HighSpeedCamera};
use crate::cnn::{INPUT, OUTPUTS, letterbox, points_to_targets};
use crate::sequence::Sequence;

/// Errors of the dataset.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    #[error(transparent)]
    Camera(#[from] CameraError),
    #[error("dataset config: {field} = {value}: {reason}")]
    Config {
        field: &'static str,
        value: String,
        reason: &'static str,
    },
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {reason}")]
    Format { path: PathBuf, reason: String },
}

/// How the dataset is made.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DatasetConfig {
    /// Source images [paper: 1000].
    pub sources: usize,
    /// Images per source, the first unchanged [paper: 9000 / 1000 = 9].
    pub copies: usize,
    /// Scale range [paper: 0.7-1.0].
    pub scale: [f32; 2],
    /// Largest rotation, degrees [paper: 60].
    pub rotation_deg: f32,
    pub seed: u64,
}

impl Default for DatasetConfig {
    fn default() -> Self {
        DatasetConfig {
            sources: 1000,
            copies: 9,
            scale: [0.7, 1.0],
            rotation_deg: 60.0,
            seed: 1,
        }
    }
}

/// Images (128x128, 8 bit), labels (12 canvas-normalised coordinates) and source ids.
#[derive(Clone, Debug, PartialEq)]
pub struct Dataset {
    pub images: Vec<u8>,
    pub labels: Vec<f32>,
    pub source: Vec<u32>,
}

/// Pixels of one network input.
pub const IMAGE: usize = INPUT * INPUT;

/// Scale `s` and rotation `theta` about the canvas centre: the image, bilinear, and its labels.
pub fn augment(
    image: &[f32],
    labels: &[f32; OUTPUTS],
    s: f32,
    theta: f32,
) -> (Vec<f32>, [f32; OUTPUTS]) {
    let n = INPUT as f32;
    let c = n / 2.0;
    let (sin, cos) = theta.sin_cos();
    let mut out = vec![0.0f32; IMAGE];
    for y in 0..INPUT {
        for x in 0..INPUT {
            // The output pixel centre taken back to the source: R(-theta) (p - c) / s + c.
            let (px, py) = (x as f32 + 0.5 - c, y as f32 + 0.5 - c);
            let qx = (cos * px + sin * py) / s + c - 0.5;
            let qy = (-sin * px + cos * py) / s + c - 0.5;
            out[y * INPUT + x] = bilinear(image, qx, qy);
        }
    }
    let l = std::array::from_fn(|k| {
        let (u, v) = (labels[k & !1] - 0.5, labels[k | 1] - 0.5);
        let (x, y) = (s * (cos * u - sin * v), s * (sin * u + cos * v));
        0.5 + if k % 2 == 0 { x } else { y }
    });
    (out, l)
}

fn bilinear(img: &[f32], x: f32, y: f32) -> f32 {
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    let at = |xi: f32, yi: f32| {
        if xi < 0.0 || yi < 0.0 || xi >= INPUT as f32 || yi >= INPUT as f32 {
            0.0
        } else {
            img[yi as usize * INPUT + xi as usize]
        }
    };
    at(x0, y0) * (1.0 - fx) * (1.0 - fy)
        + at(x0 + 1.0, y0) * fx * (1.0 - fy)
        + at(x0, y0 + 1.0) * (1.0 - fx) * fy
        + at(x0 + 1.0, y0 + 1.0) * fx * fy
}

impl DatasetConfig {
    fn validate(&self) -> Result<(), DatasetError> {
        let bad = |field, value: String, reason| {
            Err(DatasetError::Config {
                field,
                value,
                reason,
            })
        };
        if !(1..=100_000).contains(&self.sources) {
            return bad("sources", self.sources.to_string(), "must be in 1..=100000");
        }
        if !(1..=100).contains(&self.copies) {
            return bad("copies", self.copies.to_string(), "must be in 1..=100");
        }
        let [lo, hi] = self.scale;
        if !(lo.is_finite() && hi.is_finite() && 0.1 <= lo && lo <= hi && hi <= 2.0) {
            return bad(
                "scale",
                format!("{lo}..{hi}"),
                "must satisfy 0.1 <= lo <= hi <= 2",
            );
        }
        if !(self.rotation_deg.is_finite() && (0.0..=180.0).contains(&self.rotation_deg)) {
            return bad(
                "rotation_deg",
                self.rotation_deg.to_string(),
                "must be in 0..=180",
            );
        }
        Ok(())
    }
}

impl Dataset {
    /// Render and augment the dataset.
    pub fn generate(config: &DatasetConfig) -> Result<Dataset, DatasetError> {
        config.validate()?;
        let n = config.sources * config.copies;
        let mut images = Vec::with_capacity(n * IMAGE);
        let mut labels = Vec::with_capacity(n * OUTPUTS);
        let mut source = Vec::with_capacity(n);
        let mut rng = Rng::new(mix(config.seed, 0xda7a));
        let mut input = Vec::new();
        for i in 0..config.sources {
            let seq = Sequence::ALL[i % Sequence::ALL.len()];
            let frame = rng.below(seq.frames() as usize) as u64;
            let mut cam =
                HighSpeedCamera::new(CameraConfig::default(), seq, mix(config.seed, i as u64))?;
            let r = cam.render(frame);
            letterbox(r.frame.pixels(), &mut input);
            let target = points_to_targets(&r.truth.points);
            for c in 0..config.copies {
                let (img, l) = if c == 0 {
                    (input.clone(), target)
                } else {
                    let s = rng.span(config.scale);
                    let theta = rng
                        .range(-config.rotation_deg, config.rotation_deg)
                        .to_radians();
                    augment(&input, &target, s, theta)
                };
                images.extend(
                    img.iter()
                        .map(|v| (v * 255.0).round().clamp(0.0, 255.0) as u8),
                );
                labels.extend_from_slice(&l);
                source.push(i as u32);
            }
        }
        Ok(Dataset {
            images,
            labels,
            source,
        })
    }

    pub fn len(&self) -> usize {
        self.source.len()
    }

    pub fn is_empty(&self) -> bool {
        self.source.is_empty()
    }

    /// Image `i` as network input (intensities / 255).
    pub fn input(&self, i: usize) -> Vec<f32> {
        self.images[i * IMAGE..(i + 1) * IMAGE]
            .iter()
            .map(|&v| f32::from(v) / 255.0)
            .collect()
    }

    /// Labels of image `i`.
    pub fn label(&self, i: usize) -> [f32; OUTPUTS] {
        std::array::from_fn(|k| self.labels[i * OUTPUTS + k])
    }

    /// The paper's split: all images shuffled, the first `train` fraction for training.
    pub fn split_paper(&self, train: f64, seed: u64) -> (Vec<usize>, Vec<usize>) {
        let mut idx: Vec<usize> = (0..self.len()).collect();
        let mut rng = Rng::new(mix(seed, 0x5b11));
        for i in (1..idx.len()).rev() {
            idx.swap(i, rng.below(i + 1));
        }
        let cut = (self.len() as f64 * train).round() as usize;
        let val = idx.split_off(cut);
        (idx, val)
    }

    /// The split by source image: every image of a source on the same side.
    pub fn split_by_source(&self, train: f64, seed: u64) -> (Vec<usize>, Vec<usize>) {
        let sources = self
            .source
            .iter()
            .copied()
            .max()
            .map_or(0, |m| m as usize + 1);
        let mut ids: Vec<usize> = (0..sources).collect();
        let mut rng = Rng::new(mix(seed, 0x50ce));
        for i in (1..ids.len()).rev() {
            ids.swap(i, rng.below(i + 1));
        }
        let cut = (sources as f64 * train).round() as usize;
        let mut is_train = vec![false; sources];
        for &s in &ids[..cut] {
            is_train[s] = true;
        }
        (0..self.len()).partition(|&i| is_train[self.source[i] as usize])
    }

    /// Write as safetensors: `images` U8 `[N, 128, 128]`, `labels` F32 `[N, 12]`, `source` U32
    /// `[N]`.
    pub fn save(&self, path: &Path) -> Result<(), DatasetError> {
        let labels: Vec<u8> = self.labels.iter().flat_map(|v| v.to_le_bytes()).collect();
        let source: Vec<u8> = self.source.iter().flat_map(|v| v.to_le_bytes()).collect();
        let n = self.len();
        let views = vec![
            (
                "images",
                TensorView::new(Dtype::U8, vec![n, INPUT, INPUT], &self.images),
            ),
            (
                "labels",
                TensorView::new(Dtype::F32, vec![n, OUTPUTS], &labels),
            ),
            ("source", TensorView::new(Dtype::U32, vec![n], &source)),
        ];
        let views: Vec<(&str, TensorView)> = views
            .into_iter()
            .map(|(k, v)| (k, v.expect("shapes match the data")))
            .collect();
        let meta: BTreeMap<String, String> =
            [("what".to_string(), "highspeed CNN dataset".to_string())].into();
        let bytes =
            safetensors::serialize(views, Some(meta.into_iter().collect())).map_err(|e| {
                DatasetError::Format {
                    path: path.to_path_buf(),
                    reason: e.to_string(),
                }
            })?;
        std::fs::write(path, bytes).map_err(|source| DatasetError::Io {
            path: path.to_path_buf(),
            source,
        })
    }

    /// Read what [`Dataset::save`] wrote.
    pub fn load(path: &Path) -> Result<Dataset, DatasetError> {
        let fmt = |reason: String| DatasetError::Format {
            path: path.to_path_buf(),
            reason,
        };
        let bytes = std::fs::read(path).map_err(|source| DatasetError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let st = SafeTensors::deserialize(&bytes).map_err(|e| fmt(e.to_string()))?;
        let get = |name: &str, dtype: Dtype| {
            let t = st.tensor(name).map_err(|e| fmt(format!("{name}: {e}")))?;
            if t.dtype() != dtype {
                return Err(fmt(format!("{name}: {:?}, expected {dtype:?}", t.dtype())));
            }
            Ok(t)
        };
        let (im, la, so) = (
            get("images", Dtype::U8)?,
            get("labels", Dtype::F32)?,
            get("source", Dtype::U32)?,
        );
        let n = so.shape().first().copied().unwrap_or(0);
        if im.shape() != [n, INPUT, INPUT] || la.shape() != [n, OUTPUTS] {
            return Err(fmt(format!(
                "shapes {:?} {:?} {:?} do not agree",
                im.shape(),
                la.shape(),
                so.shape()
            )));
        }
        let f32s = |b: &[u8]| {
            b.chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect()
        };
        let labels: Vec<f32> = f32s(la.data());
        if !labels.iter().all(|v| v.is_finite()) {
            return Err(fmt("labels hold a non-finite value".into()));
        }
        Ok(Dataset {
            images: im.data().to_vec(),
            labels,
            source: so
                .data()
                .chunks_exact(4)
                .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// A blob of 3x3 pixels at a label's position.
    fn blob_at(u: f32, v: f32) -> Vec<f32> {
        let mut img = vec![0.0; IMAGE];
        let (cx, cy) = ((u * INPUT as f32) as i32, (v * INPUT as f32) as i32);
        for dy in -1..=1 {
            for dx in -1..=1 {
                img[((cy + dy) as usize) * INPUT + (cx + dx) as usize] = 1.0;
            }
        }
        img
    }

    fn centroid(img: &[f32]) -> (f32, f32) {
        let (mut s, mut sx, mut sy) = (0.0, 0.0, 0.0);
        for (i, &v) in img.iter().enumerate() {
            s += v;
            sx += v * ((i % INPUT) as f32 + 0.5);
            sy += v * ((i / INPUT) as f32 + 0.5);
        }
        (sx / s / INPUT as f32, sy / s / INPUT as f32)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]
        /// Labels move with the image under any scale and rotation of the augmentation.
        #[test]
        fn labels_follow_the_augmented_image(
            u in 0.3f32..0.7, v in 0.3f32..0.7, s in 0.7f32..=1.0, deg in -60.0f32..60.0,
        ) {
            let img = blob_at(u, v);
            let (cu, cv) = centroid(&img);
            let mut labels = [0.5f32; OUTPUTS];
            labels[0] = cu;
            labels[1] = cv;
            let (out, l) = augment(&img, &labels, s, deg.to_radians());
            let (au, av) = centroid(&out);
            prop_assert!((au - l[0]).abs() * 128.0 < 0.3 && (av - l[1]).abs() * 128.0 < 0.3,
                "{au} {av} vs {} {}", l[0], l[1]);
            // The centre stays put.
            prop_assert!((l[2] - 0.5).abs() < 1e-6 && (l[3] - 0.5).abs() < 1e-6);
        }
    }

    #[test]
    fn a_small_dataset_splits_both_ways_and_round_trips() {
        let cfg = DatasetConfig {
            sources: 10,
            copies: 3,
            ..DatasetConfig::default()
        };
        let d = Dataset::generate(&cfg).unwrap();
        assert_eq!(d.len(), 30);
        assert_eq!(d.images.len(), 30 * IMAGE);
        assert_eq!(d.source[..4], [0, 0, 0, 1]);
        let (tr, va) = d.split_paper(0.7, 1);
        assert_eq!((tr.len(), va.len()), (21, 9));
        let (tr, va) = d.split_by_source(0.7, 1);
        assert_eq!(tr.len() + va.len(), 30);
        for &i in &tr {
            assert!(va.iter().all(|&j| d.source[j] != d.source[i]));
        }
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("ds.safetensors");
        d.save(&p).unwrap();
        assert_eq!(Dataset::load(&p).unwrap(), d);
        std::fs::write(&p, b"nope").unwrap();
        assert!(
            Dataset::load(&p)
                .unwrap_err()
                .to_string()
                .contains("ds.safetensors")
        );
        let bad = DatasetConfig {
            scale: [0.9, 0.7],
            ..cfg
        };
        assert!(Dataset::generate(&bad).is_err());
    }
}
