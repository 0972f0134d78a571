#!/usr/bin/env python3
"""Lower frame rates: every run of the suite with only every k-th frame (runs.subsampled), so
every target and camera moves k times as far between frames, as from a camera that sends 15 or
10 frames a second. Super (tracker seeds 0-1) against the best of the PyPI peers on the same
runs (ByteTrack, OC-SORT, BoT-SORT from ../shared/tools/peers.py, in $PEERS_PY, default
/tmp/peers-venv/bin/python, made by ../shared/tools/setup-eval.sh).

usage: frame-rate.py [--rates 1,2,3] [--seeds 0,1] [--set NAME=VALUE ...]"""
import argparse, tempfile
import runs

PEERS = ['tf_bytetrack', 'pyx_bytetrack', 'pyx_ocsort', 'rf_botsort']
ap = argparse.ArgumentParser()
ap.add_argument('--rates', default='1,2,3')
ap.add_argument('--seeds', default='0,1')
ap.add_argument('--set', action='append', default=[])
a = ap.parse_args()
tmp = tempfile.mkdtemp()
seeds = [int(s) for s in a.seeds.split(',')]

print('| frames kept | runs | Super HOTA | best peer HOTA | lead | runs behind the peer |')
print('|---|---|---|---|---|---|')
for k in [int(x) for x in a.rates.split(',')]:
    rs = list(runs.RUNS) if k == 1 else [runs.subsampled(r, k, tmp) for r in runs.RUNS]
    per = [runs.evaluate(rs, seed=s, sets=a.set) for s in seeds]
    ours = {r.name: sum(p[r.name]['HOTA'] for p in per) / len(per) for r in rs}
    peer = runs.best_peers(rs, tmp, PEERS)
    behind = [r.name.replace(f'.rate{k}', '') for r in rs if ours[r.name] <= peer[r.name]]
    m, pm = sum(ours.values()) / len(rs), sum(peer.values()) / len(rs)
    print(f"| 1 in {k} | {len(rs)} | {m:.2f} | {pm:.2f} | {m - pm:+.2f} | {', '.join(behind) or 'none'} |", flush=True)
