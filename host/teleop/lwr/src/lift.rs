//! 3-D reconstruction of the tracked markers (arm-and-hand paper, Sec. II: the pixel coordinates
//! "by the RGB camera calibration matrix and by the measured depth value", read as
//! `P = Z K^-1 [u v 1]^T`; `docs/teleop/lwr.md` section 5.1).
//!
//! `Z` is the median of the valid depth pixels in a 5x5 window at the marker, keeping only the
//! marker's own surface: the readings at the marker-coloured pixels of the window (the paper
//! disc itself; within 2 cm of their median), and with fewer than [`MIN_MARKER_PIXELS`] of
//! them the readings within 2 cm of the centre pixel's (without one, within 4 cm of the
//! window's nearest), so that a window straddling the hand's edge mixes in neither the wall
//! nor a finger in front, and refusing a median more than 0.15 m from the wrist's depth (a
//! background outlier). When the window has no valid reading (a hole, a
//! reading out of range), a per-marker 1-D Kalman filter on `Z` gives its prediction for up to
//! [`LifterConfig::max_coast_frames`] frames; after that the marker has no 3-D point (its 2-D
//! track continues). No NaN leaves this module: every output is finite or absent.

use serde::{Deserialize, Serialize};

use crate::camera::{Frame, Intrinsics, MARKERS, WRIST};
use crate::track::{MarkerState, MarkerTrack};

/// The lifter's parameters (*assumptions*).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LifterConfig {
    /// Window side, pixels (odd).
    pub window: u32,
    /// Readings more than this behind the window's nearest are background, metres.
    pub foreground_m: f64,
    /// A marker's depth more than this from the wrist's is an outlier, metres.
    pub max_from_wrist_m: f64,
    /// The Z filter's process noise per frame, m^2.
    pub z_q_m2: f64,
    /// Frames the Z filter may stand in for a missing reading.
    pub max_coast_frames: u32,
}

impl Default for LifterConfig {
    fn default() -> Self {
        LifterConfig {
            window: 5,
            foreground_m: 0.04,
            max_from_wrist_m: 0.15,
            z_q_m2: 0.01 * 0.01,
            max_coast_frames: 15,
        }
    }
}

/// Where a marker's depth came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DepthSource {
    Window,
    Filter,
}

/// A lifted marker.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Lifted {
    pub position_m: [f64; 3],
    pub source: DepthSource,
}

/// The median of the valid depth readings (metres) of the marker's own surface in the
/// `window` x `window` square at `(u, v)`, or `None` without a valid reading. The surface is
/// the one under the centre pixel: the readings within half of `foreground_m` of it, on
/// either side. Without a reading at the centre (a hole) it is the foreground: the readings
/// within `foreground_m` behind the window's nearest.
///
/// Anchoring on the centre rather than the nearest reading matters where a nearer surface
/// reaches into the window: on the seeded power grasps a finger lying in front of the thumb's
/// tip covered a few pixels of its window, and the nearest-reading rule took that finger's
/// depth, 47-70 mm in front of the marker, for four frames (the largest errors of the runs).
pub fn window_depth(frame: &Frame, u: f64, v: f64, window: u32, foreground_m: f64) -> Option<f64> {
    let vals = window_readings(frame, u, v, window, |_, _| true);
    let centre = frame.depth_at(u.round() as i64, v.round() as i64);
    let (lo, hi) = if centre > 0 {
        let half = foreground_m * 500.0;
        (f64::from(centre) - half, f64::from(centre) + half)
    } else {
        let near = f64::from(*vals.iter().min()?);
        (near, near + foreground_m * 1000.0)
    };
    band_median(vals, lo, hi)
}

/// The fewest marker-coloured readings in the window from which the marker's depth is read
/// on its own pixels.
pub const MIN_MARKER_PIXELS: usize = 3;

