//! The 1000 fps mono camera of the high-speed hand paper (Sec. 3.1 and 4.1.3: a Ximea
//! MQ013MG-ON cut down to 400 x 300 pixels at 1000 fps, 0.5 ms exposure, LED light, black
//! background, 1 px = 0.7 mm, fingers about 15 px wide) looking at the core's synthetic operator
//! (`docs/teleop/highspeed.md` section 2).
//!
//! The renderer draws the hand as the paper's camera would see it: the palm a rounded polygon
//! through the wrist, the thumb's CMC and the four MCP keypoints, the forearm leaving the image on
//! the left, every phalanx a capsule, painted far to near. A capsule is lit like a cylinder under
//! the ring light (`I0 (0.6 + 0.4 cos phi)`), the palm by the cosine of its angle to the camera;
//! edges are anti-aliased by the pixel's coverage. The 0.5 ms exposure is the mean of
//! `sub_exposures` renders of the fingers spread over it (motion blur), over the palm and
//! forearm drawn once at mid-exposure (the wrist is fixed; they move by the tremor only). Background 3 DN, read noise 2 DN and
//! shot noise `sqrt(gain I)` are added and the sum clamped to 8 bits. Ground truth per frame:
//! the five fingertips and the palm centre at mid-exposure, in pixels. A fingertip is the centre
//! of the finger's rounded end (the core's tip keypoint, the end of the distal capsule's axis),
//! the paper's "center points of the fingertips" whose ROI centroid is "the center of the
//! fingertip" (Sec. 3.1.2).

use inhand_rng::{Rng, mix};
use inhand_teleop::operator::{Camera, Digit, HandTruth, JointAngles, Operator, OperatorError};
use nalgebra::{Rotation3, Vector3};
use serde::{Deserialize, Serialize};

use crate::points::{FRAME_HEIGHT, FRAME_WIDTH, HandPoints, Px};
use crate::sequence::Sequence;

/// Pixels of one frame.
pub const PIXELS: usize = (FRAME_WIDTH * FRAME_HEIGHT) as usize;
const W: usize = FRAME_WIDTH as usize;
const H: usize = FRAME_HEIGHT as usize;

/// Errors of the camera.
#[derive(Debug, thiserror::Error)]
pub enum CameraError {
    #[error("camera config: {field} = {value}: {reason}")]
    Config {
        field: &'static str,
        value: String,
        reason: &'static str,
    },
    #[error("frame {index}: {len} pixels, expected {PIXELS} (400x300)")]
    FrameSize { index: u64, len: usize },
    #[error(transparent)]
    Operator(#[from] OperatorError),
}

/// One 8-bit mono frame of 400 x 300 pixels, row-major.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Frame {
    index: u64,
    t_ns: u64,
    pixels: Vec<u8>,
}

impl Frame {
    /// A frame; `t_ns` is the end of its exposure. Refuses any size but 400 x 300.
    pub fn new(index: u64, t_ns: u64, pixels: Vec<u8>) -> Result<Frame, CameraError> {
        if pixels.len() != PIXELS {
            return Err(CameraError::FrameSize {
                index,
                len: pixels.len(),
            });
        }
        Ok(Frame {
            index,
            t_ns,
            pixels,
        })
    }

    /// A black frame.
    pub fn black(index: u64, t_ns: u64) -> Frame {
        Frame {
            index,
            t_ns,
            pixels: vec![0; PIXELS],
        }
    }

    /// The camera's frame counter.
    pub fn index(&self) -> u64 {
        self.index
    }

    /// End of exposure, nanoseconds on the camera's clock.
    pub fn t_ns(&self) -> u64 {
        self.t_ns
    }

    /// Row-major pixels.
    pub fn pixels(&self) -> &[u8] {
        &self.pixels
    }

    /// Mutable pixels (fault injection).
    pub fn pixels_mut(&mut self) -> &mut [u8] {
        &mut self.pixels
    }

    /// The pixel at column `x`, row `y` (both inside the frame).
    pub fn at(&self, x: usize, y: usize) -> u8 {
        self.pixels[y * W + x]
    }

    /// The same image under another index and time stamp.
    pub fn renumbered(mut self, index: u64, t_ns: u64) -> Frame {
        self.index = index;
        self.t_ns = t_ns;
        self
    }

    /// Binary PGM (P5).
    pub fn to_pgm(&self) -> Vec<u8> {
        let mut out = format!("P5\n{W} {H}\n255\n").into_bytes();
        out.extend_from_slice(&self.pixels);
        out
    }
}

/// The ground truth of one frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FrameTruth {
    pub index: u64,
    /// The five fingertips (centres of the rounded ends, [`fingertips`]) and the palm centre
    /// at mid-exposure, pixels.
    pub points: HandPoints,
    /// The joint angles at mid-exposure (the CNN oracle's pose).
    pub joints: JointAngles,
    /// Fingertip (thumb to pinky) over the palm rather than over the background.
    pub tip_over_hand: [bool; 5],
}

/// The five fingertips, thumb to little, camera frame, metres: the tip keypoints, which are
/// the centres of the fingers' rounded ends (a distal phalanx is drawn as a capsule from its
/// DIP, the thumb's IP, to its tip keypoint). Not the core's pads (0.6 along the distal
/// phalanx, about 21 px behind the end here): a 40x40 ROI centred there is filled by the
/// finger along its length, and its centroid cannot follow the finger along its own axis
/// (`docs/teleop/highspeed.md` section 7.1).
pub fn fingertips(truth: &HandTruth) -> [[f64; 3]; 5] {
    Digit::ALL.map(|d| truth.keypoints[d.keypoints()[3]])
}

/// A rendered frame with its truth.
#[derive(Clone, Debug, PartialEq)]
pub struct Rendered {
    pub frame: Frame,
    pub truth: FrameTruth,
}

