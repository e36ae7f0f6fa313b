//! Synthetic finger-camera datasets: 88x72 RGB frames with exact binary masks.
//!
//! Fast Reactive Grasping (section III-B) trained one weight set per object on 230-310 hand-labelled 88x72
//! images from the OV2640 fingertip cameras (section III-A); that data is not public, so this
//! crate renders look-alikes. What is modelled, and where the paper shows it:
//!
//! - **Scene** ([`scene`], [`objects`]): a typical lab with a white paper sheet on one side
//!   (Fig. 6, section III-B); the green RTV silicone of the fingers (section III-A) as a blurred
//!   rim at the image edge and as the opposing finger; the object at varying distance (pinhole
//!   scale), rotation and partial occlusion. Objects: a ruler (wood, steel, aluminium or
//!   plastic with a mm scale; Fig. 1, 6 a), the YCB 035 power drill (drawn DeWalt-style, yellow
//!   panels on a black body, black chuck with a metal nose, rubber grip, battery; the giver's
//!   hand around the handle in handovers, Fig. 6 b), pencils (several colours, hexagonal or
//!   round, often two to five in a cup that hides their lower ends, Fig. 6 c).
//! - **Camera** ([`render`]): per-depth defocus and motion blur (section IV-B "blurred
//!   images"), exposure changes, white balance, saturation, tone curve, vignetting, shot, read
//!   and line noise ("significant sensor noise"), YUV 4:2:2 chroma subsampling and JPEG-like 8x8
//!   block quantisation of the OV2640, and torn or partly transferred frames (Fig. 8 note).
//! - **Masks** are computed from the geometry at pixel centres: the visible coverage after
//!   occlusion, before blur and noise (see [`render`] for the exact rule).
//!
//! A dataset folder (the `inhand quantize --calib` convention, `NAME_mask.png` beside
//! `NAME.png`):
//!
//! ```text
//! DIR/train/0000.png  DIR/train/0000_mask.png  ...
//! DIR/test/0900.png   DIR/test/0900_mask.png   ...
//! DIR/index.json      seed, generator version, parameters, and per image its files, split,
//!                     summary (pose, distance, blur, noise, exposure, occlusion, torn frame,
//!                     positive pixels) and the full scene (re-renderable)
//! ```
//!
//! Image `i` of seed `s` depends only on `(s, i)`: the same seed gives the same bytes, whatever
//! the count, the split or the number of threads.
//!
//! May depend on `inhand-rng` (its random streams) and `quant` (image and file helpers);
//! nothing of the in-hand system. The experiments (`inhand-scenario`) re-pose its scenes.

pub mod geometry;
pub mod objects;
pub mod render;
pub mod scene;
pub mod sheet;

use std::io::Cursor;
use std::path::{Path, PathBuf};
use std::time::Instant;

use image::{DynamicImage, GrayImage, ImageFormat, RgbImage};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

pub use objects::ObjectKind;
pub use render::{Rendered, Stats, render};
pub use scene::{HEIGHT, Params, Scene, WIDTH};

/// Why a dataset folder could not be written.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    #[error("--split must be in (0, 1] (the training share), got {0}")]
    Split(f64),
    #[error("--count must be at least 1")]
    Count,
    #[error("{} exists and is not a folder", .0.display())]
    NotAFolder(PathBuf),
    #[error(
        "output folder {} exists and is not empty; pass --force to replace it",
        .0.display()
    )]
    NotEmpty(PathBuf),
    #[error("{what} {}: {error}", path.display())]
    Io {
        what: &'static str,
        path: PathBuf,
        error: std::io::Error,
    },
    #[error("serializing index.json: {0}")]
    Json(String),
}

type Result<T, E = DatasetError> = std::result::Result<T, E>;

/// An I/O error of `what` on `path`.
fn io(what: &'static str, path: &Path) -> impl FnOnce(std::io::Error) -> DatasetError {
    let path = path.to_path_buf();
    move |error| DatasetError::Io { what, path, error }
}

/// Bumped whenever the same seed would give different images.
pub const GENERATOR_VERSION: u32 = 1;

/// The scene and frame of image `id` of a dataset with `seed`.
pub fn sample(object: ObjectKind, params: &Params, seed: u64, id: u64) -> (Scene, Rendered) {
    let mut rng = inhand_rng::Rng::new(inhand_rng::mix(seed, id));
    let scene = Scene::random(object, params, &mut rng);
    let r = render(&scene);
    (scene, r)
}

/// How many of `count` images go to the training split: `round(count * split)`, but at least
/// one test image whenever `split < 1` and `count >= 2`.
pub fn train_count(count: u32, split: f64) -> u32 {
    let n = ((count as f64 * split).round() as u32).clamp(1, count);
    if split < 1.0 && n == count && count >= 2 {
        count - 1
    } else {
        n
    }
}