/// The marker's depth (metres) from its own pixels: the readings of the window's pixels for
/// which `is_marker(u, v)` holds (marker-coloured: the disc itself), within half of
/// `foreground_m` of their median; with fewer than [`MIN_MARKER_PIXELS`] of them, the
/// surface under the centre ([`window_depth`]).
///
/// Why the colour: the centroid of a marker partly covered by a nearer finger can fall on that
/// finger or on a depth hole at its edge (in the seeded power and tripod grasps a finger lies
/// over the thumb's nail; the window then holds three surfaces 35 mm apart and the centre or
/// nearest-reading rules took the finger's, 47-72 mm in front of the marker), while the
/// marker-coloured pixels are the disc's own.
pub fn marker_depth(
    frame: &Frame,
    u: f64,
    v: f64,
    window: u32,
    foreground_m: f64,
    is_marker: impl Fn(i64, i64) -> bool,
) -> Option<f64> {
    let vals = window_readings(frame, u, v, window, is_marker);
    if vals.len() < MIN_MARKER_PIXELS {
        return window_depth(frame, u, v, window, foreground_m);
    }
    let mut sorted = vals.clone();
    sorted.sort_unstable();
    let mid = f64::from(sorted[sorted.len() / 2]);
    let half = foreground_m * 500.0;
    band_median(vals, mid - half, mid + half)
}

/// The valid depth readings (mm) of the `window` x `window` square at `(u, v)` at the pixels
/// `keep` accepts.
fn window_readings(
    frame: &Frame,
    u: f64,
    v: f64,
    window: u32,
    keep: impl Fn(i64, i64) -> bool,
) -> Vec<u16> {
    let (cu, cv) = (u.round() as i64, v.round() as i64);
    let r = i64::from(window / 2);
    let mut vals: Vec<u16> = Vec::with_capacity((window * window) as usize);
    for dv in -r..=r {
        for du in -r..=r {
            let d = frame.depth_at(cu + du, cv + dv);
            if d > 0 && keep(cu + du, cv + dv) {
                vals.push(d);
            }
        }
    }
    vals
}

/// The median (metres) of the readings (mm) in `[lo, hi]` mm, if any.
fn band_median(mut vals: Vec<u16>, lo: f64, hi: f64) -> Option<f64> {
    vals.retain(|&d| (lo..=hi).contains(&f64::from(d)));
    vals.sort_unstable();
    let n = vals.len();
    if n == 0 {
        return None;
    }
    let mid = if n % 2 == 1 {
        f64::from(vals[n / 2])
    } else {
        (f64::from(vals[n / 2 - 1]) + f64::from(vals[n / 2])) / 2.0
    };
    Some(mid / 1000.0)
}

/// A 1-D random-walk Kalman filter on one marker's depth.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
struct ZFilter {
    z: f64,
    var: f64,
    /// Frames since the last reading; `None` before the first.
    since: Option<u32>,
}

/// The depth lifter: one Z filter per marker.
#[derive(Clone, Debug)]
pub struct Lifter {
    cfg: LifterConfig,
    intr: Intrinsics,
    z: [ZFilter; MARKERS],
}

impl Lifter {
    pub fn new(cfg: LifterConfig, intr: Intrinsics) -> Lifter {
        Lifter {
            cfg,
            intr,
            z: [ZFilter::default(); MARKERS],
        }
    }

    pub fn reset(&mut self) {
        self.z = [ZFilter::default(); MARKERS];
    }

    /// The wrist's current depth estimate, if any.
    pub fn wrist_depth(&self) -> Option<f64> {
        self.z[WRIST].since.map(|_| self.z[WRIST].z)
    }