/// The camera's settings (the paper's values where it gives them).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CameraConfig {
    /// Frames per second [paper: 1000].
    pub fps: f64,
    /// Exposure, milliseconds [paper: 0.5].
    pub exposure_ms: f64,
    /// Renders averaged over the exposure (motion blur) [assumption: 5].
    pub sub_exposures: u32,
    /// Millimetres per pixel at the wrist's depth [paper: 0.7].
    pub mm_per_px: f64,
    /// Finger width in pixels [paper: about 15].
    pub finger_width_px: f64,
    /// LED-lit skin intensity, DN [assumption: 185, in the spec's 150-220].
    pub i0: f64,
    /// Multiplies every lit intensity: 1 normally, 0.5 for the brightness-step fault.
    pub brightness: f64,
    /// Background level, DN [assumption: 3].
    pub background: f64,
    /// Read noise sigma, DN [assumption: 2].
    pub read_noise: f64,
    /// Shot noise: variance = gain x intensity, DN [assumption: 0.045, 3 DN at 200 DN].
    pub shot_gain: f64,
}

impl Default for CameraConfig {
    fn default() -> Self {
        CameraConfig {
            fps: 1000.0,
            exposure_ms: 0.5,
            sub_exposures: 5,
            mm_per_px: 0.7,
            finger_width_px: 15.0,
            i0: 185.0,
            brightness: 1.0,
            background: 3.0,
            read_noise: 2.0,
            shot_gain: 0.045,
        }
    }
}

fn check(field: &'static str, v: f64, lo: f64, hi: f64) -> Result<(), CameraError> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err(CameraError::Config {
            field,
            value: v.to_string(),
            reason: "out of range",
        })
    }
}

impl CameraConfig {
    fn validate(&self) -> Result<(), CameraError> {
        check("fps", self.fps, 1.0, 100_000.0)?;
        check("exposure_ms", self.exposure_ms, 0.0, 1000.0 / self.fps)?;
        check("sub_exposures", f64::from(self.sub_exposures), 1.0, 64.0)?;
        check("mm_per_px", self.mm_per_px, 0.05, 10.0)?;
        check("finger_width_px", self.finger_width_px, 1.0, 100.0)?;
        check("i0", self.i0, 0.0, 255.0)?;
        check("brightness", self.brightness, 0.0, 4.0)?;
        check("background", self.background, 0.0, 255.0)?;
        check("read_noise", self.read_noise, 0.0, 50.0)?;
        check("shot_gain", self.shot_gain, 0.0, 10.0)?;
        Ok(())
    }
}

/// Depth of the wrist in front of the camera, metres [assumption]; the focal length follows
/// from `mm_per_px` at this depth.
const WRIST_DEPTH_M: f64 = 0.45;
/// Where the wrist keypoint is in the image: fingers to the right, thumb down [assumption: the
/// open hand of `adult_m` then spans x 45-340 and y 70-230].
const WRIST_PX: [f64; 2] = [45.0, 125.0];
/// Forearm radius and length shown, as multiples of the finger radius and metres.
const FOREARM_RADIUS: f64 = 3.4;
const FOREARM_M: f64 = 0.15;
/// The palm polygon (wrist, thumb CMC, index to little MCP) and the bones drawn as capsules.
const PALM: [usize; 6] = [0, 1, 5, 9, 13, 17];
const BONES: [[usize; 2]; 15] = [
    [1, 2],
    [2, 3],
    [3, 4],
    [5, 6],
    [6, 7],
    [7, 8],
    [9, 10],
    [10, 11],
    [11, 12],
    [13, 14],
    [14, 15],
    [15, 16],
    [17, 18],
    [18, 19],
    [19, 20],
];
/// Normal deviates drawn once per camera; the noise field picks one per pixel.
const NORMAL_TABLE: usize = 4096;
/// The offsets a frame may read the noise field from: frame k reads the field from an offset
/// drawn from the seed and k, so two frames' noise is the same pattern shifted by a random
/// number of pixels (rows and columns) in 0..65536.
const NOISE_SHIFTS: usize = 1 << 16;

/// A shape of one sub-exposure, in pixels.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Capsule {
    a: [f32; 2],
    b: [f32; 2],
    r: f32,
    depth: f32,
}

/// One sub-exposure's geometry.
#[derive(Clone, Copy, Debug)]
struct Scene {
    palm: [[f32; 2]; 6],
    palm_r: f32,
    palm_shade: f32,
    forearm: Capsule,
    capsules: [Capsule; 15],
}

/// The high-speed camera looking at the synthetic operator.
pub struct HighSpeedCamera {
    config: CameraConfig,
    operator: Operator,
    pinhole: Camera,
    seed: u64,
    normals: Vec<f32>,
    /// Noise sigma per 8-bit intensity (read and shot noise together).
    sigma: [f32; 256],
    /// The noise field: an index into `normals` per pixel of a strip of
    /// `PIXELS + NOISE_SHIFTS` pixels; frame k reads it from its own offset.
    field: Vec<u16>,
    /// The field as the noisy values of uncovered pixels (background only).
    dark_field: Vec<u8>,
    accum: Vec<f32>,
    layer: Vec<f32>,
    base: Vec<f32>,
    /// The box `accum` may be non-zero in (the last fast render's).
    dirty: [usize; 4],
    /// The sub-exposures' geometry of the frame being rendered (kept to avoid allocation).
    scenes: Vec<Scene>,
    /// Per row, the columns [c0, c1) the fingers of one sub-exposure painted.
    spans: Vec<(usize, usize)>,
}

