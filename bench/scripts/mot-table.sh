#!/usr/bin/env bash
# Runs gentrack on the public MOT17 (FRCNN) and TUD sequences in ../shared/data and prints
# per-sequence metrics from `gentrack eval`.
# usage: bench/scripts/mot-table.sh [VARIANT] [extra gentrack track args...]
set -euo pipefail
here=$(cd "$(dirname "$0")/../.." && pwd)
data=${GENTRACK_DATA:-$here/../shared/data}
bin=${GENTRACK_BIN:-$here/target/release/gentrack}
variant=${1:-super}; shift || true
out=$(mktemp -d)
printf '%-16s %-11s %7s %7s %7s %7s %5s %7s %7s\n' seq variant HOTA IDF1 MOTA ATA IDSW AssA DetA
for s in MOT17-02 MOT17-04 MOT17-05 MOT17-09 TUD-Campus TUD-Stadtmitte; do
  case $s in
    MOT17*) det=$data/mot17/$s/det-frcnn.csv; gt=$data/mot17/$s/gt.txt; b=mot17 ;;
    *) det=$data/mot15/$s/det.txt; gt=$data/mot15/$s/gt.txt; b=mot15 ;;
  esac
  "$bin" track --det "$det" --out "$out/$s.txt" --variant "$variant" "$@"
  "$bin" eval --gt "$gt" --res "$out/$s.txt" --benchmark $b --json |
    python3 -c "import json,sys; m=json.load(sys.stdin); print('%-16s %-11s %7.2f %7.2f %7.2f %7.2f %5d %7.2f %7.2f' % ('$s','$variant',m['HOTA'],m['IDF1'],m['MOTA'],m['ATA'],m['IDSW'],m['AssA'],m['DetA']))"
done
rm -rf "$out"
