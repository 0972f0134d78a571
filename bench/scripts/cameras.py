#!/usr/bin/env python3
"""Cameras per box: `load` (a real gentrackd process, paced 30 fps detectors of the sim crowd, a
consumer per camera) swept over the number of cameras, without frames and with 1080p and 720p
RGB frames. Prints one markdown row per run: lists sent and seen back, lists the daemon lost,
e2e (capture -> consumer) p50 as the mean over cameras and p99 as the worst camera, the daemon's
CPU per camera in cores, and its resident memory (anonymous, the rest being shared frames).

A camera is served while every list comes back and e2e p99 stays under the 33 ms between two
lists; the knee is the first count where that fails.

usage: cameras.py [--secs 20] [--plain 1,4,8,16,32] [--p1080 1,2,4,8] [--p720 1,2,4,8]
(run from the repository root after `cargo build --release`)"""
import argparse, os, re, subprocess

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
LOAD = os.path.join(ROOT, 'target', 'release', 'load')
DAEMON = os.path.join(ROOT, 'target', 'release', 'gentrackd')

ap = argparse.ArgumentParser()
ap.add_argument('--secs', type=int, default=20)
ap.add_argument('--plain', default='1,4,8,16,32')
ap.add_argument('--p1080', default='1,2,4,8')
ap.add_argument('--p720', default='1,2,4,8')
a = ap.parse_args()


def run(cameras, height):
    args = [LOAD, '--daemon', DAEMON, '--cameras', str(cameras), '--secs', str(a.secs), '--rss-every', '100000']
    if height:
        args += ['--frames', '--frame-height', str(height)]
    out = subprocess.run(args, capture_output=True, text=True, timeout=a.secs * 10 + 120).stdout
    rows = [l.split('|')[1:-1] for l in out.splitlines() if l.startswith('| live')]
    sent = sum(int(r[1]) for r in rows)
    seen = sum(int(r[2]) for r in rows)
    lost = sum(int(r[4]) for r in rows)
    p50 = sum(float(r[5]) for r in rows) / len(rows)
    p99 = max(float(r[6]) for r in rows)
    cpu = float(re.search(r'\(([\d.]+) per camera\)', out).group(1))
    m = re.search(r'max (\d+) \(anon (\d+)\)', out)
    rss, anon = int(m.group(1)), int(m.group(2))
    served = seen == sent and p99 < 1e6 / 30
    frames = f'{height}p' if height else 'none'
    print(f'| {cameras} | {frames} | {seen} / {sent} | {lost} | {p50 / 1000:.2f} | {p99 / 1000:.2f} | '
          f'{cpu:.3f} | {rss / 1024:.0f} / {anon / 1024:.0f} | {"yes" if served else "no"} |', flush=True)


print('| cameras | frames | lists back / sent | lost | e2e p50 ms | p99 ms (worst) | cores a camera | RSS / anon MiB | served |')
print('|---|---|---|---|---|---|---|---|---|')
for n in a.plain.split(','):
    run(int(n), None)
for n in a.p1080.split(','):
    run(int(n), 1080)
for n in a.p720.split(','):
    run(int(n), 720)
