//! The hand features: the finger lengths (each fingertip marker's distance to its MCP marker),
//! their calibration with the open hand, and the five flexion bits (arm-and-hand paper,
//! Sec. II: "a calibration phase is envisaged at the first frame in order to measure the finger
//! lengths when they are fully extended. Afterwards, a threshold for identifying when a finger
//! is flexed has been defined"; `docs/teleop/lwr.md` section 5.2).
//!
//! Calibration takes the first frame with all eleven markers lifted and every length plausible
//! (fingers 50-110 mm, thumb 40-90 mm); another frame is refused, with the reason, and the next
//! one tried. Each digit's flexion is read from a *flexion length* against its calibrated value:
//! for a long finger its tip-to-MCP length, as the paper says; for the thumb the distance of its
//! tip to the middle finger's MCP marker (its *reach*, [`THUMB_REACH_BASE`]). Only the thumb's
//! IP joint lies between its tip and MCP markers, and with both markers on the dorsal side the
//! IP flexion of a grasp shortens that length by 2-5 % (the thumb's flexion in a grasp is the
//! CMC and MCP opposition, which moves the tip and the MCP marker together), so the paper's
//! length cannot show it; the reach falls to about 0.7 in every grasp and stays at 1.0 while a
//! long finger flexes alone (*assumption*, measured on the rendered task: section 5.2).
//!
//! A digit is flexed when its ratio drops under `tau` (0.8, the thumb 0.85), extended again
//! when it rises over `tau + 0.05` (hysteresis), and a change counts only after it held for
//! three frames (persistence). A digit whose tip or base has no 3-D point this frame, or whose
//! ratio exceeds 1.2 (a wrong association), keeps its bit: missing is never "extended". A
//! missing length coasts at its last value: when a change was pending (the tip crossed the
//! threshold and then turned out of view, as fingernail markers do within a few frames of the
//! flexion), the missing frames go on counting towards the persistence, so the change completes.
//! On the rendered task the nails turn away before the length has crossed the threshold (the
//! PIP and DIP lead the flexion, the tip-to-MCP distance falls last), so a tip out of view for
//! [`FlexConfig::hidden_flex_frames`] frames in a row while its base is seen counts as a
//! flexion too: an extended finger of a hand facing the camera cannot hide its nail
//! (*assumption*).

use serde::{Deserialize, Serialize};

use crate::camera::MARKERS;
use crate::code::{Finger, FlexBits};

/// The flexion thresholds (*assumptions* of the spec: the paper gives no values).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FlexConfig {
    pub tau: f64,
    pub tau_thumb: f64,
    pub hysteresis: f64,
    pub persistence: u32,
    pub finger_mm: [f64; 2],
    pub thumb_mm: [f64; 2],
    /// A length over this many calibrated lengths is not believed.
    pub max_stretch: f64,
    /// A fingertip out of view for this many frames in a row while its MCP is seen counts as
    /// flexed (its nail has turned away from the camera, which an extended finger of a hand
    /// facing the camera cannot do).
    pub hidden_flex_frames: u32,
}

impl Default for FlexConfig {
    fn default() -> Self {
        FlexConfig {
            tau: 0.8,
            tau_thumb: 0.85,
            hysteresis: 0.05,
            persistence: 3,
            finger_mm: [50.0, 110.0],
            thumb_mm: [40.0, 90.0],
            max_stretch: 1.2,
            hidden_flex_frames: 6,
        }
    }
}

/// Errors of a flexion configuration.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FeatureError {
    #[error("flex.{field} = {value}: {why}")]
    Config {
        field: &'static str,
        value: f64,
        why: &'static str,
    },
}

/// A validated configuration.
#[derive(Clone, Debug, PartialEq)]
pub struct ValidFlexConfig(FlexConfig);

impl FlexConfig {
    pub fn validate(self) -> Result<ValidFlexConfig, FeatureError> {
        let bad = |field, value: f64, why| Err(FeatureError::Config { field, value, why });
        for (field, v) in [("tau", self.tau), ("tau_thumb", self.tau_thumb)] {
            if !(v > 0.0 && v < 1.0) {
                return bad(field, v, "must be in (0, 1)");
            }
        }
        if !(self.hysteresis >= 0.0 && self.tau.max(self.tau_thumb) + self.hysteresis < 1.0) {
            return bad(
                "hysteresis",
                self.hysteresis,
                "tau + hysteresis must stay under 1",
            );
        }
        if self.persistence == 0 || self.persistence > 300 {
            return bad(
                "persistence",
                f64::from(self.persistence),
                "must be in 1..=300 frames",
            );
        }
        for (field, [lo, hi]) in [("finger_mm", self.finger_mm), ("thumb_mm", self.thumb_mm)] {
            if !(lo > 0.0 && lo < hi && hi.is_finite()) {
                return bad(field, lo, "must be an increasing positive range");
            }
        }
        if self.hidden_flex_frames == 0 || self.hidden_flex_frames > 300 {
            return bad(
                "hidden_flex_frames",
                f64::from(self.hidden_flex_frames),
                "must be in 1..=300 frames",
            );
        }
        if !(self.max_stretch > 1.0 && self.max_stretch.is_finite()) {
            return bad("max_stretch", self.max_stretch, "must be over 1");
        }
        Ok(ValidFlexConfig(self))
    }
}

