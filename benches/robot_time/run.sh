#!/usr/bin/env bash
# The README's time-accuracy curve: the true position error of the calibrated robot against
# the robot time its measurements cost, on simulated cells whose truth is known, for the
# spread plan (the old default: poses farthest apart in joint space) and the i-optimal one
# (the new default). For each cell and plan, one run of POINTS poses is recorded; then the
# first N of its points are calibrated for growing N (`calibrate --first-points N`): what a
# run stopped after N points would have given. The robot time of point N is the one the log
# records with it; the true error is `calibrate`'s `truth.position_rmse_mm`.
#
# Also per cell: the plan's predicted robot time (`acquire plan`) against the run's, and a
# run with `--until-sigma SIGMA` (the sigma the spread plan's full run predicts): where it
# stopped, its robot time and its true error.
#
# Usage: benches/robot_time/run.sh [POINTS] [CELL ...]
#   POINTS defaults to 1500; cells are benches/robot_time/*.toml names (default: cell1 cell2
#   cell3 compliant). Needs python3 and the mcap package for reading the points' robot
#   time (`target/pyenv`, made by the test suite's `tests/independent/setup.sh`, has it).
#   Takes about 5 minutes a cell on two cores. Prints Markdown tables; keeps its logs in
#   target/robot-time/.
set -euo pipefail
cd "$(dirname "$0")/../.."
points=${1:-1500}
shift || true
cells=("$@")
[ ${#cells[@]} -gt 0 ] || cells=(cell1 cell2 cell3 compliant)
cargo build --release --quiet --bin acquire --bin calibrate
acq=target/release/acquire
cal=target/release/calibrate
py=python3
[ -x target/pyenv/bin/python ] && py=target/pyenv/bin/python
out=target/robot-time
mkdir -p "$out"

# config CELL DESIGN: a copy of the cell's configuration with [plan] design set.
config() {
  local f="$out/$1-$2.toml"
  sed "s/^pose_overhead_s = /design = \"$2\"\npose_overhead_s = /" "benches/robot_time/$1.toml" >"$f"
  echo "$f"
}

# truth LOG N: "true_rmse predicted_sigma" of the first N points of LOG.
truth() {
  "$cal" "$1" --first-points "$2" --json 2>/dev/null | "$py" -c '
import json, sys
r = json.load(sys.stdin)["results"][0]
print(r["truth"]["position_rmse_mm"], r["prediction"]["position_sigma_mm"])'
}

# cell_time LOG N: the robot time (min) the log records with its N-th point.
cell_time() {
  "$py" -c '
import json, sys
from mcap.reader import make_reader
n = int(sys.argv[2])
with open(sys.argv[1], "rb") as f:
    for _, _, m in make_reader(f).iter_messages(topics=["/sync/point"]):
        p = json.loads(m.data)
        if p["index"] == n - 1:
            print(p["cell_time_s"] / 60.0)
            break' "$1" "$2"
}

for cell in "${cells[@]}"; do
  echo
  echo "### $cell"
  echo
  echo "| plan | points | robot time (min) | true error (mm) | predicted sigma (mm) |"
  echo "|---|---|---|---|---|"
  for design in spread i-optimal; do
    cfg=$(config "$cell" "$design")
    log="$out/$cell-$design.mcap"
    rm -f "$log"
    "$acq" --sim -c "$cfg" --points "$points" --no-progress -q -o "$log" >/dev/null
    for n in 60 100 150 200 300 450 700 1000 1500 2000; do
      [ "$n" -le "$points" ] || continue
      read -r err sigma <<<"$(truth "$log" "$n")"
      printf '| %s | %d | %.1f | %.5f | %.5f |\n' "$design" "$n" "$(cell_time "$log" "$n")" "$err" "$sigma"
    done
    "$acq" plan --sim -c "$cfg" --points "$points" --export "$out/$cell-$design.csv" --force -q >/dev/null
    predicted=$(sed -n 's/^# predicted robot time \([0-9.]*\) min.*/\1/p' "$out/$cell-$design.csv")
    measured=$(cell_time "$log" "$points")
    echo "$cell $design: predicted robot time $predicted min, measured $measured min" >>"$out/$cell-tour.txt"
  done
  cat "$out/$cell-tour.txt"
  rm -f "$out/$cell-tour.txt"
  read -r _ target <<<"$(truth "$out/$cell-spread.mcap" "$points")"
  log="$out/$cell-until.mcap"
  rm -f "$log"
  cfg=$(config "$cell" i-optimal)
  "$acq" --sim -c "$cfg" --points "$points" --until-sigma "$target" --no-progress -q -o "$log" >/dev/null
  n=$("$py" -c '
import sys
from mcap.reader import make_reader
with open(sys.argv[1], "rb") as f:
    print(sum(1 for _ in make_reader(f).iter_messages(topics=["/sync/point"])))' "$log")
  read -r err sigma <<<"$(truth "$log" "$n")"
  printf '%s: --until-sigma %.5f stopped after %d points, %.1f min of robot time: true error %.5f mm, predicted sigma %.5f mm\n' \
    "$cell" "$target" "$n" "$(cell_time "$log" "$n")" "$err" "$sigma"
done