impl HighSpeedCamera {
    /// The camera at the paper's settings watching `sequence`; `seed` fixes the operator's
    /// tremor and the noise.
    pub fn new(
        config: CameraConfig,
        sequence: Sequence,
        seed: u64,
    ) -> Result<HighSpeedCamera, CameraError> {
        config.validate()?;
        let focal = WRIST_DEPTH_M / (config.mm_per_px / 1000.0);
        let pinhole = Camera::from_focal(FRAME_WIDTH, FRAME_HEIGHT, focal, false)?;
        let wrist = [
            (WRIST_PX[0] - f64::from(FRAME_WIDTH) / 2.0) * WRIST_DEPTH_M / focal,
            (WRIST_PX[1] - f64::from(FRAME_HEIGHT) / 2.0) * WRIST_DEPTH_M / focal,
            WRIST_DEPTH_M,
        ];
        // Fingers up (the core's placement) turned a quarter turn: fingers to the right.
        let attitude = Rotation3::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2);
        let operator = sequence
            .operator(seed, pinhole)?
            .with_attitude(attitude)
            .with_wrist_m(wrist)?;
        Ok(HighSpeedCamera::with_operator(
            config, operator, pinhole, seed,
        ))
    }

    fn with_operator(
        config: CameraConfig,
        operator: Operator,
        pinhole: Camera,
        seed: u64,
    ) -> HighSpeedCamera {
        let mut rng = Rng::new(mix(seed, 0xca3e));
        let normals: Vec<f32> = (0..NORMAL_TABLE / 2)
            .flat_map(|_| {
                let u1 = 1.0 - rng.f64();
                let u2 = rng.f64();
                let r = (-2.0 * u1.ln()).sqrt();
                let a = std::f64::consts::TAU * u2;
                [(r * a.cos()) as f32, (r * a.sin()) as f32]
            })
            .collect();
        let sigma: [f32; 256] = std::array::from_fn(|i| {
            (config.read_noise.powi(2) + config.shot_gain * i as f64).sqrt() as f32
        });
        let background = config.background as f32;
        let dark: Vec<u8> = normals
            .iter()
            .map(|&z: &f32| {
                let level = 0.0f32 + background;
                let sigma = sigma[level.clamp(0.0, 255.0) as usize];
                (level + sigma * z).round().clamp(0.0, 255.0) as u8
            })
            .collect();
        let mut bits = 0u64;
        let mut left = 0;
        let field: Vec<u16> = (0..PIXELS + NOISE_SHIFTS)
            .map(|_| {
                if left == 0 {
                    bits = rng.u64();
                    left = 5;
                }
                let k = (bits & (NORMAL_TABLE as u64 - 1)) as u16;
                bits >>= 12;
                left -= 1;
                k
            })
            .collect();
        let dark_field = field.iter().map(|&k| dark[usize::from(k)]).collect();
        HighSpeedCamera {
            config,
            operator,
            pinhole,
            seed,
            normals,
            sigma,
            field,
            dark_field,
            accum: vec![0.0; PIXELS],
            layer: vec![0.0; PIXELS],
            base: vec![0.0; PIXELS],
            dirty: [0, 0, W, H],
            scenes: Vec::new(),
            spans: Vec::new(),
        }
    }

    pub fn config(&self) -> &CameraConfig {
        &self.config
    }

    /// Changes the LED level from the next frame on (the brightness-step fault).
    pub fn set_brightness(&mut self, brightness: f64) -> Result<(), CameraError> {
        check("brightness", brightness, 0.0, 4.0)?;
        self.config.brightness = brightness;
        Ok(())
    }

    pub fn operator(&self) -> &Operator {
        &self.operator
    }

    /// Start of exposure of frame `index`, seconds of the operator's clock.
    fn frame_start_s(&self, index: u64) -> f64 {
        index as f64 / self.config.fps
    }

    /// End of exposure of frame `index`, nanoseconds.
    pub fn t_end_ns(&self, index: u64) -> u64 {
        ((self.frame_start_s(index) + self.config.exposure_ms / 1000.0) * 1e9).round() as u64
    }

    /// The ground truth of frame `index` (at mid-exposure), without rendering.
    pub fn truth(&self, index: u64) -> FrameTruth {
        let h = self.operator.sample(self.mid_exposure_s(index));
        let scene = self.scene_of(&h);
        self.truth_of(index, &h, &scene)
    }

    /// Mid-exposure of frame `index`, seconds.
    fn mid_exposure_s(&self, index: u64) -> f64 {
        self.frame_start_s(index) + self.config.exposure_ms / 2000.0
    }

    /// The truth of frame `index` from its mid-exposure sample and scene.
    fn truth_of(&self, index: u64, truth: &HandTruth, scene: &Scene) -> FrameTruth {
        let px = |p: &[f64; 3]| {
            let [u, v] = self.pinhole.project(&Vector3::from(*p));
            Px::new(u as f32, v as f32)
        };
        let mut points = [Px::default(); 6];
        for (i, tip) in fingertips(truth).iter().enumerate() {
            points[i] = px(tip);
        }
        points[5] = px(&truth.palm);
        let tip_over_hand = std::array::from_fn(|i| {
            let p = [points[i].x, points[i].y];
            polygon_distance(&scene.palm, p) < scene.palm_r
        });
        FrameTruth {
            index,
            points: HandPoints(points),
            joints: truth.joints,
            tip_over_hand,
        }
    }

    fn scene(&self, t: f64) -> Scene {
        self.scene_of(&self.operator.sample(t))
    }

    fn scene_of(&self, h: &HandTruth) -> Scene {
        let f = self.pinhole.focal_px();
        let r_m = self.config.finger_width_px * self.config.mm_per_px / 2000.0;
        let uv = |k: usize| {
            let [u, v] = h.pixels[k];
            [u as f32, v as f32]
        };
        let radius = |z: f64| (r_m * f / z) as f32;
        let capsules = BONES.map(|[a, b]| {
            let z = (h.keypoints[a][2] + h.keypoints[b][2]) / 2.0;
            Capsule {
                a: uv(a),
                b: uv(b),
                r: radius(z),
                depth: z as f32,
            }
        });
        let wrist = Vector3::from(h.keypoints[0]);
        let along = (wrist - Vector3::from(h.keypoints[9])).normalize();
        let elbow = self.pinhole.project(&(wrist + along * FOREARM_M));
        let forearm = Capsule {
            a: uv(0),
            b: [elbow[0] as f32, elbow[1] as f32],
            r: radius(wrist.z) * FOREARM_RADIUS as f32,
            depth: wrist.z as f32,
        };
        let shade = (self.config.i0
            * self.config.brightness
            * (0.6 + 0.4 * h.palm_angle.cos().abs())) as f32;
        Scene {
            palm: PALM.map(uv),
            palm_r: radius(wrist.z),
            palm_shade: shade,
            forearm,
            capsules,
        }
    }

    /// Render frame `index` (a pure function of the config, sequence, seed and index).
    pub fn render(&mut self, index: u64) -> Rendered {
        let mut frame = Frame::black(index, self.t_end_ns(index));
        let truth = self.render_into(index, &mut frame);
        Rendered { frame, truth }
    }

    /// Render frame `index` into `frame` (no allocation after the first frame); returns its
    /// truth. The reference's image ([`HighSpeedCamera::render_reference_into`]) within 1 DN
    /// on a few pixels in ten thousand, faster (`docs/teleop/highspeed.md` section 2.1): each
    /// shape is rasterised on the rows' spans where it can cover a pixel, the capsules' rows
    /// branch-free (vectorised; the distance by `sqrt` rather than `hypot`, a few ulp apart,
    /// which moves a pixel by about 1e-4 DN and so flips its rounding only when it lies that
    /// close to a half), a pixel inside the palm skips its edge distances (its coverage is 1
    /// whatever they are), the geometry of each sub-exposure is computed once, the palm and
    /// forearm layer is copied once per frame and each sub-exposure adds only the rows' spans
    /// its fingers painted (`accum = base + sum w (layer - base)`, the same sum in another
    /// order), the frame starts as a copy of the background's noisy values and only the
    /// pixels of the hand's box are noised one by one.
    pub fn render_into(&mut self, index: u64, frame: &mut Frame) -> FrameTruth {
        frame.index = index;
        frame.t_ns = self.t_end_ns(index);
        let n = self.config.sub_exposures;
        let start = self.frame_start_s(index);
        let step = self.config.exposure_ms / 1000.0 / f64::from(n);
        let weight = 1.0 / n as f32;
        let light = (self.config.i0 * self.config.brightness) as f32;
        let mid_truth = self.operator.sample(self.mid_exposure_s(index));
        let mid = self.scene_of(&mid_truth);
        let at = |s: u32| start + (f64::from(s) + 0.5) * step;
        let mut scenes = std::mem::take(&mut self.scenes);
        scenes.clear();
        scenes.extend((0..n).map(|s| self.scene(at(s))));
        let mut bbox = scene_bbox(&mid);
        for sc in &scenes {
            let b = scene_bbox(sc);
            bbox = [
                bbox[0].min(b[0]),
                bbox[1].min(b[1]),
                bbox[2].max(b[2]),
                bbox[3].max(b[3]),
            ];
        }
        // Everything outside the last frame's box is still zero.
        clear(&mut self.accum, self.dirty);
        clear(&mut self.base, bbox);
        self.dirty = bbox;
        draw_polygon_spans(&mut self.base, &mid.palm, mid.palm_r, mid.palm_shade);
        raster_capsule_spans(&mut self.base, &mid.forearm, |_| mid.palm_shade, &mut []);
        let [x0, y0, x1, y1] = bbox;
        for y in y0..y1 {
            let r = y * W;
            self.layer[r + x0..r + x1].copy_from_slice(&self.base[r + x0..r + x1]);
            self.accum[r + x0..r + x1].copy_from_slice(&self.base[r + x0..r + x1]);
        }
        let mut spans = std::mem::take(&mut self.spans);
        spans.clear();
        spans.resize(H, (W, 0));
        for scene in &scenes {
            let mut order = scene.capsules;
            order.sort_unstable_by(|a, b| b.depth.total_cmp(&a.depth));
            for c in &order {
                let r = c.r;
                raster_capsule_spans(
                    &mut self.layer,
                    c,
                    |d| {
                        let s = (d / r).min(1.0);
                        light * (0.6 + 0.4 * (1.0 - s * s).sqrt())
                    },
                    &mut spans,
                );
            }
            // Add this sub-exposure's fingers where they were painted, and put the palm layer
            // back there for the next one.
            for (y, span) in spans.iter_mut().enumerate() {
                let (c0, c1) = std::mem::replace(span, (W, 0));
                if c0 >= c1 {
                    continue;
                }
                let row = y * W + c0..y * W + c1;
                let base = &self.base[row.clone()];
                let layer = &mut self.layer[row.clone()];
                for ((a, l), b) in self.accum[row].iter_mut().zip(layer.iter_mut()).zip(base) {
                    *a += weight * (*l - b);
                    *l = *b;
                }
            }
        }
        self.spans = spans;
        self.scenes = scenes;
        let offset = self.noise_offset(index);
        let dark = &self.dark_field[offset..offset + PIXELS];
        frame.pixels.copy_from_slice(dark);
        let field = &self.field[offset..offset + PIXELS];
        let background = self.config.background as f32;
        for y in y0..y1 {
            let row = y * W + x0..y * W + x1;
            let out = &mut frame.pixels[row.clone()];
            for ((o, &v), &k) in out
                .iter_mut()
                .zip(&self.accum[row.clone()])
                .zip(&field[row])
            {
                if v != 0.0 {
                    let level = v + background;
                    let sigma = self.sigma[level.clamp(0.0, 255.0) as usize];
                    let z = self.normals[usize::from(k)];
                    // Round half away from zero and clamp to 0-255 as the reference, by a
                    // saturating cast of `x + 0.5` (no call to `round`).
                    *o = (level + sigma * z + 0.5).max(0.0) as u8;
                }
            }
        }
        self.truth_of(index, &mid_truth, &mid)
    }

    /// Where frame `index` reads the noise field from.
    fn noise_offset(&self, index: u64) -> usize {
        Rng::new(mix(self.seed, index ^ 0x6e01_5e00)).below(NOISE_SHIFTS)
    }

    /// The plain reference renderer (`docs/teleop/highspeed.md` section 2.1): every shape
    /// tests every pixel of its bounding box, the whole frame is cleared and noised pixel by
    /// pixel. [`HighSpeedCamera::render_into`] gives the same bytes faster (proptest).
    pub fn render_reference_into(&mut self, index: u64, frame: &mut Frame) -> FrameTruth {
        frame.index = index;
        frame.t_ns = self.t_end_ns(index);
        self.accum.fill(0.0);
        self.dirty = [0, 0, W, H];
        let n = self.config.sub_exposures;
        let start = self.frame_start_s(index);
        let step = self.config.exposure_ms / 1000.0 / f64::from(n);
        let weight = 1.0 / n as f32;
        let light = (self.config.i0 * self.config.brightness) as f32;
        // The palm and the forearm hardly move within one exposure: drawn once, at
        // mid-exposure, under the fingers of every sub-exposure.
        let mid = self.scene(start + self.config.exposure_ms / 2000.0);
        let mut bbox = scene_bbox(&mid);
        clear(&mut self.base, bbox);
        draw_polygon(&mut self.base, &mid.palm, mid.palm_r, mid.palm_shade);
        draw_capsule(&mut self.base, &mid.forearm, mid.palm_shade);
        let at = |s: u32| start + (f64::from(s) + 0.5) * step;
        for s in 0..n {
            let b = scene_bbox(&self.scene(at(s)));
            bbox = [
                bbox[0].min(b[0]),
                bbox[1].min(b[1]),
                bbox[2].max(b[2]),
                bbox[3].max(b[3]),
            ];
        }
        for s in 0..n {
            let scene = self.scene(at(s));
            let [x0, y0, x1, y1] = bbox;
            for y in y0..y1 {
                let r = y * W;
                self.layer[r + x0..r + x1].copy_from_slice(&self.base[r + x0..r + x1]);
            }
            let mut order = scene.capsules;
            order.sort_unstable_by(|a, b| b.depth.total_cmp(&a.depth));
            for c in &order {
                draw_capsule_shaded(&mut self.layer, c, light);
            }
            for y in y0..y1 {
                let row = y * W;
                for x in x0..x1 {
                    self.accum[row + x] += weight * self.layer[row + x];
                }
            }
        }
        let offset = self.noise_offset(index);
        let field = &self.field[offset..offset + PIXELS];
        let background = self.config.background as f32;
        for ((out, &v), &k) in frame.pixels.iter_mut().zip(&self.accum).zip(field) {
            let z = self.normals[usize::from(k)];
            let level = v + background;
            let sigma = self.sigma[level.clamp(0.0, 255.0) as usize];
            *out = (level + sigma * z).round().clamp(0.0, 255.0) as u8;
        }
        self.truth(index)
    }
}

