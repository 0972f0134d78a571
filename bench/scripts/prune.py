#!/usr/bin/env python3
"""The rule for keeping rules, applied to a set of rules together: starting from the defaults,
each round judges every remaining rule against its off value in the current context (the mean
HOTA over every run of the suite, and leave-one-sequence-out as in loso.py) and turns off the
one whose removal raises the mean most among those that fail; it stops when every remaining
rule passes. Rules interact, so one at a time against the defaults is not enough.

A held-out sequence counts as lowered when it loses more than --tolerance (0.1 HOTA) or twice the
standard error of its per-seed differences, whichever is larger (runs.drop_tolerance): smaller
differences are noise.

usage: prune.py [--seeds 0,1,2,3] [--moving] [--tolerance 0.1] NAME=OFF [NAME=OFF ...]
  e.g. prune.py gate.growth=0 output.innovation=1 weak.border_age_step=0"""
import argparse, tempfile
import runs

ap = argparse.ArgumentParser()
ap.add_argument('rules', nargs='+')
ap.add_argument('--seeds', default='0,1,2,3')
ap.add_argument('--sims', action='store_true', help='add synthetic crowd and barn runs (runs.sims)')
ap.add_argument('--moving', action='store_true')
ap.add_argument('--tolerance', type=float, default=0.1,
                help='a held-out drop smaller than this is within the seed spread of a sequence mean (about 0.1 HOTA over seeds 0-3; MOT17-05 per seed: sd 0.13)')
a = ap.parse_args()
seeds = [int(s) for s in a.seeds.split(',')]
suite = list(runs.RUNS)
if a.moving:
    tmp = tempfile.mkdtemp()
    suite += runs.moving(tmp)
if a.sims:
    suite += runs.sims(tempfile.mkdtemp())
seqs = sorted({r.seq for r in suite})
cache = {}

def per_seed(sets):
    key = tuple(sorted(sets))
    if key not in cache:
        cache[key] = [{n: m['HOTA'] for n, m in runs.evaluate(suite, seed=s, sets=list(sets)).items()} for s in seeds]
    return cache[key]

def hota(sets):
    ps = per_seed(sets)
    return {n: sum(h[n] for h in ps) / len(ps) for n in ps[0]}

def seed_means(sets, seq):
    return [mean(h, [seq]) for h in per_seed(sets)]

def mean(h, among=None):
    v = [x for n, x in h.items() if among is None or n.split('.')[0] in among]
    return sum(v) / len(v)

off = dict(r.split('=') for r in a.rules)
removed = []
while True:
    ctx = [f'{k}={v}' for k, v in off.items() if k in removed]
    on_h = hota(ctx)
    verdicts = []
    for name in off:
        if name in removed:
            continue
        off_h = hota(ctx + [f'{name}={off[name]}'])
        gain = mean(on_h) - mean(off_h)
        loso = []
        for held in seqs:
            rest = [s for s in seqs if s != held]
            keep = mean(on_h, rest) > mean(off_h, rest)
            chosen, chosen_sets = (on_h, ctx) if keep else (off_h, ctx + [f'{name}={off[name]}'])
            # The rule is judged against being off: with `held` unseen, does the choice lower it?
            tol = runs.drop_tolerance(seed_means(chosen_sets, held), seed_means(ctx + [f'{name}={off[name]}'], held), a.tolerance)
            loso.append((held, mean(chosen, [held]) - mean(off_h, [held]), tol))
        ok = gain > 0 and all(d > -t for _, d, t in loso)
        verdicts.append((name, gain, ok, loso))
        bad = ', '.join(f'{h} {d:+.2f} (tolerance {t:.2f})' for h, d, t in loso if d <= -t)
        print(f"  {name}: on {mean(on_h):.2f} vs off {mean(off_h):.2f} ({gain:+.2f}) {'passes' if ok else 'FAILS'}{' (held out: ' + bad + ')' if bad else ''}")
    failing = [v for v in verdicts if not v[2]]
    print(f"context off: {', '.join(removed) or 'none'}; mean {mean(on_h):.2f}")
    if not failing:
        break
    worst = min(failing, key=lambda v: v[1])
    print(f"-> turn off {worst[0]}\n")
    removed.append(worst[0])
print(f"\nkept: {', '.join(n for n in off if n not in removed) or 'none'}; turned off: {', '.join(removed) or 'none'}")
