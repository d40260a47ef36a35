#!/usr/bin/env bash
# Wall time against validation success of one training recipe: trains CONFIG into RUN in
# sessions of M1, M2, … minutes (`hrlnav train --minutes`, then `--resume`), and after each
# evaluates 200 validation trials (seeds 2000000 + i, disjoint from the table's 1000000…1000999)
# behind the 3 cm safety filter, as the table's cells are. One line per session on stdout and
# in RUN/curve.txt: wall seconds of the run so far, env steps, success, SPL.
# Usage: scripts/recipe-curve.sh CONFIG RUN "M1 M2 …"
set -euo pipefail
cd "$(dirname "$0")/.."
config=$1 run=$2 sessions=$3
bin=./target/release/hrlnav
first=1
for m in $sessions; do
  if [ $first = 1 ]; then "$bin" train --config "$config" --out "$run" --minutes "$m" >> "$run.train.log" 2>&1; first=0
  else "$bin" train --resume "$run" --minutes "$m" >> "$run.train.log" 2>&1; fi
  "$bin" eval --agent hrl --run "$run" --trials 200 --seed 2000000 --shield-margin 0.03 --json > "$run/validation.json" 2>> "$run.train.log"
  python3 - "$run" <<'PY' | tee -a "$run/curve.txt"
import json, sys
run = sys.argv[1]
stop = json.load(open(f"{run}/stops.json"))[-1]
e = json.load(open(f"{run}/validation.json"))
print(f"{stop['wall_s']:.0f} {stop['step']} {e['success']:.3f} {e['spl']:.3f}")
PY
done
