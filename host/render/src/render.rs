//! Scene -> 88x72 RGB image and exact binary mask.
//!
//! The picture is made in three steps, each modelling part of the paper's finger camera:
//!
//! 1. **Optics.** The scene is split into depth layers (lab background, the object instances,
//!    then each occluder far to near). Each layer is rasterised at 3x3 samples per pixel (fine
//!    markings such as ruler ticks are box-filtered analytically), averaged to pixels with its
//!    coverage (premultiplied alpha), blurred by its own defocus (a Gaussian whose sigma grows
//!    with `|1/d - 1/focus|`: the fixed-focus OV2640 is blurry up close, section IV-B "blurred
//!    images") and by motion during the exposure (object motion, e.g. the falling ruler; arm
//!    motion, which the hand's own fingers do not share), and composited back to front.
//! 2. **Sensor.** Exposure gain, white balance, saturation, a tone curve, vignetting, shot and
//!    read noise and horizontal line noise, then 8-bit quantisation.
//! 3. **Transfer.** YUV 4:2:2 chroma subsampling, optional JPEG-like 8x8 DCT quantisation (the
//!    OV2640's on-chip compressor), and now and then a torn or partly transferred frame (Fig. 8
//!    note).
//!
//! **The mask** is the object's visible coverage at pixel centres, from the geometry: a pixel is
//! positive when the front-most shape containing its centre belongs to the object. It is taken
//! after occlusion and before blur and noise (a blurred edge is labelled where the sharp edge
//! is; a moving object where it is at mid-exposure). A torn frame moves the mask's pixels with
//! the image's (pixels that never arrived are negative), since it rearranges content rather
//! than blurring it.

use image::RgbImage;
use serde::{Deserialize, Serialize};

use super::geometry::{Inverse, Item, Rgb};
use super::scene::{HEIGHT, Instance, Scene, Tear, WIDTH};
use inhand_rng::Rng;

/// Samples per pixel along each axis.
const SS: usize = 3;
/// Pixels rendered beyond each image border so blurs see real content there.
const MARGIN: usize = 12;
/// Largest defocus sigma, px.
const MAX_SIGMA: f32 = 6.0;
/// Distance of the lab background, mm.
const BACKGROUND_MM: f32 = 1500.0;

const W: usize = WIDTH as usize;
const H: usize = HEIGHT as usize;
const EW: usize = W + 2 * MARGIN;
const EH: usize = H + 2 * MARGIN;

/// A rendered frame.
#[derive(Clone, Debug)]
pub struct Rendered {
    pub image: RgbImage,
    /// Row-major, `true` = object.
    pub mask: Vec<bool>,
    pub stats: Stats,
}

/// Facts about one rendered frame (stored per image in `index.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Stats {
    /// Mask pixels set.
    pub positive_pixels: u32,
    /// Pixels the object would cover in the frame with no occluders.
    pub unoccluded_pixels: u32,
    /// Share of the object's in-frame pixels hidden by occluders (0..1).
    pub occlusion: f32,
    /// Defocus sigma of the object layer, px.
    pub defocus_px: f32,
    /// Length of the object layer's motion blur, px.
    pub motion_px: f32,
}

struct Layer {
    items: Vec<Item>,
    sigma: f32,
    motion: [f32; 2],
}

fn add(a: [f32; 2], b: [f32; 2]) -> [f32; 2] {
    [a[0] + b[0], a[1] + b[1]]
}

fn sigma_at(scene: &Scene, distance_mm: f32) -> f32 {
    let c = &scene.camera;
    (c.defocus * (1.0 / distance_mm - 1.0 / c.focus_mm).abs()).min(MAX_SIGMA)
}

fn instance_items(i: &Instance) -> Vec<Item> {
    match i {
        Instance::Ruler { pose, style } => style.items(*pose),
        Instance::Drill { pose, style } => style.items(*pose),
        Instance::Pencil { pose, style } => style.items(*pose),
    }
}

fn layers(scene: &Scene) -> Vec<Layer> {
    let cam = &scene.camera;
    let object_motion = add(cam.object_motion, cam.camera_motion);
    let mut out = vec![Layer {
        items: scene.background.items(W as f32, H as f32),
        sigma: sigma_at(scene, BACKGROUND_MM),
        motion: cam.camera_motion,
    }];
    if !scene.instances.is_empty() {
        let d = scene
            .instances
            .iter()
            .map(|i| i.pose().distance_mm)
            .sum::<f32>()
            / scene.instances.len() as f32;
        out.push(Layer {
            items: scene.instances.iter().flat_map(instance_items).collect(),
            sigma: sigma_at(scene, d),
            motion: object_motion,
        });
    }
    for o in &scene.occluders {
        let motion = match o {
            super::objects::Occluder::Hand { .. } if !scene.instances.is_empty() => object_motion,
            _ if o.on_camera_hand() => [0.0, 0.0],
            _ => cam.camera_motion,
        };
        out.push(Layer {
            items: o.items(),
            sigma: sigma_at(scene, o.distance_mm()),
            motion,
        });
    }
    out
}

