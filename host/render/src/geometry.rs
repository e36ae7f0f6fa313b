//! Flat geometry of the renderer: shapes in an object's own frame (millimetres), a pose that
//! places that frame in the 88x72 image (pixels), and paints that colour a point of a shape.
//!
//! Image coordinates are continuous: `(0, 0)` is the top-left corner of the top-left pixel,
//! pixel `(x, y)` has its centre at `(x + 0.5, y + 0.5)`. The camera model is a pinhole with
//! [`FOCAL_PX`]: an object at distance `d` mm is drawn at `FOCAL_PX / d` pixels per mm.

use serde::{Deserialize, Serialize};

/// Focal length in pixels of the 88-pixel-wide OV2640 window (about 60 degrees horizontal field
/// of view).
pub const FOCAL_PX: f32 = 76.0;

pub type Rgb = [f32; 3];

/// Where an object's frame sits in the image.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Image position of the frame origin, pixels.
    pub x: f32,
    pub y: f32,
    /// Rotation of the frame's u axis from the image x axis, degrees (clockwise on screen,
    /// since image y points down).
    pub angle_deg: f32,
    /// Distance from the camera, mm; sets the scale (`FOCAL_PX / distance_mm` px per mm).
    pub distance_mm: f32,
    /// Mirror the frame (u -> -u) before rotating.
    #[serde(default)]
    pub mirror: bool,
}

impl Pose {
    pub fn scale(&self) -> f32 {
        FOCAL_PX / self.distance_mm
    }

    /// Image position of a frame point.
    pub fn to_image(self, p: [f32; 2]) -> [f32; 2] {
        let (s, c) = self.angle_deg.to_radians().sin_cos();
        let k = self.scale();
        let u = if self.mirror { -p[0] } else { p[0] } * k;
        let v = p[1] * k;
        [self.x + c * u - s * v, self.y + s * u + c * v]
    }

    /// The inverse transform (image position -> frame point), precomputed.
    pub fn inverse(&self) -> Inverse {
        let (s, c) = self.angle_deg.to_radians().sin_cos();
        Inverse {
            x: self.x,
            y: self.y,
            c,
            s,
            inv_k: 1.0 / self.scale(),
            mirror: self.mirror,
        }
    }
}

/// Image position -> frame point of a [`Pose`].
#[derive(Clone, Copy, Debug)]
pub struct Inverse {
    x: f32,
    y: f32,
    c: f32,
    s: f32,
    /// mm per pixel.
    pub inv_k: f32,
    mirror: bool,
}

impl Inverse {
    pub fn map(&self, q: [f32; 2]) -> [f32; 2] {
        let (dx, dy) = (q[0] - self.x, q[1] - self.y);
        let u = (self.c * dx + self.s * dy) * self.inv_k;
        let v = (-self.s * dx + self.c * dy) * self.inv_k;
        [if self.mirror { -u } else { u }, v]
    }
}

/// A filled region of an object's frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Shape {
    /// Axis-aligned rectangle `[u0, v0]..[u1, v1]`.
    Rect { min: [f32; 2], max: [f32; 2] },
    /// Polygon (any simple polygon; even-odd rule).
    Poly { points: Vec<[f32; 2]> },
    /// Axis-aligned ellipse.
    Ellipse { centre: [f32; 2], radius: [f32; 2] },
    /// All points within `radius` of the segment `a`-`b`.
    Capsule {
        a: [f32; 2],
        b: [f32; 2],
        radius: f32,
    },
}

