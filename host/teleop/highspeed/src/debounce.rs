//! Debouncing of the per-frame grasp label (high-speed hand paper, Sec. 3.2.2: "the grasping
//! operation is started when the same grasp type is received continuously for a certain number
//! of frames", the number not given; `docs/teleop/highspeed.md` section 5.4).
//!
//! With `N` frames a new label is accepted on the `N`-th identical frame after the one where it
//! first appeared (N + 1 in a row), so the debounce adds exactly N frames to a decision; N = 0
//! passes every label through. A frame without a label (uncalibrated, or a refused input) is a
//! value of its own: it interrupts a run but never becomes the decision once one was made.

use thiserror::Error;

use crate::points::GraspLabel;

/// The paper gives no N; 10 frames (10 ms at 1000 fps) is the *assumption*.
pub const DEFAULT_FRAMES: u16 = 10;

/// The largest N accepted (one second at 1000 fps).
pub const MAX_FRAMES: u16 = 1000;

#[derive(Debug, Error, Clone, PartialEq)]
pub enum DebounceError {
    #[error("debounce of {frames} frames is over {MAX_FRAMES}")]
    TooLong { frames: u16 },
}

/// A validated frame count.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DebounceConfig {
    frames: u16,
}

impl DebounceConfig {
    pub fn new(frames: u16) -> Result<Self, DebounceError> {
        if frames > MAX_FRAMES {
            return Err(DebounceError::TooLong { frames });
        }
        Ok(DebounceConfig { frames })
    }

    pub fn frames(&self) -> u16 {
        self.frames
    }
}

impl Default for DebounceConfig {
    fn default() -> Self {
        DebounceConfig {
            frames: DEFAULT_FRAMES,
        }
    }
}

/// What the debounce passes on for one frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Decision {
    /// The accepted label, `None` until a first one was accepted.
    pub label: Option<GraspLabel>,
    /// True on the frame where `label` changed.
    pub changed: bool,
}

/// Counters.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DebounceStats {
    pub frames: u64,
    pub changes: u64,
    /// Runs of a new label that ended before reaching N (flicker suppressed).
    pub suppressed: u64,
}

/// The debounce stage.
#[derive(Debug, Clone)]
pub struct Debounce {
    config: DebounceConfig,
    candidate: Option<GraspLabel>,
    run: u16,
    accepted: Option<GraspLabel>,
    stats: DebounceStats,
}

impl Debounce {
    pub fn new(config: DebounceConfig) -> Self {
        Debounce {
            config,
            candidate: None,
            run: 0,
            accepted: None,
            stats: DebounceStats::default(),
        }
    }

    /// One frame's raw label.
    pub fn process(&mut self, raw: Option<GraspLabel>) -> Decision {
        self.stats.frames += 1;
        if raw == self.candidate {
            self.run = self.run.saturating_add(1);
        } else {
            if self.candidate.is_some() && self.candidate != self.accepted {
                self.stats.suppressed += 1;
            }
            self.candidate = raw;
            self.run = 0;
        }
        let mut changed = false;
        if let Some(label) = self.candidate
            && self.accepted != Some(label)
            && self.run >= self.config.frames
        {
            self.accepted = Some(label);
            self.stats.changes += 1;
            changed = true;
        }
        Decision {
            label: self.accepted,
            changed,
        }
    }

    pub fn stats(&self) -> DebounceStats {
        self.stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use GraspLabel::{NonGrasp, Power, Precision};
    use proptest::prelude::*;

    #[test]
    fn n_zero_passes_through_and_n_adds_n_frames() {
        let mut d = Debounce::new(DebounceConfig::new(0).unwrap());
        assert_eq!(d.process(Some(Power)).label, Some(Power));
        assert_eq!(d.process(Some(NonGrasp)).label, Some(NonGrasp));
        let mut d = Debounce::new(DebounceConfig::default());
        let mut first = None;
        for k in 0..30 {
            let out = d.process(Some(Power));
            if out.changed {
                first = Some(k);
            }
        }
        assert_eq!(first, Some(10));
        assert!(DebounceConfig::new(1001).is_err());
    }

    #[test]
    fn flicker_never_reaches_the_decision() {
        // Classifier flicker: a power run interrupted by single precision and unknown frames.
        let mut d = Debounce::new(DebounceConfig::new(3).unwrap());
        let seq = [
            Some(NonGrasp),
            Some(NonGrasp),
            Some(NonGrasp),
            Some(NonGrasp),
            Some(Power),
            Some(Precision),
            Some(Power),
            None,
            Some(Power),
            Some(Power),
            Some(Precision),
            Some(Power),
            Some(Power),
            Some(Power),
            Some(Power),
        ];
        let out: Vec<Option<GraspLabel>> = seq.iter().map(|l| d.process(*l).label).collect();
        assert!(!out.contains(&Some(Precision)), "{out:?}");
        assert_eq!(out[3], Some(NonGrasp));
        assert_eq!(out[13], Some(NonGrasp));
        assert_eq!(out[14], Some(Power));
        assert_eq!(d.stats().changes, 2);
        assert!(d.stats().suppressed >= 4);
    }

    proptest! {
        /// Reference: the decision changes to l exactly when the last N + 1 raw labels are l.
        #[test]
        fn matches_the_window_definition(
            n in 0u16..6, raw in prop::collection::vec(prop::option::of(0u8..3), 1..200),
        ) {
            let raw: Vec<Option<GraspLabel>> =
                raw.iter().map(|r| r.and_then(GraspLabel::from_number)).collect();
            let mut d = Debounce::new(DebounceConfig::new(n).unwrap());
            let mut expect: Option<GraspLabel> = None;
            let w = usize::from(n) + 1;
            for (k, r) in raw.iter().enumerate() {
                if k + 1 >= w {
                    let win = &raw[k + 1 - w..=k];
                    if let Some(l) = win[0] && win.iter().all(|x| *x == Some(l)) {
                        expect = Some(l);
                    }
                }
                prop_assert_eq!(d.process(*r).label, expect);
            }
        }
    }
}