/// Rasterise a layer over the extended frame; returns premultiplied RGBA per pixel.
fn raster(items: &[Item]) -> Vec<[f32; 4]> {
    let (sw, sh) = (EW * SS, EH * SS);
    let mut samples: Vec<[f32; 4]> = vec![[0.0; 4]; sw * sh];
    let inv = 1.0 / SS as f32;
    for item in items {
        let local = item.pose.inverse();
        let fp = inv * local.inv_k;
        let b = item.image_bounds();
        let to_s = |v: f32, n: usize| ((v + MARGIN as f32) * SS as f32).clamp(0.0, n as f32);
        let (x0, x1) = (
            to_s(b[0], sw).floor() as usize,
            to_s(b[2], sw).ceil() as usize,
        );
        let (y0, y1) = (
            to_s(b[1], sh).floor() as usize,
            to_s(b[3], sh).ceil() as usize,
        );
        for sy in y0..y1 {
            let qy = (sy as f32 + 0.5) * inv - MARGIN as f32;
            for sx in x0..x1 {
                let qx = (sx as f32 + 0.5) * inv - MARGIN as f32;
                let p = local.map([qx, qy]);
                if item.shape.contains(p) {
                    let c = item.paint.colour(p, fp);
                    samples[sy * sw + sx] = [c[0], c[1], c[2], 1.0];
                }
            }
        }
    }
    let mut px = vec![[0.0f32; 4]; EW * EH];
    let norm = 1.0 / (SS * SS) as f32;
    for (i, out) in px.iter_mut().enumerate() {
        let (x, y) = (i % EW, i / EW);
        let mut acc = [0.0f32; 4];
        for dy in 0..SS {
            let row = (y * SS + dy) * sw + x * SS;
            for s in &samples[row..row + SS] {
                for c in 0..4 {
                    acc[c] += s[c];
                }
            }
        }
        *out = acc.map(|v| v * norm);
    }
    px
}

fn gaussian(buf: &mut [[f32; 4]], sigma: f32) {
    if sigma < 0.2 {
        return;
    }
    let r = (sigma * 3.0).ceil() as i32;
    let k: Vec<f32> = (-r..=r)
        .map(|i| (-(i * i) as f32 / (2.0 * sigma * sigma)).exp())
        .collect();
    let sum: f32 = k.iter().sum();
    let k: Vec<f32> = k.iter().map(|v| v / sum).collect();
    let mut tmp = vec![[0.0f32; 4]; buf.len()];
    for y in 0..EH {
        for x in 0..EW {
            let mut acc = [0.0f32; 4];
            for (j, w) in k.iter().enumerate() {
                let xx = (x as i32 + j as i32 - r).clamp(0, EW as i32 - 1) as usize;
                let s = buf[y * EW + xx];
                for c in 0..4 {
                    acc[c] += w * s[c];
                }
            }
            tmp[y * EW + x] = acc;
        }
    }
    for y in 0..EH {
        for x in 0..EW {
            let mut acc = [0.0f32; 4];
            for (j, w) in k.iter().enumerate() {
                let yy = (y as i32 + j as i32 - r).clamp(0, EH as i32 - 1) as usize;
                let s = tmp[yy * EW + x];
                for c in 0..4 {
                    acc[c] += w * s[c];
                }
            }
            buf[y * EW + x] = acc;
        }
    }
}

fn bilinear(buf: &[[f32; 4]], x: f32, y: f32) -> [f32; 4] {
    let x = x.clamp(0.0, (EW - 1) as f32);
    let y = y.clamp(0.0, (EH - 1) as f32);
    let (x0, y0) = (x.floor() as usize, y.floor() as usize);
    let (x1, y1) = ((x0 + 1).min(EW - 1), (y0 + 1).min(EH - 1));
    let (fx, fy) = (x - x0 as f32, y - y0 as f32);
    let mut out = [0.0f32; 4];
    for c in 0..4 {
        let top = buf[y0 * EW + x0][c] * (1.0 - fx) + buf[y0 * EW + x1][c] * fx;
        let bot = buf[y1 * EW + x0][c] * (1.0 - fx) + buf[y1 * EW + x1][c] * fx;
        out[c] = top * (1.0 - fy) + bot * fy;
    }
    out
}

