#!/usr/bin/env bash
# Trains the paper's design (configs/*-paper.toml: its observations only, no safety filter,
# collisions end episodes) on the calibrated worlds into runs/<agent>-paper-<world>, one run at
# a time in `--minutes` sessions with 200 validation trials (seeds 2000000 + i, no filter) after
# each (scripts/recipe-curve.sh), then copies each run's record into
# results/<agent>-paper/<world>/ (everything but the checkpoint). A run that holds a
# checkpoint resumes, so the script picks up where an interrupted one stopped.
# Usage: scripts/paper-runs.sh "hrl:rooms:6 6 6" "flat:rooms:5 5" …
set -euo pipefail
cd "$(dirname "$0")/.."
for spec in "$@"; do
  IFS=: read -r agent world sessions <<< "$spec"
  run="runs/$agent-paper-$world"
  echo "$(date -u +%T) $run: sessions of $sessions minutes" >&2
  SHIELD= scripts/recipe-curve.sh "configs/$world-$agent-paper.toml" "$run" "$sessions"
  out="results/$agent-paper/$world"
  mkdir -p "$out"
  for f in "$run"/*; do
    case "$(basename "$f")" in checkpoint.bpk) ;; *) cp "$f" "$out/" ;; esac
  done
done
