"""A synthetic detector: grey frames with bright moving blocks and their detections. Needs only
the iceoryx2 wheel; used by the Python -> Rust test.

usage: python -m gentrack_detector.synthetic --camera NAME --iox-prefix P [--frames N] [--fps F]"""

import argparse
import os
import sys
import time

from .publisher import DetectorPublisher, monotonic_ns
from .wire import PIXEL_GRAY8


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--camera", required=True)
    # One prefix convention with the Rust tools: --iox-prefix, else GENTRACK_IOX_PREFIX, else
    # gentrack_ (--prefix is the old spelling).
    ap.add_argument("--iox-prefix", "--prefix", dest="prefix", default=os.environ.get("GENTRACK_IOX_PREFIX", "gentrack_"))
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--fps", type=float, default=30.0)
    ap.add_argument("--wait", type=float, default=20.0, help="seconds to wait for gentrackd")
    a = ap.parse_args()
    w, h = 320, 240
    pub = DetectorPublisher(a.camera, a.prefix, max_frame_bytes=w * h)
    t0 = time.monotonic()
    while not pub.daemon_connected():
        if time.monotonic() - t0 > a.wait:
            print("no gentrackd subscribed", file=sys.stderr)
            return 1
        time.sleep(0.02)
    objects = [(20.0, 40.0, 2.0, 30, 60), (200.0, 120.0, -1.5, 40, 70)]
    for f in range(1, a.frames + 1):
        img = bytearray([40]) * (w * h)
        boxes = []
        for x0, y0, vx, bw, bh in objects:
            x = int(x0 + vx * f) % (w - bw)
            for yy in range(int(y0), int(y0) + bh):
                img[yy * w + x: yy * w + x + bw] = bytes([200 if (xx // 4) % 2 else 120 for xx in range(bw)])
            boxes.append((x, y0, bw, bh, 0.9, 1))
        cap = pub.publish_frame(f, img, w, h, w, PIXEL_GRAY8)
        pub.publish_detections(f, cap, boxes, (w, h))
        time.sleep(1.0 / a.fps)
    return 0


if __name__ == "__main__":
    sys.exit(main())
