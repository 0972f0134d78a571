#!/usr/bin/env python3
"""The rule for keeping rules: a parameter value (a rule switched on, a value changed) stays
only if it raises the mean HOTA over every run of the suite AND passes leave-one-sequence-out:
for each sequence (all of its detectors), the value chosen on the other sequences alone must
not lower that sequence's mean HOTA against the baseline by more than its tolerance: --tolerance
(0.1 HOTA) or twice the standard error of the per-seed differences, whichever is larger
(runs.drop_tolerance).

usage: loso.py NAME BASE V1 [V2 ...] [--variant super] [--seeds 0,1] [--set OTHER=VALUE ...] [--moving]
               [--sims] [--rates] [--builds]
  e.g. loso.py birth_containment 0 0.7     (the rule off, and on at its default)
       loso.py build /tmp/before/gentrack target/release/gentrack --builds   (a change of code:
       BASE and the values are `gentrack` binaries, built without and with it)

Prints the per-sequence mean HOTA of every value, the value chosen with each sequence held out
and what it does to that sequence, and the verdict. Exit status 0 when the best value over all
runs is not the baseline and passes leave-one-sequence-out, 1 otherwise (keep the baseline)."""
import argparse, sys, tempfile
import runs

ap = argparse.ArgumentParser()
ap.add_argument('name')
ap.add_argument('base')
ap.add_argument('values', nargs='+')
ap.add_argument('--variant', default='super')
ap.add_argument('--seeds', default='0')
ap.add_argument('--set', action='append', default=[])
ap.add_argument('--tolerance', type=float, default=0.1,
                help='a held-out drop smaller than this is within the seed spread of a sequence mean')
ap.add_argument('--sims', action='store_true', help='add synthetic crowd and barn runs (runs.sims)')
ap.add_argument('--moving', action='store_true',
                help='add the moving-camera runs: MOT17-02/04/09 x 3 detectors panned, zoomed, shaken and turned (runs.moving)')
ap.add_argument('--builds', action='store_true',
                help='BASE and the values are paths of gentrack binaries (NAME only labels them)')
ap.add_argument('--rates', action='store_true',
                help='add every run at half its frame rate (runs.subsampled): the same sequences, twice the motion a frame')
a = ap.parse_args()
if a.builds:
    runs.BIN = a.base  # the sims are made by the baseline build (any build makes the same)
suite = list(runs.RUNS)
if a.rates:
    suite += [runs.subsampled(r, 2, tempfile.mkdtemp()) for r in runs.RUNS]
if a.moving:
    tmp = tempfile.mkdtemp()
    suite += runs.moving(tmp)
seeds = [int(s) for s in a.seeds.split(',')]
values = [a.base] + a.values
if a.sims:
    suite += runs.sims(tempfile.mkdtemp())
seqs = sorted({r.seq for r in suite})

# HOTA[value][run] averaged over seeds, and per seed.
hota, per_seed = {}, {}
for v in values:
    acc = {}
    per_seed[v] = []
    if a.builds:
        runs.BIN = v
    for s in seeds:
        got = runs.evaluate(suite, variant=a.variant, seed=s, sets=a.set + ([] if a.builds else [f'{a.name}={v}']))
        per_seed[v].append({name: m['HOTA'] for name, m in got.items()})
        for name, m in got.items():
            acc[name] = acc.get(name, 0.0) + m['HOTA'] / len(seeds)
    hota[v] = acc

def seed_means(v, seq):
    out = []
    for h in per_seed[v]:
        ms = [x for n, x in h.items() if n.split('.')[0] == seq]
        out.append(sum(ms) / len(ms))
    return out

def seq_mean(v, seq):
    ms = [h for n, h in hota[v].items() if n.split('.')[0] == seq]
    return sum(ms) / len(ms)

def mean_over(v, seq_list):
    # Mean over runs (each run weighs the same) of the given sequences.
    ms = [h for n, h in hota[v].items() if n.split('.')[0] in seq_list]
    return sum(ms) / len(ms)

print(f'{a.name}: mean HOTA per sequence (runs averaged), seeds {a.seeds}')
print('| value | ' + ' | '.join(seqs) + ' | all runs |')
print('|---' * (len(seqs) + 2) + '|')
for v in values:
    print(f'| {v} | ' + ' | '.join(f'{seq_mean(v, s):.2f}' for s in seqs) + f' | {mean_over(v, seqs):.2f} |')
best = max(values, key=lambda v: mean_over(v, seqs))
print(f'\nbest over all runs: {best} ({mean_over(best, seqs):.2f} vs baseline {mean_over(a.base, seqs):.2f})')
ok = best != a.base and mean_over(best, seqs) > mean_over(a.base, seqs)
for held in seqs:
    rest = [s for s in seqs if s != held]
    chosen = max(values, key=lambda v: mean_over(v, rest))
    d = seq_mean(chosen, held) - seq_mean(a.base, held)
    tol = runs.drop_tolerance(seed_means(chosen, held), seed_means(a.base, held), a.tolerance)
    verdict = 'ok' if d > -tol else 'LOWERS it'
    ok = ok and d > -tol
    print(f'held out {held}: chosen {chosen}, {held} {seq_mean(a.base, held):.2f} -> {seq_mean(chosen, held):.2f} ({d:+.2f}, tolerance {tol:.2f}) {verdict}')
print(f"\nverdict: {'keep ' + best if ok else 'keep the baseline ' + a.base}")
sys.exit(0 if ok else 1)
