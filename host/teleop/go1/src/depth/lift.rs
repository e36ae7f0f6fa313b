//! The Depth-MediaPipe lifting (the quadruped-with-arm paper, Sec. 3.1, Eqs. 1-5;
//! `docs/teleop/go1.md` section 2.3): 21 normalised keypoints and a depth image (or one depth
//! per keypoint) to 21 points in the camera and world frames.
//!
//! Per keypoint: `u = x W`, `v = y H` (Eq. 1); the depth is the median of the valid pixels
//! (inside the hand's depth range) in a window around `(floor u, floor v)`; the palm depth is
//! the median of the palm keypoints' depths, and a keypoint whose depth is farther than the
//! gate from it is refused (a stray ceiling pixel, a flying pixel). The palm face keypoints'
//! depths (the wrist and the four MCPs) are then checked against each other, leave one out: the
//! palm is flat, so the depths of its skin over those keypoints lie on one plane, which in the
//! image is `1 / Z = a u' + b v' + c` (`u' = (u - c_x) / f_x`, `v'` likewise). Each is
//! predicted by the plane through the others; the one farthest from its prediction is refused
//! when that exceeds the plane tolerance (its window saw another surface: the thumb in front of
//! the index MCP, the hand's edge at a steep tilt) and takes the plane's depth on its ray. A
//! keypoint without an
//! accepted depth takes, in order: a measured bone neighbour's depth plus MediaPipe's relative
//! depth difference; the palm depth plus the relative depth to the palm; its own last depth
//! (when the palm itself had to be held). Then Eqs. 2-4 back-project and Eq. 5 turns the
//! camera frame by -90 deg about z into the world frame: `Xw = Y, Yw = -X, Zw = Z`.
//! Nothing non-finite comes out: a frame with no palm depth, measured or recent, gives `None`.

use inhand_teleop::landmarks::format::{Hand, LANDMARKS};
use inhand_teleop::operator::hand::BONES;

use super::{DepthError, DepthImage, Intrinsics, check};

/// The keypoints whose depths make the palm depth: the wrist, the thumb's CMC and the four
/// finger MCPs (they lie on the palm, whatever the fingers do).
pub const PALM_KEYPOINTS: [usize; 6] = [0, 1, 5, 9, 13, 17];

/// The keypoints whose centroid is the palm centre (`docs/teleop/go1.md` section 4.1).
pub const PALM_CENTRE_KEYPOINTS: [usize; 5] = [0, 5, 9, 13, 17];

/// The largest window side.
pub const MAX_WINDOW: u32 = 15;

/// Lifting settings, checked by [`Lifter::new`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LiftConfig {
    /// Side of the median window, pixels (odd, 1..=15).
    pub window: u32,
    /// Fewest valid pixels in a window for a depth.
    pub min_valid: u32,
    /// Depths a hand can have, metres: pixels outside read as no data (the ceiling is far
    /// outside).
    pub hand_range_m: [f64; 2],
    /// Largest distance of a keypoint's depth from the palm depth, metres.
    pub gate_m: f64,
    /// How many frames a last depth stays usable.
    pub hold_frames: u32,
    /// Largest distance of a palm face keypoint's depth from the plane through the other palm
    /// face keypoints' depths, metres; beyond it its window saw another surface.
    pub palm_plane_tol_m: f64,
    /// The same with three or four palm face depths, against MediaPipe's relative depths
    /// (noisier than the plane), metres.
    pub palm_relative_tol_m: f64,
}

impl Default for LiftConfig {
    /// A 5x5 window with at least 3 valid pixels, hand depths 0.2-1.0 m, a 0.1 m gate, last
    /// depths usable for 15 frames (0.5 s at 30 fps), palm face tolerances of 8 mm (plane) and
    /// 12 mm (relative depths). All
    /// *assumptions*
    /// (`docs/teleop/go1.md` section 2.3).
    fn default() -> Self {
        Self {
            window: 5,
            min_valid: 3,
            hand_range_m: [0.2, 1.0],
            gate_m: 0.1,
            hold_frames: 15,
            palm_plane_tol_m: 0.008,
            palm_relative_tol_m: 0.012,
        }
    }
}

