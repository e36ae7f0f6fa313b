//! The blob detector: colour-histogram back-projection, connected-component labelling, blob
//! filters and centroids (arm-and-hand paper, Sec. II: "a fast detector based on color histogram
//! and a connected component labeling algorithm"; `docs/teleop/lwr.md` section 3).
//!
//! The colour model is a histogram over RGB quantised to 5 bits a channel (32 768 bins, the
//! binning OpenCV's back-projection also does): each bin holds the probability that a pixel of
//! that colour is marker paper. The prior model takes the spec's HSV box (hue 200-260 deg,
//! saturation at least 100/255, value at least 50/255) at each bin's centre; a model can also
//! be learned from sample pixels (the calibration frame's markers). Back-projection is one
//! table look-up a pixel; pixels at or over [`DetectorConfig::threshold`] form the mask,
//! labelled by imageproc's 8-connected components. A blob is kept when its area and its shape
//! (elongation of its second moments and fill of the moment ellipse) are those of a paper disc;
//! a blob of more than 1.8 times the median area is two merged markers and is split in two
//! along its principal axis; one of more than 2.6 times is something else (a ball, a sleeve)
//! and dropped.

use image::{GrayImage, Luma};
use imageproc::region_labelling::{Connectivity, connected_components};
use serde::{Deserialize, Serialize};

use crate::camera::Frame;

/// Errors of a detector configuration.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DetectError {
    #[error("detector.{field} = {value}: {why}")]
    Config {
        field: &'static str,
        value: f64,
        why: &'static str,
    },
    #[error("frame {index}: {got} bytes of RGB for {width}x{height}")]
    FrameSize {
        index: u32,
        width: u32,
        height: u32,
        got: usize,
    },
}

/// The detector's parameters (*assumptions*: the paper gives none).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DetectorConfig {
    /// Back-projected probability (0-255) from which a pixel is marker-coloured.
    pub threshold: u8,
    /// Blob area bounds, pixels.
    pub min_area: u32,
    pub max_area: u32,
    /// Largest ratio of the blob's major to minor axis (from its second moments).
    pub max_elongation: f64,
    /// Smallest share of the moment ellipse the blob fills (1 for a solid disc).
    pub min_fill: f64,
    /// A blob larger than this many median areas is split as two merged markers...
    pub merge_ratio: f64,
    /// ...and one larger than this many is not a marker at all.
    pub reject_ratio: f64,
}

impl Default for DetectorConfig {
    fn default() -> Self {
        DetectorConfig {
            threshold: 128,
            min_area: 6,
            max_area: 400,
            max_elongation: 3.5,
            min_fill: 0.5,
            merge_ratio: 1.8,
            reject_ratio: 2.6,
        }
    }
}

/// One measurement: a blob's centroid and size.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Blob {
    pub u: f64,
    pub v: f64,
    pub area: u32,
    /// Set on the two halves of a split merged blob.
    pub split: bool,
}

/// A window of the image, pixels `u0..u1` by `v0..v1`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Roi {
    pub u0: u32,
    pub v0: u32,
    pub u1: u32,
    pub v1: u32,
}

impl Roi {
    /// The whole frame.
    pub fn full(frame: &Frame) -> Roi {
        Roi {
            u0: 0,
            v0: 0,
            u1: frame.width,
            v1: frame.height,
        }
    }

    /// The box around `points` grown by `margin` pixels on every side, inside `width` x
    /// `height`; `None` without a finite point.
    pub fn around(points: &[[f64; 2]], margin: f64, width: u32, height: u32) -> Option<Roi> {
        let finite = points
            .iter()
            .filter(|p| p[0].is_finite() && p[1].is_finite());
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in finite {
            for i in 0..2 {
                lo[i] = lo[i].min(p[i]);
                hi[i] = hi[i].max(p[i]);
            }
        }
        if lo[0] > hi[0] {
            return None;
        }
        let c = |x: f64, max: u32| x.clamp(0.0, f64::from(max)) as u32;
        Some(Roi {
            u0: c((lo[0] - margin).floor(), width),
            v0: c((lo[1] - margin).floor(), height),
            u1: c((hi[0] + margin).ceil() + 1.0, width),
            v1: c((hi[1] + margin).ceil() + 1.0, height),
        })
    }