/// Why a frame could not calibrate.
#[derive(Debug, Clone, PartialEq, thiserror::Error, Serialize, Deserialize)]
pub enum CalibrationRefused {
    #[error("marker {0} has no 3-D point")]
    Missing(usize),
    #[error("the {finger:?} is {mm:.1} mm long, outside {lo}-{hi} mm")]
    Length {
        finger: Finger,
        mm: f64,
        lo: f64,
        hi: f64,
    },
}

/// The open hand's lengths, metres, thumb first: the tip-to-MCP lengths (checked against the
/// plausible ranges) and the flexion lengths the bits are read from.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Calibration {
    pub extended_m: [f64; 5],
    pub flexion_m: [f64; 5],
}

/// The marker the thumb's flexion length is measured to: the middle finger's MCP, which the
/// thumb's tip approaches in every grasp (it lies over the middle phalanges in a fist).
pub const THUMB_REACH_BASE: usize = 3;

/// The marker each digit's flexion length is measured from its tip to: the thumb's
/// [`THUMB_REACH_BASE`], a long finger's own MCP.
pub fn flexion_base(finger: usize) -> usize {
    if finger == 0 {
        THUMB_REACH_BASE
    } else {
        1 + finger
    }
}

fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// The finger lengths of one frame (tip to MCP, metres), where both points exist.
pub fn lengths(points: &[Option<[f64; 3]>; MARKERS]) -> [Option<f64>; 5] {
    std::array::from_fn(|f| Some(distance(points[1 + f]?, points[6 + f]?)))
}

/// The flexion lengths of one frame (tip to [`flexion_base`], metres), where both points exist.
pub fn flexion_lengths(points: &[Option<[f64; 3]>; MARKERS]) -> [Option<f64>; 5] {
    std::array::from_fn(|f| Some(distance(points[flexion_base(f)]?, points[6 + f]?)))
}

/// The features: calibration, then flexion bits with hysteresis and persistence.
#[derive(Clone, Debug)]
pub struct FlexFeatures {
    cfg: FlexConfig,
    calibration: Option<Calibration>,
    bits: [bool; 5],
    /// A candidate change and for how many frames it held.
    pending: [(bool, u32); 5],
    /// Frames each tip has been out of view while its MCP was seen.
    hidden: [u32; 5],
}

impl FlexFeatures {
    pub fn new(cfg: ValidFlexConfig) -> FlexFeatures {
        FlexFeatures {
            cfg: cfg.0,
            calibration: None,
            bits: [false; 5],
            pending: [(false, 0); 5],
            hidden: [0; 5],
        }
    }

    pub fn calibration(&self) -> Option<&Calibration> {
        self.calibration.as_ref()
    }

    /// Calibrate on this frame if it is a good open hand; the refusal says why not.
    pub fn calibrate(
        &mut self,
        points: &[Option<[f64; 3]>; MARKERS],
    ) -> Result<Calibration, CalibrationRefused> {
        if let Some(m) = points.iter().position(Option::is_none) {
            return Err(CalibrationRefused::Missing(m));
        }
        let l = lengths(points);
        let mut ext = [0.0; 5];
        for f in Finger::ALL {
            let mm = l[f.index()].map_or(0.0, |x| x * 1000.0);
            let [lo, hi] = if f == Finger::Thumb {
                self.cfg.thumb_mm
            } else {
                self.cfg.finger_mm
            };
            if !(lo..=hi).contains(&mm) {
                return Err(CalibrationRefused::Length {
                    finger: f,
                    mm,
                    lo,
                    hi,
                });
            }
            ext[f.index()] = mm / 1000.0;
        }
        let flex = flexion_lengths(points);
        let c = Calibration {
            extended_m: ext,
            flexion_m: flex.map(|x| x.unwrap_or(0.0)),
        };
        self.calibration = Some(c);
        self.bits = [false; 5];
        self.pending = [(false, 0); 5];
        self.hidden = [0; 5];
        Ok(c)
    }

