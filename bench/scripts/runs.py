"""The accuracy suite: one list of runs, used by every script and by .ci/shared-data-check.py.

A run is a sequence and a detector: the four MOT17 sequences in ../shared/data with each of the
three public detectors (FRCNN, SDP, DPM), and the two TUD sequences with their Faster R-CNN
detections. `track()` runs `gentrack track` on one, `score()` scores it with `gentrack eval`
(TrackEval 1.3.0 semantics, checked against TrackEval's own values by the CI check), and
`peer_bars()` reads the best online peer's HOTA and IDF1 per run from the reference TSVs.
"""
import csv, json, os, subprocess, tempfile
from concurrent.futures import ThreadPoolExecutor

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
DATA = os.environ.get('GENTRACK_DATA', os.path.join(ROOT, '..', 'shared', 'data'))
BIN = os.environ.get('GENTRACK_BIN', os.path.join(ROOT, 'target', 'release', 'gentrack'))
MOT17 = ['MOT17-02', 'MOT17-04', 'MOT17-05', 'MOT17-09']
DETECTORS = ['frcnn', 'sdp', 'dpm']


class Run:
    """One run of the suite: `name` as in the reference TSVs (`MOT17-02`, `MOT17-02.sdp`, ...)."""

    def __init__(self, seq, det):
        self.seq, self.det = seq, det
        self.mot17 = seq.startswith('MOT17')
        self.name = seq if det in ('frcnn', 'tud') else f'{seq}.{det}'
        d = os.path.join(DATA, 'mot17' if self.mot17 else 'mot15', seq)
        self.det_path = os.path.join(d, f'det-{det}.csv' if self.mot17 else 'det.txt')
        self.gt = os.path.join(d, 'gt.txt')
        self.benchmark = 'mot17' if self.mot17 else 'mot15'

    def __repr__(self):
        return self.name


RUNS = [Run(s, d) for s in MOT17 for d in DETECTORS] + [Run('TUD-Campus', 'tud'), Run('TUD-Stadtmitte', 'tud')]


def available():
    return os.path.isdir(os.path.join(DATA, 'mot17'))


def track(run, out, variant='super', seed=0, sets=(), preset='default'):
    args = [BIN, 'track', '--det', run.det_path, '--out', out, '--variant', variant, '--seed', str(seed), '--preset', preset]
    for s in sets:
        args += ['--set', s]
    subprocess.run(args, check=True, capture_output=True)


def score(run, res):
    out = subprocess.run([BIN, 'eval', '--gt', run.gt, '--res', res, '--benchmark', run.benchmark, '--json'],
                         check=True, capture_output=True, text=True).stdout
    return json.loads(out)


def evaluate(runs=None, variant='super', seed=0, sets=(), jobs=2, keep=None, preset='default'):
    """Tracks and scores every run; returns {run name: metrics}. With `keep`, result files are
    written there (for TrackEval's combined rows)."""
    runs = runs or RUNS
    tmp = keep or tempfile.mkdtemp()

    def one(run):
        out = os.path.join(tmp, f'{preset}-{variant}-{seed}-{run.name}.txt')
        track(run, out, variant, seed, sets, preset)
        m = score(run, out)
        m['res'] = out
        return run.name, m

    with ThreadPoolExecutor(jobs) as ex:
        return dict(ex.map(one, runs))


def peer_bars():
    """{run name: (best peer HOTA, best peer IDF1, peer name)} over the online peers (Lif_T,
    offline, excluded), from the reference TSVs."""
    ref = os.path.join(DATA, 'reference')
    bars = {}
    for name in ['metrics_mot17_all_detectors.tsv', 'metrics_tud.tsv']:
        with open(os.path.join(ref, name)) as f:
            for r in csv.DictReader(f, delimiter='\t'):
                if r['tracker'] == 'Lif_T' or (r['seq'] == 'COMBINED_SEQ' and name == 'metrics_tud.tsv'):
                    continue
                h, i = 100 * float(r['HOTA']), 100 * float(r['IDF1'])
                b = bars.get(r['seq'], (0.0, 0.0, ''))
                bars[r['seq']] = (max(b[0], h), max(b[1], i), r['tracker'] if h > b[0] else b[2])
    return bars