/// Where a lifted keypoint's depth came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DepthSource {
    /// The window median (or the frame's own depth), within the gate.
    Measured,
    /// A palm face keypoint whose window median was off the plane of the other palm face
    /// keypoints' depths: that plane's depth on its ray.
    PalmPlane,
    /// A measured bone neighbour's depth plus the relative-depth difference.
    Neighbour,
    /// The palm depth plus the relative depth to the palm.
    Palm,
    /// This keypoint's last depth (the palm depth was held this frame).
    Last,
    /// The keypoint is outside the image (or not finite): a position is given, but it is not
    /// a measurement and must not steer anything.
    OutsideImage,
}

/// One lifted hand.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LiftedHand {
    /// Eqs. 2-4, camera frame (x right, y down, z up toward the ceiling), metres.
    pub camera_m: [[f64; 3]; LANDMARKS],
    /// Eq. 5, world frame, metres.
    pub world_m: [[f64; 3]; LANDMARKS],
    pub source: [DepthSource; LANDMARKS],
    /// The palm depth used, metres.
    pub palm_depth_m: f64,
    /// The palm depth is the last frame's (no palm keypoint had a depth this frame).
    pub palm_held: bool,
}

impl LiftedHand {
    /// Keypoint `k` is inside the image.
    pub fn valid(&self, k: usize) -> bool {
        self.source
            .get(k)
            .is_some_and(|s| *s != DepthSource::OutsideImage)
    }

    /// The palm centre in the world frame: the centroid of the wrist and the four finger MCPs,
    /// `None` if any of them is outside the image.
    pub fn palm_centre(&self) -> Option<[f64; 3]> {
        if !PALM_CENTRE_KEYPOINTS.iter().all(|&k| self.valid(k)) {
            return None;
        }
        let mut c = [0.0; 3];
        for &k in &PALM_CENTRE_KEYPOINTS {
            for (a, ca) in c.iter_mut().enumerate() {
                *ca += self.world_m[k][a] / PALM_CENTRE_KEYPOINTS.len() as f64;
            }
        }
        Some(c)
    }
}

/// The depth the lifting reads.
#[derive(Debug, Clone, Copy)]
pub enum DepthInput<'a> {
    /// A depth image aligned to the colour image.
    Image(&'a DepthImage),
    /// One depth per keypoint, metres (a frame's `depth_m`): each is a window of one pixel.
    PerKeypoint(&'a [f64; LANDMARKS]),
}

/// Counts over the frames lifted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LiftStats {
    pub frames: u64,
    /// Frames without any palm depth, measured or recent: no hand out.
    pub no_palm: u64,
    /// Frames whose palm depth was held from an earlier frame.
    pub palm_held: u64,
    /// Keypoints by depth source.
    pub measured: u64,
    pub palm_plane: u64,
    pub neighbour: u64,
    pub palm: u64,
    pub last: u64,
    pub outside: u64,
    /// Window medians refused by the gate.
    pub gated: u64,
    /// Palm face keypoints' depths refused as off the plane of the other palm face keypoints.
    pub off_plane: u64,
}

/// The keypoints on the palm's flat face whose depths are checked against each other's plane:
/// the wrist and the four finger MCPs (the thumb's CMC sits under the thumb's own surface).
pub const PALM_FACE_KEYPOINTS: [usize; 5] = [0, 5, 9, 13, 17];

/// The depth at normalised image coordinates `at = [u', v']` (`u' = (u - c_x) / f_x`) of the
/// plane fitted by least squares to `pts` (`[u', v', Z]`), in the form that is linear in the
/// image, `1 / Z = a u' + b v' + c` (a plane `n . P = d` through the camera's rays). `None` if
/// fewer than three points, if their image positions are too close to a line (the smallest
/// spread below 0.01, about 4.5 mm at 0.45 m), or if the plane does not give a positive
/// finite depth at `at`.
pub fn plane_depth(pts: &[[f64; 3]], at: [f64; 2]) -> Option<f64> {
    let n = pts.len();
    if n < 3 {
        return None;
    }
    let nf = n as f64;
    let mean = |i: usize| pts.iter().map(|p| p[i]).sum::<f64>() / nf;
    let (mu, mv) = (mean(0), mean(1));
    let mw = pts.iter().map(|p| 1.0 / p[2]).sum::<f64>() / nf;
    let (mut suu, mut suv, mut svv, mut suw, mut svw) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for p in pts {
        let (du, dv, dw) = (p[0] - mu, p[1] - mv, 1.0 / p[2] - mw);
        suu += du * du;
        suv += du * dv;
        svv += dv * dv;
        suw += du * dw;
        svw += dv * dw;
    }
    let det = suu * svv - suv * suv;
    let tr = suu + svv;
    let lmin = (tr - (tr * tr - 4.0 * det).max(0.0).sqrt()) / 2.0;
    if lmin.is_nan() || lmin / nf < 1e-4 {
        return None;
    }
    let a = (suw * svv - svw * suv) / det;
    let b = (svw * suu - suw * suv) / det;
    let w = mw + a * (at[0] - mu) + b * (at[1] - mv);
    let z = 1.0 / w;
    (z.is_finite() && z > 0.0).then_some(z)
}