/// `index.json`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Index {
    pub generator: String,
    pub generator_version: u32,
    pub inhand_version: String,
    pub seed: u64,
    pub object: ObjectKind,
    pub count: u32,
    pub split: f64,
    pub train: u32,
    pub test: u32,
    pub width: u32,
    pub height: u32,
    pub mask_rule: String,
    pub params: Params,
    pub images: Vec<Entry>,
}

/// One image of the index.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Entry {
    pub id: u64,
    /// Paths relative to the dataset folder.
    pub image: String,
    pub mask: String,
    pub split: String,
    pub positive_pixels: u32,
    pub summary: Summary,
    pub scene: Scene,
}

/// The scene parameters worth filtering on.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub instances: usize,
    /// Pose of the first instance (None without an object).
    pub pose: Option<geometry::Pose>,
    pub distance_mm: Option<f32>,
    pub defocus_px: f32,
    pub motion_px: f32,
    pub read_noise: f32,
    pub shot_noise: f32,
    pub exposure: f32,
    pub jpeg_quality: Option<u8>,
    pub occlusion: f32,
    pub unoccluded_pixels: u32,
    pub occluders: Vec<String>,
    pub torn: bool,
}

fn summary(scene: &Scene, stats: &Stats) -> Summary {
    let pose = scene.instances.first().map(|i| i.pose());
    Summary {
        instances: scene.instances.len(),
        pose,
        distance_mm: pose.map(|p| p.distance_mm),
        defocus_px: stats.defocus_px,
        motion_px: stats.motion_px,
        read_noise: scene.camera.read_noise,
        shot_noise: scene.camera.shot_noise,
        exposure: scene.camera.exposure,
        jpeg_quality: scene.camera.jpeg_quality,
        occlusion: stats.occlusion,
        unoccluded_pixels: stats.unoccluded_pixels,
        occluders: scene
            .occluders
            .iter()
            .map(|o| {
                match o {
                    objects::Occluder::FingerRim { .. } => "finger_rim",
                    objects::Occluder::Finger { .. } => "finger",
                    objects::Occluder::Hand { .. } => "hand",
                    objects::Occluder::Cup { .. } => "cup",
                }
                .to_string()
            })
            .collect(),
        torn: scene.camera.tear.is_some(),
    }
}

/// PNG bytes of a frame.
pub fn png(img: &RgbImage) -> Vec<u8> {
    let mut bytes = Vec::new();
    DynamicImage::ImageRgb8(img.clone())
        .write_to(&mut Cursor::new(&mut bytes), ImageFormat::Png)
        .expect("PNG encoding into memory cannot fail");
    bytes
}

/// PNG bytes of a mask (0 / 255 grey).
pub fn mask_png(mask: &[bool]) -> Vec<u8> {
    let img = GrayImage::from_fn(WIDTH, HEIGHT, |x, y| {
        image::Luma([if mask[(y * WIDTH + x) as usize] {
            255
        } else {
            0
        }])
    });
    let mut bytes = Vec::new();
    DynamicImage::ImageLuma8(img)
        .write_to(&mut Cursor::new(&mut bytes), ImageFormat::Png)
        .expect("PNG encoding into memory cannot fail");
    bytes
}

/// What to generate.
#[derive(Clone, Debug)]
pub struct Options {
    pub object: ObjectKind,
    pub count: u32,
    pub seed: u64,
    pub split: f64,
    /// Replace an existing non-empty output folder.
    pub force: bool,
    /// Keep this many first frames in memory for a contact sheet.
    pub keep: usize,
}

/// What [`generate`] did.
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    pub out: PathBuf,
    pub object: ObjectKind,
    pub seed: u64,
    pub count: u32,
    pub train: u32,
    pub test: u32,
    pub empty_masks: u32,
    pub mean_positive_pixels: f64,
    pub torn_frames: u32,
    pub seconds: f64,
    pub images_per_second: f64,
    #[serde(skip)]
    pub kept: Vec<(RgbImage, Vec<bool>)>,
}

/// Check `--split`: a fraction in (0, 1].
pub fn check_split(split: f64) -> Result<()> {
    if !(split > 0.0 && split <= 1.0) {
        return Err(DatasetError::Split(split));
    }
    Ok(())
}

fn check_target(out: &Path, force: bool) -> Result<()> {
    match std::fs::metadata(out) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(io("checking output folder", out)(e)),
        Ok(m) if !m.is_dir() => Err(DatasetError::NotAFolder(out.into())),
        Ok(_) => {
            let non_empty = std::fs::read_dir(out)
                .map_err(io("reading output folder", out))?
                .next()
                .is_some();
            if non_empty && !force {
                return Err(DatasetError::NotEmpty(out.into()));
            }
            Ok(())
        }
    }
}

