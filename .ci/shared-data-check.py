#!/usr/bin/env python3
"""Checks against ../shared/data (run by .ci/run when it exists):
1. `gentrack eval` on every reference result file agrees with the TrackEval values in
   reference/*.tsv within 0.05 points (HOTA, DetA, AssA, MOTA, IDF1, ATA) and exactly on counts.
2. Super with its defaults on every run of the suite (4 MOT17 sequences x 3 detectors, TUD)
   stays at or above its committed figures (bench/accuracy-floors.tsv, a ratchet); runs below
   their best online peer are reported.
Exit status 1 on any failure."""
import csv, json, os, subprocess, sys

root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
data = os.environ.get('GENTRACK_DATA', os.path.join(root, '..', 'shared', 'data'))
bin_ = os.path.join(root, 'target', 'release', 'gentrack')
ref = os.path.join(data, 'reference')
fail = []

def tsv(name):
    with open(os.path.join(ref, name)) as f:
        return list(csv.DictReader(f, delimiter='\t'))

def ev(gt, res, bench):
    out = subprocess.run([bin_, 'eval', '--gt', gt, '--res', res, '--benchmark', bench, '--json'],
                         check=True, capture_output=True, text=True).stdout
    return json.loads(out)

def gt_of(seq):
    if seq.startswith('MOT17'):
        s = seq[:8]
        return os.path.join(data, 'mot17', s, 'gt.txt'), 'mot17'
    return os.path.join(data, 'mot15', seq, 'gt.txt'), 'mot15'

def compare(row, res_path, label):
    gt, bench = gt_of(row['seq'])
    m = ev(gt, res_path, bench)
    for k in ['HOTA', 'DetA', 'AssA', 'MOTA', 'IDF1', 'ATA']:
        if abs(m[k] - 100 * float(row[k])) > 0.05:
            fail.append(f'{label}: {k} {m[k]:.3f} vs TrackEval {100*float(row[k]):.3f}')
    for k, r in [('IDSW', 'IDSW'), ('FP', 'CLR_FP'), ('FN', 'CLR_FN')]:
        if m[k] != int(float(row[r])):
            fail.append(f'{label}: {k} {m[k]} vs TrackEval {row[r]}')
    print(f'eval agrees: {label}' if not any(f.startswith(label) for f in fail) else f'eval DISAGREES: {label}')

# 1. Evaluator against the reference values.
rows = {(r['tracker'], r['seq']): r for name in ['metrics_mot17_04.tsv', 'metrics_tud.tsv', 'metrics_mot17_visible.tsv'] for r in tsv(name)}
for fn in sorted(os.listdir(os.path.join(ref, 'results'))):
    tracker, seq = fn[:-4].split('.', 1)
    key = {'motmetrics_test': 'py-motmetrics_test'}.get(tracker, tracker)
    r = rows.get((key, seq)) or rows.get((key, seq.replace('-FRCNN', '')))
    if r:
        compare(r, os.path.join(ref, 'results', fn), f'{tracker} {seq}')
for fn in sorted(os.listdir(os.path.join(ref, 'lif_t'))):
    seq = fn[:-4]
    r = rows.get(('Lif_T', seq)) or rows.get(('Lif_T', seq.replace('-FRCNN', '')))
    if r:
        compare(r, os.path.join(ref, 'lif_t', fn), f'Lif_T {seq}')

# 2. Accuracy: Super with its defaults on every run of the suite (bench/scripts/runs.py, the
# one list of runs). A ratchet: any run whose HOTA or IDF1 falls below its committed figure in
# bench/accuracy-floors.tsv fails; runs still below their best online peer are reported
# without failing. After a change that raises a figure, write the new floors with
# `python3 .ci/shared-data-check.py --write-floors`.
sys.path.insert(0, os.path.join(root, 'bench', 'scripts'))
import runs
floors_path = os.path.join(root, 'bench', 'accuracy-floors.tsv')
got = runs.evaluate()
bars = runs.peer_bars()
if '--write-floors' in sys.argv:
    with open(floors_path, 'w') as f:
        f.write('run\tHOTA\tIDF1\n')
        for r in runs.RUNS:
            f.write(f"{r.name}\t{got[r.name]['HOTA']:.3f}\t{got[r.name]['IDF1']:.3f}\n")
    print(f'wrote {floors_path}')
floors = {r['run']: r for r in csv.DictReader(open(floors_path), delimiter='\t')}
below_peer = []
for r in runs.RUNS:
    m, fl = got[r.name], floors[r.name]
    ph, pi, who = bars[r.name]
    ok_floor = m['HOTA'] >= float(fl['HOTA']) - 0.005 and m['IDF1'] >= float(fl['IDF1']) - 0.005
    above = m['HOTA'] > ph and m['IDF1'] > pi
    if not above:
        below_peer.append(r.name)
    print(f"super {r.name}: HOTA {m['HOTA']:.2f} IDF1 {m['IDF1']:.2f} (floor {float(fl['HOTA']):.2f} / {float(fl['IDF1']):.2f}; best peer {ph:.2f} / {pi:.2f} {who}) {'ok' if ok_floor else 'BELOW ITS FLOOR'}{'' if above else ', below the peer'}")
    if not ok_floor:
        fail.append(f'super {r.name} below its committed floor')
print(f"mean HOTA over {len(runs.RUNS)} runs: {runs.mean(got):.2f}")
if below_peer:
    print(f"runs still below their best peer (reported, not failed): {', '.join(below_peer)}")
if fail:
    print('\n'.join(['FAIL: ' + f for f in fail]))
    sys.exit(1)
print('shared-data check passed')