    /// Lift the markers measured this frame; coasting markers have no 3-D point.
    /// `is_marker(u, v)` says whether a pixel is marker-coloured ([`marker_depth`]).
    pub fn lift(
        &mut self,
        frame: &Frame,
        tracks: &[MarkerTrack; MARKERS],
        is_marker: impl Fn(i64, i64) -> bool,
    ) -> [Option<Lifted>; MARKERS] {
        let wrist_z = self.wrist_depth();
        let mut out = [None; MARKERS];
        // The wrist first, so that the others are gated against this frame's wrist depth.
        let order = std::iter::once(WRIST).chain((0..MARKERS).filter(|&j| j != WRIST));
        let mut reference = wrist_z;
        for j in order {
            let f = &mut self.z[j];
            if let Some(s) = f.since.as_mut() {
                *s = s.saturating_add(1);
                f.var += self.cfg.z_q_m2;
            }
            let t = &tracks[j];
            if t.state != MarkerState::Tracked {
                continue;
            }
            let [u, v] = t.pixel;
            let reading = marker_depth(
                frame,
                u,
                v,
                self.cfg.window,
                self.cfg.foreground_m,
                &is_marker,
            )
            .filter(|z| reference.is_none_or(|w| (z - w).abs() <= self.cfg.max_from_wrist_m));
            let z = match reading {
                Some(z) => {
                    let r = (1.6e-3 * z * z).powi(2);
                    if f.since.is_some() {
                        let k = f.var / (f.var + r);
                        f.z += k * (z - f.z);
                        f.var *= 1.0 - k;
                    } else {
                        f.z = z;
                        f.var = r;
                    }
                    f.since = Some(0);
                    (z, DepthSource::Window)
                }
                None => match f.since {
                    Some(s) if s <= self.cfg.max_coast_frames => (f.z, DepthSource::Filter),
                    _ => continue,
                },
            };
            if j == WRIST {
                reference = Some(z.0);
            }
            let p = self.intr.back_project(u, v, z.0);
            if p.iter().all(|c| c.is_finite()) {
                out[j] = Some(Lifted {
                    position_m: p,
                    source: z.1,
                });
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn flat(z_mm: u16) -> Frame {
        Frame {
            index: 0,
            t_s: 0.0,
            width: 64,
            height: 48,
            rgb: vec![0; 64 * 48 * 3],
            depth_mm: vec![z_mm; 64 * 48],
        }
    }

    fn tracked(u: f64, v: f64) -> MarkerTrack {
        MarkerTrack {
            state: MarkerState::Tracked,
            pixel: [u, v],
            var_px2: 1.0,
            measurement: Some(0),
        }
    }

    /// No pixel marker-coloured: the depth comes from the surface under the centre.
    fn no_colour(_: i64, _: i64) -> bool {
        false
    }

    fn intr() -> Intrinsics {
        Intrinsics {
            width: 64,
            height: 48,
            fx: 50.0,
            fy: 50.0,
            cx: 31.5,
            cy: 23.5,
        }
    }

    #[test]
    fn back_projection_inverts_the_projection() {
        let k = Intrinsics::xtion();
        let p = [0.07, -0.03, 0.91];
        let [u, v] = k.project(p);
        let q = k.back_project(u, v, p[2]);
        for i in 0..3 {
            assert!((p[i] - q[i]).abs() < 1e-12);
        }
    }

    #[test]
    fn the_window_keeps_the_foreground_and_takes_its_median() {
        let mut f = flat(2000);
        for (i, d) in [900u16, 905, 910, 0, 0].iter().enumerate() {
            f.depth_mm[10 * 64 + 10 + i] = *d;
        }
        // Only the three foreground readings count, the wall and the holes do not.
        assert_eq!(window_depth(&f, 12.0, 10.0, 5, 0.04), Some(0.905));
        let empty = flat(0);
        assert_eq!(window_depth(&empty, 12.0, 10.0, 5, 0.04), None);
        // A nearer surface reaching into the window (six pixels of a finger 60 mm in front)
        // does not take the marker's depth: the centre's surface does.
        let mut f = flat(900);
        for i in 0..6 {
            f.depth_mm[(8 + i / 3) * 64 + 10 + i % 3] = 840;
        }
        assert_eq!(window_depth(&f, 12.0, 10.0, 5, 0.04), Some(0.9));
        // With a hole at the centre the foreground (the nearest surface) is all there is.
        f.depth_mm[10 * 64 + 12] = 0;
        assert_eq!(window_depth(&f, 12.0, 10.0, 5, 0.04), Some(0.84));
    }

    #[test]
    fn a_hole_is_bridged_by_the_filter_then_dropped_never_nan() {
        let mut lifter = Lifter::new(LifterConfig::default(), intr());
        let mut tracks = [tracked(30.0, 20.0); MARKERS];
        let good = flat(900);
        let out = lifter.lift(&good, &tracks, no_colour);
        assert!(
            out.iter()
                .all(|o| o.is_some_and(|l| l.source == DepthSource::Window))
        );
        let hole = flat(0);
        for k in 0..LifterConfig::default().max_coast_frames {
            let out = lifter.lift(&hole, &tracks, no_colour);
            let l = out[3].expect("bridged");
            assert_eq!(l.source, DepthSource::Filter, "frame {k}");
            assert!((l.position_m[2] - 0.9).abs() < 1e-9);
        }
        assert!(
            lifter
                .lift(&hole, &tracks, no_colour)
                .iter()
                .all(Option::is_none)
        );
        // Out of range readings are zeros in the image too; a background outlier (1.5 m from
        // the wrist) is refused.
        let mut lifter = Lifter::new(LifterConfig::default(), intr());
        lifter.lift(&good, &tracks, no_colour);
        let mut far = flat(900);
        for v in 0..48 {
            for u in 40..64 {
                far.depth_mm[v * 64 + u] = 2400;
            }
        }
        tracks[4] = tracked(50.0, 20.0);
        let out = lifter.lift(&far, &tracks, no_colour);
        assert_eq!(out[4].map(|l| l.source), Some(DepthSource::Filter));
        // A coasting marker has no 3-D point.
        tracks[5].state = MarkerState::Coasting;
        assert!(lifter.lift(&good, &tracks, no_colour)[5].is_none());
    }

    /// A finger lying over the marker (the seeded power grasp's thumb nail at frame 476): the
    /// centre pixel is a depth hole at the finger's edge and the window holds three surfaces;
    /// the marker-coloured pixels give the marker's own, where the centre and nearest-reading
    /// rules take the finger in front.
    #[test]
    fn the_marker_coloured_pixels_give_the_depth_under_a_finger_in_front() {
        let mut f = flat(935);
        // A finger 67 mm in front over the left two columns, another 30 mm in front over the
        // middle one with a hole at the centre; the disc's pixels on the right two columns.
        for dv in -2i64..=2 {
            for du in -2i64..=0 {
                let z = if du <= -1 { 868 } else { 905 };
                f.depth_mm[((20 + dv) * 64 + 30 + du) as usize] = z;
            }
        }
        f.depth_mm[20 * 64 + 30] = 0;
        let disc = |u: i64, _: i64| u >= 31;
        assert_eq!(window_depth(&f, 30.0, 20.0, 5, 0.04), Some(0.868));
        assert_eq!(marker_depth(&f, 30.0, 20.0, 5, 0.04, disc), Some(0.935));
        // Too few marker pixels: the centre rule.
        let speck = |u: i64, v: i64| u == 32 && v == 20;
        assert_eq!(marker_depth(&f, 30.0, 20.0, 5, 0.04, speck), Some(0.868));
        // Through the lifter.
        let mut lifter = Lifter::new(LifterConfig::default(), intr());
        let tracks = [tracked(30.0, 20.0); MARKERS];
        let out = lifter.lift(&f, &tracks, disc);
        assert!(
            out.iter()
                .all(|l| l.is_some_and(|l| (l.position_m[2] - 0.935).abs() < 1e-9))
        );
    }
}
