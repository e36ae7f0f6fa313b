//! Polar features of the six points for the grasp classifier (high-speed hand paper, Sec. 3.2.1,
//! Eqs. 6-9; `docs/teleop/highspeed.md` section 5.1).
//!
//! In a calibration frame with the fingers extended the hand size `r0` is the distance from the
//! palm centre to the middle fingertip (Eq. 6). In every later frame each fingertip's distance
//! from the palm is divided by `r0` (Eq. 8) and its direction is measured from the middle
//! finger's (Eqs. 7 and 9). The paper writes `arctan(dy / dx)`; `atan2` is used so that no
//! quadrant is lost, and every angle is wrapped into (-pi, pi]. The paper's sign convention
//! (thumb side positive, little-finger side negative) is fixed once at calibration: when the
//! thumb's angle is negative in the calibration frame (the other hand, or a mirrored image) every
//! angle is negated from then on. A hand that was never calibrated gives an error, never a
//! division by zero.

use std::f64::consts::PI;

use thiserror::Error;

use crate::points::{HandPoints, Site};

/// The number of features.
pub const FEATURES: usize = 10;

/// The feature names in vector order: the five distances, then the five angles, each in the
/// paper's listing order (index, middle, ring, pinky, thumb).
pub const FEATURE_NAMES: [&str; FEATURES] = [
    "r_index",
    "r_middle",
    "r_ring",
    "r_pinky",
    "r_thumb",
    "theta_index",
    "theta_middle",
    "theta_ring",
    "theta_pinky",
    "theta_thumb",
];

/// The fingertips in feature order.
pub const FEATURE_SITES: [Site; 5] = [
    Site::Index,
    Site::Middle,
    Site::Ring,
    Site::Pinky,
    Site::Thumb,
];

/// The smallest hand size accepted at calibration, pixels (a palm-to-middle-tip distance below
/// it is no hand at the paper's 0.7 mm per pixel: 14 mm).
pub const MIN_R0_PX: f32 = 20.0;

/// One feature vector, in [`FEATURE_NAMES`] order.
pub type Features = [f32; FEATURES];

#[derive(Debug, Error, Clone, PartialEq)]
pub enum FeatureError {
    #[error("the hand size r0 is not calibrated: calibrate on an open-hand frame first")]
    Uncalibrated,
    #[error("{site} point ({x}, {y}) is not finite")]
    NotFinite { site: &'static str, x: f32, y: f32 },
    #[error("calibration hand size r0 = {r0} px is below {MIN_R0_PX} px")]
    HandTooSmall { r0: f32 },
    #[error("the {site} tip coincides with the palm centre: its direction is undefined")]
    AtPalm { site: &'static str },
}

/// Wraps an angle into (-pi, pi].
pub fn wrap_pi(a: f64) -> f64 {
    let w = a.rem_euclid(2.0 * PI);
    if w > PI { w - 2.0 * PI } else { w }
}

/// The hand size and the handedness sign of one operator, from an open-hand frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Calibration {
    r0: f64,
    sign: f64,
}

fn check_finite(points: &HandPoints) -> Result<(), FeatureError> {
    for site in Site::ALL {
        let p = points.get(site);
        if !p.is_finite() {
            return Err(FeatureError::NotFinite {
                site: site.name(),
                x: p.x,
                y: p.y,
            });
        }
    }
    Ok(())
}

/// The direction of `site` seen from the palm, radians (atan2 in image axes).
fn direction(points: &HandPoints, site: Site) -> Result<f64, FeatureError> {
    let p = points.get(site);
    let c = points.get(Site::Palm);
    let (dx, dy) = (
        f64::from(p.x) - f64::from(c.x),
        f64::from(p.y) - f64::from(c.y),
    );
    if dx == 0.0 && dy == 0.0 {
        return Err(FeatureError::AtPalm { site: site.name() });
    }
    Ok(dy.atan2(dx))
}

fn distance(points: &HandPoints, site: Site) -> f64 {
    let p = points.get(site);
    let c = points.get(Site::Palm);
    (f64::from(p.x) - f64::from(c.x)).hypot(f64::from(p.y) - f64::from(c.y))
}

impl Calibration {
    /// Calibrates on a frame with the fingers extended: `r0` (Eq. 6) and the sign that makes
    /// the thumb's angle positive. Refuses non-finite points and a hand smaller than
    /// [`MIN_R0_PX`].
    pub fn from_open_hand(points: &HandPoints) -> Result<Self, FeatureError> {
        check_finite(points)?;
        let r0 = distance(points, Site::Middle);
        if r0 < f64::from(MIN_R0_PX) {
            return Err(FeatureError::HandTooSmall { r0: r0 as f32 });
        }
        let theta_m = direction(points, Site::Middle)?;
        let thumb = wrap_pi(direction(points, Site::Thumb)? - theta_m);
        let sign = if thumb < 0.0 { -1.0 } else { 1.0 };
        Ok(Calibration { r0, sign })
    }

    /// The hand size, pixels.
    pub fn r0(&self) -> f32 {
        self.r0 as f32
    }

    /// True when the angles are negated (the thumb lay on the negative side at calibration).
    pub fn flipped(&self) -> bool {
        self.sign < 0.0
    }

    /// The ten features of a frame (Eqs. 7-9).
    pub fn features(&self, points: &HandPoints) -> Result<Features, FeatureError> {
        check_finite(points)?;
        let theta_m = direction(points, Site::Middle)?;
        let mut out = [0.0f32; FEATURES];
        for (i, site) in FEATURE_SITES.iter().enumerate() {
            out[i] = (distance(points, *site) / self.r0) as f32;
            let theta = if *site == Site::Middle {
                0.0
            } else {
                self.sign * wrap_pi(direction(points, *site)? - theta_m)
            };
            out[5 + i] = theta as f32;
        }
        Ok(out)
    }
}

/// The feature stage: holds the calibration once it is made, refuses to produce features
/// before.
#[derive(Debug, Clone, Default)]
pub struct PolarFeatures {
    calibration: Option<Calibration>,
}

impl PolarFeatures {
    pub fn new() -> Self {
        Self::default()
    }

