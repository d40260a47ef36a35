#!/usr/bin/env bash
# Trains the paper's design (configs/*-paper.toml: its observations only, no safety filter,
# collisions end episodes) on the calibrated worlds into runs/<agent>-paper-<world>, one run at
# a time in `--minutes` sessions with 200 validation trials (seeds 2000000 + i, no filter) after
# each (scripts/recipe-curve.sh), then copies each run's record into
# results/<agent>-paper/<world>/ (everything but the checkpoint). A run that holds a
# checkpoint resumes, so the script picks up where an interrupted one stopped.
# A fourth field k > 0 trains training seed k (`train --seed k`) into
# runs/<agent>-paper-<world>-seed<k> and results/<agent>-paper/<world>-seed<k>/, a further seed
# of the same table cell (`hrlnav report`); THREADS passes `train --threads`.
# Usage: [THREADS=1] scripts/paper-runs.sh "hrl:rooms:6 6 6" "flat:rooms:5 5" "hrl:rooms:6 6 6:1" …
set -euo pipefail
cd "$(dirname "$0")/.."
for spec in "$@"; do
  IFS=: read -r agent world sessions seed <<< "$spec"
  suffix=${seed:+-seed$seed}
  [ "${seed:-0}" = 0 ] && suffix=
  run="runs/$agent-paper-$world$suffix"
  echo "$(date -u +%T) $run: sessions of $sessions minutes" >&2
  SHIELD= SEED=${seed:-} scripts/recipe-curve.sh "configs/$world-$agent-paper.toml" "$run" "$sessions"
  out="results/$agent-paper/$world$suffix"
  mkdir -p "$out"
  for f in "$run"/*; do
    case "$(basename "$f")" in checkpoint.bpk) ;; *) cp "$f" "$out/" ;; esac
  done
done
