//! Motion between keyframe poses: minimum-jerk interpolation (Flash and Hogan, 1985), per
//! finger onset offsets and physiological tremor (docs/teleop/core.md section 1.3).
//!
//! A minimum-jerk move from `a` to `b` in time `T` follows `a + (b - a) s(t / T)` with
//! `s(x) = 10 x^3 - 15 x^4 + 6 x^5`: position, velocity and acceleration are continuous, and
//! velocity and acceleration are zero at both ends. Tremor is a narrow band of three
//! sinusoids per joint around the subject's centre frequency (within 8-12 Hz), each with a
//! seeded phase; its RMS is `amplitude / sqrt 2`, as one sinusoid of that amplitude.

use inhand_rng::{Rng, mix};

use crate::operator::hand::{JOINT_GROUP, JOINTS, JointAngles};

/// Minimum-jerk position profile `s(x)` for `x` in [0, 1] (clamped outside).
pub fn min_jerk(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * x * (10.0 + x * (-15.0 + 6.0 * x))
}

/// `ds/dx` of [`min_jerk`].
pub fn min_jerk_velocity(x: f64) -> f64 {
    if !(0.0..=1.0).contains(&x) {
        return 0.0;
    }
    30.0 * x * x * (1.0 - x) * (1.0 - x)
}

/// `d2s/dx2` of [`min_jerk`].
pub fn min_jerk_acceleration(x: f64) -> f64 {
    if !(0.0..=1.0).contains(&x) {
        return 0.0;
    }
    60.0 * x * (1.0 - x) * (1.0 - 2.0 * x)
}

/// One move-then-hold segment of the timeline.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Segment {
    /// When the move starts, seconds.
    pub start: f64,
    pub move_s: f64,
    pub hold_s: f64,
    pub from: [f64; JOINTS],
    pub to: [f64; JOINTS],
}

/// The poses of a script laid out in time.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Timeline {
    segments: Vec<Segment>,
}

impl Timeline {
    /// `steps` are (pose, move time, hold time); the hand starts in the first pose, and a step
    /// whose pose equals the previous one has no move.
    pub fn new(steps: &[(JointAngles, f64, f64)]) -> Timeline {
        let mut segments = Vec::with_capacity(steps.len());
        let mut t = 0.0;
        let mut prev = steps.first().map_or([0.0; JOINTS], |s| s.0.to_array());
        for (pose, move_s, hold_s) in steps {
            let to = pose.to_array();
            let move_s = if to == prev { 0.0 } else { *move_s };
            segments.push(Segment {
                start: t,
                move_s,
                hold_s: *hold_s,
                from: prev,
                to,
            });
            t += move_s + hold_s;
            prev = to;
        }
        Timeline { segments }
    }

    /// Total time of the script, seconds.
    pub fn duration(&self) -> f64 {
        self.segments
            .last()
            .map_or(0.0, |s| s.start + s.move_s + s.hold_s)
    }

    /// Joint `j`'s angle at time `t` (before the start: the first pose; after the end: the last).
    pub fn joint(&self, j: usize, t: f64) -> f64 {
        let i = self.segments.partition_point(|s| s.start <= t);
        let Some(s) = i.checked_sub(1).and_then(|i| self.segments.get(i)) else {
            return self.segments.first().map_or(0.0, |s| s.from[j]);
        };
        let x = if s.move_s > 0.0 {
            (t - s.start) / s.move_s
        } else {
            1.0
        };
        s.from[j] + (s.to[j] - s.from[j]) * min_jerk(x)
    }
}

/// The tremor of every joint: three sinusoids each.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Tremor {
    /// (amplitude rad, angular frequency rad/s, phase rad) per joint and component.
    parts: [[[f64; 3]; 3]; JOINTS],
}

impl Tremor {
    /// Amplitude `amp_rad` around `hz` (components spread +-1 Hz, kept inside 8-12 Hz when the
    /// centre is), phases from `seed`.
    pub fn new(amp_rad: f64, hz: f64, seed: u64) -> Tremor {
        let mut rng = Rng::new(mix(seed, 0x7e3d));
        let each = amp_rad / 3f64.sqrt();
        let parts = std::array::from_fn(|_| {
            std::array::from_fn(|_| {
                let f = (hz + rng.range_f64(-1.0, 1.0)).clamp(hz.min(8.0), hz.max(12.0));
                [
                    each,
                    std::f64::consts::TAU * f,
                    rng.range_f64(0.0, std::f64::consts::TAU),
                ]
            })
        });
        Tremor { parts }
    }

    /// Joint `j`'s tremor at `t`, radians.
    pub fn joint(&self, j: usize, t: f64) -> f64 {
        self.parts[j]
            .iter()
            .map(|[a, w, p]| a * (w * t + p).sin())
            .sum()
    }
}

