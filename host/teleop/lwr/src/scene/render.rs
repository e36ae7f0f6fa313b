//! The Xtion's two images of the scene (arm-and-hand paper, Sec. II: "640x480", "30fps";
//! `docs/teleop/lwr.md` section 2.2): a registered RGB image and a 16-bit depth image in
//! millimetres on the same pixel grid.
//!
//! Each pixel's ray (through the pixel's centre, OpenCV's convention: pixel `(u, v)` is centred
//! at `(u, v)`) meets the hand's bone capsules, its dorsal palm face and its forearm; the
//! nearest hit is skin (shaded by the surface's slant), a miss is the textured wall. The markers
//! are flat discs on the skin, blurred along their motion by averaging three sub-exposures; the
//! distractors are blue discs: static, moving and flickering patches on the wall, and one ball
//! crossing in front of the hand. Then shot noise on the colour, and on the depth the quadratic
//! noise model, its quantisation, holes on silhouette edges and the 0.8-3.5 m range.

use inhand_rng::{Rng, mix};
use nalgebra::Vector3;

use super::{FPS, Hand, MARKER_RADIUS_M, SceneTruth};
use crate::camera::{Frame, Intrinsics, MARKERS};

/// Depth-noise model: sigma_Z = 1.6e-3 Z^2 (m), quantisation step 2.8e-3 Z^2 (m), valid range.
pub const DEPTH_SIGMA_K: f64 = 1.6e-3;
pub const DEPTH_STEP_K: f64 = 2.8e-3;
pub const DEPTH_RANGE_M: [f64; 2] = [0.8, 3.5];
/// Share of silhouette-edge pixels without depth.
pub const EDGE_HOLE_SHARE: f64 = 0.1;
/// Colour shot noise, standard deviation in digital numbers.
pub const SHOT_NOISE_DN: f64 = 3.0;
/// Exposure time: the three sub-exposures are at -E/2, 0, +E/2 around the frame time.
pub const EXPOSURE_S: f64 = 0.016;
/// A marker centre counts as covered when a surface lies nearer than this in front of it.
const OCCLUSION_TOL_M: f64 = 0.004;

const SKIN: [f64; 3] = [205.0, 150.0, 125.0];
/// The paper markers' blue (HSV about 228 deg, 0.82, 0.75).
pub const MARKER_BLUE: [f64; 3] = [35.0, 60.0, 190.0];

/// What kind of distractor.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DistractorKind {
    /// A blue patch on the wall.
    Static,
    /// A patch moving over the wall, bouncing at the image border.
    Moving,
    /// A patch on the wall lit in a random 10 % of the frames.
    Flickering,
    /// A blue ball (4 cm across) 6 cm in front of the hand, crossing it at the knuckles twice
    /// (while the hand rests open and while it holds the grasp): it hides the markers it
    /// passes.
    Crossing,
}

/// A blue disc in the image.
#[derive(Clone, Debug, PartialEq)]
pub struct Distractor {
    pub kind: DistractorKind,
    pub radius_px: f64,
    centre: [f64; 2],
    velocity: [f64; 2],
    /// Crossing windows: frames `[k0, k1)`, from `u0` to `u1` at row `v`, depth `z`.
    passes: Vec<([f64; 2], [f64; 2], f64, f64)>,
    tint: [f64; 3],
    id: u64,
}

/// The crossing windows (frames): during the open-hand wait and during the hold.
pub const CROSSING_FRAMES: [[f64; 2]; 2] = [[180.0, 270.0], [500.0, 590.0]];

