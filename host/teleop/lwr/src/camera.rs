//! The camera PC's side of the pipeline, frame by frame: detection, tracking, 3-D lifting and
//! the flexion features (arm-and-hand paper, Sec. II; `docs/teleop/lwr.md` sections 2-5). Also
//! the values every stage shares: the RGB-D frame, the intrinsics and the eleven markers.

use serde::{Deserialize, Serialize};

use crate::code::{Finger, FlexBits};
use crate::detect::{Blob, ColourModel, Detector, DetectorConfig, Roi};
use crate::features::{Calibration, CalibrationRefused, FlexConfig, FlexFeatures};
use crate::lift::{Lifter, LifterConfig, window_depth};
use crate::track::{MarkerState, Tracker, TrackerConfig, label_open_hand};

/// The eleven markers: the wrist, the five MCP knuckles, the five fingertips.
pub const MARKERS: usize = 11;
/// The wrist marker's index.
pub const WRIST: usize = 0;

/// The index of finger `f`'s MCP marker (1..=5).
pub fn mcp(f: Finger) -> usize {
    1 + f.index()
}

/// The index of finger `f`'s tip marker (6..=10).
pub fn tip(f: Finger) -> usize {
    6 + f.index()
}

/// Whether marker `m` is a fingertip.
pub fn is_tip(m: usize) -> bool {
    (6..MARKERS).contains(&m)
}

/// The markers' names, in index order (as in `gt_markers_60hz.csv`).
pub const MARKER_NAMES: [&str; MARKERS] = [
    "wrist",
    "thumb_mcp",
    "index_mcp",
    "middle_mcp",
    "ring_mcp",
    "little_mcp",
    "thumb_tip",
    "index_tip",
    "middle_tip",
    "ring_tip",
    "little_tip",
];

/// A pinhole colour camera with the depth registered to it (OpenCV's pixel convention: pixel
/// `(u, v)` is centred at `(u, v)`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    pub width: u32,
    pub height: u32,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
}

impl Intrinsics {
    /// The Xtion PRO LIVE's colour camera at 640x480 with the ROS default PrimeSense
    /// intrinsics (fx = fy = 525, cx = 319.5, cy = 239.5): *assumption*, the paper gives none.
    pub fn xtion() -> Intrinsics {
        Intrinsics {
            width: 640,
            height: 480,
            fx: 525.0,
            fy: 525.0,
            cx: 319.5,
            cy: 239.5,
        }
    }

    /// Pixel of a camera-frame point (z > 0).
    pub fn project(&self, p: [f64; 3]) -> [f64; 2] {
        [
            self.cx + self.fx * p[0] / p[2],
            self.cy + self.fy * p[1] / p[2],
        ]
    }

    /// The ray through pixel `(u, v)` with z = 1.
    pub fn ray(&self, u: f64, v: f64) -> nalgebra::Vector3<f64> {
        nalgebra::Vector3::new((u - self.cx) / self.fx, (v - self.cy) / self.fy, 1.0)
    }

    /// The paper's lifting `P = Z K^-1 [u v 1]^T`.
    pub fn back_project(&self, u: f64, v: f64, z: f64) -> [f64; 3] {
        (self.ray(u, v) * z).into()
    }
}

/// One RGB-D frame: RGB8 rows and registered depth in millimetres (0 = no reading).
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    pub index: u32,
    pub t_s: f64,
    pub width: u32,
    pub height: u32,
    pub rgb: Vec<u8>,
    pub depth_mm: Vec<u16>,
}

impl Frame {
    /// The depth at pixel `(u, v)`, millimetres (0 outside the image).
    pub fn depth_at(&self, u: i64, v: i64) -> u16 {
        if u < 0 || v < 0 || u >= i64::from(self.width) || v >= i64::from(self.height) {
            return 0;
        }
        self.depth_mm[v as usize * self.width as usize + u as usize]
    }
}

/// Errors of the camera side.
#[derive(Debug, thiserror::Error)]
pub enum CameraError {
    #[error(transparent)]
    Detect(#[from] crate::detect::DetectError),
    #[error(transparent)]
    Track(#[from] crate::track::TrackError),
    #[error(transparent)]
    Features(#[from] crate::features::FeatureError),
    #[error("frame {index}: {got} depth pixels for {width}x{height}")]
    DepthSize {
        index: u32,
        width: u32,
        height: u32,
        got: usize,
    },
}

/// Everything the camera side is configured with.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CameraConfig {
    pub detector: DetectorConfig,
    pub tracker: TrackerConfig,
    pub lifter: LifterConfig,
    pub flex: FlexConfig,
}

/// Where the camera side stands.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CameraStatus {
    /// Looking for an open hand to label.
    Searching,
    /// Labelled; waiting for a frame good enough to calibrate the finger lengths.
    Labelled,
    /// Tracking with calibrated finger lengths.
    Calibrated,
    /// Most markers lost for half a second: the tracks were dropped; the hand is looked for
    /// again (the robot holds).
    HandLost,
}

/// One marker's estimate.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MarkerEstimate {
    pub state: MarkerState,
    /// Image position (the best hypothesis's filtered mean).
    pub pixel: [f64; 2],
    /// Camera-frame position, metres, when measured this frame with a depth.
    pub position_m: Option<[f64; 3]>,
}

