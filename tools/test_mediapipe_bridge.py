"""Tests of the bridge's message builder on fake MediaPipe results (no camera, no model, no
MediaPipe or OpenCV needed). Run: python3 -m unittest discover -s tools -p 'test_*.py'"""

import json
import math
import os
import sys
import unittest
from types import SimpleNamespace as NS

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import mediapipe_bridge as bridge  # noqa: E402


def fake_hand(label="Right", score=0.93, n=21, bad=None):
    """One hand as MediaPipe Tasks gives it: categories, normalised and world landmarks."""
    image = [
        NS(x=0.4 + 0.01 * i, y=0.6 - 0.01 * i, z=-0.002 * i, visibility=0.0, presence=0.0)
        for i in range(n)
    ]
    world = [NS(x=0.001 * i, y=-0.004 * i, z=0.0005 * i) for i in range(n)]
    if bad is not None:
        image[3].y = bad
    cats = [NS(index=0, score=score, display_name="", category_name=label)]
    return cats, image, world


def fake_result(*hands):
    return NS(
        handedness=[h[0] for h in hands],
        hand_landmarks=[h[1] for h in hands],
        hand_world_landmarks=[h[2] for h in hands],
    )


class BuildMessage(unittest.TestCase):
    def test_builder_needs_neither_opencv_nor_mediapipe(self):
        self.assertNotIn("cv2", sys.modules)
        self.assertNotIn("mediapipe", sys.modules)

    def test_one_hand_in_the_frame_format(self):
        msg = bridge.build_message(fake_result(fake_hand()), 41.5, 3)
        self.assertEqual(set(msg), {"t_ms", "frame", "hands"})
        self.assertEqual((msg["t_ms"], msg["frame"]), (41.5, 3))
        (hand,) = msg["hands"]
        self.assertEqual(set(hand), {"handedness", "score", "landmarks", "world"})
        self.assertEqual(hand["handedness"], "Right")
        self.assertEqual(len(hand["landmarks"]), 21)
        self.assertEqual(len(hand["world"]), 21)
        for got, want in zip(hand["landmarks"][2], [0.42, 0.58, -0.004]):
            self.assertAlmostEqual(got, want)
        self.assertAlmostEqual(hand["world"][20][1], -0.08)

    def test_bad_hands_are_left_out_and_nothing_is_nan(self):
        res = fake_result(
            fake_hand("Left"),
            fake_hand(n=20),
            fake_hand(bad=float("nan")),
            fake_hand(bad=float("inf")),
            fake_hand("Both"),
        )
        msg = bridge.build_message(res, 0.0, 0)
        self.assertEqual([h["handedness"] for h in msg["hands"]], ["Left"])
        data = bridge.encode(msg)
        self.assertNotIn(b"NaN", data)
        self.assertNotIn(b"Infinity", data)
        self.assertEqual(json.loads(data), msg)

    def test_no_hand_is_an_empty_list_and_scores_are_clamped(self):
        self.assertEqual(bridge.build_message(fake_result(), 5, 1)["hands"], [])
        empty = NS(handedness=None, hand_landmarks=None, hand_world_landmarks=None)
        self.assertEqual(bridge.build_message(empty, 5, 1)["hands"], [])
        msg = bridge.build_message(fake_result(fake_hand(score=1.0000001)), 5, 1)
        self.assertEqual(msg["hands"][0]["score"], 1.0)

    def test_bad_time_and_oversize_frames_are_refused(self):
        with self.assertRaises(ValueError):
            bridge.build_message(fake_result(), math.nan, 0)
        with self.assertRaises(ValueError):
            bridge.encode({"t_ms": 0.0, "frame": 0, "hands": [], "pad": "x" * bridge.MAX_FRAME_BYTES})


if __name__ == "__main__":
    unittest.main()
