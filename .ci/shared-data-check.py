#!/usr/bin/env python3
"""Checks against ../shared/data (run by .ci/run when it exists):
1. `gentrack eval` on every reference result file agrees with the TrackEval values in
   reference/*.tsv within 0.05 points (HOTA, DetA, AssA, MOTA, IDF1, ATA) and exactly on counts.
2. Super on the public detections meets the accuracy bars: MOT17-04 HOTA >= 58 and IDF1 >= 66,
   and on each MOT17 sequence beats the best online peer's HOTA and IDF1 from
   metrics_mot17_visible.tsv, and on TUD-Stadtmitte the best peer of metrics_tud.tsv (TUD-Campus,
   known to be below, is printed; see bench/README.md).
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

# 2. Accuracy bars for Super with the default parameters: above the best peer on each sequence
# (MOT17's from metrics_mot17_visible.tsv, TUD's from metrics_tud.tsv), and MOT17-04 >= 58 / 66.
# Every bar is met (bench/README.md); a bar once met must stay met.
peers = {}
for name in ['metrics_mot17_visible.tsv', 'metrics_tud.tsv']:
    for r in tsv(name):
        if r['tracker'] != 'Lif_T' and r['seq'] != 'COMBINED_SEQ':
            p = peers.setdefault(r['seq'], [0, 0])
            p[0] = max(p[0], 100 * float(r['HOTA'])); p[1] = max(p[1], 100 * float(r['IDF1']))
tmp = os.environ.get('TMPDIR', '/tmp')
sequences = [(s, 'mot17', 'det-frcnn.csv') for s in ['MOT17-02', 'MOT17-04', 'MOT17-05', 'MOT17-09']]
sequences += [(s, 'mot15', 'det.txt') for s in ['TUD-Campus', 'TUD-Stadtmitte']]
for seq, bench, det in sequences:
    out = os.path.join(tmp, f'gentrack-ci-{seq}.txt')
    subprocess.run([bin_, 'track', '--det', os.path.join(data, bench, seq, det), '--out', out], check=True)
    m = ev(os.path.join(data, bench, seq, 'gt.txt'), out, bench)
    ph, pi = peers[seq]
    ok = m['HOTA'] > ph and m['IDF1'] > pi
    if seq == 'MOT17-04':
        ok = ok and m['HOTA'] >= 58 and m['IDF1'] >= 66
    note = 'ok' if ok else 'BELOW'
    print(f"super {seq}: HOTA {m['HOTA']:.2f} IDF1 {m['IDF1']:.2f} (best peer {ph:.2f} / {pi:.2f}) {note}")
    if not ok:
        fail.append(f'super {seq} below the bar')
if fail:
    print('\n'.join(['FAIL: ' + f for f in fail]))
    sys.exit(1)
print('shared-data check passed')
