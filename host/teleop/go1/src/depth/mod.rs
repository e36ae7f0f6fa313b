//! The upward-looking RGB-D camera and the Depth-MediaPipe lifting of the quadruped-with-arm
//! paper ("Human-Robot Interaction Using Dynamic Hand Gesture for Teleoperation of Quadruped
//! Robots with a Robotic Arm", Sec. 3.1, Eqs. 1-5); `docs/teleop/go1.md` section 2.
//!
//! - [`Intrinsics`]: the pinhole of the aligned colour and depth streams (RealSense D435i-like
//!   at 640x480: fx = fy = 615 px, principal point at the centre);
//! - [`DepthCamera`]: renders the synthetic operator's hand (bones as capsules, the palm as a
//!   flat face over the wrist, the thumb's CMC and the four MCPs) in front of a flat ceiling into a [`DepthImage`] of
//!   millimetres (0 = no data, as the camera's z16 stream), with the D400 noise model (error
//!   growing with depth squared), holes, stray ceiling pixels and flying pixels at the hand's
//!   edges against the ceiling; the whole image or only the windows the lifting reads;
//! - [`lift`]: Eqs. 1-5 with a median of the valid pixels in a window, a gate against the palm
//!   depth, a check of the palm face keypoints' depths against each other's plane, and
//!   fallbacks, never a NaN out.

pub mod lift;
mod render;

pub use lift::{
    DepthInput, DepthSource, LiftConfig, LiftStats, LiftedHand, Lifter, palm_plane_outlier,
    palm_relative_outlier, plane_depth,
};
pub use render::{Capsule, DepthCamera, DepthNoise, HandScene, ray_capsule, ray_triangle};

/// Why a depth camera, an image or a lifting configuration was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DepthError {
    #[error("depth {field} = {value}: {reason}")]
    Invalid {
        field: &'static str,
        value: f64,
        reason: &'static str,
    },
    #[error("depth image of {width}x{height} has {got} pixels, expected {expected}")]
    ImageSize {
        width: u32,
        height: u32,
        expected: usize,
        got: usize,
    },
    #[error(
        "the operator's camera ({width}x{height}, f = {focal} px) is not these intrinsics: {reason}"
    )]
    CameraMismatch {
        width: u32,
        height: u32,
        focal: f64,
        reason: &'static str,
    },
}

fn check(
    field: &'static str,
    value: f64,
    lo: f64,
    hi: f64,
    reason: &'static str,
) -> Result<f64, DepthError> {
    if value.is_finite() && (lo..=hi).contains(&value) {
        Ok(value)
    } else {
        Err(DepthError::Invalid {
            field,
            value,
            reason,
        })
    }
}

/// The pinhole of the colour stream, to which the depth stream is aligned (OpenCV axes: x
/// right, y down, z forward = up for the upward-looking camera; metres and pixels).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    width: u32,
    height: u32,
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
}

impl Intrinsics {
    /// Checked intrinsics: sizes in 16..=8192 px, focal lengths in [1, 1e5] px, the principal
    /// point inside the image.
    pub fn new(
        width: u32,
        height: u32,
        fx: f64,
        fy: f64,
        cx: f64,
        cy: f64,
    ) -> Result<Self, DepthError> {
        for (field, v) in [("width", width), ("height", height)] {
            check(field, f64::from(v), 16.0, 8192.0, "must be in 16..=8192 px")?;
        }
        check("fx", fx, 1.0, 1e5, "must be in [1, 100000] px")?;
        check("fy", fy, 1.0, 1e5, "must be in [1, 100000] px")?;
        check("cx", cx, 0.0, f64::from(width), "must be inside the image")?;
        check("cy", cy, 0.0, f64::from(height), "must be inside the image")?;
        Ok(Self {
            width,
            height,
            fx,
            fy,
            cx,
            cy,
        })
    }

