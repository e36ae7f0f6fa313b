#!/usr/bin/env python3
"""Webcam -> MediaPipe hand landmarker -> landmark frames over UDP, for the teleoperation
pipelines of inhand (`inhand teleop uhand run --udp 127.0.0.1:PORT`).

Each camera frame becomes one UDP datagram holding one JSON object, the format of
docs/teleop/core.md section 2.1:

    {"t_ms": 1234.5, "frame": 29, "hands": [{"handedness": "Right", "score": 0.97,
      "landmarks": [[x, y, z], ... 21], "world": [[X, Y, Z], ... 21]}]}

x and y are normalised by the image width and height, z is relative to the wrist in the scale
of x, `world` is in metres. A frame without a hand has `"hands": []`. NaN, infinity and hands
without 21 points are never sent.

Setup (once):

    pip install mediapipe opencv-python
    # the hand landmarker model (about 7.5 MB), into tools/ beside this script:
    curl -L -o tools/hand_landmarker.task \
      https://storage.googleapis.com/mediapipe-models/hand_landmarker/hand_landmarker/float16/latest/hand_landmarker.task

Run:

    python3 tools/mediapipe_bridge.py --port 5005 [--camera 0] [--width 640 --height 480]
        [--model tools/hand_landmarker.task] [--num-hands 1] [--no-mirror]

The image is mirrored (a selfie view) before MediaPipe sees it, since MediaPipe's handedness
assumes a mirrored image; `--no-mirror` turns that off. Stop with Ctrl-C.

The message builder (`build_message`, `encode`) is pure and importable without OpenCV or
MediaPipe installed: both are imported only in `main`.
"""

import argparse
import json
import math
import os
import sys
import time

MAX_FRAME_BYTES = 32 * 1024
LANDMARKS = 21
DEFAULT_MODEL = os.path.join(os.path.dirname(os.path.abspath(__file__)), "hand_landmarker.task")


def _points(landmarks):
    """[[x, y, z], ...] of a landmark list, or None unless it has 21 finite points."""
    pts = [[float(p.x), float(p.y), float(p.z)] for p in landmarks]
    if len(pts) != LANDMARKS or not all(math.isfinite(v) for p in pts for v in p):
        return None
    return pts


def build_message(result, t_ms, frame):
    """The frame dict of a MediaPipe Tasks `HandLandmarkerResult` (or any object with its
    `handedness`, `hand_landmarks` and `hand_world_landmarks` lists). Hands with a missing
    label, a wrong point count or a non-finite value are left out."""
    hands = []
    handedness = list(getattr(result, "handedness", None) or [])
    image = list(getattr(result, "hand_landmarks", None) or [])
    world = list(getattr(result, "hand_world_landmarks", None) or [])
    for i, lms in enumerate(image):
        if i >= len(handedness) or i >= len(world) or not handedness[i]:
            continue
        best = max(handedness[i], key=lambda c: float(c.score))
        label = best.category_name
        score = float(best.score)
        if label not in ("Left", "Right") or not math.isfinite(score):
            continue
        pts = _points(lms)
        wpts = _points(world[i])
        if pts is None or wpts is None:
            continue
        hands.append(
            {
                "handedness": label,
                "score": min(max(score, 0.0), 1.0),
                "landmarks": pts,
                "world": wpts,
            }
        )
    t_ms = float(t_ms)
    if not math.isfinite(t_ms) or t_ms < 0:
        raise ValueError(f"t_ms = {t_ms}: must be finite and >= 0")
    return {"t_ms": t_ms, "frame": int(frame), "hands": hands}


def encode(message):
    """The datagram of a frame dict: compact JSON, no NaN, at most MAX_FRAME_BYTES."""
    data = json.dumps(message, allow_nan=False, separators=(",", ":")).encode("utf-8")
    if len(data) > MAX_FRAME_BYTES:
        raise ValueError(f"frame of {len(data)} bytes is over the {MAX_FRAME_BYTES}-byte limit")
    return data


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--port", type=int, default=5005)
    ap.add_argument("--camera", type=int, default=0)
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    ap.add_argument("--model", default=DEFAULT_MODEL)
    ap.add_argument("--num-hands", type=int, default=1)
    ap.add_argument("--no-mirror", action="store_true")
    args = ap.parse_args(argv)

    if not os.path.isfile(args.model):
        sys.exit(f"{args.model}: no model file; see the download command in this script's docstring")
    import socket

    import cv2  # imported here so that the builder needs neither
    import mediapipe as mp
    from mediapipe.tasks import python as mp_tasks
    from mediapipe.tasks.python import vision

    options = vision.HandLandmarkerOptions(
        base_options=mp_tasks.BaseOptions(model_asset_path=args.model),
        running_mode=vision.RunningMode.VIDEO,
        num_hands=args.num_hands,
        min_hand_detection_confidence=0.5,
        min_hand_presence_confidence=0.5,
        min_tracking_confidence=0.5,
    )
    cap = cv2.VideoCapture(args.camera)
    cap.set(cv2.CAP_PROP_FRAME_WIDTH, args.width)
    cap.set(cv2.CAP_PROP_FRAME_HEIGHT, args.height)
    if not cap.isOpened():
        sys.exit(f"camera {args.camera} cannot be opened")
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    start = time.monotonic()
    last_ts = -1
    frame = 0
    with vision.HandLandmarker.create_from_options(options) as landmarker:
        try:
            while True:
                ok, bgr = cap.read()
                if not ok:
                    sys.exit("camera read failed")
                t_ms = (time.monotonic() - start) * 1000.0
                if not args.no_mirror:
                    bgr = cv2.flip(bgr, 1)
                rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
                image = mp.Image(image_format=mp.ImageFormat.SRGB, data=rgb)
                # VIDEO mode needs strictly increasing integer time stamps.
                ts = max(int(t_ms), last_ts + 1)
                last_ts = ts
                result = landmarker.detect_for_video(image, ts)
                sock.sendto(encode(build_message(result, t_ms, frame)), (args.host, args.port))
                frame += 1
        except KeyboardInterrupt:
            pass
        finally:
            cap.release()


if __name__ == "__main__":
    main()