    /// Calibrates on an open-hand frame; a new calibration replaces the old one (a change of
    /// hands needs one).
    pub fn calibrate(&mut self, points: &HandPoints) -> Result<Calibration, FeatureError> {
        let c = Calibration::from_open_hand(points)?;
        self.calibration = Some(c);
        Ok(c)
    }

    pub fn calibration(&self) -> Option<Calibration> {
        self.calibration
    }

    /// The features of one frame; [`FeatureError::Uncalibrated`] before a calibration.
    pub fn process(&self, points: &HandPoints) -> Result<Features, FeatureError> {
        self.calibration
            .ok_or(FeatureError::Uncalibrated)?
            .features(points)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::points::Px;
    use proptest::prelude::*;

    /// An open right hand: palm at (200, 200), fingers up, thumb to the right.
    fn open_hand() -> HandPoints {
        HandPoints([
            Px::new(290.0, 150.0),
            Px::new(240.0, 70.0),
            Px::new(205.0, 60.0),
            Px::new(170.0, 70.0),
            Px::new(140.0, 95.0),
            Px::new(200.0, 200.0),
        ])
    }

    fn transform(points: &HandPoints, scale: f32, angle: f32, dx: f32, dy: f32) -> HandPoints {
        let (s, c) = angle.sin_cos();
        HandPoints(points.0.map(|p| {
            Px::new(
                scale * (c * p.x - s * p.y) + dx,
                scale * (s * p.x + c * p.y) + dy,
            )
        }))
    }

    #[test]
    fn uncalibrated_is_an_error_not_a_division_by_zero() {
        let f = PolarFeatures::new();
        assert_eq!(f.process(&open_hand()), Err(FeatureError::Uncalibrated));
        let tiny = transform(&open_hand(), 0.1, 0.0, 0.0, 0.0);
        assert!(matches!(
            Calibration::from_open_hand(&tiny),
            Err(FeatureError::HandTooSmall { .. })
        ));
        let mut nan = open_hand();
        nan.0[2].x = f32::NAN;
        assert!(matches!(
            Calibration::from_open_hand(&nan),
            Err(FeatureError::NotFinite { site: "middle", .. })
        ));
    }

    #[test]
    fn calibration_frame_gives_unit_middle_and_positive_thumb() {
        let h = open_hand();
        let c = Calibration::from_open_hand(&h).unwrap();
        let f = c.features(&h).unwrap();
        assert!((f[1] - 1.0).abs() < 1e-6);
        assert_eq!(f[6], 0.0);
        assert!(f[9] > 0.0, "thumb positive: {f:?}");
        assert!(f[8] < 0.0, "pinky negative: {f:?}");
        // The mirror image flips the sign once, at calibration.
        let m = HandPoints(h.0.map(|p| Px::new(400.0 - p.x, p.y)));
        let cm = Calibration::from_open_hand(&m).unwrap();
        assert!(cm.flipped() != c.flipped());
        let fm = cm.features(&m).unwrap();
        for i in 0..FEATURES {
            assert!((fm[i] - f[i]).abs() < 1e-5, "{i}: {fm:?} vs {f:?}");
        }
    }

    #[test]
    fn theta_wraps_across_pi() {
        // Middle pointing along -x (atan2 = pi) and a thumb just past it: the raw difference is
        // about -2 pi + small, the wrapped one small.
        let h = HandPoints([
            Px::new(100.0, 190.0),
            Px::new(100.0, 195.0),
            Px::new(100.0, 200.0),
            Px::new(100.0, 205.0),
            Px::new(100.0, 210.0),
            Px::new(200.0, 200.0),
        ]);
        let c = Calibration::from_open_hand(&h).unwrap();
        let f = c.features(&h).unwrap();
        for t in &f[5..] {
            assert!(t.abs() < 0.2, "{f:?}");
        }
        assert_eq!(wrap_pi(PI), PI);
        assert_eq!(wrap_pi(-PI), PI);
        assert!((wrap_pi(3.0 * PI + 0.1) - (-PI + 0.1)).abs() < 1e-12);
    }

    proptest! {
        #[test]
        fn features_invariant_to_scale_rotation_and_shift(
            scale in 0.5f32..2.0, angle in -3.1f32..3.1, dx in -50f32..50.0, dy in -50f32..50.0,
            bend in 0.3f32..1.0,
        ) {
            let open = open_hand();
            let mut bent = open;
            for i in 0..5 {
                let p = bent.0[i];
                bent.0[i] = Px::new(200.0 + bend * (p.x - 200.0), 200.0 + bend * (p.y - 200.0));
            }
            let c = Calibration::from_open_hand(&open).unwrap();
            let f = c.features(&bent).unwrap();
            let c2 = Calibration::from_open_hand(&transform(&open, scale, angle, dx, dy)).unwrap();
            let f2 = c2.features(&transform(&bent, scale, angle, dx, dy)).unwrap();
            for i in 0..FEATURES {
                prop_assert!((f[i] - f2[i]).abs() < 1e-5, "{} {:?} {:?}", i, f, f2);
            }
        }

        #[test]
        fn wrap_stays_in_half_open_interval(a in -100.0f64..100.0) {
            let w = wrap_pi(a);
            prop_assert!(w > -PI && w <= PI);
            let k = ((a - w) / (2.0 * PI)).round();
            prop_assert!((a - w - k * 2.0 * PI).abs() < 1e-9);
        }
    }
}