impl Shape {
    pub fn contains(&self, p: [f32; 2]) -> bool {
        match self {
            Shape::Rect { min, max } => {
                p[0] >= min[0] && p[0] < max[0] && p[1] >= min[1] && p[1] < max[1]
            }
            Shape::Poly { points } => {
                let mut inside = false;
                let n = points.len();
                for i in 0..n {
                    let a = points[i];
                    let b = points[(i + n - 1) % n];
                    if (a[1] > p[1]) != (b[1] > p[1]) {
                        let t = (p[1] - a[1]) / (b[1] - a[1]);
                        if p[0] < a[0] + t * (b[0] - a[0]) {
                            inside = !inside;
                        }
                    }
                }
                inside
            }
            Shape::Ellipse { centre, radius } => {
                let dx = (p[0] - centre[0]) / radius[0];
                let dy = (p[1] - centre[1]) / radius[1];
                dx * dx + dy * dy <= 1.0
            }
            Shape::Capsule { a, b, radius } => {
                let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
                let len2 = ex * ex + ey * ey;
                let t = if len2 > 0.0 {
                    (((p[0] - a[0]) * ex + (p[1] - a[1]) * ey) / len2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let (dx, dy) = (p[0] - a[0] - t * ex, p[1] - a[1] - t * ey);
                dx * dx + dy * dy <= radius * radius
            }
        }
    }

    /// Frame-space bounding box `[u0, v0, u1, v1]`.
    pub fn bounds(&self) -> [f32; 4] {
        match self {
            Shape::Rect { min, max } => [min[0], min[1], max[0], max[1]],
            Shape::Poly { points } => {
                points
                    .iter()
                    .fold([f32::MAX, f32::MAX, f32::MIN, f32::MIN], |b, p| {
                        [
                            b[0].min(p[0]),
                            b[1].min(p[1]),
                            b[2].max(p[0]),
                            b[3].max(p[1]),
                        ]
                    })
            }
            Shape::Ellipse { centre, radius } => [
                centre[0] - radius[0],
                centre[1] - radius[1],
                centre[0] + radius[0],
                centre[1] + radius[1],
            ],
            Shape::Capsule { a, b, radius } => [
                a[0].min(b[0]) - radius,
                a[1].min(b[1]) - radius,
                a[0].max(b[0]) + radius,
                a[1].max(b[1]) + radius,
            ],
        }
    }
}

/// How brightness varies over a part (local coordinates, mm).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Shade {
    Flat,
    /// A round body along u of radius `radius` around v = `axis`, lit from `light` (-1..1
    /// across v).
    Cylinder {
        axis: f32,
        radius: f32,
        light: f32,
    },
    /// A hexagonal pencil body: three flat faces across v.
    Hex {
        axis: f32,
        radius: f32,
        light: f32,
    },
    /// A glossy band (brushed metal, varnish) at v = `at`, `width` wide.
    Sheen {
        at: f32,
        width: f32,
        strength: f32,
    },
    /// Linear ramp: brightness `1 + du * u + dv * v`.
    Ramp {
        du: f32,
        dv: f32,
    },
}

/// Markings painted over the base colour.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Pattern {
    None,
    /// Ruler scale along u: mm ticks from the edge at v = `edge` growing towards v = `edge +
    /// dir * len`; 5 and 10 mm ticks longer; figure blocks beside every 10 mm tick.
    Ticks {
        edge: f32,
        dir: f32,
        ink: Rgb,
        origin: f32,
        numbers: bool,
    },
    /// Wood grain: stripes along u.
    Grain {
        period: f32,
        phase: f32,
        contrast: f32,
    },
    /// Rings across u (chuck knurl, grip ribs).
    Rings {
        period: f32,
        duty: f32,
        dark: f32,
    },
}

/// The colour of a part.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Paint {
    pub base: Rgb,
    pub shade: Shade,
    pub pattern: Pattern,
}

impl Paint {
    pub fn flat(base: Rgb) -> Self {
        Self {
            base,
            shade: Shade::Flat,
            pattern: Pattern::None,
        }
    }

    pub fn with_shade(mut self, shade: Shade) -> Self {
        self.shade = shade;
        self
    }

    pub fn with_pattern(mut self, pattern: Pattern) -> Self {
        self.pattern = pattern;
        self
    }

    /// Colour at frame point `p`; `fp` is the frame-space width of the sample footprint (mm),
    /// used to box-filter fine markings exactly instead of aliasing them.
    pub fn colour(&self, p: [f32; 2], fp: f32) -> Rgb {
        let (u, v) = (p[0], p[1]);
        let k = match self.shade {
            Shade::Flat => 1.0,
            Shade::Cylinder {
                axis,
                radius,
                light,
            } => {
                let t = ((v - axis) / radius).clamp(-1.0, 1.0);
                let n = (1.0 - t * t).max(0.0).sqrt();
                0.35 + 0.55 * (n + 0.6 * light * t).max(0.0)
                    + 0.35 * (-(t - light * 0.5).powi(2) * 30.0).exp()
            }
            Shade::Hex {
                axis,
                radius,
                light,
            } => {
                let t = (v - axis) / radius;
                let face = if t < -1.0 / 3.0 {
                    -1.0
                } else if t > 1.0 / 3.0 {
                    1.0
                } else {
                    0.0
                };
                0.8 + 0.22 * light * face - 0.1 * face * face + 0.05 * (1.0 - t.abs())
            }
            Shade::Sheen {
                at,
                width,
                strength,
            } => 1.0 + strength * (-((v - at) / width).powi(2)).exp(),
            Shade::Ramp { du, dv } => (1.0 + du * u + dv * v).max(0.05),
        };
        let mut c = self.base.map(|x| x * k);
        match self.pattern {
            Pattern::None => {}
            Pattern::Ticks {
                edge,
                dir,
                ink,
                origin,
                numbers,
            } => {
                let depth = (v - edge) * dir; // 0 at the edge, grows into the ruler
                let x = u - origin;
                // Tick width 0.25 mm; lengths 2.5 / 4 / 6 mm for 1 / 5 / 10 mm marks.
                let mut cover = 0.0;
                if (0.0..2.5).contains(&depth) {
                    cover += box_stripes(x, 1.0, 0.25, fp);
                } else if (2.5..4.0).contains(&depth) {
                    cover += box_stripes(x, 5.0, 0.3, fp);
                } else if (4.0..6.0).contains(&depth) {
                    cover += box_stripes(x, 10.0, 0.35, fp);
                }
                if numbers && (7.0..10.5).contains(&depth) {
                    // A figure: a 2.2 mm block right of each 10 mm tick, drawn as a grey of
                    // its stroke density.
                    cover += 0.55 * box_stripes(x - 0.6, 10.0, 2.2, fp);
                }
                let a = cover.min(1.0);
                for (ch, i) in c.iter_mut().zip(ink) {
                    *ch = *ch * (1.0 - a) + i * a;
                }
            }
            Pattern::Grain {
                period,
                phase,
                contrast,
            } => {
                let w = ((v + 0.15 * (u * 0.05).sin() * period) / period + phase)
                    * std::f32::consts::TAU;
                let g = 1.0 + contrast * (w.sin() * 0.7 + (2.3 * w).sin() * 0.3);
                c = c.map(|x| x * g);
            }
            Pattern::Rings { period, duty, dark } => {
                let a = box_stripes(u, period, period * duty, fp);
                c = c.map(|x| x * (1.0 - dark * a));
            }
        }
        c
    }
}

