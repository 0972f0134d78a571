#!/usr/bin/env python3
"""Moving-camera runs: MOT17-02/04/09 (all three detectors) with their detections and ground
truth moved together by a seeded pan, zoom or shake (runs.camera_path), plus the real moving
camera of MOT17-05, each tracked with and without camera-motion compensation.

usage: camera-motion.py [--variant super] [--seeds 0] [--set NAME=VALUE ...]"""
import argparse, tempfile
import runs

ap = argparse.ArgumentParser()
ap.add_argument('--variant', default='super')
ap.add_argument('--seeds', default='0')
ap.add_argument('--set', action='append', default=[])
ap.add_argument('--off', default='camera_min_tracks=0', help='the setting that turns compensation off')
a = ap.parse_args()
tmp = tempfile.mkdtemp()
base = [r for r in runs.RUNS if r.seq in ('MOT17-02', 'MOT17-04', 'MOT17-09')]
print('| camera | runs | HOTA without | HOTA with | IDF1 without | IDF1 with |')
print('|---|---|---|---|---|---|')
for mode in ['static', 'pan', 'zoom', 'shake']:
    for seed in [int(s) for s in a.seeds.split(',')]:
        rs = base if mode == 'static' else [runs.augmented(r, mode, seed, tmp) for r in base]
        off = runs.evaluate(rs, a.variant, 0, a.set + [a.off])
        on = runs.evaluate(rs, a.variant, 0, a.set)
        m = lambda ms, k: sum(x[k] for x in ms.values()) / len(ms)
        print(f"| {mode} (seed {seed}) | {len(rs)} | {m(off, 'HOTA'):.2f} | {m(on, 'HOTA'):.2f} | {m(off, 'IDF1'):.2f} | {m(on, 'IDF1'):.2f} |")
        if mode == 'static':
            break
real = [r for r in runs.RUNS if r.seq == 'MOT17-05']
off = runs.evaluate(real, a.variant, 0, a.set + [a.off])
on = runs.evaluate(real, a.variant, 0, a.set)
m = lambda ms, k: sum(x[k] for x in ms.values()) / len(ms)
print(f"| MOT17-05 (a real walking camera) | 3 | {m(off, 'HOTA'):.2f} | {m(on, 'HOTA'):.2f} | {m(off, 'IDF1'):.2f} | {m(on, 'IDF1'):.2f} |")