/// Generate a dataset into `out`. Everything is written into a temporary folder beside `out`
/// and renamed into place at the end, so a failure leaves no partial dataset. `progress` is
/// called with the number of images done.
pub fn generate(opts: &Options, out: &Path, progress: &(dyn Fn(u64) + Sync)) -> Result<Report> {
    if opts.count == 0 {
        return Err(DatasetError::Count);
    }
    check_split(opts.split)?;
    check_target(out, opts.force)?;
    let start = Instant::now();
    let parent = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&parent).map_err(io("creating folder", &parent))?;
    let name = out
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "dataset".into());
    let tmp = tempfile::Builder::new()
        .prefix(&format!(".{name}.inhand-"))
        .suffix(".part")
        .tempdir_in(&parent)
        .map_err(io("creating a temporary folder in", &parent))?;
    let train = train_count(opts.count, opts.split);
    for split in ["train", "test"] {
        let dir = tmp.path().join(split);
        std::fs::create_dir(&dir).map_err(io("creating folder", &dir))?;
    }
    let params = Params::default();
    let digits = (opts.count.saturating_sub(1)).to_string().len().max(4);
    let mut entries = Vec::with_capacity(opts.count as usize);
    let mut kept = Vec::new();
    let (mut empty, mut torn, mut positives) = (0u32, 0u32, 0u64);
    let chunk = 256u64;
    let mut done = 0u64;
    for c0 in (0..opts.count as u64).step_by(chunk as usize) {
        let ids: Vec<u64> = (c0..(c0 + chunk).min(opts.count as u64)).collect();
        let frames: Vec<_> = ids
            .par_iter()
            .map(|&id| {
                let (scene, r) = sample(opts.object, &params, opts.seed, id);
                let bytes = (png(&r.image), mask_png(&r.mask));
                (id, scene, r, bytes)
            })
            .collect();
        for (id, scene, r, (img_png, mask_bytes)) in frames {
            let split = if id < train as u64 { "train" } else { "test" };
            let image = format!("{split}/{id:0digits$}.png");
            let mask = format!("{split}/{id:0digits$}_mask.png");
            std::fs::write(tmp.path().join(&image), &img_png)
                .map_err(io("writing", Path::new(&image)))?;
            std::fs::write(tmp.path().join(&mask), &mask_bytes)
                .map_err(io("writing", Path::new(&mask)))?;
            empty += (r.stats.positive_pixels == 0) as u32;
            torn += scene.camera.tear.is_some() as u32;
            positives += r.stats.positive_pixels as u64;
            entries.push(Entry {
                id,
                image,
                mask,
                split: split.into(),
                positive_pixels: r.stats.positive_pixels,
                summary: summary(&scene, &r.stats),
                scene,
            });
            if kept.len() < opts.keep {
                kept.push((r.image, r.mask));
            }
        }
        done += ids.len() as u64;
        progress(done);
    }
    let index = Index {
        generator: "inhand dataset".into(),
        generator_version: GENERATOR_VERSION,
        inhand_version: env!("CARGO_PKG_VERSION").into(),
        seed: opts.seed,
        object: opts.object,
        count: opts.count,
        split: opts.split,
        train,
        test: opts.count - train,
        width: WIDTH,
        height: HEIGHT,
        mask_rule: "visible object coverage at pixel centres from the scene geometry, after \
                    occlusion, before blur and noise; torn frames move mask pixels with image \
                    pixels"
            .into(),
        params,
        images: entries,
    };
    let json = serde_json::to_vec(&index).map_err(|e| DatasetError::Json(e.to_string()))?;
    std::fs::write(tmp.path().join("index.json"), json)
        .map_err(io("writing", Path::new("index.json")))?;
    install(tmp, out)?;
    let seconds = start.elapsed().as_secs_f64();
    Ok(Report {
        out: out.to_path_buf(),
        object: opts.object,
        seed: opts.seed,
        count: opts.count,
        train,
        test: opts.count - train,
        empty_masks: empty,
        mean_positive_pixels: positives as f64 / opts.count as f64,
        torn_frames: torn,
        seconds,
        images_per_second: opts.count as f64 / seconds.max(1e-9),
        kept,
    })
}

/// Move the finished temporary folder to `out`, replacing an existing (checked) folder.
fn install(tmp: tempfile::TempDir, out: &Path) -> Result<()> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(tmp.path(), std::fs::Permissions::from_mode(0o755))
            .map_err(io("setting permissions of", tmp.path()))?;
    }
    let old = if out.exists() {
        let old = tmp.path().with_extension("old");
        std::fs::rename(out, &old).map_err(io("moving aside the old", out))?;
        Some(old)
    } else {
        None
    };
    let path = tmp.keep();
    if let Err(e) = std::fs::rename(&path, out) {
        if let Some(old) = &old {
            let _ = std::fs::rename(old, out);
        }
        let _ = std::fs::remove_dir_all(&path);
        return Err(io("moving the dataset to", out)(e));
    }
    if let Some(old) = old {
        std::fs::remove_dir_all(&old).map_err(io("removing the replaced dataset", &old))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests;