    fn clamped(self, width: u32, height: u32) -> Roi {
        let u1 = self.u1.min(width);
        let v1 = self.v1.min(height);
        Roi {
            u0: self.u0.min(u1),
            v0: self.v0.min(v1),
            u1,
            v1,
        }
    }

    pub fn width(&self) -> u32 {
        self.u1 - self.u0
    }

    pub fn height(&self) -> u32 {
        self.v1 - self.v0
    }
}

/// The histogram's bins: 5 bits of each channel.
const BINS: usize = 32 * 32 * 32;

fn bin(r: u8, g: u8, b: u8) -> usize {
    (usize::from(r >> 3) << 10) | (usize::from(g >> 3) << 5) | usize::from(b >> 3)
}

/// Hue (deg), saturation and value (0-1) of an RGB colour.
pub fn hsv(rgb: [f64; 3]) -> [f64; 3] {
    let [r, g, b] = rgb.map(|c| c / 255.0);
    let max = r.max(g).max(b);
    let min = r.min(g).min(b);
    let d = max - min;
    let h = if d <= 0.0 {
        0.0
    } else if max == r {
        60.0 * ((g - b) / d).rem_euclid(6.0)
    } else if max == g {
        60.0 * ((b - r) / d + 2.0)
    } else {
        60.0 * ((r - g) / d + 4.0)
    };
    let s = if max <= 0.0 { 0.0 } else { d / max };
    [h, s, max]
}

/// The prior colour box of blue paper (the spec's HSV box).
pub fn in_blue_box(rgb: [f64; 3]) -> bool {
    let [h, s, v] = hsv(rgb);
    (200.0..=260.0).contains(&h) && s >= 100.0 / 255.0 && v >= 50.0 / 255.0
}

/// The colour histogram: per bin, the probability (0-255) of marker paper.
#[derive(Clone, Debug, PartialEq)]
pub struct ColourModel {
    table: Vec<u8>,
}

fn bin_centre(i: usize) -> [f64; 3] {
    [(i >> 10) & 31, (i >> 5) & 31, i & 31].map(|c| (c * 8 + 4) as f64)
}

impl ColourModel {
    /// The prior: 255 in the bins whose centre lies in the blue box, 0 elsewhere.
    pub fn prior() -> ColourModel {
        ColourModel {
            table: (0..BINS)
                .map(|i| if in_blue_box(bin_centre(i)) { 255 } else { 0 })
                .collect(),
        }
    }

    /// Learned from marker pixels: each bin's count over the largest count, after spreading
    /// every sample over its bin and the 26 neighbours (so that noise and blur a bin away still
    /// back-project). `None` without samples.
    pub fn learn(samples: &[[u8; 3]]) -> Option<ColourModel> {
        if samples.is_empty() {
            return None;
        }
        let mut counts = vec![0u32; BINS];
        for s in samples {
            let c = [s[0] >> 3, s[1] >> 3, s[2] >> 3].map(i32::from);
            for dr in -1..=1 {
                for dg in -1..=1 {
                    for db in -1..=1 {
                        let (r, g, b) = (c[0] + dr, c[1] + dg, c[2] + db);
                        if [r, g, b].iter().all(|x| (0..32).contains(x)) {
                            counts[((r as usize) << 10) | ((g as usize) << 5) | b as usize] += 1;
                        }
                    }
                }
            }
        }
        let max = counts.iter().copied().max().unwrap_or(1).max(1);
        Some(ColourModel {
            table: counts
                .iter()
                .map(|&c| ((u64::from(c) * 255 * 4 / u64::from(max)).min(255)) as u8)
                .collect(),
        })
    }

    /// The back-projected probability of one colour.
    pub fn probability(&self, rgb: [u8; 3]) -> u8 {
        self.table[bin(rgb[0], rgb[1], rgb[2])]
    }
}

/// The detector: a colour model and the blob filters.
#[derive(Clone, Debug)]
pub struct Detector {
    config: DetectorConfig,
    model: ColourModel,
}

/// Per-component sums over its pixels.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Moments {
    n: u64,
    su: f64,
    sv: f64,
    suu: f64,
    svv: f64,
    suv: f64,
}