impl Distractor {
    /// Centre (px) at frame time `f` (frames, fractional), `None` when it is not there; with
    /// its depth for the crossing ball.
    pub fn at(
        &self,
        f: f64,
        seed: u64,
        frame: u32,
        intr: &Intrinsics,
    ) -> Option<([f64; 2], Option<f64>)> {
        match self.kind {
            DistractorKind::Static => Some((self.centre, None)),
            DistractorKind::Flickering => {
                let mut rng = Rng::new(mix(mix(seed, self.id), u64::from(frame)));
                rng.chance_f64(0.1).then_some((self.centre, None))
            }
            DistractorKind::Moving => {
                let fold = |x: f64, lo: f64, hi: f64| {
                    let span = hi - lo;
                    let m = (x - lo).rem_euclid(2.0 * span);
                    lo + if m > span { 2.0 * span - m } else { m }
                };
                let r = self.radius_px + 1.0;
                Some((
                    [
                        fold(
                            self.centre[0] + self.velocity[0] * f,
                            r,
                            f64::from(intr.width) - 1.0 - r,
                        ),
                        fold(
                            self.centre[1] + self.velocity[1] * f,
                            r,
                            f64::from(intr.height) - 1.0 - r,
                        ),
                    ],
                    None,
                ))
            }
            DistractorKind::Crossing => {
                self.passes.iter().find_map(|&([k0, k1], [u0, u1], v, z)| {
                    (f >= k0 && f < k1).then(|| {
                        let x = (f - k0) / (k1 - k0);
                        ([u0 + x * (u1 - u0), v], Some(z))
                    })
                })
            }
        }
    }
}

/// The renderer: the wall's texture and the distractors, fixed for a scene.
#[derive(Clone, Debug)]
pub struct Renderer {
    intr: Intrinsics,
    wall_rgb: Vec<[u8; 3]>,
    wall_depth: Vec<f32>,
    distractors: Vec<Distractor>,
    seed: u64,
}

/// A value-noise texture in [0, 1] with lattice `cell` px.
fn value_noise(rng: &mut Rng, w: usize, h: usize, cell: usize) -> Vec<f64> {
    let (gw, gh) = (w / cell + 2, h / cell + 2);
    let grid: Vec<f64> = (0..gw * gh).map(|_| rng.f64()).collect();
    let mut out = vec![0.0; w * h];
    for v in 0..h {
        for u in 0..w {
            let (x, y) = (u as f64 / cell as f64, v as f64 / cell as f64);
            let (i, j) = (x as usize, y as usize);
            let (fx, fy) = (x - i as f64, y - j as f64);
            let g = |a: usize, b: usize| grid[b * gw + a];
            let top = g(i, j) * (1.0 - fx) + g(i + 1, j) * fx;
            let bot = g(i, j + 1) * (1.0 - fx) + g(i + 1, j + 1) * fx;
            out[v * w + u] = top * (1.0 - fy) + bot * fy;
        }
    }
    out
}

/// The wall's depth at pixel row `v` and column `u`: a wall sloping from 1.9 to 2.4 m, with a
/// doorway on the left through which the corridor lies beyond the range (no depth).
fn wall_z(u: usize, v: usize, h: usize) -> f64 {
    if u < 110 && v < 220 {
        4.2
    } else {
        1.9 + 0.5 * v as f64 / h as f64
    }
}

