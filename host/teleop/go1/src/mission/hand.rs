//! The mission operator's hand as the camera and the GRU see it (docs/teleop/go1.md section
//! 8.3): each gesture the operator decides on is played by the core's synthetic operator with
//! the gesture dataset's hand shapes (the quadruped-with-arm paper's HG5 classes, Sec. 3.2.3),
//! through the dataset's MediaPipe noise, into the online recogniser with the shipped GRU
//! (sliding window, threshold held for N frames, refractory after `switch`).
//!
//! A gesture is one segment of a script: the shape the hand holds now (one second, which fills
//! the recogniser's window without running the network), a transition of 8 to 20 frames into
//! the gesture's shape, and a hold. The network runs on every frame of the segment until the
//! gesture fires or the operator gives up (`give_up_s` after the start) and tries again with
//! the hand dropped to rest in between. Between gestures the hand holds its last shape and the
//! network is not run: the held shape is taken to keep its classification (the debouncer fires
//! a shape once, so a held shape gives no new event).

use inhand_rng::{Rng, mix};
use inhand_teleop::landmarks::SyntheticSource;
use inhand_teleop::landmarks::synthetic::NoiseModel;
use inhand_teleop::operator::{Operator, Profile, Script, Side};

use crate::gesture::dataset::{
    IMAGE_H, IMAGE_W, PlanStep, Pose, Shape, SplitName, SynthConfig, noise, profile, script_toml,
    with_wrist,
};
use crate::gesture::features::WINDOW;
use crate::gesture::{Gesture, GestureError, GruNet, Recognizer, RecognizerConfig, hand_features};

/// The frame rate of the camera and the mission's clock.
const FPS: f64 = 30.0;

/// One gesture being performed.
struct Segment {
    gesture: Gesture,
    source: SyntheticSource,
    started_s: f64,
}

/// What a frame of the hand gave.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HandFrame {
    /// The gesture the recogniser fired this frame (whatever the operator meant).
    pub event: Option<Gesture>,
    /// The intended gesture fired: its recognition time, seconds from the start of the
    /// transition.
    pub recognised: Option<(Gesture, f64)>,
    /// The operator gave up on the intended gesture this frame (a miss).
    pub missed: Option<Gesture>,
    /// The network ran this frame.
    pub classified: bool,
}

/// The operator's hand: its shape, the gesture being performed, the recogniser.
pub struct OperatorHand<'n> {
    recognizer: Recognizer<&'n GruNet>,
    profile: Profile,
    noise: NoiseModel,
    rng: Rng,
    seed: u64,
    /// The pose the hand holds (joint angles with the wrist).
    held: Pose,
    segment: Option<Segment>,
    segments: u64,
    give_up_s: f64,
}

fn op_err(e: impl std::fmt::Display) -> GestureError {
    GestureError::Operator(e.to_string())
}

impl<'n> OperatorHand<'n> {
    /// A subject drawn from `seed` (the dataset's training subjects: hand scale 0.9-1.1,
    /// 0.3-0.55 m from the camera), the hand at rest.
    pub fn new(net: &'n GruNet, seed: u64, give_up_s: f64) -> Result<Self, GestureError> {
        let mut rng = Rng::new(seed);
        let synth = SynthConfig::default();
        let scale = rng.range_f64(synth.scale[0], synth.scale[1]);
        let profile = profile(&mut rng, Side::Right, scale)
            .validate()
            .map_err(op_err)?;
        let noise = noise(SplitName::Val, &synth).validate().map_err(op_err)?;
        let held = with_wrist(Shape::Rest.pose(&mut rng), 0.0, 0.0);
        Ok(OperatorHand {
            recognizer: Recognizer::new(net, RecognizerConfig::default().validate()?),
            profile,
            noise,
            rng,
            seed,
            held,
            segment: None,
            segments: 0,
            give_up_s,
        })
    }

    /// Whether a gesture is being performed.
    pub fn busy(&self) -> bool {
        self.segment.is_some()
    }

    /// Starts `gesture` at `now_s`; `flexion_deg` tilts the wrist (a steering palm), `retry`
    /// drops the hand to rest first (a repeated gesture).
    pub fn perform(
        &mut self,
        gesture: Gesture,
        now_s: f64,
        flexion_deg: f64,
        retry: bool,
    ) -> Result<(), GestureError> {
        let r = &mut self.rng;
        let target = with_wrist(Shape::of(gesture).pose(r), 0.0, flexion_deg);
        let mut steps = vec![PlanStep {
            pose: self.held,
            move_s: 0.01,
            hold_s: WINDOW as f64 / FPS,
        }];
        if retry {
            steps.push(PlanStep {
                pose: with_wrist(Shape::Rest.pose(r), 0.0, 0.0),
                move_s: r.range_f64(8.0, 20.0) / FPS,
                hold_s: r.range_f64(0.1, 0.3),
            });
        }
        steps.push(PlanStep {
            pose: target,
            move_s: r.range_f64(8.0, 20.0) / FPS,
            hold_s: self.give_up_s + 1.0,
        });
        let lead_in = steps
            .iter()
            .take(steps.len() - 1)
            .fold(0.0, |a, s| a + s.move_s.max(0.01) + s.hold_s);
        let script = Script::from_toml(&script_toml("mission", &steps), "<mission gesture>")
            .map_err(op_err)?;
        self.segments += 1;
        let seed = mix(self.seed, self.segments);
        let op = Operator::new(self.profile.clone(), &script, mix(seed, 1));
        let mut source = SyntheticSource::new(op, self.noise, mix(seed, 2), None);
        // The held shape fills the window (the past second): no network.
        for _ in 0..WINDOW {
            let f = source.next_frame().and_then(|f| features(&f.frame));
            self.recognizer.observe(f.as_ref());
        }
        self.held = target;
        // The segment's clock starts where the transition into the gesture does.
        let started_s = now_s + (lead_in - WINDOW as f64 / FPS).max(0.0);
        self.segment = Some(Segment {
            gesture,
            source,
            started_s,
        });
        Ok(())
    }

    /// One frame at `now_s`.
    pub fn frame(&mut self, now_s: f64) -> HandFrame {
        let mut out = HandFrame {
            event: None,
            recognised: None,
            missed: None,
            classified: false,
        };
        let Some(seg) = self.segment.as_mut() else {
            return out;
        };
        let f = seg.source.next_frame().and_then(|f| features(&f.frame));
        let rec = self.recognizer.process(f.as_ref());
        out.classified = true;
        out.event = rec.event.filter(|g| *g != Gesture::Empty);
        let elapsed = now_s - seg.started_s;
        if rec.event == Some(seg.gesture) {
            out.recognised = Some((seg.gesture, elapsed.max(0.0)));
            self.segment = None;
        } else if elapsed >= self.give_up_s {
            out.missed = Some(seg.gesture);
            self.segment = None;
        }
        out
    }
}

/// The features the network was trained on: the first hand in the dataset camera's pixels.
fn features(frame: &inhand_teleop::landmarks::Frame) -> Option<[f32; crate::gesture::FEATURES]> {
    frame
        .hands()
        .first()
        .and_then(|h| hand_features(h, IMAGE_W, IMAGE_H))
}