/// The pixel rectangle [x0, y0, x1, y1) covering a scene's shapes, clipped to the frame.
fn scene_bbox(s: &Scene) -> [usize; 4] {
    let mut lo = [f32::INFINITY; 2];
    let mut hi = [f32::NEG_INFINITY; 2];
    let mut add = |p: [f32; 2], r: f32| {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k] - r);
            hi[k] = hi[k].max(p[k] + r);
        }
    };
    for p in s.palm {
        add(p, s.palm_r);
    }
    add(s.forearm.a, s.forearm.r);
    add(s.forearm.b, s.forearm.r);
    for c in &s.capsules {
        add(c.a, c.r);
        add(c.b, c.r);
    }
    clip_box(lo, hi)
}

fn clip_box(lo: [f32; 2], hi: [f32; 2]) -> [usize; 4] {
    let cx = |v: f32, n: usize| (v.floor().max(0.0) as usize).min(n);
    [
        cx(lo[0] - 1.0, W),
        cx(lo[1] - 1.0, H),
        cx(hi[0] + 2.0, W),
        cx(hi[1] + 2.0, H),
    ]
}

fn clear(buf: &mut [f32], [x0, y0, x1, y1]: [usize; 4]) {
    for y in y0..y1 {
        buf[y * W + x0..y * W + x1].fill(0.0);
    }
}

