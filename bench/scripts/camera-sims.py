#!/usr/bin/env python3
"""Rendered sims seen by a moving camera (`gentrack sim --camera static|pan|zoom|shake`): Super
without frames, with frames but without the camera's shift read from them
(`camera.from_frames=0`), and with it (the default); with `--peers` also the best of the PyPI
peers (ByteTrack, OC-SORT, BoT-SORT from ../shared/tools/peers.py in $PEERS_PY, default
/tmp/peers-venv/bin/python) on the same detections. Mean HOTA over scenes x scene seeds x
tracker seeds, [min, max] of the per-tracker-seed means.

usage: camera-sims.py [--scenes crowd:33,barn:33,crowd:34,barn:34] [--seeds 2] [--variant super]
                      [--cameras static,pan,zoom,shake] [--set NAME=VALUE ...] [--peers]"""
import argparse
import concurrent.futures as cf
import os
import subprocess
import tempfile

import frames

PEERS = ['tf_bytetrack', 'pyx_ocsort', 'rf_botsort']
ap = argparse.ArgumentParser()
ap.add_argument('--scenes', default='crowd:33,barn:33,crowd:34,barn:34')
ap.add_argument('--seeds', type=int, default=2)
ap.add_argument('--variant', default='super')
ap.add_argument('--cameras', default='static,pan,zoom,shake')
ap.add_argument('--frames', type=int, default=300)
ap.add_argument('--set', action='append', default=[])
ap.add_argument('--peers', action='store_true')
ap.add_argument('--cache', default=os.path.join(tempfile.gettempdir(), 'gentrack-frames'))
a = ap.parse_args()
os.makedirs(a.cache, exist_ok=True)
tmp = tempfile.mkdtemp()
py = os.environ.get('PEERS_PY', '/tmp/peers-venv/bin/python')
tool = os.path.join(os.path.dirname(frames.HERE), '..', '..', 'shared', 'tools', 'peers.py')
MODES = [('without frames', False, ['camera.from_frames=0']), ('frames, no shift', True, ['camera.from_frames=0']),
         ('frames and shift', True, [])]


def peer(d, name):
    out = os.path.join(tmp, f'{os.path.basename(d)}-{name}.txt')
    subprocess.run([py, tool, name, os.path.join(d, 'det.txt'), out], check=True, capture_output=True)
    res = subprocess.run([frames.BIN, 'eval', '--gt', os.path.join(d, 'gt.txt'), '--res', out, '--benchmark', 'mot15',
                          '--json'], check=True, capture_output=True, text=True).stdout
    import json
    return json.loads(res)['HOTA']


print('| camera | ' + ' | '.join(m[0] for m in MODES) + (' | best peer |' if a.peers else ' |'))
print('|---' * (len(MODES) + 1 + a.peers) + '|')
for cam in a.cameras.split(','):
    dirs = [frames.render(a.cache, sc, int(sd), a.frames, ['--camera', cam]) for sc, sd in
            (s.split(':') for s in a.scenes.split(','))]
    with cf.ThreadPoolExecutor(os.cpu_count() or 2) as ex:
        jobs = {(m, s, d): ex.submit(frames.hota, d, a.variant, s, fr, a.set + sets, 'default', tmp)
                for m, fr, sets in MODES for s in range(a.seeds) for d in dirs}
        peers = {(d, p): ex.submit(peer, d, p) for d in dirs for p in PEERS} if a.peers else {}
        r = {k: f.result() for k, f in jobs.items()}
        pr = {k: f.result() for k, f in peers.items()}
    row = [cam]
    for m, _, _ in MODES:
        per_seed = [sum(r[(m, s, d)] for d in dirs) / len(dirs) for s in range(a.seeds)]
        row.append('%.2f [%.2f, %.2f]' % (sum(per_seed) / len(per_seed), min(per_seed), max(per_seed)))
    if a.peers:
        row.append('%.2f' % (sum(max(pr[(d, p)] for p in PEERS) for d in dirs) / len(dirs)))
    print('| ' + ' | '.join(row) + ' |', flush=True)
