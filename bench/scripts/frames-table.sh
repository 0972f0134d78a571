#!/usr/bin/env bash
# What appearance from frames does: renders sim scenes (by default barn and crowd, seeds 3 and
# 11, 300 frames), tracks each with every variant and tracker seeds 0..N-1, with and without the
# frames, and prints mean HOTA over scenes and seeds [min, max of the per-seed scene means].
# usage: [SCENES="barn:5 crowd:21"] bench/scripts/frames-table.sh [SEEDS] [extra gentrack track args...]
set -euo pipefail
here=$(cd "$(dirname "$0")/../.." && pwd)
bin=${GENTRACK_BIN:-$here/target/release/gentrack}
seeds=${1:-4}; shift || true
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
scenes=${SCENES:-barn:3 crowd:3 barn:11 crowd:11}
count=$(wc -w <<<"$scenes")
for sc in $scenes; do
  "$bin" sim --scene "${sc%:*}" --frames 300 --seed "${sc#*:}" --out "$work/${sc/:/-}" --render >/dev/null
done
hota() {
  "$bin" eval --gt "$1/gt.txt" --res "$work/res.txt" --benchmark mot15 --json |
    python3 -c "import json,sys; print(json.load(sys.stdin)['HOTA'])"
}
printf '| variant | without frames | with frames |\n|---|---|---|\n'
for v in simple strengthen super; do
  row="| $v |"
  for with in no yes; do
    means=()
    for ((s = 0; s < seeds; s++)); do
      sum=0
      for sc in $scenes; do
        d=$work/${sc/:/-}
        args=(--det "$d/det.txt" --out "$work/res.txt" --variant "$v" --seed "$s" "$@")
        [[ $with == yes ]] && args+=(--frames "$d")
        "$bin" track "${args[@]}"
        sum=$(python3 -c "print($sum + $(hota "$d"))")
      done
      means+=("$(python3 -c "print($sum / $count)")")
    done
    row+=$(python3 -c "import sys; m=[float(x) for x in sys.argv[1:]]; print(' %.2f [%.2f, %.2f] |' % (sum(m)/len(m), min(m), max(m)))" "${means[@]}")
  done
  echo "$row"
done
