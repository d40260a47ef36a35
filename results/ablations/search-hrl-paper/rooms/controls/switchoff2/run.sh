#!/usr/bin/env bash
# A control beside the search, on its rungs (409,600 env steps each, 200 validation trials
# after each): the paper's text with the switch-off following the layers' own interactions
# only, levels 0.35 (L2), 0.15 (L3). Trained with the binary of commit b1a9b0c.
# The config is sweep.toml beside this file. Copy the folder under runs/ and run it there with
# HRLNAV_BIN set: it trains into ./run.
set -euo pipefail
cd "$(dirname "$0")"
bin=${HRLNAV_BIN:?set HRLNAV_BIN to a built hrlnav}
export RAYON_NUM_THREADS=1
for rung in 1 2 3; do
  steps=$((rung * 409600))
  if [ -f run/checkpoint.bpk ]; then $bin train --threads 1 --steps $steps --resume run >> train.log 2>&1
  else $bin train --threads 1 --steps $steps --config sweep.toml --out run >> train.log 2>&1; fi
  $bin eval --agent hrl --run run --trials 200 --seed 2000000 --json > eval-$rung.json 2>> train.log
  python3 -c "import json; e=json.load(open('eval-$rung.json')); s=json.load(open('run/stops.json'))[-1]; print(json.dumps({'rung': $rung, 'val_success': e['success'], 'val_spl': e['spl'], 'val_collision': e['collision'], 'steps': s['step'], 'wall_s': s['wall_s']}))" >> rungs.jsonl
done
rm -f run/checkpoint.bpk
