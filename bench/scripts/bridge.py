#!/usr/bin/env python3
"""The Zenoh bridge's cost: the extra hop and what one bridge carries.

hop:        gentrack replay (sim crowd, 30 fps) -> gentrackd -> local tap, and -> gentrack
            bridge -> Zenoh TCP on loopback -> remote tap, in the same run; capture-to-receipt
            latency of both taps, round by round (the remote one on CLOCK_REALTIME, same host).
throughput: C cameras at F fps through one gentrackd and one bridge, one remote tap per
            camera: lists the remote taps received and missed, the bridge's CPU and memory.

usage: bench/scripts/bridge.py hop [--rounds 3] [--frames 900]
       bench/scripts/bridge.py throughput [--cameras 1,4,8,16] [--fps 30] [--secs 20]
"""

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
BIN = os.path.join(ROOT, "target", "release")


def free_port():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    p = s.getsockname()[1]
    s.close()
    return p


def run(*args, **kw):
    return subprocess.Popen([os.path.join(BIN, args[0]), *args[1:]], **kw)


def cpu_s(pid):
    """User + system CPU seconds of a process."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def rss_mib(pid):
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return 0.0


def wait_for(proc, text, limit=30):
    """Reads proc's stderr lines until one contains text."""
    t0 = time.time()
    while time.time() - t0 < limit:
        line = proc.stderr.readline()
        if text in line:
            return
    raise SystemExit(f"no {text!r} within {limit} s")


def hop_round(a, r, with_bridge):
    """One run: the local tap's latency, and the remote tap's when with_bridge."""
    d = tempfile.mkdtemp()
    p = f"gtbr{os.getpid()}_{r}_{int(with_bridge)}_"
    ep = f"tcp/127.0.0.1:{free_port()}"
    subprocess.run([os.path.join(BIN, "gentrack"), "sim", "--scene", "crowd", "--frames", str(a.frames),
                    "--seed", str(r), "--out", d], check=True, stdout=subprocess.DEVNULL)
    log = open(f"{d}/daemon.log", "w")
    daemon = run("gentrackd", "--camera", "cam0", "--iox-prefix", p, stderr=log, env=dict(os.environ, RUST_LOG="info"))
    procs = [daemon]
    taps = 1
    if with_bridge:
        bridge = run("gentrack", "bridge", "--camera", "cam0", "--site", "bench", "--zenoh-listen", ep,
                     "--iox-prefix", p, stderr=subprocess.PIPE, text=True)
        procs.insert(0, bridge)
        wait_for(bridge, "to zenoh keys")
        # The remote tap stands for another host: at nice 10 it takes from the daemon and the
        # local tap only what they leave.
        remote = run("gentrack", "tap", "--camera", "cam0", "--site", "bench", "--zenoh-connect", ep,
                     "--count", str(a.frames), "--idle-exit", "10", "--out", f"{d}/remote.txt",
                     "--latency", f"{d}/remote.json", stderr=subprocess.DEVNULL, preexec_fn=lambda: os.nice(10))
        wait_for(bridge, "a remote subscriber is listening")
        taps = 2
    time.sleep(0.5)
    local = run("gentrack", "tap", "--camera", "cam0", "--iox-prefix", p, "--count", str(a.frames),
                "--idle-exit", "10", "--out", f"{d}/local.txt", "--latency", f"{d}/local.json")
    time.sleep(0.5)
    subprocess.run([os.path.join(BIN, "gentrack"), "replay", "--camera", "cam0", "--iox-prefix", p, "--fps", "30",
                    "--wait-taps", str(taps), "--det", f"{d}/det.txt"], check=True, stderr=subprocess.DEVNULL)
    local.wait(60)
    lo = json.load(open(f"{d}/local.json"))
    re, same = None, None
    if with_bridge:
        remote.wait(60)
        re = json.load(open(f"{d}/remote.json"))
        same = open(f"{d}/local.txt").read() == open(f"{d}/remote.txt").read()
    for proc in procs:
        proc.terminate()
        proc.wait(10)
    log.close()
    lo["daemon"] = daemon_e2e(f"{d}/daemon.log")
    return lo, re, same


def daemon_e2e(path):
    """Mean of the daemon's per-second e2e p50 and p99 (capture -> publish) while lists flowed."""
    p50, p99 = [], []
    for line in open(path):
        if "stats camera" in line and "fps=" in line:
            kv = dict(f.split("=", 1) for f in line.split() if "=" in f)
            if float(kv["fps"].strip('"')) > 20:
                p50.append(float(kv["e2e_p50_us"]))
                p99.append(float(kv["e2e_p99_us"]))
    return (sum(p50) / len(p50), sum(p99) / len(p99)) if p50 else (0.0, 0.0)


