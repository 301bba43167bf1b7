#!/usr/bin/env bash
# The README's generalisation table: a calibration judged the way it is used, on a recording
# it never saw. For each UR10 series pair (fit one series, `--validate` the other, only the
# other's base-to-tracker transform refitted) and each measurement kind, the default
# calibration against the nominal robot and two fixed models, with the default's
# `prediction.unseen_position_rmse_mm` beside the measured figure; then the joint fit of both
# series leaving one recording out (`--split sessions`). Prints a Markdown table.
# Usage: benches/generalisation.sh            (needs python3; builds the release binary)
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet --bin calibrate
cal=target/release/calibrate
robot=(--robot config/robots/ur10.toml --mapping config/mappings/ipa-ur10-tracker.toml)
B=fixtures/ipa-ur10-tracker/measurements_joint_configurations.csv
A=fixtures/ipa-ur10-tracker/series-a-grid/measurements_grid.csv

# validate TRAIN VALIDATE MEASUREMENT [flags]: "nominal after unseen model" of the first result.
validate() {
  local train=$1 val=$2 m=$3
  shift 3
  "$cal" "${robot[@]}" "$train" --validate "$val" --measurement "$m" --json "$@" 2>/dev/null |
    python3 -c '
import json, sys
d = json.load(sys.stdin)
r = d["results"][0]
v = r["validation"]
s = d["selection"]
unseen = (r.get("prediction") or {}).get("unseen_position_rmse_mm")
chosen = s["chosen"]["model"] + (" / %g mm" % s["chosen"]["prior"]["sigma_mm"] if s["chosen"]["prior"] else "")
if s.get("verdict") == "nominal":
    chosen = "nominal"
print(v["before"]["rmse"], v["after"]["rmse"], unseen if unseen is not None else "nan", chosen.replace(" ", "_"))
'
}

echo "| train → validate | measurement | nominal | default | × nominal | predicted unseen | chosen | dh+compliance, 1 mm | dh, 1 mm |"
echo "|---|---|---|---|---|---|---|---|---|"
for pair in "B A" "A B"; do
  read -r t v <<<"$pair"
  train=${!t}
  val=${!v}
  for m in point pose; do
    read -r nominal after unseen chosen <<<"$(validate "$train" "$val" "$m")"
    read -r _ comp _ _ <<<"$(validate "$train" "$val" "$m" --model dh+compliance --prior 1,0.1)"
    read -r _ dh _ _ <<<"$(validate "$train" "$val" "$m" --model dh --prior 1,0.1)"
    awk -v t="$t" -v v="$v" -v m="$m" -v n="$nominal" -v a="$after" -v u="$unseen" -v c="$chosen" -v k="$comp" -v d="$dh" \
      'BEGIN { gsub("_", " ", c); printf "| %s → %s | %s | %.3f | %.3f | %.2f | %.3f | %s | %.3f | %.3f |\n", t, v, m, n, a, a / n, u, c, k, d }'
  done
done

echo
echo "| joint fit of A and B, \`--split sessions\` | measurement | left out | nominal | default | × nominal |"
echo "|---|---|---|---|---|---|"
for m in point pose; do
  "$cal" "${robot[@]}" "$A" "$B" --split sessions --measurement "$m" --json 2>/dev/null |
    python3 -c '
import json, sys
m = sys.argv[1]
r = json.load(sys.stdin)["results"][0]
for name, f in zip(["A", "B"], r["repeats"]):
    b, a = f["before"]["test"]["rmse"], f["after"]["test"]["rmse"]
    print("| | %s | %s | %.3f | %.3f | %.2f |" % (m, name, b, a, a / b))
' "$m"
done
