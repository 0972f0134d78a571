#!/usr/bin/env python3
"""What appearance from frames does: renders sim scenes, tracks each with every variant and
tracker seeds 0..N-1, with and without the frames, and prints mean HOTA per scene and over all
scenes as `mean [min, max]` over the tracker seeds (the seed spread).

usage: bench/scripts/frames.py [--scenes crowd:31,barn:31] [--seeds 4] [--variants ...]
                               [--set name=value ...] [--preset paper] [--sim-args=--hard]
                               [--json FILE]

`--json FILE` also writes every run's HOTA (variant, frames yes/no, tracker seed, scene), for
comparing two settings scene by scene.

Scene seeds are the renderer's; pick ones not used for choosing a parameter when judging it.
"""
import argparse
import concurrent.futures as cf
import json
import os
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
BIN = os.environ.get('GENTRACK_BIN', os.path.join(HERE, '..', '..', 'target', 'release', 'gentrack'))


def render(folder, scene, seed, frames, extra):
    out = os.path.join(folder, f'{scene}-{seed}' + ''.join(x.strip('-') for x in extra))
    if not os.path.exists(os.path.join(out, 'gt.txt')):
        subprocess.run([BIN, 'sim', '--scene', scene, '--frames', str(frames), '--seed', str(seed), '--out', out,
                        '--render', *extra], check=True, stdout=subprocess.DEVNULL)
    return out


def hota(d, variant, seed, frames, sets, preset, tmp):
    res = os.path.join(tmp, f'{os.path.basename(d)}-{variant}-{seed}-{frames}.txt')
    args = [BIN, 'track', '--det', os.path.join(d, 'det.txt'), '--out', res, '--variant', variant, '--seed', str(seed),
            '--preset', preset]
    for s in sets:
        args += ['--set', s]
    if frames:
        args += ['--frames', d]
    subprocess.run(args, check=True, stderr=subprocess.DEVNULL)
    out = subprocess.run([BIN, 'eval', '--gt', os.path.join(d, 'gt.txt'), '--res', res, '--benchmark', 'mot15',
                          '--json'], check=True, capture_output=True, text=True).stdout
    return json.loads(out)['HOTA']


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--scenes', default='crowd:31,barn:31,crowd:32,barn:32')
    ap.add_argument('--seeds', type=int, default=4)
    ap.add_argument('--frames', type=int, default=300)
    ap.add_argument('--variants', default='simple,strengthen,super')
    ap.add_argument('--with', dest='modes', default='no,yes', help='no,yes: without and/or with frames')
    ap.add_argument('--set', action='append', default=[])
    ap.add_argument('--preset', default='default', help='default or paper (`gentrack track --preset`)')
    ap.add_argument('--sim-args', default='', help="extra `gentrack sim` arguments, e.g. --sim-args=--hard (or \"--alike --posts\")")
    ap.add_argument('--cache', default=os.path.join(tempfile.gettempdir(), 'gentrack-frames'))
    ap.add_argument('--jobs', type=int, default=os.cpu_count() or 2)
    ap.add_argument('--json', help='also write every run as JSON here')
    a = ap.parse_args()
    os.makedirs(a.cache, exist_ok=True)
    extra = a.sim_args.split()
    scenes = [s.split(':') for s in a.scenes.split(',')]
    dirs = [render(a.cache, sc, int(sd), a.frames, extra) for sc, sd in scenes]
    tmp = tempfile.mkdtemp()
    jobs = {}
    with cf.ThreadPoolExecutor(a.jobs) as ex:
        for v in a.variants.split(','):
            for m in a.modes.split(','):
                for s in range(a.seeds):
                    for d in dirs:
                        jobs[(v, m, s, d)] = ex.submit(hota, d, v, s, m == 'yes', a.set, a.preset, tmp)
    r = {k: f.result() for k, f in jobs.items()}
    if a.json:
        with open(a.json, 'w') as f:
            json.dump([{'variant': v, 'frames': m, 'seed': s, 'scene': os.path.basename(d), 'hota': h}
                       for (v, m, s, d), h in r.items()], f, indent=1)
    kinds = sorted({os.path.basename(d).split('-')[0] for d in dirs})
    head = [f'{k} {m}' for m in a.modes.split(',') for k in kinds + ['all']]
    print('| variant | ' + ' | '.join(h.replace(' no', ' without frames').replace(' yes', ' with frames')
                                       for h in head) + ' |')
    print('|---' * (len(head) + 1) + '|')
    for v in a.variants.split(','):
        row = [v]
        for m in a.modes.split(','):
            for k in kinds + ['all']:
                ds = [d for d in dirs if k == 'all' or os.path.basename(d).split('-')[0] == k]
                per_seed = [sum(r[(v, m, s, d)] for d in ds) / len(ds) for s in range(a.seeds)]
                row.append('%.2f [%.2f, %.2f]' % (sum(per_seed) / len(per_seed), min(per_seed), max(per_seed)))
        print('| ' + ' | '.join(row) + ' |')
    sys.stdout.flush()


if __name__ == '__main__':
    main()
