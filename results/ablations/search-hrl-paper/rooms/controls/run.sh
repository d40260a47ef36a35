#!/usr/bin/env bash
# One control beside the search, on its rungs (409,600 env steps each, 200 validation trials,
# seeds 2000000 + i, after each): trains DIR/sweep.toml into DIR/run with one thread, writes
# DIR/eval-<rung>.json and DIR/rungs.jsonl, and deletes the checkpoint at the end. DIR/about.txt
# says what the control is and which binary trained it. Train from a copy of DIR under runs/.
# Usage: HRLNAV_BIN=path/to/hrlnav controls/run.sh DIR
set -euo pipefail
cd "$1"
bin=${HRLNAV_BIN:?set HRLNAV_BIN to a built hrlnav}
export RAYON_NUM_THREADS=1
for rung in 1 2 3; do
  steps=$((rung * 409600))
  if [ -f run/checkpoint.bpk ]; then "$bin" train --threads 1 --steps $steps --resume run >> train.log 2>&1
  else "$bin" train --threads 1 --steps $steps --config sweep.toml --out run >> train.log 2>&1; fi
  "$bin" eval --agent hrl --run run --trials 200 --seed 2000000 --json > eval-$rung.json 2>> train.log
  python3 -c "import json; e=json.load(open('eval-$rung.json')); s=json.load(open('run/stops.json'))[-1]; print(json.dumps({'rung': $rung, 'val_success': e['success'], 'val_spl': e['spl'], 'val_collision': e['collision'], 'steps': s['step'], 'wall_s': s['wall_s']}))" >> rungs.jsonl
done
rm -f run/checkpoint.bpk
