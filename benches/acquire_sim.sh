#!/usr/bin/env bash
# Benchmark of the README's first command: `acquire --sim --points N` then `calibrate` on
# its log. Prints, per run, the wall time, the CPU time (user + system) and the average
# share of one core, then the medians, and the calibration's test RMSE.
# Usage: benches/acquire_sim.sh [POINTS] [RUNS]     (defaults 2000 and 3)
set -euo pipefail
cd "$(dirname "$0")/.."
points=${1:-2000}
runs=${2:-3}
cargo build --release --quiet --bin acquire --bin calibrate
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
TIMEFORMAT='%R %U %S'
walls=(); cores=()
for r in $(seq 1 "$runs"); do
  t=$( { time target/release/acquire --sim --points "$points" --output "$dir/cell$r.mcap" \
         >/dev/null 2>"$dir/err$r.txt"; } 2>&1 )
  read -r wall user sys <<<"$t"
  core=$(awk -v w="$wall" -v u="$user" -v s="$sys" 'BEGIN { printf "%.1f", 100 * (u + s) / w }')
  echo "run $r: $points points in ${wall} s wall, $(awk -v u="$user" -v s="$sys" 'BEGIN{print u+s}') s CPU, ${core}% of one core; $(tail -1 "$dir/err$r.txt")"
  walls+=("$wall"); cores+=("$core")
done
median() { printf '%s\n' "$@" | sort -g | awk '{a[NR]=$1} END {print (NR%2 ? a[(NR+1)/2] : (a[NR/2]+a[NR/2+1])/2)}'; }
echo "median wall: $(median "${walls[@]}") s; median CPU: $(median "${cores[@]}")% of one core"
rmse=$(target/release/calibrate "$dir/cell1.mcap" --json | python3 -c 'import json,sys; d=json.load(sys.stdin); r=d["results"][0]; print(r["after"]["test"]["rmse"], r["before"]["test"]["rmse"])')
echo "calibrate cell1.mcap: test RMSE after, before (mm): $rmse"
