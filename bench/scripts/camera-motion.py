#!/usr/bin/env python3
"""Moving-camera runs: MOT17-02/04/09 (all three detectors) with their detections and ground
truth moved together by a seeded pan, zoom, shake or turn (runs.camera_path), plus the real moving
camera of MOT17-05, each tracked with and without camera-motion compensation (`--off`, by
default `camera.min_tracks=0`: no estimate and no following), and with `--peers` the best of
the PyPI peers (ByteTrack, OC-SORT, BoT-SORT from ../shared/tools/peers.py, in $PEERS_PY,
default /tmp/peers-venv/bin/python, made by ../shared/tools/setup-eval.sh) on the same runs.

usage: camera-motion.py [--variant super] [--seeds 0] [--modes static,pan,zoom,shake,turn] [--set NAME=VALUE ...] [--off NAME=VALUE] [--peers]"""
import argparse, tempfile
import runs

PEERS = ['tf_bytetrack', 'pyx_ocsort', 'rf_botsort']
ap = argparse.ArgumentParser()
ap.add_argument('--variant', default='super')
ap.add_argument('--seeds', default='0')
ap.add_argument('--set', action='append', default=[])
ap.add_argument('--off', default='camera.min_tracks=0', help='the setting that turns compensation off')
ap.add_argument('--modes', default=','.join(('static',) + runs.MOVES), help='camera paths (runs.camera_path), static for none')
ap.add_argument('--peers', action='store_true', help='add the best peer per run (mean of the per-run best)')
a = ap.parse_args()
tmp = tempfile.mkdtemp()


def best_peer(rs):
    best = runs.best_peers(rs, tmp, PEERS)
    return sum(best.values()) / len(best)


def row(label, rs):
    off = runs.evaluate(rs, a.variant, 0, a.set + [a.off])
    on = runs.evaluate(rs, a.variant, 0, a.set)
    m = lambda ms, k: sum(x[k] for x in ms.values()) / len(ms)
    peer = f" | {best_peer(rs):.2f}" if a.peers else ''
    print(f"| {label} | {len(rs)} | {m(off, 'HOTA'):.2f} | {m(on, 'HOTA'):.2f} | {m(off, 'IDF1'):.2f} | {m(on, 'IDF1'):.2f}{peer} |", flush=True)


print('| camera | runs | HOTA without | HOTA with | IDF1 without | IDF1 with |' + (' best peer HOTA |' if a.peers else ''))
print('|---|---|---|---|---|---|' + ('---|' if a.peers else ''))
base = runs.STILL
for mode in a.modes.split(','):
    for seed in [int(s) for s in a.seeds.split(',')]:
        rs = base if mode == 'static' else [runs.augmented(r, mode, seed, tmp) for r in base]
        row(mode if mode == 'static' else f'{mode} (seed {seed})', rs)
        if mode == 'static':
            break
row('MOT17-05 (a real walking camera)', [r for r in runs.RUNS if r.seq == 'MOT17-05'])