/// The vector from the point of the segment a-b nearest to `p` to `p`.
fn segment_offset(a: [f32; 2], b: [f32; 2], p: [f32; 2]) -> (f32, f32) {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let (px, py) = (p[0] - a[0], p[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        ((px * dx + py * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (px - t * dx, py - t * dy)
}

/// Distance from `p` to the segment a-b.
fn segment_distance(a: [f32; 2], b: [f32; 2], p: [f32; 2]) -> f32 {
    let (ex, ey) = segment_offset(a, b, p);
    ex.hypot(ey)
}

/// Signed distance from `p` to a simple polygon's boundary: negative inside.
fn polygon_distance(poly: &[[f32; 2]], p: [f32; 2]) -> f32 {
    let mut d = f32::INFINITY;
    let mut inside = false;
    let n = poly.len();
    for i in 0..n {
        let a = poly[i];
        let b = poly[(i + 1) % n];
        d = d.min(segment_distance(a, b, p));
        if (a[1] > p[1]) != (b[1] > p[1]) {
            let x = a[0] + (p[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0]);
            if p[0] < x {
                inside = !inside;
            }
        }
    }
    if inside { -d } else { d }
}

/// Paint `value` with coverage `alpha` over the pixel.
fn paint(px: &mut f32, value: f32, alpha: f32) {
    *px += alpha * (value - *px);
}

fn draw_polygon(buf: &mut [f32], poly: &[[f32; 2]; 6], r: f32, shade: f32) {
    let mut lo = [f32::INFINITY; 2];
    let mut hi = [f32::NEG_INFINITY; 2];
    for p in poly {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k] - r);
            hi[k] = hi[k].max(p[k] + r);
        }
    }
    let [x0, y0, x1, y1] = clip_box(lo, hi);
    for y in y0..y1 {
        for x in x0..x1 {
            let p = [x as f32 + 0.5, y as f32 + 0.5];
            let alpha = (0.5 + r - polygon_distance(poly, p)).clamp(0.0, 1.0);
            if alpha > 0.0 {
                paint(&mut buf[y * W + x], shade, alpha);
            }
        }
    }
}

/// A capsule of one flat shade.
fn draw_capsule(buf: &mut [f32], c: &Capsule, shade: f32) {
    raster_capsule(buf, c, |_| shade);
}

/// A capsule lit like a cylinder: `light (0.6 + 0.4 cos phi)` across its width.
fn draw_capsule_shaded(buf: &mut [f32], c: &Capsule, light: f32) {
    let r = c.r;
    raster_capsule(buf, c, |d| {
        let s = (d / r).min(1.0);
        light * (0.6 + 0.4 * (1.0 - s * s).sqrt())
    });
}

fn raster_capsule(buf: &mut [f32], c: &Capsule, shade: impl Fn(f32) -> f32) {
    let lo = [c.a[0].min(c.b[0]) - c.r, c.a[1].min(c.b[1]) - c.r];
    let hi = [c.a[0].max(c.b[0]) + c.r, c.a[1].max(c.b[1]) + c.r];
    let [x0, y0, x1, y1] = clip_box(lo, hi);
    for y in y0..y1 {
        for x in x0..x1 {
            let d = segment_distance(c.a, c.b, [x as f32 + 0.5, y as f32 + 0.5]);
            let alpha = (0.5 + c.r - d).clamp(0.0, 1.0);
            if alpha > 0.0 {
                paint(&mut buf[y * W + x], shade(d), alpha);
            }
        }
    }
}

/// Pixels a row's span is widened by on each side beyond the exact reach of a shape: the
/// spans are only ever too wide, so the per-pixel coverage test decides as in the reference.
const SPAN_MARGIN: f32 = 1.0;

/// The x interval where a point on the row through `py` can lie within `reach` of the segment
/// a-b: the segment's x range over the rows `py +- reach`, widened by `reach`. A superset of
/// the exact interval (a point within `reach` of the segment has a segment point within
/// `reach` in both x and y).
fn segment_row_span(a: [f32; 2], b: [f32; 2], py: f32, reach: f32) -> Option<(f32, f32)> {
    let (lo, hi) = (py - reach, py + reach);
    let (ya, yb) = (a[1].min(b[1]), a[1].max(b[1]));
    if yb < lo || ya > hi {
        return None;
    }
    let dy = b[1] - a[1];
    let (x0, x1) = if dy.abs() < 1e-3 {
        (a[0].min(b[0]), a[0].max(b[0]))
    } else {
        let x_at = |y: f32| a[0] + (y.clamp(ya, yb) - a[1]) / dy * (b[0] - a[0]);
        let (p, q) = (x_at(lo), x_at(hi));
        (p.min(q), p.max(q))
    };
    Some((x0 - reach, x1 + reach))
}

/// The pixel columns [c0, c1) whose centres may lie in [x_lo, x_hi], widened by the margin and
/// clipped to the box [bx0, bx1).
fn span_columns(x_lo: f32, x_hi: f32, bx0: usize, bx1: usize) -> (usize, usize) {
    let c0 = (x_lo - 0.5 - SPAN_MARGIN).floor().max(0.0) as usize;
    let c1 = ((x_hi - 0.5 + SPAN_MARGIN).ceil() + 1.0).max(0.0) as usize;
    (c0.max(bx0), c1.min(bx1))
}

/// [`raster_capsule`] on the rows' spans only, branch-free so that a row vectorises: the
/// segment's parameter by a multiplication with `1 / |b - a|^2` instead of a division and the
/// distance by `sqrt` of the squared offsets instead of `hypot` (each within a few ulp of the
/// reference's), and every pixel of the span painted with its coverage (a pixel outside the
/// shape gets coverage 0, which leaves it unchanged: `p + 0 (v - p) = p`).
/// Each row's span painted is joined into `painted[y]` when `painted` has the frame's rows.
/// On a CPU with AVX2 (checked at run time) the rows run eight pixels a step instead of four:
/// the same operations, each exactly rounded, so the same bits.
fn raster_capsule_spans(
    buf: &mut [f32],
    c: &Capsule,
    shade: impl Fn(f32) -> f32,
    painted: &mut [(usize, usize)],
) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked just above.
        unsafe { raster_capsule_spans_avx2(buf, c, shade, painted) };
        return;
    }
    raster_capsule_rows(buf, c, shade, painted);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn raster_capsule_spans_avx2(
    buf: &mut [f32],
    c: &Capsule,
    shade: impl Fn(f32) -> f32,
    painted: &mut [(usize, usize)],
) {
    raster_capsule_rows(buf, c, shade, painted);
}

