//! Online gesture recognition (docs/teleop/go1.md section 5.4): the last 30 frames in a sliding
//! window, classified every frame; a gesture fires once when its probability has stayed at or
//! above a threshold for N consecutive frames (spec B1.7: 0.9 for 3 frames), and after `switch`
//! nothing fires for a refractory period (1.0 s). A window with more than 20 % of its frames
//! missing is `empty` without running the network. The quadruped-with-arm paper (Sec. 3.2.3)
//! classifies whole windows; these rules are assumptions that keep one flickering frame from
//! switching the robot's target.

use super::features::{FEATURES, WINDOW};
use super::gru::GruNet;
use super::{CLASSES, Gesture, GestureError};

/// Anything that turns a 30 x 63 window into class probabilities.
pub trait WindowClassifier {
    fn classify(&self, window: &[f32]) -> [f32; CLASSES];
}

impl<C: WindowClassifier + ?Sized> WindowClassifier for &C {
    fn classify(&self, window: &[f32]) -> [f32; CLASSES] {
        (**self).classify(window)
    }
}

impl WindowClassifier for GruNet {
    fn classify(&self, window: &[f32]) -> [f32; CLASSES] {
        let p = self.probabilities(window);
        std::array::from_fn(|i| p.get(i).copied().unwrap_or(0.0))
    }
}

/// The recogniser's settings.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RecognizerConfig {
    /// Probability a class must reach, (0, 1].
    pub threshold: f32,
    /// Consecutive frames at or above it before the class fires, >= 1.
    pub hold_frames: u32,
    /// Frames after `switch` in which nothing fires.
    pub refractory_frames: u32,
    /// Largest fraction of missing frames in a window the network still sees, [0, 1].
    pub max_missing: f32,
}

impl Default for RecognizerConfig {
    /// p >= 0.9 for 3 frames; 30 frames (1.0 s at 30 fps) after `switch`; at most 20 % missing.
    fn default() -> Self {
        RecognizerConfig {
            threshold: 0.9,
            hold_frames: 3,
            refractory_frames: 30,
            max_missing: 0.2,
        }
    }
}

/// A checked [`RecognizerConfig`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rules {
    config: RecognizerConfig,
}

impl RecognizerConfig {
    pub fn validate(self) -> Result<Rules, GestureError> {
        let bad = |field, value: String, reason| {
            Err(GestureError::Config {
                field,
                value,
                reason,
            })
        };
        if !(self.threshold.is_finite() && self.threshold > 0.0 && self.threshold <= 1.0) {
            return bad("threshold", self.threshold.to_string(), "must be in (0, 1]");
        }
        if self.hold_frames == 0 || self.hold_frames > 300 {
            return bad(
                "hold_frames",
                self.hold_frames.to_string(),
                "must be 1 to 300",
            );
        }
        if self.refractory_frames > 3000 {
            return bad(
                "refractory_frames",
                self.refractory_frames.to_string(),
                "must be at most 3000",
            );
        }
        if !(self.max_missing.is_finite() && (0.0..=1.0).contains(&self.max_missing)) {
            return bad(
                "max_missing",
                self.max_missing.to_string(),
                "must be in [0, 1]",
            );
        }
        Ok(Rules { config: self })
    }
}

/// What one frame gave.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Recognition {
    /// The class probabilities of the current window.
    pub probabilities: [f32; CLASSES],
    /// Fraction of the window's frames without a hand.
    pub missing: f32,
    /// The class at or above the threshold this frame, if any.
    pub candidate: Option<Gesture>,
    /// The gesture that fired this frame.
    pub event: Option<Gesture>,
    /// The gesture that fired last and is still above the threshold (a held palm).
    pub held: Option<Gesture>,
}

/// The debouncing rules on a stream of probabilities, without the window or the network.
#[derive(Clone, Debug, PartialEq)]
pub struct Debouncer {
    rules: Rules,
    run: Option<(Gesture, u32)>,
    fired: bool,
    refractory_left: u32,
}

impl Debouncer {
    pub fn new(rules: Rules) -> Debouncer {
        Debouncer {
            rules,
            run: None,
            fired: false,
            refractory_left: 0,
        }
    }

