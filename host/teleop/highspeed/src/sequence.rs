//! The operator's motion in front of the 1000 fps camera: the three sequences of the high-speed
//! hand paper's experiments (Sec. 4.1.3 and 4.2.3; `docs/teleop/highspeed.md` section 2).
//!
//! - `open-close` (Exp. 1-A): 1000 frames in 1 s, the fingers extended, bent, "folding it back
//!   around Frame 400" and stretched again (Fig. 9);
//! - `power` and `precision` (Exp. 1-B): 500 frames each, open, a grasp, open again (Fig. 10
//!   and 11: the paper's tree judged the grasp at frame 82 (power) and 72 (precision) and the
//!   non-grasp again at frame 440).
//!
//! The paper gives no joint trajectories; the schedules below are ours (*assumption*): minimum-
//! jerk moves of the core's synthetic operator with fixed move and hold times (no draws), the
//! closure of a grasp taking the 150 ms of the paper's Fig. 15. The subject is `adult_m` with
//! its tremor and onset offsets.

use inhand_teleop::operator::{Camera, Operator, OperatorError, Profile, Script};
use serde::{Deserialize, Serialize};

/// One of the paper's recorded motions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Sequence {
    /// Exp. 1-A: open, closed by frame 400, open again; 1000 frames.
    OpenClose,
    /// Exp. 1-B: open, power grasp, open; 500 frames.
    Power,
    /// Exp. 1-B: open, precision grasp, open; 500 frames.
    Precision,
}

/// The poses of the sequences (degrees, the core's script format). Power: the four fingers
/// curl together toward the thumb, the thumb stays nearly open (the paper's "all four fingers,
/// and not the thumb, move in the same way and tend to face the thumb"). Precision: thumb and
/// index meet in a pinch, the middle finger follows halfway, ring and little stay nearly
/// straight (the paper's "positions of the thumb and index finger tend to separate from those
/// of the little finger and ring finger"). Open-close: every finger bent by about 40 % of a fist, the speed tuned once so that the
/// hold-last-CNN baseline of Table 2 is near the paper's 1.27 px.
const POSES: &str = r#"
[poses.hs_power]
thumb = { cmc_flex = 10, cmc_abd = 10, mcp = 10, ip = 10 }
fingers = { mcp = 65, pip = 95, dip = 60 }

[poses.hs_precision]
thumb = { cmc_flex = 20, cmc_abd = 50, mcp = 30, ip = 20 }
index = { mcp = 45, pip = 55, dip = 30 }
middle = { mcp = 25, pip = 30, dip = 15 }
ring = { mcp = 8, pip = 10, dip = 5 }
little = { mcp = 5, pip = 8, dip = 5 }

[poses.hs_bent]
thumb = { cmc_flex = 12, cmc_abd = 8, mcp = 14, ip = 16 }
fingers = { mcp = 24, pip = 32, dip = 22 }
"#;

/// One step of a schedule: a pose, its move time and its hold time, seconds.
struct Step(&'static str, f64, f64);

impl Sequence {
    /// Every sequence.
    pub const ALL: [Sequence; 3] = [Sequence::OpenClose, Sequence::Power, Sequence::Precision];

    /// The CLI name.
    pub fn name(self) -> &'static str {
        match self {
            Sequence::OpenClose => "open-close",
            Sequence::Power => "power",
            Sequence::Precision => "precision",
        }
    }

    /// From the CLI name.
    pub fn from_name(name: &str) -> Option<Sequence> {
        Sequence::ALL.into_iter().find(|s| s.name() == name)
    }

    /// The number of frames the paper recorded (1000 for Exp. 1-A, 500 for Exp. 1-B).
    pub fn frames(self) -> u32 {
        match self {
            Sequence::OpenClose => 1000,
            Sequence::Power | Sequence::Precision => 500,
        }
    }

    /// The schedule (pose, move, hold), starting in the open pose at t = 0.
    fn steps(self) -> [Step; 3] {
        match self {
            // Closed at 0.40 s, open again by 0.85 s.
            Sequence::OpenClose => [
                Step("open", 0.01, 0.04),
                Step("hs_bent", 0.35, 0.0),
                Step("open", 0.45, 0.1),
            ],
            // The 150 ms closure of Fig. 15 from frame 0, held, then reopened from 0.38 s
            // over 0.12 s.
            Sequence::Power => [
                Step("open", 0.01, 0.0),
                Step("hs_power", 0.15, 0.22),
                Step("open", 0.12, 0.0),
            ],
            Sequence::Precision => [
                Step("open", 0.01, 0.0),
                Step("hs_precision", 0.15, 0.22),
                Step("open", 0.12, 0.0),
            ],
        }
    }

    /// The schedule as a script of the core's format.
    pub fn script_toml(self) -> String {
        let mut text = format!("name = \"hs_{}\"\n{POSES}", self.name().replace('-', "_"));
        for Step(pose, move_s, hold_s) in self.steps() {
            text.push_str(&format!(
                "\n[[step]]\npose = \"{pose}\"\nmove_s = {move_s}\nhold_s = {hold_s}\n"
            ));
        }
        text
    }

    /// The script.
    pub fn script(self) -> Result<Script, OperatorError> {
        Script::from_toml(&self.script_toml(), &format!("<sequence {}>", self.name()))
    }

    /// The subject (`adult_m`) performing this sequence in front of `camera`; `seed` fixes its
    /// tremor phases and onset offsets.
    pub fn operator(self, seed: u64, camera: Camera) -> Result<Operator, OperatorError> {
        Ok(Operator::with_camera(
            Profile::builtin("adult_m")?,
            &self.script()?,
            seed,
            camera,
        ))
    }
}

impl std::fmt::Display for Sequence {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_sequence_parses_and_keeps_its_schedule() {
        for s in Sequence::ALL {
            assert_eq!(Sequence::from_name(s.name()), Some(s));
            let op = s.operator(1, Camera::c920()).unwrap();
            let d = op.duration();
            assert!(d <= f64::from(s.frames()) / 1000.0 + 1e-9, "{s}: {d}");
        }
        assert_eq!(Sequence::from_name("fist"), None);
        // Exp. 1-A is bent most near frame 400.
        let op = Sequence::OpenClose.operator(1, Camera::c920()).unwrap();
        let flex = |t: f64| op.joints(t).middle.pip;
        assert!(flex(0.40) > flex(0.30) && flex(0.40) > flex(0.50));
        assert!(flex(0.0) < 0.05 && flex(0.95) < 0.05);
    }
}
