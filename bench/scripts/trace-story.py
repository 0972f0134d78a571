#!/usr/bin/env python3
"""The story of every identity switch and lost track, from a trace and the ground truth.

usage: gentrack track --det D --out R [--frames F] --trace T.jsonl
       bench/scripts/trace-story.py --trace T.jsonl --gt gt.txt [--iou 0.5] [--context 3]

Each ground-truth target is followed through the reported tracks that cover it (IoU >= --iou).
A switch is a change of the covering track; a loss is a run of frames where the target is in
the ground truth and no reported track covers it. For each, the frames around it tell what the
tracks did: state, prediction, the swarm's best and its fitness terms (history, exploration,
social, appearance; h* the highest history fitness, which recovery is judged by), match and
cost, penalty, age, recovery, expiry. The summary counts how each old track ended: expired,
unmatched while the target was detected nearby, or taken over.
"""
import argparse
import collections
import json


def iou(a, b):
    x1, y1 = max(a[0], b[0]), max(a[1], b[1])
    x2, y2 = min(a[0] + a[2], b[0] + b[2]), min(a[1] + a[3], b[1] + b[3])
    i = max(0.0, x2 - x1) * max(0.0, y2 - y1)
    u = a[2] * a[3] + b[2] * b[3] - i
    return i / u if u > 0 else 0.0


def line(r):
    s = f"    f{r['frame']:>5} uid {r['uid']:>4} id {r['id']} {r['state']:<6} pen {r['penalty']:.2f} age {r['age']:>2} miss {r['misses']:>2}"
    if r['matched']:
        s += f" | det {r['matched']['det']} cost {r['matched']['cost']:.3f} motion {r['matched']['motion']:.3f}"
    else:
        s += ' | unmatched'
    if r['best']:
        b = r['best']
        s += f" | best f {b['fitness']:.3f} (h {b['history']:.3f} p {b['exploration']:.3f} i {b['social']:.3f} s {b['appearance']:.3f})"
        if b.get('best_history') is not None:
            s += f" h* {b['best_history']:.3f}"
    if r['recovered']:
        s += ' recovered'
    if r['expired']:
        s += ' EXPIRED'
    if not r['reported']:
        s += ' (not reported)'
    return s


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--trace', required=True)
    ap.add_argument('--gt', required=True)
    ap.add_argument('--iou', type=float, default=0.5)
    ap.add_argument('--context', type=int, default=3)
    ap.add_argument('--max', type=int, default=20, help='stories printed (all are counted)')
    a = ap.parse_args()
    by_frame = collections.defaultdict(list)
    by_uid = collections.defaultdict(dict)
    for l in open(a.trace):
        r = json.loads(l)
        by_frame[r['frame']].append(r)
        by_uid[r['uid']][r['frame']] = r
    gt = collections.defaultdict(dict)
    for l in open(a.gt):
        c = l.strip().split(',')
        if len(c) >= 6 and (len(c) < 7 or float(c[6]) != 0):
            gt[int(float(c[1]))][int(c[0])] = [float(x) for x in c[2:6]]
    stories, endings = [], collections.Counter()
    for gid, frames in sorted(gt.items()):
        cover, lost_since = None, None
        for f in sorted(frames):
            cands = [(iou(r['box'], frames[f]), r) for r in by_frame.get(f, []) if r['reported']]
            best = max(cands, key=lambda x: x[0], default=(0.0, None))
            uid = best[1]['uid'] if best[0] >= a.iou else None
            if uid is None:
                lost_since = lost_since or f
                continue
            if cover is not None and uid != cover:
                old = by_uid[cover]
                last = max(k for k in old if k <= f)
                end = 'expired' if old[last]['expired'] else 'alive, lost the target' if last == f else 'gone'
                endings[end] += 1
                stories.append((f'target {gid}: switch at frame {f}, track {cover} -> {uid} (old track {end})',
                                [old.get(k) for k in range(f - a.context, f + 1)] +
                                [by_uid[uid].get(k) for k in range(f - a.context, f + 1)]))
            elif lost_since is not None and f - lost_since > a.context:
                stories.append((f'target {gid}: uncovered frames {lost_since}-{f - 1}, then track {uid}',
                                [by_uid[cover].get(k) for k in range(lost_since - 1, lost_since + a.context)] if cover else []))
                endings['lost, found again'] += 1
            cover, lost_since = uid, None
    for title, recs in stories[:a.max]:
        print(title)
        for r in recs:
            if r:
                print(line(r))
    print(f'\n{len(stories)} stories; how the old track ended: {dict(endings)}')


if __name__ == '__main__':
    main()
