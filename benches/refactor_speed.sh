#!/usr/bin/env bash
# Speed of a refactor: the release `calibrate` of a base commit against the working tree's,
# on the cases of `cargo bench -p calibrate --bench process` (D1 default, UR10 pose default,
# UR10 Series B point default). The two binaries run alternately (base first on even rounds,
# head first on odd ones), so a machine that slows down during the run charges both alike;
# prints each case's medians and their ratio.
# Usage: benches/refactor_speed.sh BASE_COMMIT [ROUNDS]   (needs git and python3)
set -euo pipefail
cd "$(dirname "$0")/.."
base=${1:?usage: benches/refactor_speed.sh BASE_COMMIT [ROUNDS]}
rounds=${2:-11}
work=$(mktemp -d)
trap 'git worktree remove --force "$work/base" >/dev/null 2>&1 || true; rm -rf "$work"' EXIT
git worktree add --detach --quiet "$work/base" "$base"
cargo build --release --quiet -p calibrate
cp target/release/calibrate "$work/head"
(cd "$work/base" && cargo build --release --quiet -p calibrate --target-dir "$work/target")
cp "$work/target/release/calibrate" "$work/base-bin"
python3 - "$work/base-bin" "$work/head" "$rounds" <<'EOF'
import statistics, subprocess, sys, time
base, head, rounds = sys.argv[1], sys.argv[2], int(sys.argv[3])
ur10 = ["--robot", "config/robots/ur10.toml", "--mapping", "config/mappings/ipa-ur10-tracker.toml"]
b = "fixtures/ipa-ur10-tracker/measurements_joint_configurations.csv"
cases = {
    "D1 default": ["fixtures/robotcali/RobotCali_Sheet1_120pts.csv"],
    "UR10 pose default": ur10 + [b],
    "UR10 Series B point default": ur10 + ["--measurement", "point", b],
}
for name, args in cases.items():
    times = {base: [], head: []}
    for r in range(rounds):
        for binary in ([base, head] if r % 2 == 0 else [head, base]):
            start = time.perf_counter()
            done = subprocess.run([binary] + args, capture_output=True)
            times[binary].append(time.perf_counter() - start)
            if done.returncode != 0:
                sys.exit(f"{name}: {binary} failed: {done.stderr.decode()[-400:]}")
    mb, mh = statistics.median(times[base]), statistics.median(times[head])
    print(f"{name}: base {mb:.3f} s, head {mh:.3f} s, head/base {mh / mb:.3f} ({rounds} rounds)")
EOF
