#!/usr/bin/env bash
# The IPC floor beside the daemon: ROUNDS rounds of `e2e` (replay -> gentrackd -> subscriber)
# and `e2e --floor` (the same peers with a bare relay in the daemon's place), alternating, with
# the same arguments (e.g. --lists 900, --frames). Prints one table row per run.
# usage: bench/scripts/floor.sh [ROUNDS] [e2e arguments...]
set -euo pipefail
cd "$(dirname "$0")/../.."
rounds=${1:-3}
shift || true
cargo build --release -q -p gentrack-bench --bin e2e
for r in $(seq 1 "$rounds"); do
  for mode in daemon floor; do
    extra=()
    [[ $mode == floor ]] && extra=(--floor)
    target/release/e2e "$@" "${extra[@]}" | tail -n 1 | sed "s/^/round $r /"
  done
done
