#!/usr/bin/env python3
"""Instructions the step costs, counted by callgrind: the measure of a speed change on a VM
whose timings move 10-20 % between runs (criterion's figures are the ones the bars name).

usage: bench/scripts/instructions.py [--only NAME,...]

Counts the instructions of `Tracker::step_traced` (the whole step, sampling and PSO included)
under `valgrind --tool=callgrind` for each workload and prints millions in all and per frame:
MOT17-04 FRCNN, first 300 frames, each variant (skipped without ../shared/data); a grid of
1000 targets, 30 frames, Super; the sim crowd rendered at 1080p, 40 frames, Super with its
frames. Deterministic: the same build gives the same counts. Needs valgrind (apt-get install
valgrind).
"""
import argparse
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import runs  # noqa: E402

BIN = runs.BIN
STEP = 'gentrack::tracker::Tracker::step_traced'


def grid(path, n=1000, frames=30):
    """The criterion group `targets`' grid (bench/benches/step.rs): n people in rows, moving
    a pixel a frame."""
    cols = math.ceil(math.sqrt(n))
    with open(path, 'w') as f:
        f.write('Frame,X_UL,Y_UL,W,H,PDET\n')
        for fr in range(frames):
            for i in range(n):
                f.write(f'{fr + 1},{20 + (i % cols) * 60 + fr:.1f},{20 + (i // cols) * 110:.1f},30,80,0.9\n')


def mot17_head(path, frames=300):
    src = os.path.join(runs.DATA, 'mot17', 'MOT17-04', 'det-frcnn.csv')
    if not os.path.exists(src):
        return False
    with open(src) as f, open(path, 'w') as out:
        for k, line in enumerate(f):
            if k == 0 or int(line.split(',', 1)[0]) <= frames:
                out.write(line)
    return True


def count(args, tmp):
    out = os.path.join(tmp, 'cg.out')
    p = subprocess.run(['valgrind', '--tool=callgrind', f'--callgrind-out-file={out}', f'--toggle-collect={STEP}',
                        BIN, 'track', *args, '--out', os.path.join(tmp, 'res.txt')],
                       capture_output=True, text=True, check=True)
    m = re.search(r'refs:\s+([\d,]+)', p.stderr)
    return int(m.group(1).replace(',', ''))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--only', default='', help='comma-separated workload names')
    a = ap.parse_args()
    if not shutil.which('valgrind'):
        sys.exit('valgrind is not installed (apt-get install valgrind)')
    only = set(filter(None, a.only.split(',')))
    with tempfile.TemporaryDirectory() as tmp:
        work = []
        head = os.path.join(tmp, 'mot17-04-300.csv')
        if mot17_head(head):
            for v in ['simple', 'strengthen', 'super']:
                work.append((f'mot17_04_300/{v}', 300, ['--det', head, '--variant', v]))
        else:
            print('skipping MOT17-04: ../shared/data is absent')
        g = os.path.join(tmp, 'grid.csv')
        grid(g)
        work.append(('grid_1000/super', 30, ['--det', g, '--variant', 'super']))
        crowd = os.path.join(tmp, 'crowd')
        subprocess.run([BIN, 'sim', '--scene', 'crowd', '--frames', '40', '--seed', '2', '--out', crowd, '--render'],
                       check=True, stdout=subprocess.DEVNULL)
        work.append(('crowd_1080p_40/super_frames', 40,
                     ['--det', os.path.join(crowd, 'det.txt'), '--variant', 'super', '--frames', crowd]))
        print('| workload | M instructions | per frame (M) |')
        print('|---|---|---|')
        for name, frames, args in work:
            if only and name not in only:
                continue
            n = count(args, tmp)
            print(f'| {name} | {n / 1e6:.1f} | {n / 1e6 / frames:.3f} |', flush=True)


if __name__ == '__main__':
    main()
