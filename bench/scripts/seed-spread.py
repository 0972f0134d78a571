#!/usr/bin/env python3
"""How much the accuracy table depends on the seed: tracks every public sequence with each
variant and seeds 0..N-1 (default 8), scores each run with `gentrack eval`, and prints per
variant and sequence the mean, min and max HOTA and the mean IDF1. With TE_EVAL (path to
te_eval.py) it adds TrackEval's combined MOT17 HOTA per seed and the number of seeds on which
the combined order Super >= Strengthen >= Simple holds.

usage: [TE_EVAL=../shared/tools/te_eval.py] bench/scripts/seed-spread.py [SEEDS]"""
import json, os, subprocess, sys, tempfile
root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
data = os.environ.get('GENTRACK_DATA', os.path.join(root, '..', 'shared', 'data'))
te = os.environ.get('TE_EVAL')
py = os.environ.get('EVAL_PY', '/tmp/eval-venv/bin/python')
b = os.path.join(root, 'target', 'release', 'gentrack')
n = int(sys.argv[1]) if len(sys.argv) > 1 else 8
seqs = [('MOT17-02', 'mot17'), ('MOT17-04', 'mot17'), ('MOT17-05', 'mot17'), ('MOT17-09', 'mot17'),
        ('TUD-Campus', 'mot15'), ('TUD-Stadtmitte', 'mot15')]
variants = ['simple', 'strengthen', 'super']
tmp = tempfile.mkdtemp()
res = {}  # (variant, seq) -> [(hota, idf1)] by seed
te_args = [py, te or '', '--benchmark', 'MOT17']
for s, bench in seqs:
    d = os.path.join(data, bench, s)
    det = os.path.join(d, 'det-frcnn.csv' if bench == 'mot17' else 'det.txt')
    if bench == 'mot17':
        te_args += ['--gt', f'{s}={os.path.join(d, "gt.txt")}']
    for v in variants:
        for seed in range(n):
            out = os.path.join(tmp, f'{v}-{seed}-{s}.txt')
            subprocess.run([b, 'track', '--det', det, '--out', out, '--variant', v, '--seed', str(seed)], check=True)
            m = json.loads(subprocess.run([b, 'eval', '--gt', os.path.join(d, 'gt.txt'), '--res', out, '--benchmark',
                                           bench, '--json'], check=True, capture_output=True, text=True).stdout)
            res.setdefault((v, s), []).append((m['HOTA'], m['IDF1']))
            if bench == 'mot17':
                te_args += ['--res', f'{v}-{seed}:{s}={out}']

print(f'Seeds 0..{n - 1}. HOTA mean [min, max] / IDF1 mean')
print()
print('| sequence | ' + ' | '.join(variants) + ' |')
print('|---|' + '---|' * len(variants))
for s, _ in seqs:
    cells = []
    for v in variants:
        h = [x[0] for x in res[(v, s)]]
        f = [x[1] for x in res[(v, s)]]
        cells.append(f'{sum(h) / n:.2f} [{min(h):.2f}, {max(h):.2f}] / {sum(f) / n:.2f}')
    print(f'| {s} | ' + ' | '.join(cells) + ' |')
if te:
    o = subprocess.run(te_args, check=True, capture_output=True, text=True).stdout
    comb = {}
    for line in o.splitlines():
        w = line.split()
        if len(w) > 2 and w[1] == 'COMBINED_SEQ':
            v, seed = w[0].rsplit('-', 1)
            comb[(v, int(seed))] = float(w[2])
    cells = []
    for v in variants:
        h = [comb[(v, k)] for k in range(n)]
        cells.append(f'{sum(h) / n:.2f} [{min(h):.2f}, {max(h):.2f}]')
    print('| MOT17 combined (TrackEval) | ' + ' | '.join(cells) + ' |')
    order = sum(comb[('super', k)] >= comb[('strengthen', k)] >= comb[('simple', k)] for k in range(n))
    print()
    print(f'Combined order Super >= Strengthen >= Simple holds on {order} of {n} seeds;')
    print('per seed (simple / strengthen / super): ' +
          ', '.join(f'{k}: {comb[("simple", k)]:.2f} / {comb[("strengthen", k)]:.2f} / {comb[("super", k)]:.2f}'
                    for k in range(n)))