#[inline(always)]
fn raster_capsule_rows(
    buf: &mut [f32],
    c: &Capsule,
    shade: impl Fn(f32) -> f32,
    painted: &mut [(usize, usize)],
) {
    let lo = [c.a[0].min(c.b[0]) - c.r, c.a[1].min(c.b[1]) - c.r];
    let hi = [c.a[0].max(c.b[0]) + c.r, c.a[1].max(c.b[1]) + c.r];
    let [x0, y0, x1, y1] = clip_box(lo, hi);
    let reach = c.r + 0.5 + SPAN_MARGIN;
    let (dx, dy) = (c.b[0] - c.a[0], c.b[1] - c.a[1]);
    let len2 = dx * dx + dy * dy;
    let inv = if len2 > 0.0 { 1.0 / len2 } else { 0.0 };
    let edge = 0.5 + c.r;
    for y in y0..y1 {
        let py = y as f32 + 0.5;
        let Some((sl, sh)) = segment_row_span(c.a, c.b, py, reach) else {
            continue;
        };
        let (c0, c1) = span_columns(sl, sh, x0, x1);
        if c0 >= c1 {
            continue;
        }
        if let Some(p) = painted.get_mut(y) {
            *p = (p.0.min(c0), p.1.max(c1));
        }
        let oy = py - c.a[1];
        let row = &mut buf[y * W + c0..y * W + c1];
        for (i, px) in row.iter_mut().enumerate() {
            let ox = (c0 + i) as f32 + 0.5 - c.a[0];
            let t = ((ox * dx + oy * dy) * inv).clamp(0.0, 1.0);
            let (ex, ey) = (ox - t * dx, oy - t * dy);
            let d = (ex * ex + ey * ey).sqrt();
            let alpha = (edge - d).clamp(0.0, 1.0);
            *px += alpha * (shade(d) - *px);
        }
    }
}