/// Box blur along the motion vector, centred (the pose is the mid-exposure position).
fn motion_blur(buf: &mut [[f32; 4]], m: [f32; 2]) {
    let len = (m[0] * m[0] + m[1] * m[1]).sqrt();
    if len < 0.5 {
        return;
    }
    let n = (len * 2.0).ceil() as usize + 1;
    let src = buf.to_vec();
    for y in 0..EH {
        for x in 0..EW {
            let mut acc = [0.0f32; 4];
            for i in 0..n {
                let t = i as f32 / (n - 1) as f32 - 0.5;
                let s = bilinear(&src, x as f32 + t * m[0], y as f32 + t * m[1]);
                for c in 0..4 {
                    acc[c] += s[c];
                }
            }
            buf[y * EW + x] = acc.map(|v| v / n as f32);
        }
    }
}

/// The optical image (before the sensor), `W*H` linear-ish RGB, and the mask statistics.
fn optics(layers: &[Layer]) -> Vec<Rgb> {
    let mut out = vec![[0.0f32; 3]; EW * EH];
    for layer in layers {
        let mut buf = raster(&layer.items);
        gaussian(&mut buf, layer.sigma);
        motion_blur(&mut buf, layer.motion);
        for (o, s) in out.iter_mut().zip(&buf) {
            let a = s[3].min(1.0);
            for c in 0..3 {
                o[c] = s[c] + (1.0 - a) * o[c];
            }
        }
    }
    let mut img = Vec::with_capacity(W * H);
    for y in 0..H {
        for x in 0..W {
            img.push(out[(y + MARGIN) * EW + x + MARGIN]);
        }
    }
    img
}

/// The exact mask at pixel centres, and the object's unoccluded coverage.
fn geometric_mask(layers: &[Layer], has_object: bool) -> (Vec<bool>, u32) {
    let mut mask = vec![false; W * H];
    let mut unoccluded = 0;
    let locals: Vec<Vec<Inverse>> = layers
        .iter()
        .map(|l| l.items.iter().map(|i| i.pose.inverse()).collect())
        .collect();
    for y in 0..H {
        for x in 0..W {
            let q = [x as f32 + 0.5, y as f32 + 0.5];
            'layers: for (layer, loc) in layers.iter().zip(&locals).rev() {
                for (item, l) in layer.items.iter().zip(loc).rev() {
                    if item.shape.contains(l.map(q)) {
                        mask[y * W + x] = item.label;
                        break 'layers;
                    }
                }
            }
            if has_object {
                let obj = &layers[1];
                if obj
                    .items
                    .iter()
                    .zip(&locals[1])
                    .any(|(i, l)| i.label && i.shape.contains(l.map(q)))
                {
                    unoccluded += 1;
                }
            }
        }
    }
    (mask, unoccluded)
}

/// Exposure, colour, tone, vignetting and noise; 8-bit result per channel.
fn sensor(scene: &Scene, img: &[Rgb]) -> Vec<[f32; 3]> {
    let c = &scene.camera;
    let mut rng = Rng::new(c.noise_seed);
    let row_offsets: Vec<f32> = (0..H).map(|_| rng.normal() * c.row_noise).collect();
    let (cx, cy) = (W as f32 / 2.0, H as f32 / 2.0);
    let r_max2 = cx * cx + cy * cy;
    let mut out = Vec::with_capacity(W * H);
    for (i, p) in img.iter().enumerate() {
        let (x, y) = ((i % W) as f32 + 0.5, (i / W) as f32 + 0.5);
        let r2 = ((x - cx).powi(2) + (y - cy).powi(2)) / r_max2;
        let gain = c.exposure * (1.0 - c.vignette * r2);
        let mut v = [0, 1, 2].map(|ch| p[ch] * gain * c.white_balance[ch]);
        let luma = 0.299 * v[0] + 0.587 * v[1] + 0.114 * v[2];
        v = v.map(|ch| luma + c.saturation * (ch - luma));
        let mut px = [0.0f32; 3];
        for ch in 0..3 {
            let t = v[ch].clamp(0.0, 1.0).powf(c.gamma) * 255.0;
            let sigma = (c.read_noise * c.read_noise + c.shot_noise * t).sqrt();
            px[ch] = (t + sigma * rng.normal() + row_offsets[i / W])
                .round()
                .clamp(0.0, 255.0);
        }
        out.push(px);
    }
    out
}