    /// One frame's probabilities -> (candidate, event, held).
    pub fn process(
        &mut self,
        p: &[f32; CLASSES],
    ) -> (Option<Gesture>, Option<Gesture>, Option<Gesture>) {
        let c = &self.rules.config;
        let best = (0..CLASSES)
            .max_by(|&a, &b| p[a].total_cmp(&p[b]))
            .expect("five classes");
        let candidate = (p[best] >= c.threshold)
            .then(|| Gesture::from_index(best))
            .flatten();
        self.run = match (candidate, self.run) {
            (Some(g), Some((r, n))) if g == r => Some((g, n.saturating_add(1))),
            (Some(g), _) => {
                self.fired = false;
                Some((g, 1))
            }
            (None, _) => {
                self.fired = false;
                None
            }
        };
        let refractory = self.refractory_left > 0;
        self.refractory_left = self.refractory_left.saturating_sub(1);
        let mut event = None;
        if let Some((g, n)) = self.run
            && n >= c.hold_frames
            && !self.fired
            && !refractory
        {
            self.fired = true;
            event = Some(g);
            if g == Gesture::Switch {
                self.refractory_left = c.refractory_frames;
            }
        }
        let held = self.run.filter(|_| self.fired).map(|(g, _)| g);
        (candidate, event, held)
    }

    /// A frame whose probabilities were not computed, the caller knowing the hand holds the
    /// shape last classified: the run is kept as it is, the refractory period counts down.
    pub fn skip(&mut self) {
        self.refractory_left = self.refractory_left.saturating_sub(1);
    }
}

/// The live recogniser: window, classifier and rules.
pub struct Recognizer<C: WindowClassifier> {
    classifier: C,
    rules: Rules,
    debouncer: Debouncer,
    /// The last 30 frames, oldest first (a ring: `head` is the oldest).
    window: Vec<[f32; FEATURES]>,
    present: Vec<bool>,
    head: usize,
    scratch: Vec<f32>,
}

impl<C: WindowClassifier> Recognizer<C> {
    /// Starts with a window of 30 missing frames.
    pub fn new(classifier: C, rules: Rules) -> Recognizer<C> {
        Recognizer {
            classifier,
            rules,
            debouncer: Debouncer::new(rules),
            window: vec![[0.0; FEATURES]; WINDOW],
            present: vec![false; WINDOW],
            head: 0,
            scratch: vec![0.0; WINDOW * FEATURES],
        }
    }

    fn push(&mut self, frame: Option<&[f32; FEATURES]>) {
        self.window[self.head] = frame.copied().unwrap_or([0.0; FEATURES]);
        self.present[self.head] = frame.is_some();
        self.head = (self.head + 1) % WINDOW;
    }

    /// A frame into the window without running the network ([`Debouncer::skip`]): for a
    /// caller that knows the hand holds its last classified shape (the mission runs the
    /// network only while a gesture is performed, docs/teleop/go1.md section 8.3).
    pub fn observe(&mut self, frame: Option<&[f32; FEATURES]>) {
        self.push(frame);
        self.debouncer.skip();
    }

    /// One frame: its features ([`super::features`]), or `None` when no hand was seen.
    pub fn process(&mut self, frame: Option<&[f32; FEATURES]>) -> Recognition {
        self.push(frame);
        let missing = self.present.iter().filter(|p| !**p).count() as f32 / WINDOW as f32;
        let probabilities = if missing > self.rules.config.max_missing {
            let mut p = [0.0; CLASSES];
            p[Gesture::Empty as usize] = 1.0;
            p
        } else {
            for k in 0..WINDOW {
                let f = &self.window[(self.head + k) % WINDOW];
                self.scratch[k * FEATURES..(k + 1) * FEATURES].copy_from_slice(f);
            }
            self.classifier.classify(&self.scratch)
        };
        let (candidate, event, held) = self.debouncer.process(&probabilities);
        Recognition {
            probabilities,
            missing,
            candidate,
            event,
            held,
        }
    }