    /// *Assumption*: the paper reads the intrinsics from its D435i and does not print them; a
    /// D435i's colour stream at 640x480 has about fx = fy = 615 px with the principal point
    /// near the centre (320, 240).
    pub fn d435i_640x480() -> Self {
        Self {
            width: 640,
            height: 480,
            fx: 615.0,
            fy: 615.0,
            cx: 320.0,
            cy: 240.0,
        }
    }

    pub fn width(&self) -> u32 {
        self.width
    }

    pub fn height(&self) -> u32 {
        self.height
    }

    /// `[fx, fy, cx, cy]`, pixels.
    pub fn pinhole(&self) -> [f64; 4] {
        [self.fx, self.fy, self.cx, self.cy]
    }

    /// The camera of the synthetic operator with these intrinsics: not mirrored (the depth
    /// camera's colour stream is not flipped, and the depth pixels must line up with the
    /// colour ones). The operator's camera has square pixels and a centred principal point,
    /// so other intrinsics are refused.
    pub fn operator_camera(&self) -> Result<inhand_teleop::operator::Camera, DepthError> {
        let mismatch = |reason| DepthError::CameraMismatch {
            width: self.width,
            height: self.height,
            focal: self.fx,
            reason,
        };
        if self.fx != self.fy {
            return Err(mismatch("fx != fy"));
        }
        if self.cx != f64::from(self.width) / 2.0 || self.cy != f64::from(self.height) / 2.0 {
            return Err(mismatch("the principal point is not the image centre"));
        }
        inhand_teleop::operator::Camera::from_focal(self.width, self.height, self.fx, false)
            .map_err(|_| mismatch("the operator's camera refuses the size or the focal length"))
    }

    /// The camera-frame point of pixel coordinates `(u, v)` at depth `z` (Eqs. 2-4).
    pub fn back_project(&self, u: f64, v: f64, z: f64) -> [f64; 3] {
        [(u - self.cx) * z / self.fx, (v - self.cy) * z / self.fy, z]
    }

    /// The pixel coordinates of a camera-frame point in front of the camera.
    pub fn project(&self, p: [f64; 3]) -> [f64; 2] {
        [
            self.cx + self.fx * p[0] / p[2],
            self.cy + self.fy * p[1] / p[2],
        ]
    }
}

/// A depth image as the camera's z16 stream: millimetres per pixel, row-major, 0 = no data.
#[derive(Debug, Clone, PartialEq)]
pub struct DepthImage {
    width: u32,
    height: u32,
    mm: Vec<u16>,
}

impl DepthImage {
    /// An image of `width` x `height` with no data anywhere.
    pub fn empty(width: u32, height: u32) -> Self {
        Self {
            width,
            height,
            mm: vec![0; width as usize * height as usize],
        }
    }

    /// An image from a recording or a live camera (`mm.len()` must be `width * height`).
    pub fn from_mm(width: u32, height: u32, mm: Vec<u16>) -> Result<Self, DepthError> {
        let expected = (width as usize).saturating_mul(height as usize);
        if mm.len() != expected {
            return Err(DepthError::ImageSize {
                width,
                height,
                expected,
                got: mm.len(),
            });
        }
        Ok(Self { width, height, mm })
    }

    pub fn width(&self) -> u32 {
        self.width
    }

    pub fn height(&self) -> u32 {
        self.height
    }

    /// The raw value at pixel `(u, v)` (0 outside the image).
    pub fn mm(&self, u: u32, v: u32) -> u16 {
        if u < self.width && v < self.height {
            self.mm[v as usize * self.width as usize + u as usize]
        } else {
            0
        }
    }

    pub(crate) fn set(&mut self, u: u32, v: u32, mm: u16) {
        if u < self.width && v < self.height {
            self.mm[v as usize * self.width as usize + u as usize] = mm;
        }
    }

    /// Every pixel, row-major.
    pub fn pixels(&self) -> &[u16] {
        &self.mm
    }
}

#[cfg(test)]
mod tests;