// JPEG (ITU T.81 Annex K) quantisation tables.
const LUMA_Q: [u16; 64] = [
    16, 11, 10, 16, 24, 40, 51, 61, 12, 12, 14, 19, 26, 58, 60, 55, 14, 13, 16, 24, 40, 57, 69, 56,
    14, 17, 22, 29, 51, 87, 80, 62, 18, 22, 37, 56, 68, 109, 103, 77, 24, 35, 55, 64, 81, 104, 113,
    92, 49, 64, 78, 87, 103, 121, 120, 101, 72, 92, 95, 98, 112, 100, 103, 99,
];
const CHROMA_Q: [u16; 64] = [
    17, 18, 24, 47, 99, 99, 99, 99, 18, 21, 26, 66, 99, 99, 99, 99, 24, 26, 56, 99, 99, 99, 99, 99,
    47, 66, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99,
    99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99,
];

/// IJG quality scaling of a base table.
fn quant_table(base: &[u16; 64], quality: u8) -> [f32; 64] {
    let q = quality.clamp(1, 100) as u32;
    let scale = if q < 50 { 5000 / q } else { 200 - 2 * q };
    base.map(|t| ((t as u32 * scale + 50) / 100).clamp(1, 255) as f32)
}

fn dct_basis() -> [[f32; 8]; 8] {
    let mut b = [[0.0f32; 8]; 8];
    for (k, row) in b.iter_mut().enumerate() {
        let a = if k == 0 {
            (1.0f32 / 8.0).sqrt()
        } else {
            (2.0f32 / 8.0).sqrt()
        };
        for (n, v) in row.iter_mut().enumerate() {
            *v = a * ((2 * n + 1) as f32 * k as f32 * std::f32::consts::PI / 16.0).cos();
        }
    }
    b
}

/// Quantise a plane (`w x h`, values 0..255) through 8x8 DCT blocks (edges replicated).
fn jpeg_plane(plane: &mut [f32], w: usize, h: usize, table: &[f32; 64]) {
    let b = dct_basis();
    for by in (0..h).step_by(8) {
        for bx in (0..w).step_by(8) {
            let mut blk = [[0.0f32; 8]; 8];
            for (y, row) in blk.iter_mut().enumerate() {
                for (x, v) in row.iter_mut().enumerate() {
                    *v = plane[(by + y).min(h - 1) * w + (bx + x).min(w - 1)] - 128.0;
                }
            }
            // Forward: C = B X B^T.
            let mut tmp = [[0.0f32; 8]; 8];
            for k in 0..8 {
                for x in 0..8 {
                    tmp[k][x] = (0..8).map(|n| b[k][n] * blk[n][x]).sum();
                }
            }
            let mut coef = [[0.0f32; 8]; 8];
            for k in 0..8 {
                for l in 0..8 {
                    let c: f32 = (0..8).map(|n| tmp[k][n] * b[l][n]).sum();
                    let q = table[k * 8 + l];
                    coef[k][l] = (c / q).round() * q;
                }
            }
            // Inverse: X = B^T C B.
            for n in 0..8 {
                for l in 0..8 {
                    tmp[n][l] = (0..8).map(|k| b[k][n] * coef[k][l]).sum();
                }
            }
            for y in 0..8 {
                for x in 0..8 {
                    if by + y < h && bx + x < w {
                        let v: f32 = (0..8).map(|l| tmp[y][l] * b[l][x]).sum();
                        plane[(by + y) * w + bx + x] = v + 128.0;
                    }
                }
            }
        }
    }
}