/// Joint angles at `t`: the timeline delayed by each group's onset offset, plus tremor,
/// clamped into the joint limits.
pub(crate) fn joints_at(
    timeline: &Timeline,
    tremor: &Tremor,
    onset_s: &[f64; 6],
    t: f64,
) -> JointAngles {
    let a: [f64; JOINTS] = std::array::from_fn(|j| {
        timeline.joint(j, t - onset_s[JOINT_GROUP[j]]) + tremor.joint(j, t)
    });
    JointAngles::from_array(&a).clamped()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn min_jerk_boundary_conditions() {
        assert_eq!(min_jerk(0.0), 0.0);
        assert_eq!(min_jerk(1.0), 1.0);
        assert_eq!(min_jerk(0.5), 0.5);
        for x in [0.0, 1.0] {
            assert_eq!(min_jerk_velocity(x), 0.0);
            assert_eq!(min_jerk_acceleration(x), 0.0);
        }
        // Peak velocity 15/8 at the middle (Flash-Hogan).
        assert!((min_jerk_velocity(0.5) - 1.875).abs() < 1e-12);
    }

    proptest! {
        /// The derivatives are the closed forms' own: central differences agree.
        #[test]
        fn min_jerk_derivatives_match_finite_differences(x in 0.01f64..0.99) {
            let h = 1e-5;
            let v = (min_jerk(x + h) - min_jerk(x - h)) / (2.0 * h);
            prop_assert!((v - min_jerk_velocity(x)).abs() < 1e-6);
            let a = (min_jerk_velocity(x + h) - min_jerk_velocity(x - h)) / (2.0 * h);
            prop_assert!((a - min_jerk_acceleration(x)).abs() < 1e-5);
        }

        /// The binary search over segments agrees with a plain scan of every segment.
        #[test]
        fn segment_lookup_matches_a_linear_scan(
            times in proptest::collection::vec((0.0f64..2.0, 0.0f64..2.0, -1.0f64..1.0), 1..12),
            t in -1.0f64..30.0,
        ) {
            let steps: Vec<(JointAngles, f64, f64)> = times
                .iter()
                .map(|&(m, h, v)| {
                    let mut a = JointAngles::default();
                    a.ring.dip = v;
                    (a, m, h)
                })
                .collect();
            let tl = Timeline::new(&steps);
            // Reference: the last segment that has started, found by looking at each in turn.
            let mut want = tl.segments[0].from[15];
            for s in &tl.segments {
                if s.start <= t {
                    let x = if s.move_s > 0.0 { (t - s.start) / s.move_s } else { 1.0 };
                    want = s.from[15] + (s.to[15] - s.from[15]) * min_jerk(x);
                }
            }
            prop_assert_eq!(tl.joint(15, t), want);
        }

        /// Between keyframes every joint stays between its two poses.
        #[test]
        fn moves_stay_between_their_poses(t in -1.0f64..10.0) {
            let mut a = JointAngles::default();
            a.index.pip = 1.0;
            let tl = Timeline::new(&[(JointAngles::default(), 0.7, 1.0), (a, 0.9, 1.2), (JointAngles::default(), 0.5, 0.3)]);
            let v = tl.joint(6, t);
            prop_assert!((0.0..=1.0).contains(&v));
        }
    }

    #[test]
    fn timeline_positions_and_velocities_at_segment_ends() {
        let mut a = JointAngles::default();
        a.index.pip = 1.0;
        let tl = Timeline::new(&[(JointAngles::default(), 0.7, 1.0), (a, 0.8, 1.2)]);
        // The first step has nothing to move: it starts holding at once.
        assert_eq!(tl.segments[0].move_s, 0.0);
        assert!((tl.duration() - 3.0).abs() < 1e-12);
        let j = 6;
        let (start, end) = (1.0, 1.8);
        assert_eq!(tl.joint(j, start), 0.0);
        assert!((tl.joint(j, end) - 1.0).abs() < 1e-12);
        assert!((tl.joint(j, 1.4) - 0.5).abs() < 1e-12);
        let h = 1e-6;
        for t in [start, end] {
            let v = (tl.joint(j, t + h) - tl.joint(j, t - h)) / (2.0 * h);
            assert!(v.abs() < 1e-6, "velocity {v} at {t}");
        }
        assert_eq!(tl.joint(j, -5.0), 0.0);
        assert_eq!(tl.joint(j, 99.0), 1.0);
    }

    #[test]
    fn tremor_rms_is_amplitude_over_root_two() {
        let amp = 0.4f64.to_radians();
        let tr = Tremor::new(amp, 10.0, 3);
        let n = 200_000;
        let ms: f64 = (0..n)
            .map(|i| tr.joint(5, i as f64 * 1e-3).powi(2))
            .sum::<f64>()
            / n as f64;
        let rms = ms.sqrt();
        assert!((rms / (amp / 2f64.sqrt()) - 1.0).abs() < 0.05, "{rms}");
        for p in &tr.parts {
            for [_, w, _] in p {
                let f = w / std::f64::consts::TAU;
                assert!((8.0..=12.0).contains(&f), "{f}");
            }
        }
    }
}