/// Fraction of the interval `[x - fp/2, x + fp/2]` covered by stripes `[n p, n p + w)`.
pub fn box_stripes(x: f32, p: f32, w: f32, fp: f32) -> f32 {
    let f = |t: f32| {
        let n = (t / p).floor();
        n * w + (t - n * p).clamp(0.0, w)
    };
    if fp <= 1e-6 {
        return if (x - (x / p).floor() * p) < w {
            1.0
        } else {
            0.0
        };
    }
    ((f(x + fp * 0.5) - f(x - fp * 0.5)) / fp).clamp(0.0, 1.0)
}

/// One painted part placed in the image; `label` says whether it belongs to the target object.
#[derive(Clone, Debug, PartialEq)]
pub struct Item {
    pub shape: Shape,
    pub paint: Paint,
    pub pose: Pose,
    pub label: bool,
}

impl Item {
    /// Image-space bounding box `[x0, y0, x1, y1]`.
    pub fn image_bounds(&self) -> [f32; 4] {
        let b = self.shape.bounds();
        [[b[0], b[1]], [b[2], b[1]], [b[0], b[3]], [b[2], b[3]]]
            .iter()
            .map(|&p| self.pose.to_image(p))
            .fold([f32::MAX, f32::MAX, f32::MIN, f32::MIN], |a, q| {
                [
                    a[0].min(q[0]),
                    a[1].min(q[1]),
                    a[2].max(q[0]),
                    a[3].max(q[1]),
                ]
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pose_round_trips_and_scales() {
        let pose = Pose {
            x: 40.0,
            y: 30.0,
            angle_deg: 33.0,
            distance_mm: 76.0,
            mirror: true,
        };
        assert_eq!(pose.scale(), 1.0);
        let p = [12.5, -3.0];
        let q = pose.inverse().map(pose.to_image(p));
        assert!((q[0] - p[0]).abs() < 1e-4 && (q[1] - p[1]).abs() < 1e-4);
    }

    #[test]
    fn shapes_contain_what_they_should() {
        let tri = Shape::Poly {
            points: vec![[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]],
        };
        assert!(tri.contains([2.0, 2.0]));
        assert!(!tri.contains([8.0, 8.0]));
        let cap = Shape::Capsule {
            a: [0.0, 0.0],
            b: [10.0, 0.0],
            radius: 2.0,
        };
        assert!(cap.contains([11.5, 0.0]) && !cap.contains([5.0, 2.5]));
        let e = Shape::Ellipse {
            centre: [1.0, 1.0],
            radius: [4.0, 1.0],
        };
        assert!(e.contains([4.9, 1.0]) && !e.contains([1.0, 2.1]));
    }

    #[test]
    fn stripe_filter_averages_to_duty() {
        // A footprint of many periods sees the duty cycle; a point sample sees 0 or 1.
        let a = box_stripes(3.3, 1.0, 0.25, 10.0);
        assert!((a - 0.25).abs() < 0.03, "{a}");
        assert_eq!(box_stripes(0.1, 1.0, 0.25, 0.0), 1.0);
        assert_eq!(box_stripes(0.5, 1.0, 0.25, 0.0), 0.0);
    }
}