/// Chroma subsampling and JPEG-like compression; returns 8-bit RGB.
fn transfer(scene: &Scene, px: &[[f32; 3]]) -> Vec<[u8; 3]> {
    let c = &scene.camera;
    let mut yp = vec![0.0f32; W * H];
    let mut cb = vec![0.0f32; W * H];
    let mut cr = vec![0.0f32; W * H];
    for (i, p) in px.iter().enumerate() {
        yp[i] = 0.299 * p[0] + 0.587 * p[1] + 0.114 * p[2];
        cb[i] = 128.0 - 0.168_736 * p[0] - 0.331_264 * p[1] + 0.5 * p[2];
        cr[i] = 128.0 + 0.5 * p[0] - 0.418_688 * p[1] - 0.081_312 * p[2];
    }
    let cw = if c.chroma_subsampling { W / 2 } else { W };
    let sub = |plane: &[f32]| -> Vec<f32> {
        if !c.chroma_subsampling {
            return plane.to_vec();
        }
        (0..H * cw)
            .map(|i| {
                let (x, y) = (i % cw, i / cw);
                (plane[y * W + 2 * x] + plane[y * W + 2 * x + 1]) * 0.5
            })
            .collect()
    };
    let (mut cb_s, mut cr_s) = (sub(&cb), sub(&cr));
    if let Some(q) = c.jpeg_quality {
        jpeg_plane(&mut yp, W, H, &quant_table(&LUMA_Q, q));
        let t = quant_table(&CHROMA_Q, q);
        jpeg_plane(&mut cb_s, cw, H, &t);
        jpeg_plane(&mut cr_s, cw, H, &t);
    }
    let up = |plane: &[f32], x: usize, y: usize| -> f32 {
        if !c.chroma_subsampling {
            return plane[y * W + x];
        }
        // Linear interpolation between chroma sample centres (at 2x + 0.5).
        let pos = (x as f32 - 0.5) / 2.0;
        let x0 = pos.floor().clamp(0.0, (cw - 1) as f32) as usize;
        let x1 = (x0 + 1).min(cw - 1);
        let f = (pos - x0 as f32).clamp(0.0, 1.0);
        plane[y * cw + x0] * (1.0 - f) + plane[y * cw + x1] * f
    };
    let mut out = Vec::with_capacity(W * H);
    for y in 0..H {
        for x in 0..W {
            let l = yp[y * W + x];
            let b = up(&cb_s, x, y) - 128.0;
            let r = up(&cr_s, x, y) - 128.0;
            let rgb = [
                l + 1.402 * r,
                l - 0.344_136 * b - 0.714_136 * r,
                l + 1.772 * b,
            ];
            out.push(rgb.map(|v| v.round().clamp(0.0, 255.0) as u8));
        }
    }
    out
}

/// Apply a torn-frame defect to image and mask alike.
fn tear(t: Tear, img: &mut [[u8; 3]], mask: &mut [bool]) {
    let shift_row = |img: &mut [[u8; 3]], mask: &mut [bool], y: usize, dx: i32| {
        let row: Vec<[u8; 3]> = img[y * W..(y + 1) * W].to_vec();
        let mrow: Vec<bool> = mask[y * W..(y + 1) * W].to_vec();
        for x in 0..W {
            let src = (x as i32 - dx).rem_euclid(W as i32) as usize;
            img[y * W + x] = row[src];
            mask[y * W + x] = mrow[src];
        }
    };
    match t {
        Tear::Shift { row, dx } => {
            for y in (row as usize).min(H)..H {
                shift_row(img, mask, y, dx);
            }
        }
        Tear::Missing { row } => {
            for i in (row as usize).min(H) * W..W * H {
                img[i] = [0, 0, 0];
                mask[i] = false;
            }
        }
        Tear::Repeat { row } => {
            let r = (row as usize).clamp(1, H);
            for y in r..H {
                img.copy_within((r - 1) * W..r * W, y * W);
                mask.copy_within((r - 1) * W..r * W, y * W);
            }
        }
        Tear::Band { row, rows, dx } => {
            for y in (row as usize).min(H)..((row + rows) as usize).min(H) {
                shift_row(img, mask, y, dx);
            }
        }
    }
}

/// Render a scene: the camera image and the exact mask.
pub fn render(scene: &Scene) -> Rendered {
    let layers = layers(scene);
    let has_object = !scene.instances.is_empty();
    let (mut mask, unoccluded) = geometric_mask(&layers, has_object);
    let visible = mask.iter().filter(|&&m| m).count() as u32;
    let optical = optics(&layers);
    let sensed = sensor(scene, &optical);
    let mut px = transfer(scene, &sensed);
    if let Some(t) = scene.camera.tear {
        tear(t, &mut px, &mut mask);
    }
    let image = RgbImage::from_fn(WIDTH, HEIGHT, |x, y| {
        image::Rgb(px[(y * WIDTH + x) as usize])
    });
    let (defocus_px, motion_px) = if has_object {
        let l = &layers[1];
        (l.sigma, (l.motion[0].powi(2) + l.motion[1].powi(2)).sqrt())
    } else {
        (0.0, 0.0)
    };
    Rendered {
        image,
        stats: Stats {
            positive_pixels: mask.iter().filter(|&&m| m).count() as u32,
            unoccluded_pixels: unoccluded,
            occlusion: if unoccluded > 0 {
                1.0 - visible as f32 / unoccluded as f32
            } else {
                0.0
            },
            defocus_px,
            motion_px,
        },
        mask,
    }
}