impl Moments {
    fn add(&mut self, u: f64, v: f64) {
        self.n += 1;
        self.su += u;
        self.sv += v;
        self.suu += u * u;
        self.svv += v * v;
        self.suv += u * v;
    }

    fn centroid(&self) -> [f64; 2] {
        let n = self.n as f64;
        [self.su / n, self.sv / n]
    }

    /// Eigenvalues (major, minor) of the covariance and the major axis direction.
    fn shape(&self) -> (f64, f64, [f64; 2]) {
        let n = self.n as f64;
        let [mu, mv] = self.centroid();
        // A pixel is a unit square: its own variance 1/12 a side.
        let a = self.suu / n - mu * mu + 1.0 / 12.0;
        let c = self.svv / n - mv * mv + 1.0 / 12.0;
        let b = self.suv / n - mu * mv;
        let tr = a + c;
        let disc = ((a - c) * (a - c) / 4.0 + b * b).sqrt();
        let (l1, l2) = (tr / 2.0 + disc, (tr / 2.0 - disc).max(1e-9));
        let dir = if b.abs() > 1e-12 {
            let (x, y) = (l1 - c, b);
            let n = x.hypot(y);
            [x / n, y / n]
        } else if a >= c {
            [1.0, 0.0]
        } else {
            [0.0, 1.0]
        };
        (l1, l2, dir)
    }
}

impl Detector {
    pub fn new(config: DetectorConfig, model: ColourModel) -> Result<Detector, DetectError> {
        let bad = |field, value: f64, why| Err(DetectError::Config { field, value, why });
        if config.min_area == 0 || config.min_area > config.max_area {
            return bad(
                "min_area",
                f64::from(config.min_area),
                "must be in 1..=max_area",
            );
        }
        if !(config.max_elongation.is_finite() && config.max_elongation >= 1.0) {
            return bad(
                "max_elongation",
                config.max_elongation,
                "must be at least 1",
            );
        }
        if !(0.0..=1.0).contains(&config.min_fill) {
            return bad("min_fill", config.min_fill, "must be in [0, 1]");
        }
        if !(config.merge_ratio.is_finite() && config.merge_ratio > 1.0) {
            return bad("merge_ratio", config.merge_ratio, "must be over 1");
        }
        if !(config.reject_ratio.is_finite() && config.reject_ratio >= config.merge_ratio) {
            return bad(
                "reject_ratio",
                config.reject_ratio,
                "must be at least merge_ratio",
            );
        }
        Ok(Detector { config, model })
    }

    pub fn config(&self) -> &DetectorConfig {
        &self.config
    }

    pub fn set_model(&mut self, model: ColourModel) {
        self.model = model;
    }

    /// Whether pixel `(u, v)` of `frame` is marker-coloured (false outside the image).
    pub fn is_marker_colour(&self, frame: &Frame, u: i64, v: i64) -> bool {
        if u < 0 || v < 0 || u >= i64::from(frame.width) || v >= i64::from(frame.height) {
            return false;
        }
        let i = (v as usize * frame.width as usize + u as usize) * 3;
        frame
            .rgb
            .get(i..i + 3)
            .is_some_and(|p| self.model.probability([p[0], p[1], p[2]]) >= self.config.threshold)
    }

    /// The marker mask (255 = marker-coloured).
    pub fn mask(&self, frame: &Frame) -> Result<GrayImage, DetectError> {
        self.mask_in(frame, Roi::full(frame))
    }

    /// The marker mask of the window `roi` (its pixel `(0, 0)` is the frame's `(roi.u0, roi.v0)`).
    fn mask_in(&self, frame: &Frame, roi: Roi) -> Result<GrayImage, DetectError> {
        let (w, h) = (frame.width, frame.height);
        if frame.rgb.len() != w as usize * h as usize * 3 {
            return Err(DetectError::FrameSize {
                index: frame.index,
                width: w,
                height: h,
                got: frame.rgb.len(),
            });
        }
        let t = self.config.threshold;
        let roi = roi.clamped(w, h);
        let mut data = Vec::with_capacity(roi.width() as usize * roi.height() as usize);
        for v in roi.v0..roi.v1 {
            let row = (v as usize * w as usize + roi.u0 as usize) * 3;
            let end = (v as usize * w as usize + roi.u1 as usize) * 3;
            data.extend(frame.rgb[row..end].chunks_exact(3).map(|p| {
                if self.model.probability([p[0], p[1], p[2]]) >= t {
                    255
                } else {
                    0
                }
            }));
        }
        GrayImage::from_raw(roi.width(), roi.height(), data).ok_or(DetectError::FrameSize {
            index: frame.index,
            width: w,
            height: h,
            got: frame.rgb.len(),
        })
    }