impl Renderer {
    pub fn new(hand: &Hand, intr: &Intrinsics, clutter: u32, seed: u64) -> Renderer {
        let (w, h) = (intr.width as usize, intr.height as usize);
        let mut rng = Rng::new(mix(seed, 0xba11));
        let coarse = value_noise(&mut rng, w, h, 40);
        let fine = value_noise(&mut rng, w, h, 6);
        let mut wall_rgb = Vec::with_capacity(w * h);
        let mut wall_depth = Vec::with_capacity(w * h);
        for v in 0..h {
            for u in 0..w {
                let n = 0.55 + 0.3 * coarse[v * w + u] + 0.15 * fine[v * w + u];
                let stripe = if (u / 64 + v / 48) % 2 == 0 {
                    1.0
                } else {
                    0.85
                };
                let base = if u < 110 && v < 220 {
                    [70.0, 66.0, 60.0]
                } else {
                    [165.0, 140.0, 112.0]
                };
                wall_rgb.push(base.map(|c: f64| (c * n * stripe).clamp(0.0, 255.0) as u8));
                wall_depth.push(wall_z(u, v, h) as f32);
            }
        }
        let mut distractors = Vec::new();
        if clutter > 0 {
            let passes = CROSSING_FRAMES
                .iter()
                .map(|&[k0, k1]| {
                    let truth = hand.truth((k0 + k1) / 2.0 / FPS);
                    let (mut su, mut sv) = (0.0, 0.0);
                    for m in &truth.markers[1..6] {
                        let [u, v] = intr.project(m.centre);
                        su += u / 5.0;
                        sv += v / 5.0;
                    }
                    let z = truth.markers[0].centre[2] - 0.06;
                    ([k0, k1], [su - 140.0, su + 140.0], sv, z)
                })
                .collect();
            distractors.push(Distractor {
                kind: DistractorKind::Crossing,
                radius_px: 0.02 * intr.fx / 0.88,
                centre: [0.0; 2],
                velocity: [0.0; 2],
                passes,
                tint: MARKER_BLUE,
                id: 0,
            });
        }
        let kinds = [
            DistractorKind::Static,
            DistractorKind::Moving,
            DistractorKind::Flickering,
        ];
        for i in 0..clutter {
            let speed = rng.range_f64(1.0, 4.0);
            let dir = rng.range_f64(0.0, std::f64::consts::TAU);
            distractors.push(Distractor {
                kind: kinds[i as usize % 3],
                radius_px: rng.range_f64(2.5, 5.0),
                centre: [
                    rng.range_f64(20.0, w as f64 - 20.0),
                    rng.range_f64(20.0, h as f64 - 20.0),
                ],
                velocity: [speed * dir.cos(), speed * dir.sin()],
                passes: Vec::new(),
                tint: MARKER_BLUE.map(|c| c * rng.range_f64(0.85, 1.1)),
                id: u64::from(i) + 1,
            });
        }
        Renderer {
            intr: *intr,
            wall_rgb,
            wall_depth,
            distractors,
            seed,
        }
    }

    pub fn distractors(&self) -> &[Distractor] {
        &self.distractors
    }

