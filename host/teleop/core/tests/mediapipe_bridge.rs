//! `tools/mediapipe_bridge.py` and the Rust parser speak the same format
//! (docs/teleop/core.md section 2.1): the bridge's own message builder, run by `python3` on
//! fake MediaPipe results, produces datagrams that `Frame::parse` accepts with the values put
//! in. The Python unit tests run here too. Needs `python3` (fails, does not skip, without it);
//! needs neither MediaPipe nor OpenCV (their imports are blocked to prove it).

use std::path::PathBuf;
use std::process::Command;

use inhand_teleop::landmarks::{Frame, Handedness};

fn tools() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../tools")
}

fn python(args: &[&str]) -> String {
    let out = Command::new("python3")
        .args(args)
        .current_dir(tools())
        .output()
        .unwrap_or_else(|e| panic!("python3 is needed by this test and could not be run: {e}"));
    assert!(
        out.status.success(),
        "python3 {args:?} failed:\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

const FAKE: &str = r#"
import sys
sys.modules["cv2"] = None        # any import of these now fails
sys.modules["mediapipe"] = None
from types import SimpleNamespace as NS
import mediapipe_bridge as b

def hand(label, score, dx):
    image = [NS(x=0.3 + dx + 0.01 * i, y=0.7 - 0.02 * i, z=-0.003 * i) for i in range(21)]
    world = [NS(x=0.002 * i, y=-0.005 * i, z=0.001 * i) for i in range(21)]
    return [NS(category_name=label, score=score)], image, world

def result(*hands):
    return NS(handedness=[h[0] for h in hands], hand_landmarks=[h[1] for h in hands],
              hand_world_landmarks=[h[2] for h in hands])

nan = hand("Right", 0.9, 0.0)
nan[1][5].x = float("nan")
for msg in [b.build_message(result(hand("Right", 0.96, 0.0)), 41.666, 1),
            b.build_message(result(hand("Left", 0.8, 0.2), hand("Right", 0.99, 0.0)), 83.3, 2),
            b.build_message(result(), 125.0, 3),
            b.build_message(result(nan), 166.7, 4)]:
    sys.stdout.write(b.encode(msg).decode() + "\n")
"#;

#[test]
fn the_bridge_builder_output_parses_with_the_rust_parser() {
    let out = python(&["-c", FAKE]);
    let frames: Vec<Frame> = out
        .lines()
        .map(|l| Frame::parse(l.as_bytes()).unwrap_or_else(|e| panic!("{e}: {l}")))
        .collect();
    assert_eq!(frames.len(), 4);
    let f = &frames[0];
    assert_eq!((f.t_ms(), f.frame()), (41.666, 1));
    let h = &f.hands()[0];
    assert_eq!(h.handedness(), Handedness::Right);
    assert_eq!(h.score(), 0.96);
    assert_eq!(h.presence(), None);
    assert!((h.landmarks()[10][0] - 0.4).abs() < 1e-12);
    assert!((h.landmarks()[10][1] - 0.5).abs() < 1e-12);
    assert!((h.landmarks()[10][2] + 0.03).abs() < 1e-12);
    assert!((h.world()[20][1] + 0.1).abs() < 1e-12);
    let two = frames[1].hands();
    assert_eq!(
        [two[0].handedness(), two[1].handedness()],
        [Handedness::Left, Handedness::Right]
    );
    assert!(frames[2].hands().is_empty());
    assert!(frames[3].hands().is_empty(), "a hand with NaN is not sent");
}

#[test]
fn the_python_unit_tests_pass() {
    python(&["-m", "unittest", "discover", "-s", ".", "-p", "test_*.py"]);
}