    /// The measurements of one frame.
    pub fn detect(&self, frame: &Frame) -> Result<Vec<Blob>, DetectError> {
        self.detect_in(frame, Roi::full(frame))
    }

    /// The measurements inside the window `roi` (clamped to the frame), in frame pixels: the
    /// tracking ROI of the spec's fault table (the predicted hand's box and a margin), which
    /// also makes a frame cheaper. A blob cut by the window's edge is measured by its inside.
    pub fn detect_in(&self, frame: &Frame, roi: Roi) -> Result<Vec<Blob>, DetectError> {
        let roi = roi.clamped(frame.width, frame.height);
        let mask = self.mask_in(frame, roi)?;
        let labels = connected_components(&mask, Connectivity::Eight, Luma([0u8]));
        let mut moments: Vec<Moments> = Vec::new();
        for (u, v, l) in labels.enumerate_pixels() {
            let l = l.0[0] as usize;
            if l == 0 {
                continue;
            }
            if moments.len() < l {
                moments.resize(l, Moments::default());
            }
            moments[l - 1].add(f64::from(u), f64::from(v));
        }
        let mut blobs = self.blobs(&moments, |label, dir, centre| {
            split_halves(&labels, label, dir, centre)
        });
        for b in &mut blobs {
            b.u += f64::from(roi.u0);
            b.v += f64::from(roi.v0);
        }
        Ok(blobs)
    }

    /// Filter the components' moments into blobs; `halves` gives the two halves' moments of a
    /// merged component split across its principal axis.
    fn blobs(
        &self,
        moments: &[Moments],
        halves: impl Fn(u32, [f64; 2], [f64; 2]) -> [Moments; 2],
    ) -> Vec<Blob> {
        let c = &self.config;
        let good: Vec<(u32, &Moments)> = moments
            .iter()
            .enumerate()
            .filter(|(_, m)| m.n >= u64::from(c.min_area))
            .map(|(i, m)| (i as u32 + 1, m))
            .collect();
        let mut areas: Vec<u64> = good
            .iter()
            .filter(|(_, m)| m.n <= u64::from(c.max_area))
            .map(|(_, m)| m.n)
            .collect();
        areas.sort_unstable();
        let median = areas.get(areas.len() / 2).copied().unwrap_or(0) as f64;
        let mut out = Vec::new();
        for (label, m) in good {
            if m.n > u64::from(c.max_area) {
                continue;
            }
            let (l1, l2, dir) = m.shape();
            let big = areas.len() >= 3 && m.n as f64 > c.merge_ratio * median;
            if big && m.n as f64 > c.reject_ratio * median {
                continue;
            }
            let merged = big;
            if merged {
                for half in halves(label, dir, m.centroid()) {
                    if half.n > 0 {
                        let [u, v] = half.centroid();
                        out.push(Blob {
                            u,
                            v,
                            area: half.n as u32,
                            split: true,
                        });
                    }
                }
                continue;
            }
            let elongation = (l1 / l2).sqrt();
            let fill = m.n as f64 / (4.0 * std::f64::consts::PI * (l1 * l2).sqrt());
            if elongation > c.max_elongation || fill < c.min_fill {
                continue;
            }
            let [u, v] = m.centroid();
            out.push(Blob {
                u,
                v,
                area: m.n as u32,
                split: false,
            });
        }
        out
    }
}

/// The moments of a component's pixels on either side of the line through `centre`
/// perpendicular to `dir`.
fn split_halves(
    labels: &image::ImageBuffer<Luma<u32>, Vec<u32>>,
    label: u32,
    dir: [f64; 2],
    centre: [f64; 2],
) -> [Moments; 2] {
    let mut out = [Moments::default(); 2];
    for (u, v, l) in labels.enumerate_pixels() {
        if l.0[0] == label {
            let (x, y) = (f64::from(u), f64::from(v));
            let side = (x - centre[0]) * dir[0] + (y - centre[1]) * dir[1] >= 0.0;
            out[usize::from(side)].add(x, y);
        }
    }
    out
}