def best_peers(rs, folder, peers=('tf_bytetrack', 'pyx_ocsort', 'rf_botsort')):
    """{run name: the best HOTA of `peers`} on runs `rs` (their own detections), each peer run
    by ../shared/tools/peers.py in $PEERS_PY (default /tmp/peers-venv/bin/python, made by
    ../shared/tools/setup-eval.sh); results are written under `folder`."""
    py = os.environ.get('PEERS_PY', '/tmp/peers-venv/bin/python')
    tool = os.path.join(os.path.dirname(DATA), 'tools', 'peers.py')

    def one(job):
        peer, r = job
        out = os.path.join(folder, f'{peer}-{r.name}.txt')
        subprocess.run([py, tool, peer, r.det_path, out], check=True, capture_output=True)
        return r.name, score(r, out)['HOTA']
    best = {}
    with ThreadPoolExecutor(2) as ex:
        for name, h in ex.map(one, [(p, r) for p in peers for r in rs]):
            best[name] = max(best.get(name, 0.0), h)
    return best


def drop_tolerance(chosen, base, floor=0.1):
    """How far a held-out sequence may fall before it counts as lowered: `floor`, or twice the
    standard error of the paired per-seed differences (`chosen[s] - base[s]`, the sequence's mean
    HOTA with each seed), whichever is larger. A sequence whose seeds spread by 2-3 HOTA
    (TUD-Campus) is not lowered by a few tenths; one that every seed agrees on is."""
    d = [c - b for c, b in zip(chosen, base)]
    if len(d) < 2:
        return floor
    m = sum(d) / len(d)
    sd = (sum((x - m) ** 2 for x in d) / (len(d) - 1)) ** 0.5
    return max(floor, 2 * sd / len(d) ** 0.5)


def mean(ms, key='HOTA'):
    return sum(m[key] for m in ms.values()) / len(ms)


def combined(ms, te_eval=None, py=None):
    """TrackEval's combined HOTA / IDF1 over the MOT17 runs of `ms` (needs te_eval.py and a
    Python with trackeval: $TE_EVAL, $EVAL_PY); None without them."""
    te_eval = te_eval or os.environ.get('TE_EVAL', os.path.join(ROOT, '..', 'shared', 'tools', 'te_eval.py'))
    py = py or os.environ.get('EVAL_PY', '/tmp/eval-venv/bin/python')
    if not (os.path.exists(te_eval) and os.path.exists(py)):
        return None
    args = [py, te_eval, '--benchmark', 'MOT17']
    for r in RUNS:
        if r.mot17 and r.name in ms:
            args += ['--gt', f'{r.name}={r.gt}', '--res', f'gentrack:{r.name}={ms[r.name]["res"]}']
    o = subprocess.run(args, check=True, capture_output=True, text=True).stdout
    row = [l for l in o.splitlines() if 'COMBINED' in l][0].split()
    return float(row[2]), float(row[6])