/// Leave one out on the palm face: `pts[i] = (keypoint, [u', v', Z])` for the measured palm face
/// keypoints. With at least five, each is left out in turn and [`plane_depth`] of the others
/// is checked on those others (the largest of their distances from it); the keypoint whose
/// leaving out makes the others fit best is returned with its plane's depth if its own
/// distance from that plane exceeds `tol`. Judging a removal by how well the rest fit, not by
/// the left-out keypoint's own residual, keeps a wrong depth inside the fit from pushing the
/// plane far off at the keypoints at the end of the MCP row. With four, a plane through three
/// always fits, so which one is off cannot be told by the plane: see
/// [`palm_relative_outlier`].
pub fn palm_plane_outlier(pts: &[(usize, [f64; 3])], tol: f64) -> Option<(usize, f64)> {
    if pts.len() < 5 {
        return None;
    }
    let mut others = Vec::with_capacity(pts.len());
    // (keypoint, largest residual of the others, own residual, own prediction)
    let mut best: Option<(usize, f64, f64, f64)> = None;
    for (i, &(k, p)) in pts.iter().enumerate() {
        others.clear();
        others.extend(
            pts.iter()
                .enumerate()
                .filter(|&(j, _)| j != i)
                .map(|(_, q)| q.1),
        );
        let Some(pred) = plane_depth(&others, [p[0], p[1]]) else {
            continue;
        };
        let fit = others
            .iter()
            .map(|q| plane_depth(&others, [q[0], q[1]]).map_or(f64::INFINITY, |z| (q[2] - z).abs()))
            .fold(0.0, f64::max);
        let own = (p[2] - pred).abs();
        if fit.is_finite() && own.is_finite() && best.is_none_or(|b| fit < b.1) {
            best = Some((k, fit, own, pred));
        }
    }
    best.filter(|b| b.2 > tol).map(|b| (b.0, b.3))
}

/// Leave one out with MediaPipe's relative depths, for three or four measured palm face
/// keypoints (too few for [`palm_plane_outlier`]): `pts[i] = (keypoint, Z, z)`, each predicted
/// by every other as `Z_n + (z_k - z_n) scale` (`scale` metres per unit of z), its residual
/// the distance from the median of those predictions. The one with the largest residual is
/// returned with its median prediction if the residual exceeds `tol`: with one wrong depth
/// among three, its residual is twice the others'.
pub fn palm_relative_outlier(
    pts: &[(usize, f64, f64)],
    scale: f64,
    tol: f64,
) -> Option<(usize, f64)> {
    if pts.len() < 3 {
        return None;
    }
    let mut worst: Option<(usize, f64, f64)> = None;
    for (i, &(k, zk, rk)) in pts.iter().enumerate() {
        let mut pred: Vec<f64> = pts
            .iter()
            .enumerate()
            .filter(|&(j, _)| j != i)
            .map(|(_, &(_, zn, rn))| zn + (rk - rn) * scale)
            .collect();
        let p = median_of(&mut pred);
        let r = (zk - p).abs();
        if r.is_finite() && worst.is_none_or(|w| r > w.1) {
            worst = Some((k, r, p));
        }
    }
    worst.filter(|w| w.1 > tol).map(|w| (w.0, w.2))
}

