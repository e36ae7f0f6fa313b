//! The CNN oracle (`docs/teleop/highspeed.md` section 3.3): what a trained fingertip CNN gives,
//! without training one, for fast tests and for the tracking experiments. The high-speed hand
//! paper's CNN has a validation MAE under 10 px (Sec. 4.1.2) but its Table 2 errors against the
//! CNN on every frame are about 1 px, so its error must be mostly a smooth function of the pose,
//! not white noise (white noise of sigma s alone would give errors of at least s sqrt 2). The
//! oracle is the ground truth plus a fixed random smooth function of the joint angles (3-6 px)
//! plus white noise (0.3 px) drawn from the frame index, so the same frame always gives the same
//! answer, as a deterministic network would.

use inhand_rng::{Rng, mix};
use inhand_teleop::operator::hand::JOINTS;

use crate::camera::FrameTruth;
use crate::points::{HandPoints, Px};

/// Sinusoids per coordinate in the bias.
const TERMS: usize = 3;

/// One term of the bias: `amp sin(w . q + phase)`.
#[derive(Clone, Debug, PartialEq)]
struct Term {
    amp: f32,
    w: [f64; JOINTS],
    phase: f64,
}

/// The oracle's parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OracleConfig {
    /// RMS of the pose-dependent bias per coordinate, pixels [assumption: 3, so |b| about 4 px].
    pub bias_rms_px: f32,
    /// Spatial frequency of the bias in joint space, per radian [assumption: 1].
    pub bias_freq: f64,
    /// White noise per coordinate, pixels [spec: 0.3].
    pub noise_px: f32,
}

impl Default for OracleConfig {
    fn default() -> Self {
        OracleConfig {
            bias_rms_px: 3.0,
            bias_freq: 1.0,
            noise_px: 0.3,
        }
    }
}

/// The CNN oracle.
#[derive(Clone, Debug, PartialEq)]
pub struct CnnOracle {
    seed: u64,
    noise_px: f32,
    terms: Vec<[Term; TERMS]>,
}

impl CnnOracle {
    /// The oracle of `seed` (its bias function and noise).
    pub fn new(config: OracleConfig, seed: u64) -> CnnOracle {
        let mut rng = Rng::new(mix(seed, 0x0a0c));
        // Each term has amplitude a with RMS a / sqrt 2; three terms of a = rms sqrt(2/3).
        let amp = config.bias_rms_px * (2.0f32 / TERMS as f32).sqrt();
        let terms = (0..12)
            .map(|_| {
                std::array::from_fn(|_| {
                    let mut w: [f64; JOINTS] = std::array::from_fn(|_| rng.normal_f64());
                    let norm = w.iter().map(|v| v * v).sum::<f64>().sqrt().max(1e-9);
                    for v in &mut w {
                        *v *= config.bias_freq / norm;
                    }
                    Term {
                        amp,
                        w,
                        phase: rng.range_f64(0.0, std::f64::consts::TAU),
                    }
                })
            })
            .collect();
        CnnOracle {
            seed,
            noise_px: config.noise_px,
            terms,
        }
    }

    /// The pose-dependent bias of the 12 coordinates, pixels.
    pub fn bias(&self, truth: &FrameTruth) -> [f32; 12] {
        let q = truth.joints.to_array();
        std::array::from_fn(|k| {
            self.terms[k]
                .iter()
                .map(|t| {
                    let arg: f64 = t.w.iter().zip(&q).map(|(a, b)| a * b).sum::<f64>() + t.phase;
                    t.amp * arg.sin() as f32
                })
                .sum()
        })
    }

    /// The oracle's points for a frame: truth + bias + white noise of that frame.
    pub fn infer(&self, truth: &FrameTruth) -> HandPoints {
        let b = self.bias(truth);
        let mut rng = Rng::new(mix(self.seed, truth.index));
        let mut noise = || {
            let u1 = 1.0 - rng.f64();
            let u2 = rng.f64();
            ((-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()) as f32
        };
        HandPoints(std::array::from_fn(|i| {
            let p = truth.points.0[i];
            Px::new(
                p.x + b[2 * i] + self.noise_px * noise(),
                p.y + b[2 * i + 1] + self.noise_px * noise(),
            )
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{CameraConfig, HighSpeedCamera};
    use crate::sequence::Sequence;

    #[test]
    fn the_bias_is_a_few_pixels_and_smooth_over_frames() {
        let cam = HighSpeedCamera::new(CameraConfig::default(), Sequence::OpenClose, 1).unwrap();
        let oracle = CnnOracle::new(OracleConfig::default(), 5);
        let (mut sum, mut n, mut max_step) = (0.0f64, 0, 0.0f32);
        let mut last: Option<[f32; 12]> = None;
        for i in 0..1000 {
            let t = cam.truth(i);
            let b = oracle.bias(&t);
            for k in 0..6 {
                sum += f64::from(b[2 * k].hypot(b[2 * k + 1]));
                n += 1;
            }
            if let Some(l) = last {
                for k in 0..12 {
                    max_step = max_step.max((b[k] - l[k]).abs());
                }
            }
            last = Some(b);
        }
        let mean = sum / f64::from(n);
        assert!((2.0..7.0).contains(&mean), "mean |b| {mean}");
        assert!(max_step < 0.1, "bias step per frame {max_step}");
        // Same frame, same answer; the noise is about 0.3 px.
        let t = cam.truth(300);
        assert_eq!(oracle.infer(&t), oracle.infer(&t));
        let b = oracle.bias(&t);
        let p = oracle.infer(&t);
        let dev = (0..6)
            .map(|k| (p.0[k].x - t.points.0[k].x - b[2 * k]).abs())
            .fold(0.0f32, f32::max);
        assert!(dev > 0.0 && dev < 1.5, "{dev}");
    }
}
