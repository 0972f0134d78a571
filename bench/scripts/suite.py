#!/usr/bin/env python3
"""The accuracy suite in one table per variant: every run of runs.RUNS (4 MOT17 sequences x 3
detectors, TUD-Campus, TUD-Stadtmitte) tracked with one parameter set, its HOTA / IDF1 / MOTA /
IDSW / ATA (means over the seeds, with the HOTA range) beside the best online peer's HOTA /
IDF1, the mean over runs and, with TrackEval installed ($EVAL_PY, default
/tmp/eval-venv/bin/python; ../shared/tools/te_eval.py), the 12-run combined MOT17 row per seed.
With several variants it checks the order Super >= Strengthen >= Simple on the combined HOTA of
each seed (on the mean over runs without TrackEval).

usage: suite.py [--variants super] [--seeds 0,1,2,3] [--set NAME=VALUE ...]"""
import argparse
import runs

ap = argparse.ArgumentParser()
ap.add_argument('--variants', default='super')
ap.add_argument('--seeds', default='0')
ap.add_argument('--set', action='append', default=[])
ap.add_argument('--preset', default='default', help='default or paper (Params::paper)')
ap.add_argument('--sims', action='store_true', help='add the synthetic runs (runs.sims)')
a = ap.parse_args()
bars = runs.peer_bars()
seeds = [int(s) for s in a.seeds.split(',')]
variants = a.variants.split(',')
headline = {}
suite = list(runs.RUNS)
if a.sims:
    import tempfile
    suite += runs.sims(tempfile.mkdtemp())
for v in variants:
    per_seed = [runs.evaluate(suite, variant=v, seed=s, sets=a.set, preset=a.preset) for s in seeds]
    print(f'\n{v} ({a.preset}), seeds {a.seeds}' + (f", {' '.join(a.set)}" if a.set else ''))
    print('| run | HOTA | (range) | IDF1 | MOTA | IDSW | ATA | best peer HOTA / IDF1 | above |')
    print('|---|---|---|---|---|---|---|---|---|')
    below = 0
    for r in suite:
        ms = [p[r.name] for p in per_seed]
        avg = {k: sum(m[k] for m in ms) / len(ms) for k in ['HOTA', 'IDF1', 'MOTA', 'IDSW', 'ATA']}
        lo, hi = min(m['HOTA'] for m in ms), max(m['HOTA'] for m in ms)
        ph, pi, who = bars.get(r.name, (0.0, 0.0, 'none'))
        ok = avg['HOTA'] > ph and avg['IDF1'] > pi
        below += not ok
        print(f"| {r.name} | {avg['HOTA']:.2f} | {lo:.2f}-{hi:.2f} | {avg['IDF1']:.2f} | {avg['MOTA']:.2f} | {avg['IDSW']:.0f} | {avg['ATA']:.2f} | {ph:.2f} / {pi:.2f} ({who}) | {'yes' if ok else 'NO'} |")
    means = [runs.mean(p) for p in per_seed]
    print(f"mean HOTA over {len(suite)} runs: {sum(means) / len(means):.2f} (per seed {', '.join(f'{m:.2f}' for m in means)}); runs below their peer bar: {below}")
    comb = [runs.combined(p) for p in per_seed]
    if all(comb):
        h, i = sum(c[0] for c in comb) / len(comb), sum(c[1] for c in comb) / len(comb)
        print(f"12-run MOT17 combined (TrackEval): HOTA {h:.2f}, IDF1 {i:.2f} (per seed {', '.join(f'{c[0]:.2f}' for c in comb)}); best peer {bars['COMBINED_SEQ'][0]:.2f} / {bars['COMBINED_SEQ'][1]:.2f}")
        headline[v] = [c[0] for c in comb]
    else:
        headline[v] = means
order = [v for v in ['super', 'strengthen', 'simple'] if v in headline]
if len(order) > 1:
    holds = [all(headline[order[k]][s] >= headline[order[k + 1]][s] for k in range(len(order) - 1)) for s in range(len(seeds))]
    print(f"\n{' >= '.join(order)} holds on {sum(holds)} of {len(seeds)} seeds")