    /// Frame `k` and the true visibility of each marker in it.
    pub fn render(&self, hand: &Hand, k: u32) -> (Frame, [bool; MARKERS]) {
        let intr = &self.intr;
        let (w, h) = (intr.width as usize, intr.height as usize);
        let t = f64::from(k) / FPS;
        let truth = hand.truth(t);
        let mut rgb: Vec<[f64; 3]> = self.wall_rgb.iter().map(|c| c.map(f64::from)).collect();
        let mut zbuf = vec![f32::INFINITY; w * h];
        raster_hand(intr, &truth, &mut zbuf, &mut rgb);
        let fk = f64::from(k);
        // Wall patches, only where the wall is seen.
        for d in &self.distractors {
            if d.kind == DistractorKind::Crossing {
                continue;
            }
            let subs: Vec<[f64; 2]> = [-0.5, 0.0, 0.5]
                .iter()
                .filter_map(|s| {
                    d.at(fk + s * EXPOSURE_S * FPS, self.seed, k, intr)
                        .map(|p| p.0)
                })
                .collect();
            disc(intr, &subs, d.radius_px, |i, cov| {
                if zbuf[i].is_infinite() {
                    blend(&mut rgb[i], d.tint, cov);
                }
            });
        }
        // Markers, blurred over the exposure, where no nearer surface covers them.
        let subs: Vec<SceneTruth> = [-0.5, 0.5]
            .iter()
            .map(|s| hand.truth(t + s * EXPOSURE_S))
            .collect();
        let mut jitter = Rng::new(mix(mix(self.seed, 0x1e7), u64::from(k)));
        for m in 0..MARKERS {
            let vj = jitter.range_f64(0.9, 1.1);
            if !truth.facing[m] {
                continue;
            }
            let poses = [subs[0].markers[m], truth.markers[m], subs[1].markers[m]];
            marker_disc(intr, &poses, &zbuf, |i, cov| {
                blend(&mut rgb[i], MARKER_BLUE.map(|c| c * vj), cov);
            });
        }
        // The crossing ball in front of everything.
        for d in self
            .distractors
            .iter()
            .filter(|d| d.kind == DistractorKind::Crossing)
        {
            let subs: Vec<([f64; 2], Option<f64>)> = [-0.5, 0.0, 0.5]
                .iter()
                .filter_map(|s| d.at(fk + s * EXPOSURE_S * FPS, self.seed, k, intr))
                .collect();
            let z = subs.iter().find_map(|p| p.1).unwrap_or(1.0) as f32;
            let centres: Vec<[f64; 2]> = subs.iter().map(|p| p.0).collect();
            disc(intr, &centres, d.radius_px, |i, cov| {
                if z < zbuf[i] {
                    blend(&mut rgb[i], d.tint, cov);
                    if cov >= 0.5 {
                        zbuf[i] = z;
                    }
                }
            });
        }
        let visible = std::array::from_fn(|m| {
            let c = truth.markers[m].centre;
            let [u, v] = intr.project(c);
            let (ui, vi) = (u.round(), v.round());
            truth.facing[m]
                && ui >= 0.0
                && vi >= 0.0
                && (ui as usize) < w
                && (vi as usize) < h
                && f64::from(zbuf[vi as usize * w + ui as usize]) >= c[2] - OCCLUSION_TOL_M
        });
        let mut rng = Rng::new(mix(mix(self.seed, 0xf4a3e), u64::from(k)));
        let mut out_rgb = Vec::with_capacity(w * h * 3);
        for px in &rgb {
            let r = rng.u64();
            for (c, val) in px.iter().enumerate() {
                let n = tri(r >> (c * 20)) * SHOT_NOISE_DN;
                out_rgb.push((val + n).round().clamp(0.0, 255.0) as u8);
            }
        }
        let mut depth = Vec::with_capacity(w * h);
        for v in 0..h {
            for u in 0..w {
                let i = v * w + u;
                let zb = zbuf[i];
                let r = rng.u64();
                let edge = zb.is_finite() && {
                    let near = |j: usize| (zbuf[j].min(self.wall_depth[j]) - zb).abs() > 0.03;
                    (u > 0 && near(i - 1))
                        || (u + 1 < w && near(i + 1))
                        || (v > 0 && near(i - w))
                        || (v + 1 < h && near(i + w))
                };
                let z = f64::from(if zb.is_finite() {
                    zb
                } else {
                    self.wall_depth[i]
                });
                let hole = edge && ((r >> 40) & 0xffff) as f64 / 65536.0 < EDGE_HOLE_SHARE;
                depth.push(if hole {
                    0
                } else {
                    depth_mm(z, approx_normal(r))
                });
            }
        }
        let frame = Frame {
            index: k,
            t_s: t,
            width: intr.width,
            height: intr.height,
            rgb: out_rgb,
            depth_mm: depth,
        };
        (frame, visible)
    }
}

/// A triangular variate of unit variance from the low 20 bits of `r`.
fn tri(r: u64) -> f64 {
    let a = (r & 0x3ff) as f64 / 1024.0;
    let b = ((r >> 10) & 0x3ff) as f64 / 1024.0;
    (a + b - 1.0) * 6f64.sqrt()
}

/// An approximately normal variate (the sum of four 10-bit uniforms, unit variance).
fn approx_normal(r: u64) -> f64 {
    let s: f64 = (0..4)
        .map(|i| ((r >> (10 * i)) & 0x3ff) as f64 / 1024.0)
        .sum();
    (s - 2.0) * 3f64.sqrt()
}

/// The sensor's reading of a surface at `z` metres with the standard normal draw `n`: noise
/// sigma 1.6e-3 z^2, quantised to steps of 2.8e-3 z^2, 0 outside 0.8-3.5 m.
pub fn depth_mm(z: f64, n: f64) -> u16 {
    let noisy = z + DEPTH_SIGMA_K * z * z * n;
    if !(DEPTH_RANGE_M[0]..=DEPTH_RANGE_M[1]).contains(&noisy) {
        return 0;
    }
    let step = DEPTH_STEP_K * noisy * noisy;
    let q = (noisy / step).round() * step;
    (q * 1000.0).round() as u16
}

fn blend(px: &mut [f64; 3], c: [f64; 3], cov: f64) {
    for (p, c) in px.iter_mut().zip(c) {
        *p += (c - *p) * cov;
    }
}