def camera_path(mode, frames, width, height, seed):
    """A seeded, smooth camera motion per frame: (scale, du, dv) about the image centre.
    pan: a slow sweep of a tenth of the width and back; zoom: in and out by 15 %; shake: a
    hand-held camera, a random walk of the velocity pulled back to the rest position; turn: a
    vehicle's camera yawing, a third of the width in 45 frames (up to 1.2 % of the width a
    frame), every 150 frames, alternately left and right; swerve: the same turn in 15 frames
    (up to 3.5 %, 67 px a frame at 1920; not in `MOVES`). `augmented` drops the boxes the
    view leaves."""
    import math, random
    rng = random.Random(seed)
    phase = rng.uniform(0, 2 * math.pi)
    out, u, v, vu, vv = [], 0.0, 0.0, 0.0, 0.0
    for f in range(frames + 1):
        if mode == 'pan':
            out.append((1.0, 0.1 * width * math.sin(2 * math.pi * f / 150 + phase), 0.02 * height * math.sin(2 * math.pi * f / 90 + phase)))
        elif mode == 'zoom':
            out.append((1.0 + 0.15 * math.sin(2 * math.pi * f / 200 + phase), 0.0, 0.0))
        elif mode in ('turn', 'swerve'):
            # Each turn eases in and out (a raised cosine), so the speed peaks mid-turn.
            k, t = divmod((f + int(phase / (2 * math.pi) * 150)) % 300, 150)
            x = min(t / (45.0 if mode == 'turn' else 15.0), 1.0)
            step = 0.5 - 0.5 * math.cos(math.pi * x)
            out.append((1.0, width / 3 * (step if k == 0 else 1.0 - step) - width / 6, 0.0))
        elif mode == 'shake':
            vu = 0.7 * vu - 0.05 * u + rng.gauss(0, 0.004 * width)
            vv = 0.7 * vv - 0.05 * v + rng.gauss(0, 0.004 * height)
            u, v = u + vu, v + vv
            out.append((1.0, u, v))
        else:
            raise ValueError(mode)
    return out


MOVES = ('pan', 'zoom', 'shake', 'turn')
# The still-camera sequences the camera paths move.
STILL = [r for r in RUNS if r.seq in ('MOT17-02', 'MOT17-04', 'MOT17-09')]


def moving(folder, seed=0):
    """MOT17-02/04/09 x 3 detectors seen by each camera path of `MOVES`: the moving-camera
    runs of `loso.py --moving` and `prune.py --moving`."""
    return [augmented(r, m, seed, folder) for m in MOVES for r in STILL]


def augmented(run, mode, seed, folder):
    """`run` with its detections and ground truth moved together by `camera_path` (the image
    size from seqinfo.ini or the TUD size), written under `folder`: a moving-camera run."""
    import configparser
    d = os.path.dirname(run.gt)
    ini = os.path.join(d, 'seqinfo.ini')
    width, height, frames = 640, 480, 0
    if os.path.exists(ini):
        c = configparser.ConfigParser()
        c.read(ini)
        s = c['Sequence']
        width, height, frames = int(s['imWidth']), int(s['imHeight']), int(s['seqLength'])
    out = os.path.join(folder, f'{run.name}.{mode}{seed}')
    os.makedirs(out, exist_ok=True)
    rows_gt = [l.strip().split(',') for l in open(run.gt) if l.strip()]
    frames = max(frames, max(int(float(r[0])) for r in rows_gt))
    path = camera_path(mode, frames, width, height, seed)
    cx, cy = width / 2, height / 2

    def move(f, x, y, w, h):
        s, du, dv = path[min(int(f), frames)]
        u, v = x + w / 2, y + h / 2
        u, v = s * (u - cx) + cx + du, s * (v - cy) + cy + dv
        return u - s * w / 2, v - s * h / 2, s * w, s * h

    def seen(x, y, w, h):
        """A box whose centre left the image is gone: a real sequence's ground truth holds
        only what the camera saw (kept, the zoomed runs lost 1.9 HOTA to targets wholly out
        of view, which the entrance penalty rightly lets go)."""
        return 0 <= x + w / 2 < width and 0 <= y + h / 2 < height

    with open(os.path.join(out, 'gt.txt'), 'w') as g:
        for r in rows_gt:
            x, y, w, h = move(r[0], *map(float, r[2:6]))
            if not seen(x, y, w, h):
                continue
            g.write(','.join(r[:2] + [f'{x:.2f}', f'{y:.2f}', f'{w:.2f}', f'{h:.2f}'] + r[6:]) + '\n')
    lines = [l.rstrip('\n') for l in open(run.det_path) if l.strip()]
    det_out = os.path.join(out, os.path.basename(run.det_path))
    with open(det_out, 'w') as o:
        for l in lines:
            r = l.split(',')
            if not r[0].strip().lstrip('-').replace('.', '').isdigit():
                o.write(l + '\n')  # the CSV header
                continue
            xs = 1 if run.mot17 else 2  # CSV: Frame,X,Y,W,H,P; MOT det: frame,id,x,y,w,h,...
            x, y, w, h = move(r[0], *map(float, r[xs:xs + 4]))
            if not seen(x, y, w, h):
                continue
            r[xs:xs + 4] = [f'{x:.2f}', f'{y:.2f}', f'{w:.2f}', f'{h:.2f}']
            o.write(','.join(r) + '\n')
    if os.path.exists(ini):
        import shutil
        shutil.copy(ini, os.path.join(out, 'seqinfo.ini'))
    a = Run(run.seq, run.det)
    a.name, a.det_path, a.gt = f'{run.name}.{mode}{seed}', det_out, os.path.join(out, 'gt.txt')
    return a


