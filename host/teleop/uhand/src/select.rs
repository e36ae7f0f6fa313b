//! Which hand of a frame drives the robot (`docs/teleop/uhand.md` section 6.5). MediaPipe
//! reports each hand with a handedness label that flips now and then, and a second hand may walk
//! into the picture; the paper assumes one hand (*assumption*, from MediaPipe's public issue
//! reports):
//!
//! - The stage locks to one handedness (the calibrated one).
//! - Of the hands with that label, it takes the one whose wrist is nearest the previous wrist.
//! - A frame whose only hands carry the other label is dropped, unless that has been so for
//!   [`FLIP_FRAMES`] frames in a row: then the label is taken to be wrong (the same hand) and the
//!   nearest hand is used again.

/// Frames in a row of the other label before it is believed.
pub const FLIP_FRAMES: u32 = 3;

/// Left or right, as MediaPipe labels a hand.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Handedness {
    Left,
    Right,
}

/// What the stage needs of each detected hand.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Candidate {
    pub handedness: Handedness,
    /// Wrist position in the image, pixels.
    pub wrist: [f64; 2],
}

/// Why a frame gave no hand.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NoHand {
    /// No hand detected.
    Absent,
    /// Only hands of the other label, not yet for [`FLIP_FRAMES`] frames.
    Flipped,
}

/// The selection stage: locked handedness, the previous wrist and the run of flipped frames.
#[derive(Clone, Debug)]
pub struct HandSelector {
    locked: Handedness,
    previous: Option<[f64; 2]>,
    flipped_run: u32,
}

impl HandSelector {
    /// A selector locked to `handedness`.
    pub fn new(handedness: Handedness) -> Self {
        Self {
            locked: handedness,
            previous: None,
            flipped_run: 0,
        }
    }

    fn nearest<'a>(&self, hands: impl Iterator<Item = (usize, &'a Candidate)>) -> Option<usize> {
        let distance = |c: &Candidate| match self.previous {
            Some(p) => (c.wrist[0] - p[0]).hypot(c.wrist[1] - p[1]),
            None => 0.0,
        };
        hands
            .min_by(|a, b| distance(a.1).total_cmp(&distance(b.1)))
            .map(|(i, _)| i)
    }

    /// The index of the hand to use in `hands`, or why there is none.
    pub fn process(&mut self, hands: &[Candidate]) -> Result<usize, NoHand> {
        if hands.is_empty() {
            return Err(NoHand::Absent);
        }
        let locked = self.locked;
        let pick = match self.nearest(
            hands
                .iter()
                .enumerate()
                .filter(|(_, c)| c.handedness == locked),
        ) {
            Some(i) => {
                self.flipped_run = 0;
                i
            }
            None => {
                self.flipped_run = self.flipped_run.saturating_add(1);
                if self.flipped_run < FLIP_FRAMES {
                    return Err(NoHand::Flipped);
                }
                self.nearest(hands.iter().enumerate())
                    .expect("hands is not empty")
            }
        };
        self.previous = Some(hands[pick].wrist);
        Ok(pick)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hand(handedness: Handedness, x: f64) -> Candidate {
        Candidate {
            handedness,
            wrist: [x, 240.0],
        }
    }

    #[test]
    fn second_hand_is_ignored_by_label_and_distance() {
        let mut s = HandSelector::new(Handedness::Right);
        assert_eq!(s.process(&[hand(Handedness::Right, 300.0)]), Ok(0));
        // A left hand walks in: the right one is kept.
        let two = [
            hand(Handedness::Left, 310.0),
            hand(Handedness::Right, 305.0),
        ];
        assert_eq!(s.process(&two), Ok(1));
        // Two right hands: the one nearest the previous wrist.
        let rr = [
            hand(Handedness::Right, 100.0),
            hand(Handedness::Right, 300.0),
        ];
        assert_eq!(s.process(&rr), Ok(1));
        assert_eq!(s.process(&[]), Err(NoHand::Absent));
    }

    #[test]
    fn a_flip_is_dropped_until_it_lasts_three_frames() {
        let mut s = HandSelector::new(Handedness::Right);
        s.process(&[hand(Handedness::Right, 300.0)]).unwrap();
        let flipped = [hand(Handedness::Left, 302.0)];
        assert_eq!(s.process(&flipped), Err(NoHand::Flipped));
        assert_eq!(s.process(&flipped), Err(NoHand::Flipped));
        assert_eq!(s.process(&flipped), Ok(0));
        // A correct label resets the run.
        s.process(&[hand(Handedness::Right, 300.0)]).unwrap();
        assert_eq!(s.process(&flipped), Err(NoHand::Flipped));
    }
}