/// Visit every pixel a disc of `radius` px at the sub-exposure centres covers, with the share
/// of sub-exposures that cover it.
fn disc(intr: &Intrinsics, centres: &[[f64; 2]], radius: f64, mut visit: impl FnMut(usize, f64)) {
    if centres.is_empty() {
        return;
    }
    let (w, h) = (intr.width as i64, intr.height as i64);
    let lo = |i: usize| centres.iter().map(|c| c[i]).fold(f64::INFINITY, f64::min) - radius - 1.0;
    let hi = |i: usize| {
        centres
            .iter()
            .map(|c| c[i])
            .fold(f64::NEG_INFINITY, f64::max)
            + radius
            + 1.0
    };
    let (u0, u1) = (
        (lo(0).floor() as i64).max(0),
        (hi(0).ceil() as i64).min(w - 1),
    );
    let (v0, v1) = (
        (lo(1).floor() as i64).max(0),
        (hi(1).ceil() as i64).min(h - 1),
    );
    let n = centres.len() as f64;
    let r2 = radius * radius;
    for v in v0..=v1 {
        for u in u0..=u1 {
            let hits = centres
                .iter()
                .filter(|c| (u as f64 - c[0]).powi(2) + (v as f64 - c[1]).powi(2) <= r2)
                .count();
            if hits > 0 {
                visit(v as usize * w as usize + u as usize, hits as f64 / n);
            }
        }
    }
}

/// Visit every pixel a marker disc covers at its sub-exposure poses, unoccluded.
fn marker_disc(
    intr: &Intrinsics,
    poses: &[super::MarkerPose; 3],
    zbuf: &[f32],
    mut visit: impl FnMut(usize, f64),
) {
    let (w, h) = (intr.width as i64, intr.height as i64);
    let mut box_lo = [f64::INFINITY; 2];
    let mut box_hi = [f64::NEG_INFINITY; 2];
    for p in poses {
        let [u, v] = intr.project(p.centre);
        let r = MARKER_RADIUS_M * intr.fx / p.centre[2] + 1.5;
        box_lo = [box_lo[0].min(u - r), box_lo[1].min(v - r)];
        box_hi = [box_hi[0].max(u + r), box_hi[1].max(v + r)];
    }
    let (u0, u1) = (
        (box_lo[0].floor() as i64).max(0),
        (box_hi[0].ceil() as i64).min(w - 1),
    );
    let (v0, v1) = (
        (box_lo[1].floor() as i64).max(0),
        (box_hi[1].ceil() as i64).min(h - 1),
    );
    for v in v0..=v1 {
        for u in u0..=u1 {
            let i = v as usize * w as usize + u as usize;
            let d = intr.ray(u as f64, v as f64);
            let mut hits = 0;
            for p in poses {
                let (c, n) = (Vector3::from(p.centre), Vector3::from(p.normal));
                let dn = d.dot(&n);
                if dn.abs() < 1e-9 {
                    continue;
                }
                let t = c.dot(&n) / dn;
                if t <= 0.0 || (d * t - c).norm() > MARKER_RADIUS_M {
                    continue;
                }
                if f64::from(zbuf[i]) >= t - OCCLUSION_TOL_M {
                    hits += 1;
                }
            }
            if hits > 0 {
                visit(i, f64::from(hits) / 3.0);
            }
        }
    }
}