def hop(a):
    rows = []
    for r in range(a.rounds):
        alone, _, _ = hop_round(a, r, False)
        rows.append((r, alone) + hop_round(a, r, True))
    print("| round | lists | daemon e2e p50 / p99, no bridge | bridge on | local tap p50 / p99, no bridge "
          "| bridge on | remote tap p50 / p99 | hop p50 / p99 | remote missed | rows equal |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r, alone, lo, re, same in rows:
        n, l, m = alone["e2e_us"], lo["e2e_us"], re["e2e_us"]
        (a50, a99), (b50, b99) = alone["daemon"], lo["daemon"]
        print(f"| {r} | {re['count']} | {a50:.0f} / {a99:.0f} us | {b50:.0f} / {b99:.0f} us "
              f"| {n['p50']:.0f} / {n['p99']:.0f} us | {l['p50']:.0f} / {l['p99']:.0f} us "
              f"| {m['p50']:.0f} / {m['p99']:.0f} us | {m['p50'] - l['p50']:+.0f} / {m['p99'] - l['p99']:+.0f} us "
              f"| {re['missed']} | {same} |")


def throughput(a):
    print("| cameras | fps | lists sent | received remotely | missed remotely | bridge CPU | bridge RSS |")
    print("|---|---|---|---|---|---|---|")
    for c in [int(x) for x in a.cameras.split(",")]:
        d = tempfile.mkdtemp()
        p = f"gtbt{os.getpid()}_{c}_"
        ep = f"tcp/127.0.0.1:{free_port()}"
        cams = [f"c{k}" for k in range(c)]
        n = int(a.fps * a.secs)
        subprocess.run([os.path.join(BIN, "gentrack"), "sim", "--scene", "crowd", "--frames", str(n), "--seed", "0",
                        "--out", d], check=True, stdout=subprocess.DEVNULL)
        with open(f"{d}/daemon.toml", "w") as f:
            f.write(f'iox_prefix = "{p}"\n')
            for cam in cams:
                f.write(f'[[camera]]\nname = "{cam}"\nvariant = "simple"\n')
        daemon = run("gentrackd", "--config", f"{d}/daemon.toml", stderr=subprocess.DEVNULL)
        cam_args = [x for cam in cams for x in ("--camera", cam)]
        bridge = run("gentrack", "bridge", *cam_args, "--site", "bench", "--zenoh-listen", ep, "--iox-prefix", p,
                     stderr=subprocess.PIPE, text=True)
        wait_for(bridge, "to zenoh keys")
        taps = [run("gentrack", "tap", "--camera", cam, "--site", "bench", "--zenoh-connect", ep, "--count", str(n),
                    "--idle-exit", "5", "--out", "/dev/null", "--latency", f"{d}/{cam}.json",
                    stderr=subprocess.DEVNULL) for cam in cams]
        for _ in cams:
            wait_for(bridge, "a remote subscriber is listening")
        time.sleep(1.0)
        cpu0 = cpu_s(bridge.pid)
        t0 = time.time()
        replays = [run("gentrack", "replay", "--camera", cam, "--iox-prefix", p, "--fps", str(a.fps), "--wait-taps", "1",
                       "--det", f"{d}/det.txt", stderr=subprocess.DEVNULL) for cam in cams]
        rss = 0.0
        while any(r.poll() is None for r in replays):
            rss = max(rss, rss_mib(bridge.pid))
            time.sleep(0.5)
        cpu = (cpu_s(bridge.pid) - cpu0) / (time.time() - t0)
        for t in taps:
            t.wait(30)
        for proc in (bridge, daemon):
            proc.terminate()
            proc.wait(10)
        got = [json.load(open(f"{d}/{cam}.json")) for cam in cams if os.path.exists(f"{d}/{cam}.json")]
        recv = sum(g["count"] for g in got)
        missed = sum(g["missed"] for g in got)
        print(f"| {c} | {a.fps:g} | {n * c} | {recv} | {missed} | {100 * cpu:.1f} % of a core | {rss:.0f} MiB |")
        sys.stdout.flush()


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    h = sub.add_parser("hop")
    h.add_argument("--rounds", type=int, default=3)
    h.add_argument("--frames", type=int, default=900)
    t = sub.add_parser("throughput")
    t.add_argument("--cameras", default="1,4,8,16")
    t.add_argument("--fps", type=float, default=30)
    t.add_argument("--secs", type=float, default=20)
    a = ap.parse_args()
    hop(a) if a.cmd == "hop" else throughput(a)


if __name__ == "__main__":
    main()
