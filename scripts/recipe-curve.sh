#!/usr/bin/env bash
# Wall time against validation success of one training recipe: trains CONFIG into RUN in
# sessions of M1, M2, … minutes (`hrlnav train --minutes`, then `--resume`; a RUN that holds a
# checkpoint already resumes from the first session on), and after each evaluates 200
# validation trials (seeds 2000000 + i, disjoint from the table's 1000000…1000999) behind the
# safety filter of SHIELD m (default 0.03, as the table's cells beyond the paper; SHIELD= for
# none, as the paper's design). One line per session on stdout and in RUN/curve.txt: wall
# seconds of the run so far, env steps, success, SPL, collision.
# SEED overrides the config's train.seed (`train --seed`), THREADS sets `train --threads`.
# Usage: [SHIELD=0.03] [SEED=k] [THREADS=n] [HRLNAV_BIN=path] scripts/recipe-curve.sh CONFIG RUN "M1 M2 …"
set -euo pipefail
cd "$(dirname "$0")/.."
config=$1 run=$2 sessions=$3
shield=${SHIELD-0.03}
bin=${HRLNAV_BIN:-./target/release/hrlnav}
agent=$(sed -n 's/^agent *= *"\(.*\)"/\1/p' "$config")
margin=() seed=() threads=()
[ -n "$shield" ] && margin=(--shield-margin "$shield")
[ -n "${SEED:-}" ] && seed=(--seed "$SEED")
[ -n "${THREADS:-}" ] && threads=(--threads "$THREADS")
for m in $sessions; do
  if [ -f "$run/checkpoint.bpk" ]; then "$bin" train --resume "$run" --minutes "$m" "${threads[@]}" >> "$run.train.log" 2>&1
  else mkdir -p "$(dirname "$run")"; "$bin" train --config "$config" --out "$run" --minutes "$m" "${seed[@]}" "${threads[@]}" >> "$run.train.log" 2>&1; fi
  "$bin" eval --agent "$agent" --run "$run" --trials 200 --seed 2000000 "${margin[@]}" --json > "$run/validation.json" 2>> "$run.train.log"
  python3 - "$run" <<'PY' | tee -a "$run/curve.txt"
import json, sys
run = sys.argv[1]
stop = json.load(open(f"{run}/stops.json"))[-1]
e = json.load(open(f"{run}/validation.json"))
print(f"{stop['wall_s']:.0f} {stop['step']} {e['success']:.3f} {e['spl']:.3f} {e['collision']:.3f}")
PY
done