/// The median of the valid values (inside `range`) among the pixels of the window of side
/// `2 half + 1` around `(u, v)`, if there are at least `min_valid`. The fast path: the values
/// go into a fixed array and the middle ones are selected, not sorted.
pub fn window_median(
    img: &DepthImage,
    u: u32,
    v: u32,
    half: u32,
    min_valid: u32,
    range_m: [f64; 2],
) -> Option<f64> {
    let mut buf = [0u16; (MAX_WINDOW * MAX_WINDOW) as usize];
    let half = half.min(MAX_WINDOW / 2);
    let lo_mm = range_m[0] * 1000.0;
    let hi_mm = range_m[1] * 1000.0;
    let mut n = 0usize;
    let (u0, v0) = (u.saturating_sub(half), v.saturating_sub(half));
    let u1 = u.saturating_add(half).min(img.width().saturating_sub(1));
    let v1 = v.saturating_add(half).min(img.height().saturating_sub(1));
    for y in v0..=v1 {
        for x in u0..=u1 {
            let d = img.mm(x, y);
            let f = f64::from(d);
            if d != 0 && f >= lo_mm && f <= hi_mm {
                buf[n] = d;
                n += 1;
            }
        }
    }
    if n == 0 || n < min_valid as usize {
        return None;
    }
    let vals = &mut buf[..n];
    let (_, &mut hi, _) = vals.select_nth_unstable(n / 2);
    let mid = if n % 2 == 1 {
        f64::from(hi)
    } else {
        // The largest of the lower half is the other middle value.
        let lo = vals[..n / 2].iter().copied().max().unwrap_or(hi);
        (f64::from(lo) + f64::from(hi)) / 2.0
    };
    Some(mid / 1000.0)
}

/// The lifting, with the last depths it falls back on.
#[derive(Debug, Clone, PartialEq)]
pub struct Lifter {
    cfg: LiftConfig,
    intrinsics: Intrinsics,
    /// Last depth of each keypoint and its age in frames.
    last: [Option<(f64, u32)>; LANDMARKS],
    last_palm: Option<(f64, u32)>,
    stats: LiftStats,
}

fn median_of(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    }
}

impl Lifter {
    /// Check `cfg` once: an odd window of 1..=15 pixels, `min_valid` within the window, a
    /// hand range inside (0, 10] m, a positive gate.
    pub fn new(cfg: LiftConfig, intrinsics: Intrinsics) -> Result<Self, DepthError> {
        if cfg.window.is_multiple_of(2) || !(1..=MAX_WINDOW).contains(&cfg.window) {
            return Err(DepthError::Invalid {
                field: "window",
                value: f64::from(cfg.window),
                reason: "must be odd, 1..=15 px",
            });
        }
        let area = cfg.window * cfg.window;
        if !(1..=area).contains(&cfg.min_valid) {
            return Err(DepthError::Invalid {
                field: "min_valid",
                value: f64::from(cfg.min_valid),
                reason: "must be 1..=window^2",
            });
        }
        let [lo, hi] = cfg.hand_range_m;
        check("hand_range_m[0]", lo, 0.0, 10.0, "must be in [0, 10] m")?;
        check(
            "hand_range_m[1]",
            hi,
            lo,
            10.0,
            "must be in [hand_range_m[0], 10] m",
        )?;
        if lo >= hi {
            return Err(DepthError::Invalid {
                field: "hand_range_m[1]",
                value: hi,
                reason: "must be above hand_range_m[0]",
            });
        }
        check("gate_m", cfg.gate_m, 1e-3, 10.0, "must be in [1 mm, 10 m]")?;
        check(
            "palm_plane_tol_m",
            cfg.palm_plane_tol_m,
            1e-3,
            1.0,
            "must be in [1 mm, 1 m]",
        )?;
        check(
            "palm_relative_tol_m",
            cfg.palm_relative_tol_m,
            1e-3,
            1.0,
            "must be in [1 mm, 1 m]",
        )?;
        Ok(Self {
            cfg,
            intrinsics,
            last: [None; LANDMARKS],
            last_palm: None,
            stats: LiftStats::default(),
        })
    }

    pub fn config(&self) -> &LiftConfig {
        &self.cfg
    }

    pub fn intrinsics(&self) -> &Intrinsics {
        &self.intrinsics
    }

