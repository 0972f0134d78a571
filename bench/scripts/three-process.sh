#!/usr/bin/env bash
# Three processes over iceoryx2 on MOT17-04 public detections: gentrack replay (30 fps) ->
# gentrackd -> gentrack tap; then checks that all 1050 lists arrived and equal `gentrack track`.
# usage: bench/scripts/three-process.sh [FPS] [GENTRACKD FLAGS...]   (e.g. 30 --pipeline)
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
b=$root/target/release
det=${GENTRACK_DATA:-$root/../shared/data}/mot17/MOT17-04/det-frcnn.csv
fps=${1:-30}
shift || true
p=gt3p$$_
out=$(mktemp -d)
"$b/gentrackd" --camera cam0 --iox-prefix $p "$@" --histogram-log "$out/e2e.hlog" 2> "$out/daemon.log" &
d=$!
"$b/gentrack" tap --camera cam0 --iox-prefix $p --count 1050 --idle-exit 10 --out "$out/tap.txt" --latency "$out/lat.json" &
t=$!
"$b/gentrack" replay --det "$det" --camera cam0 --iox-prefix $p --fps "$fps" --wait-taps 1
wait $t
kill -TERM $d; wait $d
"$b/gentrack" track --det "$det" --out "$out/offline.txt"
echo "lists received: $(cut -d, -f1 "$out/tap.txt" | sort -un | wc -l) frames with tracks; rows $(wc -l < "$out/tap.txt") vs offline $(wc -l < "$out/offline.txt")"
cmp -s "$out/tap.txt" "$out/offline.txt" && echo "identical to gentrack track" || { echo "DIFFERENT from gentrack track"; exit 1; }
echo "tap latency (capture -> receipt): $(cat "$out/lat.json")"
grep -o 'stats.*' "$out/daemon.log" | tail -2 | sed 's/\x1b\[[0-9;]*m//g'
rm -rf "$out"
rm -f /dev/shm/${p}*.global_mgmt  # the one file iceoryx2 keeps per prefix