/// [`draw_polygon`] on the rows' spans only: the span of a row joins the spans of the edges
/// (as capsules of the rounding radius) and the interior's crossings; a pixel inside the
/// polygon is fully covered when the radius is at least half a pixel (its coverage
/// `0.5 + r + d` is then at least 1 whatever the edge distance d), so only pixels outside
/// need the distances.
fn draw_polygon_spans(buf: &mut [f32], poly: &[[f32; 2]; 6], r: f32, shade: f32) {
    let mut lo = [f32::INFINITY; 2];
    let mut hi = [f32::NEG_INFINITY; 2];
    for p in poly {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k] - r);
            hi[k] = hi[k].max(p[k] + r);
        }
    }
    let [x0, y0, x1, y1] = clip_box(lo, hi);
    let reach = r + 0.5 + SPAN_MARGIN;
    let n = poly.len();
    for y in y0..y1 {
        let py = y as f32 + 0.5;
        // The reference's crossings of this row, computed by its formula.
        let mut cross = [0.0f32; 6];
        let mut nc = 0;
        let (mut sl, mut sh) = (f32::INFINITY, f32::NEG_INFINITY);
        for i in 0..n {
            let a = poly[i];
            let b = poly[(i + 1) % n];
            if (a[1] > py) != (b[1] > py) {
                let x = a[0] + (py - a[1]) / (b[1] - a[1]) * (b[0] - a[0]);
                cross[nc] = x;
                nc += 1;
                sl = sl.min(x);
                sh = sh.max(x);
            }
            if let Some((l, h)) = segment_row_span(a, b, py, reach) {
                sl = sl.min(l);
                sh = sh.max(h);
            }
        }
        if sl > sh {
            continue;
        }
        let (c0, c1) = span_columns(sl, sh, x0, x1);
        for x in c0..c1 {
            let p = [x as f32 + 0.5, py];
            let inside = cross[..nc].iter().filter(|&&cx| p[0] < cx).count() % 2 == 1;
            let alpha = if inside && r >= 0.5 {
                1.0
            } else if inside {
                (0.5 + r - polygon_distance(poly, p)).clamp(0.0, 1.0)
            } else {
                (0.5 + r - outside_distance(poly, p)).clamp(0.0, 1.0)
            };
            if alpha > 0.0 {
                paint(&mut buf[y * W + x], shade, alpha);
            }
        }
    }
}

