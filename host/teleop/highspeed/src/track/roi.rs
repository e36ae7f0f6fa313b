//! Binarisation and image moments in a square ROI (high-speed hand paper, Eqs. 2 and 3;
//! `docs/teleop/highspeed.md` section 4.1): `f(i, j) = 1` where the pixel is at least `thre`,
//! `m_pq = sum i^p j^q f(i, j)`, the centroid `(m10 / m00, m01 / m00)`. The ROI is clipped to
//! the frame; coordinates are pixel centres (`x + 0.5`) of the whole frame.

use crate::camera::Frame;
use crate::points::{FRAME_HEIGHT, FRAME_WIDTH, Px};

const W: usize = FRAME_WIDTH as usize;

/// The clipped ROI: columns `x0..x1`, rows `y0..y1`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Roi {
    pub x0: usize,
    pub y0: usize,
    pub x1: usize,
    pub y1: usize,
    /// The ROI lost part of its area to the frame's border.
    pub clipped: bool,
}

impl Roi {
    /// The `size` x `size` square centred at `c` (rounded to whole pixels), clipped to the frame.
    pub fn centred(c: Px, size: u32) -> Roi {
        let half = f64::from(size) / 2.0;
        let x0 = (f64::from(c.x) - half).round() as i64;
        let y0 = (f64::from(c.y) - half).round() as i64;
        let (x1, y1) = (x0 + i64::from(size), y0 + i64::from(size));
        let clip = |v: i64, n: u32| v.clamp(0, i64::from(n)) as usize;
        let r = Roi {
            x0: clip(x0, FRAME_WIDTH),
            y0: clip(y0, FRAME_HEIGHT),
            x1: clip(x1, FRAME_WIDTH),
            y1: clip(y1, FRAME_HEIGHT),
            clipped: false,
        };
        let full = (r.x1 - r.x0) * (r.y1 - r.y0) == (size * size) as usize;
        Roi {
            clipped: !full,
            ..r
        }
    }

    /// Pixels inside the (clipped) ROI.
    pub fn area(&self) -> u32 {
        ((self.x1 - self.x0) * (self.y1 - self.y0)) as u32
    }

    /// The centre of the (clipped) ROI, pixels.
    pub fn centre(&self) -> Px {
        Px::new(
            (self.x0 + self.x1) as f32 / 2.0,
            (self.y0 + self.y1) as f32 / 2.0,
        )
    }

    /// Distance from `p` to the nearest edge of the ROI, pixels (negative outside).
    pub fn inset(&self, p: Px) -> f32 {
        let (x0, y0, x1, y1) = (
            self.x0 as f32,
            self.y0 as f32,
            self.x1 as f32,
            self.y1 as f32,
        );
        (p.x - x0).min(x1 - p.x).min(p.y - y0).min(y1 - p.y)
    }
}

/// The moments m00, m10, m01 of the binarised ROI (frame coordinates of pixel centres).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Moments {
    pub m00: u32,
    pub m10: f64,
    pub m01: f64,
}

impl Moments {
    /// The centroid, `None` when the ROI holds no pixel at or above the threshold (m00 = 0).
    pub fn centroid(&self) -> Option<Px> {
        (self.m00 > 0).then(|| {
            let n = f64::from(self.m00);
            Px::new((self.m10 / n) as f32, (self.m01 / n) as f32)
        })
    }
}

/// Eqs. 2 and 3 over the ROI, one pass per row with integer sums.
pub fn moments(frame: &Frame, roi: &Roi, thre: u8) -> Moments {
    let px = frame.pixels();
    let (mut m00, mut sx, mut sy) = (0u64, 0u64, 0u64);
    for y in roi.y0..roi.y1 {
        let row = &px[y * W + roi.x0..y * W + roi.x1];
        let (mut cnt, mut sum) = (0u64, 0u64);
        for (k, &v) in row.iter().enumerate() {
            let on = u64::from(v >= thre);
            cnt += on;
            sum += on * k as u64;
        }
        m00 += cnt;
        sx += sum + cnt * roi.x0 as u64;
        sy += cnt * y as u64;
    }
    Moments {
        m00: m00 as u32,
        m10: sx as f64 + 0.5 * m00 as f64,
        m01: sy as f64 + 0.5 * m00 as f64,
    }
}

