#!/usr/bin/env python3
"""Weak, noisy detections from MOTChallenge ground truth (for the paper's weak-detector claim):
pedestrians (class 1, consider 1) are missed in bursts and more often when occluded, boxes
jitter in proportion to their size, false positives appear, and scores follow visibility.
Deterministic for a seed. usage: degrade.py GT.txt OUT_det.txt [--seed S] [--miss M]"""
import argparse, math, random

ap = argparse.ArgumentParser()
ap.add_argument("gt"); ap.add_argument("out")
ap.add_argument("--seed", type=int, default=0)
ap.add_argument("--miss", type=float, default=0.2, help="base miss probability")
a = ap.parse_args()
rnd = random.Random(a.seed)
rows = {}
W = H = 0
for line in open(a.gt):
    f, i, x, y, w, h, c, cls, vis = line.strip().split(",")[:9]
    if int(float(c)) == 0 or int(float(cls)) != 1:
        continue
    rows.setdefault(int(f), []).append((int(i), float(x), float(y), float(w), float(h), float(vis)))
    W, H = max(W, float(x) + float(w)), max(H, float(y) + float(h))
bad = {}
out = []
for f in sorted(rows):
    for (i, x, y, w, h, vis) in rows[f]:
        b = bad.get(i, False)
        if rnd.random() < (0.25 if b else 0.04):
            b = not b
        bad[i] = b
        p_miss = 0.9 if b else a.miss + 0.6 * (1 - vis) ** 2
        if rnd.random() < p_miss:
            continue
        jx, jy = rnd.gauss(0, 0.05 * w), rnd.gauss(0, 0.04 * h)
        sw, sh = max(4.0, w * (1 + rnd.gauss(0, 0.06))), max(4.0, h * (1 + rnd.gauss(0, 0.06)))
        s = min(1.0, max(0.05, 0.3 + 0.6 * vis + rnd.gauss(0, 0.1)))
        out.append(f"{f},-1,{x + jx + (w - sw) / 2:.2f},{y + jy + (h - sh) / 2:.2f},{sw:.2f},{sh:.2f},{s:.4f},-1,-1,-1")
    for _ in range(int(rnd.random() < 0.7) + int(rnd.random() < 0.3)):
        w = rnd.uniform(20, 120); h = w * rnd.uniform(2.0, 3.0)
        out.append(f"{f},-1,{rnd.uniform(0, W - w):.2f},{rnd.uniform(0, H - h):.2f},{w:.2f},{h:.2f},{rnd.uniform(0.2, 0.6):.4f},-1,-1,-1")
open(a.out, "w").write("\n".join(out) + "\n")