def subsampled(run, k, folder):
    """`run` at a k-th of its frame rate: every k-th frame of its detections and ground truth,
    renumbered, written under `folder` (with seqinfo.ini's rate and length divided by k). A
    camera that sends fewer frames, so every target moves k times as far between them."""
    import configparser
    out = os.path.join(folder, f'{run.name}.rate{k}')
    os.makedirs(out, exist_ok=True)

    def frame(f):
        f = int(float(f))
        return str((f - 1) // k + 1) if (f - 1) % k == 0 else None

    with open(os.path.join(out, 'gt.txt'), 'w') as g:
        for l in open(run.gt):
            r = l.strip().split(',')
            if len(r) > 1 and frame(r[0]):
                g.write(','.join([frame(r[0])] + r[1:]) + '\n')
    det_out = os.path.join(out, os.path.basename(run.det_path))
    with open(det_out, 'w') as o:
        for l in open(run.det_path):
            r = l.strip().split(',')
            if not r[0].strip().isdigit():
                o.write(l)  # the CSV header
            elif frame(r[0]):
                o.write(','.join([frame(r[0])] + r[1:]) + '\n')
    ini = os.path.join(os.path.dirname(run.gt), 'seqinfo.ini')
    if os.path.exists(ini):
        c = configparser.ConfigParser()
        c.optionxform = str
        c.read(ini)
        s = c['Sequence']
        s['frameRate'] = str(max(1, round(float(s['frameRate']) / k)))
        s['seqLength'] = str((int(s['seqLength']) - 1) // k + 1)
        with open(os.path.join(out, 'seqinfo.ini'), 'w') as f:
            c.write(f, space_around_delimiters=False)
    a = Run(run.seq, run.det)
    a.name, a.det_path, a.gt = f'{run.name}.rate{k}', det_out, os.path.join(out, 'gt.txt')
    return a


def sims(folder, scenes=('crowd', 'barn'), seeds=(11, 12), frames=300):
    """Synthetic runs (`gentrack sim`, detections with the renderer's jitter, misses and false
    positives, no frames), named `SIM-<scene>.<seed>`: each scene is a sequence of its own for
    leave-one-sequence-out. The seeds are not those of the tests or the sim tables."""
    out = []
    for sc in scenes:
        for sd in seeds:
            d = os.path.join(folder, f'sim-{sc}-{sd}')
            if not os.path.exists(os.path.join(d, 'gt.txt')):
                subprocess.run([BIN, 'sim', '--scene', sc, '--frames', str(frames), '--seed', str(sd), '--out', d],
                               check=True, capture_output=True)
            r = Run(f'SIM-{sc}', 'tud')
            r.name, r.det_path, r.gt, r.benchmark, r.mot17 = f'SIM-{sc}.{sd}', os.path.join(d, 'det.txt'), os.path.join(d, 'gt.txt'), 'mot15', False
            out.append(r)
    return out