    pub fn classifier(&self) -> &C {
        &self.classifier
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn one_hot(g: Gesture, p: f32) -> [f32; CLASSES] {
        let mut v = [(1.0 - p) / 4.0; CLASSES];
        v[g as usize] = p;
        v
    }

    fn rules() -> Rules {
        RecognizerConfig::default().validate().unwrap()
    }

    #[test]
    fn a_gesture_fires_once_after_three_frames() {
        let mut d = Debouncer::new(rules());
        let ev: Vec<_> = (0..10)
            .map(|_| d.process(&one_hot(Gesture::Fist, 0.95)).1)
            .collect();
        assert_eq!(ev[2], Some(Gesture::Fist));
        assert_eq!(ev.iter().flatten().count(), 1);
        assert_eq!(
            d.process(&one_hot(Gesture::Fist, 0.95)).2,
            Some(Gesture::Fist)
        );
    }

    #[test]
    fn flicker_never_fires() {
        // Two good frames, one below the threshold, over and over: never three in a row.
        let mut d = Debouncer::new(rules());
        for i in 0..300 {
            let p = if i % 3 == 2 { 0.6 } else { 0.97 };
            assert_eq!(d.process(&one_hot(Gesture::Switch, p)).1, None, "frame {i}");
        }
        // Alternating classes: never.
        for i in 0..300 {
            let g = if i % 2 == 0 {
                Gesture::Palm
            } else {
                Gesture::Pinch
            };
            assert_eq!(d.process(&one_hot(g, 0.99)).1, None);
        }
    }

    #[test]
    fn switch_needs_a_rising_edge_and_starts_a_refractory_period() {
        let mut d = Debouncer::new(rules());
        let mut events = Vec::new();
        for i in 0..100 {
            events.push((i, d.process(&one_hot(Gesture::Switch, 0.99)).1));
        }
        assert_eq!(events.iter().filter(|(_, e)| e.is_some()).count(), 1);
        // Release, then switch again inside the refractory period: refused; a palm held
        // through the period fires when it ends.
        let mut d = Debouncer::new(rules());
        for _ in 0..3 {
            d.process(&one_hot(Gesture::Switch, 0.99));
        }
        d.process(&one_hot(Gesture::Empty, 0.5));
        for _ in 0..5 {
            assert_eq!(d.process(&one_hot(Gesture::Switch, 0.99)).1, None);
        }
        d.process(&one_hot(Gesture::Empty, 0.5));
        let mut first_palm = None;
        for i in 0..40 {
            if d.process(&one_hot(Gesture::Palm, 0.99)).1 == Some(Gesture::Palm) {
                first_palm.get_or_insert(i);
            }
        }
        // The switch fired at frame 2; 30 refractory frames follow (frames 3-32); frames 3-9
        // were used above, so the palm (from frame 10) fires at frame 33, its 24th frame.
        assert_eq!(first_palm, Some(23));
    }

    proptest! {
        #[test]
        fn events_only_after_n_consecutive_frames_above_threshold(
            seq in proptest::collection::vec((0usize..5, 0.0f32..1.0), 1..300),
            n in 1u32..6,
        ) {
            let r = RecognizerConfig { hold_frames: n, refractory_frames: 7, ..RecognizerConfig::default() }
                .validate().unwrap();
            let mut d = Debouncer::new(r);
            let mut runs: Vec<Option<usize>> = Vec::new();
            let mut last_switch: Option<usize> = None;
            for (t, &(c, p)) in seq.iter().enumerate() {
                let probs = one_hot(Gesture::ALL[c], p);
                let (cand, ev, _) = d.process(&probs);
                runs.push(cand.map(|g| g as usize));
                if let Some(g) = ev {
                    let k = n as usize;
                    prop_assert!(t + 1 >= k);
                    for back in runs[t + 1 - k..=t].iter() {
                        prop_assert_eq!(*back, Some(g as usize));
                    }
                    if let Some(s) = last_switch {
                        prop_assert!(t > s + 7);
                    }
                    if g == Gesture::Switch {
                        last_switch = Some(t);
                    }
                }
            }
        }
    }

    struct Fixed;
    impl WindowClassifier for Fixed {
        fn classify(&self, w: &[f32]) -> [f32; CLASSES] {
            // "palm" when the newest frame's first value is positive.
            one_hot(
                if w[(WINDOW - 1) * FEATURES] > 0.0 {
                    Gesture::Palm
                } else {
                    Gesture::Fist
                },
                0.99,
            )
        }
    }

    #[test]
    fn the_window_slides_and_missing_frames_mean_empty() {
        let mut rec = Recognizer::new(Fixed, rules());
        let mut f = [0.0; FEATURES];
        f[0] = 1.0;
        // A new window is all missing: empty until 24 of 30 frames are present.
        for i in 0..23 {
            let r = rec.process(Some(&f));
            assert_eq!(r.candidate, Some(Gesture::Empty), "frame {i}");
        }
        let r = rec.process(Some(&f));
        assert!((r.missing - 0.2).abs() < 1e-6);
        assert_eq!(r.candidate, Some(Gesture::Palm));
        // The newest frame is what `Fixed` looks at: the ring keeps the order.
        let mut g = [0.0; FEATURES];
        g[0] = -1.0;
        assert_eq!(rec.process(Some(&g)).candidate, Some(Gesture::Fist));
        // Seven missing frames (> 20 %): empty.
        for _ in 0..6 {
            rec.process(None);
        }
        assert_eq!(rec.process(None).candidate, Some(Gesture::Empty));
    }

    #[test]
    fn bad_configs_are_refused() {
        for c in [
            RecognizerConfig {
                threshold: 0.0,
                ..RecognizerConfig::default()
            },
            RecognizerConfig {
                threshold: f32::NAN,
                ..RecognizerConfig::default()
            },
            RecognizerConfig {
                hold_frames: 0,
                ..RecognizerConfig::default()
            },
            RecognizerConfig {
                max_missing: 1.5,
                ..RecognizerConfig::default()
            },
        ] {
            assert!(c.validate().is_err());
        }
    }
}