    pub fn stats(&self) -> &LiftStats {
        &self.stats
    }

    /// Forget the last depths (a new hand).
    pub fn reset(&mut self) {
        self.last = [None; LANDMARKS];
        self.last_palm = None;
    }

    /// Lift a validated hand of a landmark frame: its own `depth_m` when it carries one,
    /// else `image`; `None` without either, or without a palm depth.
    pub fn lift_hand(&mut self, hand: &Hand, image: Option<&DepthImage>) -> Option<LiftedHand> {
        match (hand.depth_m(), image) {
            (Some(d), _) => self.lift(hand.landmarks(), DepthInput::PerKeypoint(d)),
            (None, Some(img)) => self.lift(hand.landmarks(), DepthInput::Image(img)),
            (None, None) => {
                self.stats.frames += 1;
                self.stats.no_palm += 1;
                self.age();
                None
            }
        }
    }

    fn age(&mut self) {
        for (_, age) in self.last.iter_mut().chain([&mut self.last_palm]).flatten() {
            *age = age.saturating_add(1);
        }
    }

    fn fresh(&self, l: Option<(f64, u32)>) -> Option<f64> {
        l.filter(|&(_, age)| age < self.cfg.hold_frames)
            .map(|(z, _)| z)
    }

    /// Lift 21 normalised keypoints (`[x, y, z]`: x, y in [0, 1] of the image, z MediaPipe's
    /// relative depth in units of x) with `depth`.
    pub fn lift(
        &mut self,
        landmarks: &[[f64; 3]; LANDMARKS],
        depth: DepthInput<'_>,
    ) -> Option<LiftedHand> {
        self.stats.frames += 1;
        let (w, h) = (
            f64::from(self.intrinsics.width()),
            f64::from(self.intrinsics.height()),
        );
        let [fx, ..] = self.intrinsics.pinhole();
        let [zlo, zhi] = self.cfg.hand_range_m;
        let half = self.cfg.window / 2;
        let mut inside = [false; LANDMARKS];
        let mut pix = [[0.0; 2]; LANDMARKS];
        let mut zrel = [0.0; LANDMARKS];
        let mut measure = [None; LANDMARKS];
        for k in 0..LANDMARKS {
            let [x, y, z] = landmarks[k];
            let finite = x.is_finite() && y.is_finite();
            inside[k] = finite && (0.0..=1.0).contains(&x) && (0.0..=1.0).contains(&y);
            // Outside the image the position is only a placeholder: keep it near the image.
            let (x, y) = if finite {
                (x.clamp(-1.0, 2.0), y.clamp(-1.0, 2.0))
            } else {
                (0.5, 0.5)
            };
            pix[k] = [x * w, y * h];
            zrel[k] = if z.is_finite() {
                z.clamp(-10.0, 10.0)
            } else {
                0.0
            };
            if !inside[k] {
                continue;
            }
            measure[k] = match depth {
                DepthInput::Image(img) => {
                    let u = (pix[k][0].floor() as u32).min(self.intrinsics.width() - 1);
                    let v = (pix[k][1].floor() as u32).min(self.intrinsics.height() - 1);
                    window_median(img, u, v, half, self.cfg.min_valid, [zlo, zhi])
                }
                DepthInput::PerKeypoint(d) => {
                    Some(d[k]).filter(|z| z.is_finite() && (zlo..=zhi).contains(z))
                }
            };
        }
        let mut palm: Vec<f64> = PALM_KEYPOINTS.iter().filter_map(|&k| measure[k]).collect();
        let (palm_z, palm_held) = if palm.is_empty() {
            match self.fresh(self.last_palm) {
                Some(z) => (z, true),
                None => {
                    self.stats.no_palm += 1;
                    self.age();
                    return None;
                }
            }
        } else {
            (median_of(&mut palm), false)
        };
        // Gate against the palm depth.
        let mut z = [None; LANDMARKS];
        let mut source = [DepthSource::OutsideImage; LANDMARKS];
        for k in 0..LANDMARKS {
            if let Some(m) = measure[k] {
                if (m - palm_z).abs() <= self.cfg.gate_m {
                    z[k] = Some(m);
                    source[k] = DepthSource::Measured;
                } else {
                    self.stats.gated += 1;
                }
            }
        }
        // MediaPipe's relative depth is (Z - Z_wrist) f_x / (Z_wrist W): metres per unit.
        let scale = palm_z * w / fx;
        let palm_ref = {
            let used: Vec<f64> = PALM_KEYPOINTS
                .iter()
                .filter(|&&k| inside[k])
                .map(|&k| zrel[k])
                .collect();
            if used.is_empty() {
                zrel[0]
            } else {
                used.iter().sum::<f64>() / used.len() as f64
            }
        };
        // The palm face is flat: a depth off the plane of the others saw another surface.
        let [_, fy, cx, cy] = self.intrinsics.pinhole();
        let face: Vec<(usize, [f64; 3])> = PALM_FACE_KEYPOINTS
            .iter()
            .filter_map(|&k| z[k].map(|zk| (k, [(pix[k][0] - cx) / fx, (pix[k][1] - cy) / fy, zk])))
            .collect();
        let off = if face.len() >= 5 {
            palm_plane_outlier(&face, self.cfg.palm_plane_tol_m)
        } else {
            let rel: Vec<(usize, f64, f64)> =
                face.iter().map(|&(k, p)| (k, p[2], zrel[k])).collect();
            palm_relative_outlier(&rel, scale, self.cfg.palm_relative_tol_m)
        };
        if let Some((k, pred)) = off {
            self.stats.off_plane += 1;
            if (pred - palm_z).abs() <= self.cfg.gate_m {
                z[k] = Some(pred);
                source[k] = DepthSource::PalmPlane;
            } else {
                z[k] = None;
            }
        }
        let measured = z;
        for k in 0..LANDMARKS {
            if measured[k].is_some() {
                continue;
            }
            let neighbours: Vec<f64> = BONES
                .iter()
                .filter_map(|&[a, b]| match (a == k, b == k) {
                    (true, _) => Some(b),
                    (_, true) => Some(a),
                    _ => None,
                })
                .filter_map(|n| measured[n].map(|zn| zn + (zrel[k] - zrel[n]) * scale))
                .collect();
            let from_palm = palm_z + (zrel[k] - palm_ref) * scale;
            let (zk, src) = if !neighbours.is_empty() {
                let mean = neighbours.iter().sum::<f64>() / neighbours.len() as f64;
                (mean, DepthSource::Neighbour)
            } else if palm_held && let Some(l) = self.fresh(self.last[k]) {
                (l, DepthSource::Last)
            } else {
                (from_palm, DepthSource::Palm)
            };
            // A fallback stays within the gate of the palm too.
            let zk = zk.clamp(palm_z - self.cfg.gate_m, palm_z + self.cfg.gate_m);
            z[k] = Some(zk);
            source[k] = if inside[k] {
                src
            } else {
                DepthSource::OutsideImage
            };
        }
        let mut camera_m = [[0.0; 3]; LANDMARKS];
        let mut world_m = [[0.0; 3]; LANDMARKS];
        for k in 0..LANDMARKS {
            let zk = z[k].unwrap_or(palm_z);
            let [x, y, zc] = self.intrinsics.back_project(pix[k][0], pix[k][1], zk);
            camera_m[k] = [x, y, zc];
            world_m[k] = [y, -x, zc];
            match source[k] {
                DepthSource::Measured => self.stats.measured += 1,
                DepthSource::PalmPlane => self.stats.palm_plane += 1,
                DepthSource::Neighbour => self.stats.neighbour += 1,
                DepthSource::Palm => self.stats.palm += 1,
                DepthSource::Last => self.stats.last += 1,
                DepthSource::OutsideImage => self.stats.outside += 1,
            }
        }
        self.age();
        for k in 0..LANDMARKS {
            if matches!(
                source[k],
                DepthSource::Measured
                    | DepthSource::PalmPlane
                    | DepthSource::Neighbour
                    | DepthSource::Palm
            ) {
                self.last[k] = Some((camera_m[k][2], 0));
            }
        }
        if palm_held {
            self.stats.palm_held += 1;
        } else {
            self.last_palm = Some((palm_z, 0));
        }
        Some(LiftedHand {
            camera_m,
            world_m,
            source,
            palm_depth_m: palm_z,
            palm_held,
        })
    }
}
