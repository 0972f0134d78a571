"""A real detector: OpenCV 4's built-in HOG people detector (no model download) on a video,
publishing each frame (BGR8) and its detections into gentrack.

usage: python -m gentrack_detector.hog_video --camera NAME [--video PATH] [--iox-prefix P]
                                              [--fps F] [--max-frames N]

The default video is the pedestrian clip Debian's opencv-doc package ships. Needs
``opencv-python-headless<5`` (5.x dropped HOGDescriptor) beside the iceoryx2 wheel."""

import argparse
import os
import sys
import time

import cv2

from .publisher import DetectorPublisher, monotonic_ns
from .wire import PIXEL_BGR8

DEFAULT_VIDEO = "/usr/share/doc/opencv-doc/examples/data/vtest.avi"


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--camera", required=True)
    ap.add_argument("--video", default=DEFAULT_VIDEO)
    # One prefix convention with the Rust tools: --iox-prefix, else GENTRACK_IOX_PREFIX, else
    # gentrack_ (--prefix is the old spelling).
    ap.add_argument("--iox-prefix", "--prefix", dest="prefix", default=os.environ.get("GENTRACK_IOX_PREFIX", "gentrack_"))
    ap.add_argument("--fps", type=float, default=0.0, help="pace (0: as fast as detection runs)")
    ap.add_argument("--max-frames", type=int, default=0)
    ap.add_argument("--wait", type=float, default=30.0, help="seconds to wait for gentrackd")
    a = ap.parse_args()
    cap = cv2.VideoCapture(a.video)
    if not cap.isOpened():
        print(f"{a.video}: cannot open video", file=sys.stderr)
        return 1
    w, h = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
    hog = cv2.HOGDescriptor()
    hog.setSVMDetector(cv2.HOGDescriptor_getDefaultPeopleDetector())
    pub = DetectorPublisher(a.camera, a.prefix, max_frame_bytes=w * h * 3)
    t0 = time.monotonic()
    while not pub.daemon_connected():
        if time.monotonic() - t0 > a.wait:
            print("no gentrackd subscribed", file=sys.stderr)
            return 1
        time.sleep(0.05)
    frame_id = 0
    start = time.monotonic()
    while True:
        ok, img = cap.read()
        if not ok or (a.max_frames and frame_id >= a.max_frames):
            break
        frame_id += 1
        captured = monotonic_ns()
        rects, weights = hog.detectMultiScale(img, winStride=(8, 8), padding=(8, 8), scale=1.05)
        # detectMultiScale's SVM margins are unbounded; squash them into [0, 1].
        boxes = [
            (float(x), float(y), float(bw), float(bh), float(1.0 / (1.0 + pow(2.718281828, -float(s)))), 1)
            for (x, y, bw, bh), s in zip(rects, list(weights) if len(rects) else [])
        ]
        pub.publish_frame(frame_id, img.tobytes(), w, h, w * 3, PIXEL_BGR8)
        pub.publish_detections(frame_id, captured, boxes, (w, h))
        if a.fps > 0:
            due = start + frame_id / a.fps
            time.sleep(max(0.0, due - time.monotonic()))
    print(f"published {frame_id} frames from {a.video}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
