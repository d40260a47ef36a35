#!/usr/bin/env bash
# Measures eval.json for every run folder under results/ablations/ that lacks one, one after
# another on one core, with the command its README's `Evaluated:` line names (1000 trials,
# evaluation seeds 1000000 + i). Resumable: a folder with an eval.json is skipped. Then
# `hrlnav ablations` regenerates docs/ablations.md. Usage, from the repository root:
#   results/ablations/eval.sh [path/to/hrlnav]   (default target/release/hrlnav)
set -uo pipefail
cd "$(dirname "$0")/../.."
bin="${1:-target/release/hrlnav}"
# Fast ones first: rooms episodes are short, and mazes runs that end in walls are quick.
for dir in \
  rooms/hrl-latent-only rooms/hrl-no-shield rooms/hrl-no-target rooms/hrl-l2-target \
  rooms/hrl-many-worlds rooms/hrl-many-worlds-noise rooms/hrl-many-worlds-128 rooms/hrl-many-worlds-4updates rooms/hrl-many-worlds-batch2048 rooms/hrl-many-worlds-256nets mazes/hrl-many-worlds \
  mazes/hrl-latent-only mazes/hrl-frontier-seed1 mazes/hrl-trail mazes/hrl-no-trail mazes/hrl-trail-seed1 \
  mazes/hrl-trail-target mazes/hrl-l3-target mazes/hrl-l3-lidar mazes/hrl-shield-norelease mazes/hrl-l3-gamma98 \
  mazes/hrl-visits mazes/hrl-trail-3h mazes/hrl-trail-target-3h mazes/hrl-through-collisions \
  rooms/flat-paper-obs mazes/flat-paper-obs; do
  world="${dir%%/*}" run="results/ablations/${dir#*/}/$world"
  [ -s "$run/eval.json" ] && continue
  cmd=$(grep -m1 '^Evaluated: `hrlnav eval' "$run/README.md" | sed 's/^Evaluated: `hrlnav \(.*\)`$/\1/')
  [ -n "$cmd" ] || { echo "$run: no 'Evaluated:' line in its README" >&2; continue; }
  echo "$(date -u +%T) $run: hrlnav $cmd" >&2
  # shellcheck disable=SC2086
  if RAYON_NUM_THREADS=1 nice -n 19 "$bin" $cmd > "$run/eval.json.tmp"; then
    mv "$run/eval.json.tmp" "$run/eval.json"
    echo "$(date -u +%T) $run: $(cut -c1-150 "$run/eval.json")" >&2
  else
    rm -f "$run/eval.json.tmp"
    echo "$(date -u +%T) $run: FAILED" >&2
  fi
done