/// The camera side's output for one frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CameraFrameOut {
    pub index: u32,
    pub t_s: f64,
    pub status: CameraStatus,
    pub markers: [MarkerEstimate; MARKERS],
    /// The flexion bits, once calibrated.
    pub flex: Option<FlexBits>,
    /// The wrist marker, camera frame, metres, when seen this frame.
    pub wrist_m: Option<[f32; 3]>,
    pub blobs: usize,
    /// Why this frame did not calibrate (while `Labelled`).
    pub refused: Option<CalibrationRefused>,
}

/// Once tracking, the detector looks only at the box of the predicted hand (the markers and
/// each finger's reach) grown by this many pixels (the spec's "predicted hand hull + 40 px";
/// at the hand speeds of the task a marker moves under 8 px a frame).
pub const ROI_MARGIN_PX: f64 = 40.0;

/// Frames (half a second) with at most two markers tracked before the hand counts as lost.
pub const HAND_LOST_FRAMES: u32 = 15;
/// Refused calibration frames after which the labelling is distrusted and redone.
pub const RELABEL_AFTER: u32 = 30;

/// The camera PC's per-frame pipeline: detect, track, lift, features.
#[derive(Clone, Debug)]
pub struct CameraSide {
    intr: Intrinsics,
    detector: Detector,
    tracker: Tracker,
    lifter: Lifter,
    lifter_cfg: LifterConfig,
    features: FlexFeatures,
    refusals: u32,
    sparse_frames: u32,
}

impl CameraSide {
    pub fn new(cfg: CameraConfig, intr: Intrinsics) -> Result<CameraSide, CameraError> {
        Ok(CameraSide {
            intr,
            detector: Detector::new(cfg.detector, ColourModel::prior())?,
            tracker: Tracker::new(cfg.tracker.validate()?),
            lifter: Lifter::new(cfg.lifter.clone(), intr),
            lifter_cfg: cfg.lifter,
            features: FlexFeatures::new(cfg.flex.validate()?),
            refusals: 0,
            sparse_frames: 0,
        })
    }

    pub fn calibration(&self) -> Option<&Calibration> {
        self.features.calibration()
    }

    /// The blobs at hand depth, lifted, for the labelling: each marker's pixel and 3-D point.
    fn label(&self, frame: &Frame, blobs: &[Blob]) -> Option<[([f64; 2], [f64; 3]); MARKERS]> {
        let cfg = &self.lifter_cfg;
        let near: Vec<(&Blob, [f64; 3])> = blobs
            .iter()
            .filter_map(|b| {
                let z = window_depth(frame, b.u, b.v, cfg.window, cfg.foreground_m)?;
                (0.5..=1.6)
                    .contains(&z)
                    .then(|| (b, self.intr.back_project(b.u, b.v, z)))
            })
            .collect();
        let points: Vec<[f64; 3]> = near.iter().map(|n| n.1).collect();
        let ids = label_open_hand(&points).ok()?;
        Some(ids.map(|i| ([near[i].0.u, near[i].0.v], near[i].1)))
    }