    /// This frame's bits (`None` before calibration).
    #[allow(clippy::needless_range_loop)] // lengths, calibration, bits and pending, per finger
    pub fn update(&mut self, points: &[Option<[f64; 3]>; MARKERS]) -> Option<FlexBits> {
        let cal = self.calibration?;
        let l = flexion_lengths(points);
        for f in 0..5 {
            self.hidden[f] = if points[6 + f].is_none() && points[flexion_base(f)].is_some() {
                self.hidden[f].saturating_add(1)
            } else {
                0
            };
            let want = match l[f].map(|len| len / cal.flexion_m[f]) {
                Some(ratio) if ratio <= self.cfg.max_stretch => {
                    let tau = if f == 0 {
                        self.cfg.tau_thumb
                    } else {
                        self.cfg.tau
                    };
                    if self.bits[f] {
                        ratio <= tau + self.cfg.hysteresis
                    } else {
                        ratio < tau
                    }
                }
                // Not believed: the bit and a pending change stay as they are.
                Some(_) => continue,
                // Missing: the length coasts at its last value, so a change that was pending
                // (the tip crossed the threshold, then turned away) goes on counting.
                None if self.pending[f].1 > 0 => self.pending[f].0,
                None if self.hidden[f] >= self.cfg.hidden_flex_frames => true,
                None => continue,
            };
            if want == self.bits[f] {
                self.pending[f] = (want, 0);
                continue;
            }
            let n = if self.pending[f].0 == want {
                self.pending[f].1 + 1
            } else {
                1
            };
            self.pending[f] = (want, n);
            if n >= self.cfg.persistence {
                self.bits[f] = want;
                self.pending[f] = (want, 0);
            }
        }
        Some(FlexBits::from_flags(self.bits))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An open hand with the given finger lengths (mm), fingers along +y from their MCPs.
    fn hand(len_mm: [f64; 5]) -> [Option<[f64; 3]>; MARKERS] {
        let mut p = [Some([0.0, 0.0, 0.9]); MARKERS];
        for f in 0..5 {
            let x = 0.02 * f as f64;
            p[1 + f] = Some([x, 0.08, 0.9]);
            p[6 + f] = Some([x, 0.08 + len_mm[f] / 1000.0, 0.9]);
        }
        p
    }

    fn features() -> FlexFeatures {
        FlexFeatures::new(FlexConfig::default().validate().unwrap())
    }

    const OPEN: [f64; 5] = [60.0, 90.0, 95.0, 90.0, 72.0];

    #[test]
    fn a_bad_calibration_frame_is_refused_and_the_next_good_one_taken() {
        let mut f = features();
        let mut missing = hand(OPEN);
        missing[8] = None;
        assert_eq!(f.calibrate(&missing), Err(CalibrationRefused::Missing(8)));
        let short = hand([60.0, 30.0, 95.0, 90.0, 72.0]);
        assert!(matches!(
            f.calibrate(&short),
            Err(CalibrationRefused::Length {
                finger: Finger::Index,
                ..
            })
        ));
        assert!(
            f.update(&hand(OPEN)).is_none(),
            "no bits before calibration"
        );
        assert!(f.calibrate(&hand(OPEN)).is_ok());
        assert_eq!(f.update(&hand(OPEN)), Some(FlexBits::OPEN));
    }

    #[test]
    fn bits_need_the_threshold_and_three_frames_and_release_with_hysteresis() {
        let mut f = features();
        f.calibrate(&hand(OPEN)).unwrap();
        let mut index = OPEN;
        index[1] = 0.75 * OPEN[1];
        let bent = hand(index);
        assert_eq!(f.update(&bent).unwrap().code(), "00000");
        assert_eq!(f.update(&bent).unwrap().code(), "00000");
        assert_eq!(f.update(&bent).unwrap().code(), "01000");
        // 0.83 is over the threshold but inside the hysteresis band: still flexed.
        index[1] = 0.83 * OPEN[1];
        for _ in 0..5 {
            assert_eq!(f.update(&hand(index)).unwrap().code(), "01000");
        }
        // A one-frame blip back to open does not clear it.
        assert_eq!(f.update(&hand(OPEN)).unwrap().code(), "01000");
        assert_eq!(f.update(&bent).unwrap().code(), "01000");
        for _ in 0..2 {
            assert_eq!(f.update(&hand(OPEN)).unwrap().code(), "01000");
        }
        assert_eq!(f.update(&hand(OPEN)).unwrap().code(), "00000");
    }

    #[test]
    fn an_occluded_tip_keeps_its_bit_never_missing_means_extended() {
        let mut f = features();
        f.calibrate(&hand(OPEN)).unwrap();
        let fist = hand(OPEN.map(|l| 0.5 * l));
        for _ in 0..3 {
            f.update(&fist);
        }
        let mut gone = fist;
        for g in gone.iter_mut().skip(6) {
            *g = None;
        }
        for _ in 0..30 {
            assert_eq!(f.update(&gone).unwrap().code(), "11111");
        }
        // A wrong association stretching a finger past 1.2 L_ext is not believed either.
        let mut stretched = fist;
        stretched[7] = Some([0.02, 0.08 + 0.2, 0.9]);
        for _ in 0..5 {
            assert_eq!(f.update(&stretched).unwrap().code(), "11111");
        }
    }

    #[test]
    fn a_tip_that_turns_away_right_after_the_threshold_still_completes_the_flexion() {
        let mut f = features();
        f.calibrate(&hand(OPEN)).unwrap();
        let mut index = OPEN;
        index[1] = 0.7 * OPEN[1];
        assert_eq!(f.update(&hand(index)).unwrap().code(), "00000");
        let mut gone = hand(index);
        gone[7] = None;
        assert_eq!(f.update(&gone).unwrap().code(), "00000");
        assert_eq!(f.update(&gone).unwrap().code(), "01000");
        for _ in 0..30 {
            assert_eq!(f.update(&gone).unwrap().code(), "01000");
        }
        // An open finger whose tip drops out for a few frames with nothing pending keeps
        // "extended"; a nail hidden for six frames with its MCP in view is a flexion.
        let mut middle = hand(index);
        middle[8] = None;
        for _ in 0..5 {
            assert_eq!(f.update(&middle).unwrap().code(), "01000");
        }
        assert_eq!(f.update(&hand(index)).unwrap().code(), "01000");
        for _ in 0..7 {
            f.update(&middle);
        }
        assert_eq!(f.update(&middle).unwrap().code(), "01100");
        let mut both_gone = middle;
        both_gone[3] = None;
        assert_eq!(f.update(&both_gone).unwrap().code(), "01100");
        for _ in 0..3 {
            f.update(&hand(index));
        }
        assert_eq!(f.update(&hand(index)).unwrap().code(), "01000");
        // And the release coasts the same way.
        assert_eq!(f.update(&hand(OPEN)).unwrap().code(), "01000");
        let mut away = hand(OPEN);
        away[7] = None;
        assert_eq!(f.update(&away).unwrap().code(), "01000");
        assert_eq!(f.update(&away).unwrap().code(), "00000");
    }

    /// The reference markers of the rendered task (the truth-marker source) through the
    /// features: the quadrant code shows the index alone, every grasp its own code (the thumb's
    /// reach falls under its threshold, its tip-to-MCP length would not), the release opens.
    #[test]
    fn the_reference_markers_give_each_scenarios_codes() {
        use crate::scene::{Scenario, Scene, SceneConfig};
        for scenario in Scenario::ALL {
            let scene = Scene::new(SceneConfig {
                scenario,
                clutter: 0,
                seed: 4,
                profile: inhand_teleop::operator::Profile::builtin("adult_m").unwrap(),
            })
            .unwrap();
            let mut f = features();
            let mut codes = Vec::new();
            for k in 0..scene.frames() {
                let (_, markers) = scene.reference(2 * k);
                let points = markers.map(Some);
                if k == 0 {
                    f.calibrate(&points).unwrap();
                }
                codes.push(f.update(&points).unwrap().code());
            }
            let at = |t_s: f64| codes[(t_s * crate::scene::FPS) as usize].as_str();
            let grasp = match scenario {
                Scenario::Power => "11111",
                Scenario::Pinch => "11000",
                Scenario::Tripod => "11100",
            };
            assert_eq!(at(2.0), "00000", "{scenario:?}");
            assert_eq!(at(5.0), "01000", "{scenario:?}");
            assert_eq!(at(8.0), "00000", "{scenario:?}");
            for t in [17.0, 18.0, 19.5] {
                assert_eq!(at(t), grasp, "{scenario:?} at {t} s");
            }
            assert_eq!(codes.last().unwrap(), "00000", "{scenario:?}");
            // The thumb's bit is never set outside the grasp (15-20.6 s plus the onsets).
            let outside = codes
                .iter()
                .enumerate()
                .filter(|(k, _)| !(450..=630).contains(k))
                .filter(|(_, c)| c.starts_with('1'))
                .count();
            assert_eq!(outside, 0, "{scenario:?}");
            // The paper's own length for the thumb hardly moves: it never crosses 0.85.
            let (_, open) = scene.reference(0);
            let (_, held) = scene.reference(2 * 540);
            let l = |m: [[f64; 3]; MARKERS]| lengths(&m.map(Some))[0].unwrap();
            assert!(l(held) / l(open) > 0.9, "{scenario:?}");
        }
    }

    #[test]
    fn bad_configs_are_refused() {
        assert!(
            FlexConfig {
                tau: 1.2,
                ..FlexConfig::default()
            }
            .validate()
            .is_err()
        );
        assert!(
            FlexConfig {
                hysteresis: 0.3,
                ..FlexConfig::default()
            }
            .validate()
            .is_err()
        );
        assert!(
            FlexConfig {
                persistence: 0,
                ..FlexConfig::default()
            }
            .validate()
            .is_err()
        );
    }
}