/// The depth `t` (the ray has `dir.z = 1`) at which the ray enters the capsule `a`-`b` of
/// radius `r`, with the outward normal there.
pub fn ray_capsule(
    d: &Vector3<f64>,
    a: &Vector3<f64>,
    b: &Vector3<f64>,
    r: f64,
) -> Option<(f64, Vector3<f64>)> {
    let ba = b - a;
    let oa = -a;
    let baba = ba.dot(&ba);
    let bard = ba.dot(d);
    let baoa = ba.dot(&oa);
    let rdoa = d.dot(&oa);
    let oaoa = oa.dot(&oa);
    let rdrd = d.dot(d);
    let mut best: Option<f64> = None;
    let qa = baba * rdrd - bard * bard;
    let qb = baba * rdoa - baoa * bard;
    let qc = baba * oaoa - baoa * baoa - r * r * baba;
    if qa > 1e-18 * baba * rdrd {
        let disc = qb * qb - qa * qc;
        if disc >= 0.0 {
            let t = (-qb - disc.sqrt()) / qa;
            let y = baoa + t * bard;
            if t > 0.0 && y > 0.0 && y < baba {
                best = Some(t);
            }
        }
    }
    for end in [a, b] {
        let bb = d.dot(end);
        let c = end.dot(end) - r * r;
        let disc = bb * bb - rdrd * c;
        if disc >= 0.0 {
            let t = (bb - disc.sqrt()) / rdrd;
            if t > 0.0 && best.is_none_or(|x| t < x) {
                best = Some(t);
            }
        }
    }
    best.map(|t| {
        let p = d * t;
        let s = ((p - a).dot(&ba) / baba).clamp(0.0, 1.0);
        (t, (p - (a + ba * s)) / r)
    })
}

/// Rasterise the hand into the depth buffer and the colour image.
fn raster_hand(intr: &Intrinsics, truth: &SceneTruth, zbuf: &mut [f32], rgb: &mut [[f64; 3]]) {
    let (w, h) = (intr.width as i64, intr.height as i64);
    let bbox = |pts: &[[f64; 3]], r: f64| {
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        for p in pts {
            let [u, v] = intr.project(*p);
            let rp = r * intr.fx / p[2].max(0.05) + 2.0;
            lo = [lo[0].min(u - rp), lo[1].min(v - rp)];
            hi = [hi[0].max(u + rp), hi[1].max(v + rp)];
        }
        (
            (lo[0].floor() as i64).max(0),
            (hi[0].ceil() as i64).min(w - 1),
            (lo[1].floor() as i64).max(0),
            (hi[1].ceil() as i64).min(h - 1),
        )
    };
    let mut put = |i: usize, t: f64, shade: f64, zbuf: &mut [f32]| {
        if (t as f32) < zbuf[i] {
            zbuf[i] = t as f32;
            rgb[i] = SKIN.map(|c| c * shade);
        }
    };
    for (a, b, r) in &truth.shape.capsules {
        let (u0, u1, v0, v1) = bbox(&[*a, *b], *r);
        let (av, bv) = (Vector3::from(*a), Vector3::from(*b));
        for v in v0..=v1 {
            for u in u0..=u1 {
                let d = intr.ray(u as f64, v as f64);
                if let Some((t, n)) = ray_capsule(&d, &av, &bv, *r) {
                    let shade = 0.55 + 0.45 * n.dot(&d.normalize()).abs();
                    put(v as usize * w as usize + u as usize, t, shade, zbuf);
                }
            }
        }
    }
    let poly = &truth.shape.palm;
    let n = Vector3::from(truth.shape.palm_normal);
    let p0 = Vector3::from(poly[0]);
    let px: Vec<[f64; 2]> = poly.iter().map(|p| intr.project(*p)).collect();
    let (u0, u1, v0, v1) = bbox(poly, 0.0);
    for v in v0..=v1 {
        for u in u0..=u1 {
            if !inside(&px, [u as f64, v as f64]) {
                continue;
            }
            let d = intr.ray(u as f64, v as f64);
            let dn = d.dot(&n);
            if dn.abs() < 1e-9 {
                continue;
            }
            let t = p0.dot(&n) / dn;
            if t > 0.0 {
                let shade = 0.55 + 0.45 * (dn / d.norm()).abs();
                put(v as usize * w as usize + u as usize, t, shade, zbuf);
            }
        }
    }
}

/// Point in a simple polygon (even-odd rule).
fn inside(poly: &[[f64; 2]], p: [f64; 2]) -> bool {
    let mut c = false;
    let n = poly.len();
    for i in 0..n {
        let (a, b) = (poly[i], poly[(i + n - 1) % n]);
        if (a[1] > p[1]) != (b[1] > p[1])
            && p[0] < (b[0] - a[0]) * (p[1] - a[1]) / (b[1] - a[1]) + a[0]
        {
            c = !c;
        }
    }
    c
}