/// The plain reference: binarise the ROI into an image f(i, j) (Eq. 2), then sum
/// `i^p j^q f(i, j)` by the definition (Eq. 3) with i, j the pixel centres.
pub fn moments_reference(frame: &Frame, roi: &Roi, thre: u8) -> Moments {
    let mut f = Vec::new();
    for y in roi.y0..roi.y1 {
        for x in roi.x0..roi.x1 {
            f.push((x, y, u8::from(frame.at(x, y) >= thre)));
        }
    }
    let m = |p: i32, q: i32| -> f64 {
        f.iter()
            .map(|&(x, y, v)| (x as f64 + 0.5).powi(p) * (y as f64 + 0.5).powi(q) * f64::from(v))
            .sum()
    };
    Moments {
        m00: m(0, 0) as u32,
        m10: m(1, 0),
        m01: m(0, 1),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn frame_with(points: &[(usize, usize, u8)]) -> Frame {
        let mut f = Frame::black(0, 0);
        for &(x, y, v) in points {
            f.pixels_mut()[y * W + x] = v;
        }
        f
    }

    #[test]
    fn hand_made_rois() {
        // A 2x2 block at (100..102, 50..52): centroid (101, 51).
        let f = frame_with(&[
            (100, 50, 255),
            (101, 50, 20),
            (100, 51, 30),
            (101, 51, 99),
            (103, 50, 19),
        ]);
        let roi = Roi::centred(Px::new(101.0, 51.0), 40);
        assert!(!roi.clipped && roi.area() == 1600);
        let m = moments(&f, &roi, 20);
        assert_eq!(m.m00, 4);
        assert_eq!(m.centroid(), Some(Px::new(101.0, 51.0)));
        // Threshold 20: 19 is off, 20 is on (Eq. 2: 0 if src < thre).
        assert_eq!(moments(&f, &roi, 21).m00, 3);
        // Empty ROI: no centroid, no division.
        let empty = Roi::centred(Px::new(300.0, 200.0), 40);
        assert_eq!(moments(&f, &empty, 20).centroid(), None);
    }

    #[test]
    fn rois_at_the_border_are_clipped() {
        let r = Roi::centred(Px::new(5.0, 290.0), 40);
        assert!(r.clipped);
        assert_eq!((r.x0, r.x1, r.y0, r.y1), (0, 25, 270, 300));
        let far = Roi::centred(Px::new(-100.0, -100.0), 40);
        assert_eq!(far.area(), 0);
        let f = Frame::black(0, 0);
        assert_eq!(moments(&f, &far, 20).m00, 0);
        assert_eq!(
            Roi::centred(Px::new(20.0, 20.0), 40).inset(Px::new(3.0, 20.0)),
            3.0
        );
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        /// The row-wise integer sums equal the definition for any image, ROI and threshold.
        #[test]
        fn fast_moments_match_the_definition(
            seed in 0u64..10_000, cx in -30.0f32..430.0, cy in -30.0f32..330.0,
            size in 1u32..64, thre in 1u8..=255,
        ) {
            let mut rng = inhand_rng::Rng::new(seed);
            let mut f = Frame::black(0, 0);
            for v in f.pixels_mut() {
                *v = (rng.u64() & 0xff) as u8;
            }
            let roi = Roi::centred(Px::new(cx, cy), size);
            let (a, b) = (moments(&f, &roi, thre), moments_reference(&f, &roi, thre));
            prop_assert_eq!(a.m00, b.m00);
            prop_assert!((a.m10 - b.m10).abs() < 1e-6 * (1.0 + b.m10.abs()));
            prop_assert!((a.m01 - b.m01).abs() < 1e-6 * (1.0 + b.m01.abs()));
        }
    }
}
