#!/usr/bin/env bash
# Paper figures of trained runs (issue 38): for each run folder given, `hrlnav render` draws
# into that folder the first success and the first failure (a collision or a time-out) from
# the evaluation seeds on (SEED, default 1000000: seed 1000000 + i is `hrlnav eval`'s trial i),
# each as figure-success.png / .svg and figure-failure.png / .svg (legend, 1 m scale bar,
# caption line with the run, world, seed, outcome, steps, path and geodesic lengths, SPL),
# and the success animated with its scan as episode-success.gif.
# The agent (flat or hrl) is the run's config.toml's. As in `hrlnav report --shield-margin`,
# the runs beyond the paper that trained without a safety filter are deployed behind one of
# SHIELD_MARGIN m (default 0.03; empty for none), the paper's design (a folder *-paper/…) never.
# A run with no episode of an outcome within 1000 seeds gets no figure of it, and the script
# goes on to the next.
# Usage: [HRLNAV_BIN=path] [SEED=S] [SHIELD_MARGIN=m] scripts/figures.sh results/hrl/mazes results/hrl-paper/rooms …
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${HRLNAV_BIN:-./target/release/hrlnav}
[[ -x $bin ]] || cargo build --release --bin hrlnav
seed=${SEED:-1000000}
margin=${SHIELD_MARGIN-0.03}
status=0
for run in "$@"; do
  run=${run%/}
  agent=$(sed -n 's/^agent = "\(.*\)"$/\1/p' "$run/config.toml" | head -n 1)
  [[ $agent == flat || $agent == hrl ]] || { echo "$run: no agent = \"flat\" or \"hrl\" in config.toml" >&2; status=1; continue; }
  shield=()
  case $run in
    *-paper/*) ;;
    *) [[ -n $margin ]] && shield=(--shield-margin "$margin") ;;
  esac
  for outcome in success failure; do
    gif=()
    [[ $outcome == success ]] && gif=(--gif "$run/episode-success.gif")
    RAYON_NUM_THREADS=${RAYON_NUM_THREADS:-1} "$bin" render --agent "$agent" --run "$run" "${shield[@]}" --seed "$seed" \
      --outcome "$outcome" --out "$run/figure-$outcome.png" --svg "${gif[@]}" || status=1
  done
done
exit $status
