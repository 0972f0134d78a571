#!/usr/bin/env python3
"""Prints the markdown table of bench/README.md: variant x sequence x (HOTA, IDF1, MOTA, IDSW,
ATA, step p50) on the public MOT17 FRCNN and TUD detections, scored by `gentrack eval`
(TrackEval semantics), plus TrackEval-style combined rows over the MOT17 sequences. Each
sequence is tracked three times; the step p50 is the median of the three runs' p50s (the
machine is noisy) and the three outputs must be identical (determinism)."""
import json, os, subprocess, sys, tempfile
root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
data = os.environ.get('GENTRACK_DATA', os.path.join(root, '..', 'shared', 'data'))
te = os.environ.get('TE_EVAL')  # optional: path to te_eval.py for the combined rows
py = os.environ.get('EVAL_PY', '/tmp/eval-venv/bin/python')
b = os.path.join(root, 'target', 'release', 'gentrack')
seqs = [('MOT17-02', 'mot17'), ('MOT17-04', 'mot17'), ('MOT17-05', 'mot17'), ('MOT17-09', 'mot17'),
        ('TUD-Campus', 'mot15'), ('TUD-Stadtmitte', 'mot15')]
tmp = tempfile.mkdtemp()
print('| variant | sequence | HOTA | IDF1 | MOTA | IDSW | ATA | step p50 (us) |')
print('|---|---|---|---|---|---|---|---|')
for v in ['simple', 'strengthen', 'super']:
    comb = []
    for s, bench in seqs:
        d = os.path.join(data, 'mot17' if bench == 'mot17' else 'mot15', s)
        det = os.path.join(d, 'det-frcnn.csv' if bench == 'mot17' else 'det.txt')
        out = os.path.join(tmp, f'{v}-{s}.txt'); st = os.path.join(tmp, 'st.json')
        p50s, outs = [], []
        for k in range(3):
            subprocess.run([b, 'track', '--det', det, '--out', out, '--variant', v, '--stats', st], check=True)
            p50s.append(json.load(open(st))['step_us']['p50'])
            outs.append(open(out).read())
        assert outs[0] == outs[1] == outs[2], f'{v} {s}: runs differ'
        m = json.loads(subprocess.run([b, 'eval', '--gt', os.path.join(d, 'gt.txt'), '--res', out, '--benchmark', bench, '--json'],
                                      check=True, capture_output=True, text=True).stdout)
        p50 = sorted(p50s)[1]
        print(f"| {v} | {s} | {m['HOTA']:.2f} | {m['IDF1']:.2f} | {m['MOTA']:.2f} | {m['IDSW']} | {m['ATA']:.2f} | {p50:.1f} |")
        if bench == 'mot17':
            comb.append((s, os.path.join(d, 'gt.txt'), out))
    if te:
        args = [py, te, '--benchmark', 'MOT17']
        for s, g, r in comb:
            args += ['--gt', f'{s}={g}', '--res', f'{v}:{s}={r}']
        o = subprocess.run(args, check=True, capture_output=True, text=True).stdout
        row = [l for l in o.splitlines() if 'COMBINED' in l][0].split()
        print(f"| {v} | MOT17 combined (TrackEval) | {row[2]} | {row[6]} | {row[5]} | {row[7]} | {row[10]} | |")