    /// One frame in, the markers and flexion bits out.
    pub fn process(&mut self, frame: &Frame) -> Result<CameraFrameOut, CameraError> {
        if frame.depth_mm.len() != frame.width as usize * frame.height as usize {
            return Err(CameraError::DepthSize {
                index: frame.index,
                width: frame.width,
                height: frame.height,
                got: frame.depth_mm.len(),
            });
        }
        let window = Roi::around(
            &self.tracker.hand_points(),
            ROI_MARGIN_PX,
            frame.width,
            frame.height,
        )
        .unwrap_or(Roi::full(frame));
        let blobs = self.detector.detect_in(frame, window)?;
        let mut lost_now = false;
        if !self.tracker.is_initialised()
            && let Some(labelled) = self.label(frame, &blobs)
        {
            self.tracker.initialise(labelled.map(|l| l.0));
            self.tracker
                .set_reach_from_3d(&labelled.map(|l| l.1), self.intr.fx);
            self.lifter.reset();
        }
        let tracks = self.tracker.step(&blobs);
        let detector = &self.detector;
        let lifted = self.lifter.lift(frame, &tracks, |u, v| {
            detector.is_marker_colour(frame, u, v)
        });
        let points = lifted.map(|l| l.map(|l| l.position_m));
        let mut refused = None;
        if self.tracker.is_initialised() {
            let tracked = tracks
                .iter()
                .filter(|t| t.state == MarkerState::Tracked)
                .count();
            self.sparse_frames = if tracked <= 2 {
                self.sparse_frames + 1
            } else {
                0
            };
            if self.sparse_frames >= HAND_LOST_FRAMES {
                self.tracker.reset();
                self.sparse_frames = 0;
                lost_now = true;
            } else if self.features.calibration().is_none() {
                match self.features.calibrate(&points) {
                    Ok(_) => self.refusals = 0,
                    Err(e) => {
                        refused = Some(e);
                        self.refusals += 1;
                        if self.refusals >= RELABEL_AFTER {
                            self.tracker.reset();
                            self.refusals = 0;
                        }
                    }
                }
            }
        }
        let flex = self.features.update(&points);
        let status = if lost_now {
            CameraStatus::HandLost
        } else if !self.tracker.is_initialised() {
            if self.features.calibration().is_some() {
                CameraStatus::HandLost
            } else {
                CameraStatus::Searching
            }
        } else if self.features.calibration().is_some() {
            CameraStatus::Calibrated
        } else {
            CameraStatus::Labelled
        };
        let markers = std::array::from_fn(|j| MarkerEstimate {
            state: tracks[j].state,
            pixel: tracks[j].pixel,
            position_m: points[j],
        });
        Ok(CameraFrameOut {
            index: frame.index,
            t_s: frame.t_s,
            status,
            markers,
            flex,
            wrist_m: points[WRIST].map(|p| p.map(|c| c as f32)),
            blobs: blobs.len(),
            refused,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{Scenario, Scene, SceneConfig};

    fn scene() -> Scene {
        Scene::new(SceneConfig {
            scenario: Scenario::Power,
            clutter: 5,
            seed: 4,
            profile: inhand_teleop::operator::Profile::builtin("adult_m").unwrap(),
        })
        .unwrap()
    }

    #[test]
    fn the_first_open_hand_frame_labels_and_calibrates_within_millimetres() {
        let s = scene();
        let mut side = CameraSide::new(CameraConfig::default(), *s.intrinsics()).unwrap();
        let (frame, visible) = s.frame(0);
        let out = side.process(&frame).unwrap();
        assert_eq!(out.status, CameraStatus::Calibrated, "{:?}", out.refused);
        assert_eq!(out.flex, Some(FlexBits::OPEN));
        let truth = s.truth(frame.t_s);
        for m in 0..MARKERS {
            assert!(visible[m]);
            let p = out.markers[m].position_m.expect("lifted");
            let c = truth.markers[m].centre;
            let e = ((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) + (p[2] - c[2]).powi(2)).sqrt();
            assert!(e < 0.005, "{} off by {e} m", MARKER_NAMES[m]);
        }
        assert!(out.wrist_m.is_some());
    }

    #[test]
    fn the_hand_leaving_the_view_drops_the_tracks_then_it_is_found_again() {
        let s = scene();
        let mut side = CameraSide::new(CameraConfig::default(), *s.intrinsics()).unwrap();
        let (open, _) = s.frame(0);
        side.process(&open).unwrap();
        // The hand leaves: a frame of wall only (no blue, no near depth).
        let mut empty = open.clone();
        empty.rgb.iter_mut().for_each(|c| *c = 120);
        empty.depth_mm.iter_mut().for_each(|d| *d = 2000);
        let mut statuses = Vec::new();
        for _ in 0..HAND_LOST_FRAMES + 2 {
            let out = side.process(&empty).unwrap();
            assert!(out.wrist_m.is_none());
            assert_eq!(
                out.flex,
                Some(FlexBits::OPEN),
                "bits are kept, never invented"
            );
            statuses.push(out.status);
        }
        assert!(statuses.contains(&CameraStatus::HandLost));
        assert_eq!(statuses.last(), Some(&CameraStatus::HandLost));
        let back = side.process(&open).unwrap();
        assert_eq!(back.status, CameraStatus::Calibrated);
        assert!(back.markers.iter().all(|m| m.state == MarkerState::Tracked));
    }

    /// The power grasp during the hold, where the fingernail markers have turned out of view
    /// before their lengths crossed the threshold: the four long fingers' flexions complete and
    /// hold (the thumb's bit is not asserted: its tip's association in the fist is not reliable
    /// yet, `docs/teleop/lwr.md` section 8).
    #[test]
    fn the_long_fingers_hold_their_flexion_while_their_tips_are_out_of_view() {
        use crate::scene::true_flex;
        let s = scene();
        let mut side = CameraSide::new(CameraConfig::default(), *s.intrinsics()).unwrap();
        let mut hidden_tips = 0;
        for k in 0..560 {
            let (frame, visible) = s.frame(k);
            let out = side.process(&frame).unwrap();
            if k >= 530 {
                let want = true_flex(&s.script().joints(frame.t_s)).flags();
                let got = out.flex.expect("calibrated").flags();
                assert_eq!(got[1..], want[1..], "frame {k}");
                assert!(want[1..].iter().all(|&b| b));
                hidden_tips += (7..MARKERS).filter(|&m| !visible[m]).count();
            }
        }
        assert!(hidden_tips > 0, "the tips were never out of view");
    }

    /// After the release the nails come back into view while the hand has turned at the wrist;
    /// each must be re-acquired by its own finger, so the code is back to all extended
    /// (`docs/teleop/lwr.md` section 8.1), in each grasp.
    #[test]
    fn after_the_release_every_returning_nail_is_its_own_fingers_and_the_code_is_open() {
        for scenario in [Scenario::Power, Scenario::Pinch, Scenario::Tripod] {
            let s = Scene::new(SceneConfig {
                scenario,
                clutter: 5,
                seed: 1,
                profile: inhand_teleop::operator::Profile::builtin("adult_m").unwrap(),
            })
            .unwrap();
            let mut side = CameraSide::new(CameraConfig::default(), *s.intrinsics()).unwrap();
            let mut out = None;
            for k in 0..=660 {
                out = Some(side.process(&s.frame(k).0).unwrap());
            }
            let out = out.expect("frames ran");
            assert_eq!(
                out.flex.map(|f| f.code()),
                Some(FlexBits::OPEN.code()),
                "{} at frame 660",
                scenario.name()
            );
            let (frame, visible) = s.frame(660);
            let truth = s.truth(frame.t_s);
            for m in 7..MARKERS {
                if visible[m] {
                    let want = s.intrinsics().project(truth.markers[m].centre);
                    let got = out.markers[m].pixel;
                    let e = (got[0] - want[0]).hypot(got[1] - want[1]);
                    assert!(
                        e < 3.0,
                        "{} {} {e} px off",
                        scenario.name(),
                        MARKER_NAMES[m]
                    );
                }
            }
        }
    }

    /// The first `frames` frames of a seeded scenario through the camera side, scored.
    fn scored_run(scenario: Scenario, seed: u64, frames: u32) -> crate::eval::Evaluation {
        let s = Scene::new(SceneConfig {
            scenario,
            clutter: 5,
            seed,
            profile: inhand_teleop::operator::Profile::builtin("adult_m").unwrap(),
        })
        .unwrap();
        let scored = crate::eval::run_scene(&s, &CameraConfig::default(), frames).unwrap();
        crate::eval::evaluate(&scored, s.intrinsics())
    }

    /// The frames of power seed 1 that switched identities or spiked (`docs/teleop/lwr.md`
    /// section 8.1, *Traced*): in the grasp (frames 461-471) the little and ring nails reached
    /// past the image reach and were taken one finger over (4 identity switches), and at
    /// frames 476-479 the thumb nail's window lay on the finger in front (68-73 mm). Now: no
    /// identity switch and no 3-D error of 10 mm or more through frame 600 (the release's
    /// frames 610-617 still hand the little's nail to the ring for four frames).
    #[test]
    fn power_seed_1_keeps_every_identity_through_the_grasp_without_a_depth_spike() {
        let e = scored_run(Scenario::Power, 1, 601);
        assert!(e.switches.is_empty(), "{:?}", e.switches);
        let worst = e
            .errors
            .iter()
            .enumerate()
            .flat_map(|(k, r)| {
                r.iter()
                    .enumerate()
                    .filter_map(move |(m, x)| x.map(|x| (x, k, m)))
            })
            .max_by(|a, b| a.0.total_cmp(&b.0))
            .unwrap();
        assert!(
            worst.0 < 10.0,
            "{} mm at frame {} ({})",
            worst.0,
            worst.1,
            MARKER_NAMES[worst.2]
        );
    }

    #[test]
    fn a_frame_of_the_wrong_size_is_an_error_not_a_panic() {
        let s = scene();
        let mut side = CameraSide::new(CameraConfig::default(), *s.intrinsics()).unwrap();
        let (mut f, _) = s.frame(0);
        f.depth_mm.truncate(10);
        assert!(matches!(
            side.process(&f),
            Err(CameraError::DepthSize { .. })
        ));
        f.rgb.truncate(10);
        assert!(side.process(&f).is_err());
    }
}