/// [`polygon_distance`] of a point outside the polygon by one `sqrt` of the least squared
/// distance to an edge instead of `hypot` per edge (within a few ulp; the sign is the
/// caller's, which knows the point is outside).
fn outside_distance(poly: &[[f32; 2]], p: [f32; 2]) -> f32 {
    let n = poly.len();
    let mut d2 = f32::INFINITY;
    for i in 0..n {
        let (ex, ey) = segment_offset(poly[i], poly[(i + 1) % n], p);
        d2 = d2.min(ex * ex + ey * ey);
    }
    d2.sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::points::Site;

    fn camera(seq: Sequence) -> HighSpeedCamera {
        HighSpeedCamera::new(CameraConfig::default(), seq, 3).unwrap()
    }

    #[test]
    fn frames_are_400x300_with_a_dark_background_and_a_bright_hand() {
        let mut cam = camera(Sequence::OpenClose);
        let r = cam.render(0);
        assert_eq!(r.frame.pixels().len(), PIXELS);
        assert_eq!(r.frame.t_ns(), 500_000);
        // Corner: background 3 +- 2 DN.
        let corner: Vec<f64> = (0..40)
            .flat_map(|y| (360..400).map(move |x| (x, y)))
            .map(|(x, y)| f64::from(r.frame.at(x, y)))
            .collect();
        let mean = corner.iter().sum::<f64>() / corner.len() as f64;
        assert!((mean - 3.0).abs() < 0.5, "{mean}");
        assert!(corner.iter().all(|&v| v < 20.0));
        // Every point in the frame and on a bright pixel.
        for site in Site::ALL {
            let p = r.truth.points.get(site);
            assert!(
                p.x > 0.0 && p.x < 400.0 && p.y > 0.0 && p.y < 300.0,
                "{site:?} {p:?}"
            );
            assert!(r.frame.at(p.x as usize, p.y as usize) > 100, "{site:?}");
        }
        assert_eq!(r.truth.tip_over_hand, [false; 5]);
    }

    #[test]
    fn fingers_are_about_15_px_wide_and_the_scale_is_0_7_mm_per_px() {
        let mut cam = camera(Sequence::OpenClose);
        let r = cam.render(0);
        // A column across the middle finger's middle phalanx (fingers point right).
        let h = cam.operator().sample(0.00025);
        let [u, v] = h.pixels[10];
        let [u2, v2] = h.pixels[11];
        let (cx, cy) = (((u + u2) / 2.0) as usize, (v + v2) / 2.0);
        let lit = (0..300)
            .filter(|&y| (f64::from(y as u32) - cy).abs() < 12.0)
            .filter(|&y| r.frame.at(cx, y) >= 20)
            .count();
        assert!((13..=17).contains(&lit), "{lit} px");
        // The middle phalanx is 1.05 x 1.07 x 26 mm long: 41.7 px at 0.7 mm/px.
        let len = (u - u2).hypot(v - v2);
        assert!((len - 1.05 * 1.07 * 26.0 / 0.7).abs() < 1.0, "{len}");
    }

    /// The fingertip points are the centres of the fingers' rounded ends: walking from a tip
    /// along its distal phalanx outward, the finger ends one radius (7.5 px) later; walking
    /// inward it stays lit for more than the ROI's half-width.
    #[test]
    fn fingertips_are_the_centres_of_the_rounded_ends() {
        let mut cam = camera(Sequence::OpenClose);
        let r = cam.render(0);
        let h = cam.operator().sample(0.00025);
        for (k, d) in Digit::ALL.into_iter().enumerate() {
            let [_, _, dip, tip] = d.keypoints();
            let p = r.truth.points.0[k];
            let [u, v] = h.pixels[tip];
            assert!(
                (f64::from(p.x) - u).hypot(f64::from(p.y) - v) < 1e-3,
                "{d:?}"
            );
            let [a, b] = h.pixels[dip];
            let len = (u - a).hypot(v - b);
            let dir = [(u - a) / len, (v - b) / len];
            let lit = |s: f64| {
                let (x, y) = (f64::from(p.x) + s * dir[0], f64::from(p.y) + s * dir[1]);
                r.frame.at(x.round() as usize, y.round() as usize) >= 20
            };
            let end = (0..40)
                .map(|i| f64::from(i) * 0.25)
                .find(|&s| !lit(s))
                .expect("the finger ends");
            assert!(
                (6.0..=9.0).contains(&end),
                "{d:?}: the end {end} px beyond the tip"
            );
            assert!((0..=20).all(|s| lit(-f64::from(s))), "{d:?}");
        }
    }

    #[test]
    fn rendering_is_deterministic_and_the_noise_changes_per_frame() {
        let mut a = camera(Sequence::Power);
        let mut b = camera(Sequence::Power);
        assert_eq!(a.render(7), b.render(7));
        let f7 = a.render(7).frame;
        let f7b = a.render(7).frame.renumbered(8, f7.t_ns());
        assert_eq!(f7, f7b.renumbered(7, f7.t_ns()));
        assert_ne!(a.render(8).frame.pixels(), f7.pixels());
    }

    #[test]
    fn motion_blur_spreads_a_moving_edge() {
        // Halfway through the closure the tips move fastest; more sub-exposures give more
        // intermediate (neither dark nor fully lit) pixels.
        let count_mid = |n: u32| {
            let cfg = CameraConfig {
                sub_exposures: n,
                read_noise: 0.0,
                shot_gain: 0.0,
                ..CameraConfig::default()
            };
            let mut cam = HighSpeedCamera::new(cfg, Sequence::Power, 3).unwrap();
            let f = cam.render(75).frame;
            f.pixels()
                .iter()
                .filter(|&&v| (30..90).contains(&v))
                .count()
        };
        assert!(count_mid(5) > count_mid(1));
    }

    #[test]
    fn brightness_scales_the_hand_not_the_background() {
        let cfg = CameraConfig {
            brightness: 0.5,
            ..CameraConfig::default()
        };
        let mut dim = HighSpeedCamera::new(cfg, Sequence::OpenClose, 3).unwrap();
        let mut full = camera(Sequence::OpenClose);
        let (d, f) = (dim.render(0), full.render(0));
        let p = f.truth.points.get(Site::Palm);
        let (x, y) = (p.x as usize, p.y as usize);
        let (vd, vf) = (f64::from(d.frame.at(x, y)), f64::from(f.frame.at(x, y)));
        assert!((vd / vf - 0.5).abs() < 0.08, "{vd} {vf}");
        assert!(vd > 20.0);
    }

    #[test]
    fn bad_configs_and_frame_sizes_are_refused() {
        let bad = CameraConfig {
            exposure_ms: 2.0,
            ..CameraConfig::default()
        };
        let e = HighSpeedCamera::new(bad, Sequence::Power, 0).err().unwrap();
        assert!(e.to_string().contains("exposure_ms = 2"), "{e}");
        let nan = CameraConfig {
            i0: f64::NAN,
            ..CameraConfig::default()
        };
        assert!(HighSpeedCamera::new(nan, Sequence::Power, 0).is_err());
        assert!(Frame::new(0, 0, vec![0; 10]).is_err());
        let pgm = Frame::black(0, 0).to_pgm();
        assert!(pgm.starts_with(b"P5\n400 300\n255\n") && pgm.len() == 15 + PIXELS);
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(16))]

        /// The fast renderer gives the reference's truth exactly and its bytes within 1 DN on
        /// at most 0.1 % of the pixels (the distance by `sqrt` instead of `hypot`), frame
        /// after frame (the cleared box of the last frame included), for any sequence, seed,
        /// frame, sub-exposure count, brightness and finger width.
        #[test]
        fn the_fast_renderer_gives_the_reference_bytes(
            seq in 0usize..3, seed in 0u64..1000, index in 0u64..1000,
            subs in 1u32..8, dim in proptest::bool::ANY, width in 6.0f64..30.0,
        ) {
            let cfg = CameraConfig {
                sub_exposures: subs,
                brightness: if dim { 0.5 } else { 1.0 },
                finger_width_px: width,
                ..CameraConfig::default()
            };
            let mut cam = HighSpeedCamera::new(cfg, Sequence::ALL[seq], seed).unwrap();
            let mut fast = Frame::black(0, 0);
            let mut plain = Frame::black(0, 0);
            for i in [index, index + 1, index / 2] {
                let tf = cam.render_into(i, &mut fast);
                let tp = cam.render_reference_into(i, &mut plain);
                proptest::prop_assert_eq!(&tf, &tp);
                let diff: Vec<i16> = fast
                    .pixels()
                    .iter()
                    .zip(plain.pixels())
                    .map(|(a, b)| i16::from(*a) - i16::from(*b))
                    .filter(|d| *d != 0)
                    .collect();
                proptest::prop_assert!(diff.iter().all(|d| d.abs() <= 1), "frame {}: {:?}", i, diff);
                proptest::prop_assert!(diff.len() <= PIXELS / 1000, "frame {}: {} pixels", i, diff.len());
            }
        }
    }

    /// The span rasteriser paints what the bounding-box one does, within float rounding.
    #[test]
    fn row_spans_cover_every_pixel_a_capsule_touches() {
        let c = Capsule {
            a: [10.3, 20.7],
            b: [60.1, 80.2],
            r: 7.5,
            depth: 0.4,
        };
        let mut fast = vec![0.0; PIXELS];
        let mut plain = vec![0.0; PIXELS];
        raster_capsule_spans(&mut fast, &c, |_| 100.0, &mut []);
        raster_capsule(&mut plain, &c, |_| 100.0);
        let close = |f: &[f32], p: &[f32]| f.iter().zip(p).all(|(a, b)| (a - b).abs() < 1e-3);
        assert!(close(&fast, &plain));
        assert!(plain.iter().filter(|v| **v > 0.0).count() > 500);
        // Horizontal and vertical segments and a point.
        for (a, b) in [
            ([5.0, 5.0], [90.0, 5.0]),
            ([50.0, 0.0], [50.0, 99.0]),
            ([7.0, 7.0], [7.0, 7.0]),
        ] {
            let c = Capsule {
                a,
                b,
                r: 3.2,
                depth: 0.0,
            };
            let mut fast = vec![0.0; PIXELS];
            let mut plain = vec![0.0; PIXELS];
            raster_capsule_spans(&mut fast, &c, |_| 50.0, &mut []);
            raster_capsule(&mut plain, &c, |_| 50.0);
            assert!(close(&fast, &plain), "{a:?} {b:?}");
        }
    }

    #[test]
    fn signed_polygon_distance_is_negative_inside() {
        let sq = [[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]];
        assert_eq!(polygon_distance(&sq, [5.0, 5.0]), -5.0);
        assert_eq!(polygon_distance(&sq, [13.0, 5.0]), 3.0);
        assert_eq!(segment_distance([0.0, 0.0], [0.0, 0.0], [3.0, 4.0]), 5.0);
    }
}
