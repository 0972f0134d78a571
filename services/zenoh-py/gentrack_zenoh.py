"""Reads gentrack track lists and stats from Zenoh, without gentrack's code.

The encoding is `services/wire/README.md`'s "Between hosts" section: little-endian, a 28-byte
envelope (magic "GTRK", version 1, kind, bridge epoch and sequence, camera name), then a list
header and 72-byte track records, or a stats body. Needs PyPI's eclipse-zenoh==1.10.2.

    python gentrack_zenoh.py --connect tcp/10.0.0.5:7447 --site barn-host --camera barn
    python gentrack_zenoh.py ... --rows --count 300 > remote.txt   # MOTChallenge rows, as `gentrack tap`
"""

import argparse
import json
import struct
import sys
import time

MAGIC = b"GTRK"
VERSION = 1
KIND_TRACKS, KIND_STATS = 1, 2
ENVELOPE = struct.Struct("<4sHHQQHH")  # 28 bytes
LIST_HEADER = struct.Struct("<6QII")  # frame_id, capture_ns, publish_ns, sequence, stream_epoch, capture_realtime_ns, count, reserved
TRACK = struct.Struct("<Q6diIII")  # id, x, y, w, h, score, penalty, class_id, state, age, pad
STATES = {0: "strong", 1: "weak", 2: "new"}
STATS_HEAD = struct.Struct("<QQfIQQ")  # taken_ns, frames, fps, frames_missing, dropped, rejected_detections
LATENCY = struct.Struct("<4f")  # p50, p99, p99.9, max in microseconds


class Refused(ValueError):
    """A message this reader does not understand."""


def envelope(b):
    if len(b) >= 4 and b[:4] != MAGIC:
        raise Refused("not a gentrack message")
    if len(b) < ENVELOPE.size:
        raise Refused(f"message of {len(b)} bytes is shorter than its envelope")
    magic, version, kind, epoch, seq, n, _ = ENVELOPE.unpack_from(b)
    if version != VERSION:
        raise Refused(f"message encoding version {version}, but this reader reads version {VERSION} only")
    camera = b[ENVELOPE.size:ENVELOPE.size + n].decode()
    return {"kind": kind, "bridge_epoch": epoch, "bridge_seq": seq, "camera": camera}, ENVELOPE.size + n


def decode_list(b):
    """A track list as a dict: envelope fields, the list header, and its tracks."""
    env, at = envelope(b)
    if env["kind"] != KIND_TRACKS:
        raise Refused(f"message kind {env['kind']} is not a track list")
    frame_id, capture_ns, publish_ns, sequence, stream_epoch, capture_rt, count, _ = LIST_HEADER.unpack_from(b, at)
    at += LIST_HEADER.size
    if len(b) != at + count * TRACK.size:
        raise Refused(f"message of {len(b)} bytes, but its {count} tracks need {at + count * TRACK.size}")
    tracks = []
    for k in range(count):
        tid, x, y, w, h, score, penalty, class_id, state, age, _ = TRACK.unpack_from(b, at + k * TRACK.size)
        tracks.append({"id": tid, "x": x, "y": y, "w": w, "h": h, "score": score, "penalty": penalty,
                       "class_id": class_id, "state": STATES.get(state, state), "age": age})
    return dict(env, frame_id=frame_id, capture_ns=capture_ns, publish_ns=publish_ns, sequence=sequence,
                stream_epoch=stream_epoch, capture_realtime_ns=capture_rt, tracks=tracks)


def decode_stats(b):
    """The daemon's stats snapshot (the first fields) and the bridge's counters."""
    env, at = envelope(b)
    if env["kind"] != KIND_STATS:
        raise Refused(f"message kind {env['kind']} is not a stats snapshot")
    if len(b) < at + 280:
        raise Refused("stats message too short")
    taken, frames, fps, missing, dropped, rejected = STATS_HEAD.unpack_from(b, at)
    e2e = LATENCY.unpack_from(b, at + 72)
    forwarded, missed, refused, not_sent = struct.unpack_from("<4Q", b, at + 248)
    return dict(env, frames=frames, fps=fps, frames_missing=missing, dropped=dropped, rejected=rejected,
                e2e_p50_us=e2e[0], e2e_p99_us=e2e[1], bridge_forwarded=forwarded, bridge_missed=missed,
                bridge_refused=refused, bridge_not_sent=not_sent)


def mot_rows(lst):
    """The list as `gentrack tap` writes it: MOTChallenge result rows."""
    return "".join(f"{lst['frame_id']},{t['id']},{t['x']:.2f},{t['y']:.2f},{t['w']:.2f},{t['h']:.2f},"
                   f"{t['score']:.4f},-1,-1,-1\n" for t in lst["tracks"])


def main():
    import zenoh  # imported here so the decoders work without it

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--connect", action="append", required=True, help="Zenoh endpoint, e.g. tcp/127.0.0.1:7447")
    p.add_argument("--site", required=True)
    p.add_argument("--camera", required=True)
    p.add_argument("--count", type=int, help="stop after this many track lists")
    p.add_argument("--idle-exit", type=float, default=30.0, help="stop after this many seconds without a list")
    p.add_argument("--rows", action="store_true", help="print MOTChallenge rows instead of one JSON line per list")
    a = p.parse_args()

    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("connect/endpoints", json.dumps(a.connect))
    key = f"gentrack/{a.site}/{a.camera}"
    n, refused, last = 0, 0, time.monotonic()
    with zenoh.open(conf) as session:
        tracks = session.declare_subscriber(f"{key}/tracks", zenoh.handlers.FifoChannel(1024))
        stats = session.declare_subscriber(f"{key}/stats", zenoh.handlers.FifoChannel(16))
        while not list(session.info.peers_zid()):
            time.sleep(0.05)
        print("gentrack_zenoh: connected", file=sys.stderr)
        while (a.count is None or n < a.count) and time.monotonic() - last < a.idle_exit:
            s = tracks.try_recv()
            if s is None:
                st = stats.try_recv()
                if st is not None:
                    try:
                        print(json.dumps(decode_stats(st.payload.to_bytes())), file=sys.stderr)
                    except Refused as e:
                        print(f"refused: {e}", file=sys.stderr)
                time.sleep(0.005)
                continue
            try:
                lst = decode_list(s.payload.to_bytes())
            except Refused as e:
                refused += 1
                print(f"refused: {e}", file=sys.stderr)
                continue
            n += 1
            last = time.monotonic()
            if a.rows:
                sys.stdout.write(mot_rows(lst))
            else:
                print(json.dumps({k: lst[k] for k in ("camera", "frame_id", "sequence", "tracks")}))
            sys.stdout.flush()
    print(f"gentrack_zenoh: {n} track lists, {refused} refused", file=sys.stderr)
    return 0 if n > 0 else 1


if __name__ == "__main__":
    sys.exit(main())