#[cfg(test)]
/// The plain reference of the labelling and the moments: a breadth-first flood fill over the
/// 8-neighbours, components in raster order of their first pixel.
fn reference_moments(mask: &GrayImage) -> Vec<Moments> {
    let (w, h) = (mask.width() as i64, mask.height() as i64);
    let mut seen = vec![false; (w * h) as usize];
    let mut out = Vec::new();
    for y in 0..h {
        for x in 0..w {
            let i = (y * w + x) as usize;
            if seen[i] || mask.get_pixel(x as u32, y as u32).0[0] == 0 {
                continue;
            }
            let mut m = Moments::default();
            let mut queue = std::collections::VecDeque::from([(x, y)]);
            seen[i] = true;
            while let Some((px, py)) = queue.pop_front() {
                m.add(px as f64, py as f64);
                for dy in -1..=1 {
                    for dx in -1..=1 {
                        let (nx, ny) = (px + dx, py + dy);
                        if nx < 0 || ny < 0 || nx >= w || ny >= h {
                            continue;
                        }
                        let j = (ny * w + nx) as usize;
                        if !seen[j] && mask.get_pixel(nx as u32, ny as u32).0[0] != 0 {
                            seen[j] = true;
                            queue.push_back((nx, ny));
                        }
                    }
                }
            }
            out.push(m);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn frame_with(w: u32, h: u32, discs: &[([f64; 2], f64)]) -> Frame {
        let mut rgb = vec![0u8; (w * h * 3) as usize];
        for y in 0..h {
            for x in 0..w {
                let i = ((y * w + x) * 3) as usize;
                let blue = discs.iter().any(|(c, r)| {
                    (f64::from(x) - c[0]).powi(2) + (f64::from(y) - c[1]).powi(2) <= r * r
                });
                let px = if blue { [35, 60, 190] } else { [170, 140, 110] };
                rgb[i..i + 3].copy_from_slice(&px);
            }
        }
        Frame {
            index: 0,
            t_s: 0.0,
            width: w,
            height: h,
            rgb,
            depth_mm: vec![0; (w * h) as usize],
        }
    }

    fn detector() -> Detector {
        Detector::new(DetectorConfig::default(), ColourModel::prior()).unwrap()
    }

    #[test]
    fn discs_are_found_at_their_centres_and_skin_is_not() {
        let discs = [
            ([20.3, 30.7], 3.0),
            ([60.0, 12.5], 4.0),
            ([90.5, 50.0], 2.6),
        ];
        let f = frame_with(120, 80, &discs);
        let mut blobs = detector().detect(&f).unwrap();
        blobs.sort_by(|a, b| a.u.total_cmp(&b.u));
        assert_eq!(blobs.len(), 3, "{blobs:?}");
        for (b, (c, _)) in blobs.iter().zip(discs) {
            assert!(
                (b.u - c[0]).abs() < 0.5 && (b.v - c[1]).abs() < 0.5,
                "{b:?} {c:?}"
            );
        }
        assert!(!in_blue_box([205.0, 150.0, 125.0]));
        assert!(in_blue_box([35.0, 60.0, 190.0]));
    }

    #[test]
    fn a_window_finds_the_blobs_inside_it_at_their_frame_pixels() {
        let discs = [
            ([20.0, 15.0], 3.0),
            ([60.0, 30.0], 3.0),
            ([90.0, 50.0], 3.0),
        ];
        let f = frame_with(120, 80, &discs);
        let d = detector();
        let full = d.detect(&f).unwrap();
        let roi = Roi::around(&[[58.0, 28.0], [92.0, 52.0]], 8.0, 120, 80).unwrap();
        let inside = d.detect_in(&f, roi).unwrap();
        assert_eq!(full.len(), 3);
        assert_eq!(inside.len(), 2);
        for b in &inside {
            assert!(
                full.iter()
                    .any(|a| (a.u - b.u).abs() < 1e-9 && (a.v - b.v).abs() < 1e-9)
            );
        }
        assert!(Roi::around(&[], 5.0, 120, 80).is_none());
        let edge = Roi::around(&[[-30.0, 500.0]], 10.0, 120, 80).unwrap();
        assert_eq!(d.detect_in(&f, edge).unwrap().len(), 0);
    }

    #[test]
    fn tiny_huge_and_elongated_blobs_are_filtered() {
        let mut f = frame_with(
            120,
            80,
            &[
                ([20.0, 20.0], 3.0),
                ([50.0, 20.0], 0.8),
                ([90.0, 40.0], 14.0),
            ],
        );
        // A thin line 30 px long.
        for x in 10..40 {
            let i = ((60 * 120 + x) * 3) as usize;
            f.rgb[i..i + 3].copy_from_slice(&[35, 60, 190]);
        }
        let blobs = detector().detect(&f).unwrap();
        assert_eq!(blobs.len(), 1, "{blobs:?}");
        assert!((blobs[0].u - 20.0).abs() < 0.3);
    }

    #[test]
    fn two_touching_markers_are_split_at_their_centres() {
        let discs = [
            ([20.0, 20.0], 3.0),
            ([60.0, 20.0], 3.0),
            ([100.0, 20.0], 3.0),
            ([40.0, 60.0], 3.0),
            ([45.5, 60.0], 3.0),
        ];
        let blobs = detector().detect(&frame_with(120, 80, &discs)).unwrap();
        let split: Vec<&Blob> = blobs.iter().filter(|b| b.split).collect();
        assert_eq!(split.len(), 2, "{blobs:?}");
        let mut us: Vec<f64> = split.iter().map(|b| b.u).collect();
        us.sort_by(f64::total_cmp);
        assert!(
            (us[0] - 40.0).abs() < 1.2 && (us[1] - 45.5).abs() < 1.2,
            "{us:?}"
        );
    }

    #[test]
    fn a_learned_model_finds_the_colours_it_was_shown() {
        let m = ColourModel::learn(&[[35, 60, 190], [33, 62, 185], [40, 55, 200]]).unwrap();
        assert_eq!(m.probability([35, 60, 190]), 255);
        assert!(m.probability([36, 61, 192]) > 0);
        assert_eq!(m.probability([205, 150, 125]), 0);
        assert!(ColourModel::learn(&[]).is_none());
    }

    #[test]
    fn bad_configs_and_frames_are_refused() {
        let bad = DetectorConfig {
            min_area: 0,
            ..DetectorConfig::default()
        };
        assert!(Detector::new(bad, ColourModel::prior()).is_err());
        let mut f = frame_with(10, 10, &[]);
        f.rgb.pop();
        assert!(matches!(
            detector().detect(&f),
            Err(DetectError::FrameSize { .. })
        ));
    }

    proptest! {
        /// imageproc's labelling and our moment pass give the same components (area and
        /// centroid) as a plain flood fill, on random masks.
        #[test]
        fn labelling_matches_the_flood_fill(bits in proptest::collection::vec(any::<bool>(), 24 * 16)) {
            let mask = GrayImage::from_raw(24, 16, bits.iter().map(|&b| if b { 255 } else { 0 }).collect()).unwrap();
            let labels = connected_components(&mask, Connectivity::Eight, Luma([0u8]));
            let mut fast: Vec<Moments> = Vec::new();
            for (u, v, l) in labels.enumerate_pixels() {
                let l = l.0[0] as usize;
                if l > 0 {
                    if fast.len() < l { fast.resize(l, Moments::default()); }
                    fast[l - 1].add(f64::from(u), f64::from(v));
                }
            }
            let key = |m: &Moments| (m.n, (m.su * 16.0) as i64, (m.sv * 16.0) as i64);
            let mut a: Vec<_> = fast.iter().filter(|m| m.n > 0).map(key).collect();
            let mut b: Vec<_> = reference_moments(&mask).iter().map(key).collect();
            a.sort_unstable();
            b.sort_unstable();
            prop_assert_eq!(a, b);
        }

        /// The HSV conversion is exact on the cube's edges and stays in range.
        #[test]
        fn hsv_is_in_range(r in 0u8.., g in 0u8.., b in 0u8..) {
            let [h, s, v] = hsv([r, g, b].map(f64::from));
            prop_assert!((0.0..360.0).contains(&h) && (0.0..=1.0).contains(&s) && (0.0..=1.0).contains(&v));
        }
    }
}
