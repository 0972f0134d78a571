#!/usr/bin/env python3
"""The accuracy suite in one table: every run of runs.RUNS (4 MOT17 sequences x 3 detectors,
TUD-Campus, TUD-Stadtmitte) tracked with one variant and parameter set, its HOTA / IDF1 /
MOTA / IDSW / ATA beside the best online peer's HOTA / IDF1, the mean over runs and, with
TrackEval installed ($EVAL_PY, $TE_EVAL), the 12-run combined MOT17 row.

usage: suite.py [--variant super] [--seeds 0,1,2,3] [--set NAME=VALUE ...] [--json FILE]"""
import argparse, json, sys
import runs

ap = argparse.ArgumentParser()
ap.add_argument('--variant', default='super')
ap.add_argument('--seeds', default='0')
ap.add_argument('--set', action='append', default=[])
ap.add_argument('--json')
a = ap.parse_args()
bars = runs.peer_bars()
seeds = [int(s) for s in a.seeds.split(',')]
per_seed = [runs.evaluate(variant=a.variant, seed=s, sets=a.set) for s in seeds]
print(f'| run | HOTA | IDF1 | MOTA | IDSW | ATA | best peer HOTA / IDF1 | above |')
print('|---|---|---|---|---|---|---|---|')
below = 0
for r in runs.RUNS:
    ms = [p[r.name] for p in per_seed]
    avg = {k: sum(m[k] for m in ms) / len(ms) for k in ['HOTA', 'IDF1', 'MOTA', 'IDSW', 'ATA']}
    ph, pi, who = bars[r.name]
    ok = avg['HOTA'] > ph and avg['IDF1'] > pi
    below += not ok
    print(f"| {r.name} | {avg['HOTA']:.2f} | {avg['IDF1']:.2f} | {avg['MOTA']:.2f} | {avg['IDSW']:.0f} | {avg['ATA']:.2f} | {ph:.2f} / {pi:.2f} ({who}) | {'yes' if ok else 'NO'} |")
means = [runs.mean(p) for p in per_seed]
print(f"\nmean HOTA over {len(runs.RUNS)} runs: {sum(means) / len(means):.2f} (seeds {a.seeds}: {', '.join(f'{m:.2f}' for m in means)}); runs below their peer bar: {below}")
comb = [runs.combined(p) for p in per_seed]
if all(comb):
    h = sum(c[0] for c in comb) / len(comb)
    i = sum(c[1] for c in comb) / len(comb)
    print(f"12-run MOT17 combined (TrackEval): HOTA {h:.2f}, IDF1 {i:.2f}; best peer {bars['COMBINED_SEQ'][0]:.2f} / {bars['COMBINED_SEQ'][1]:.2f}")
if a.json:
    json.dump({'seeds': seeds, 'runs': [{k: v for k, v in p.items()} for p in per_seed], 'combined': comb}, open(a.json, 'w'))
