#!/usr/bin/env bash
# Trains one training seed of a learned cell of Table 1 on the calibrated worlds, within the
# cell's wall-clock budget, and records it as the cell's run folder for `hrlnav report`.
#
# A spec is COLUMN:WORLD:SESSIONS[:SEED]. COLUMN is a column of the table (src/report/columns.rs)
# and picks the recipe:
#   flat-paper  configs/WORLD-flat-paper.toml       the paper's design, no safety filter
#   hrl-paper   configs/WORLD-hrl-paper.toml        the paper's design, no safety filter
#   flat        configs/WORLD-flat-lidar-fast.toml  beyond the paper, filter (3 cm) at evaluation
#   hrl         configs/WORLD-hrl-fast.toml         beyond the paper, filter (3 cm)
# SESSIONS ("5 5 5") are `train --minutes` sessions, each followed by 200 validation trials
# (seeds 2000000 + i; scripts/recipe-curve.sh), so their sum is the cell's budget. SEED k > 0
# trains `train --seed k` into results/COLUMN/WORLD-seed<k>, a further seed of the cell.
# A hierarchy's p3 is then retrained on its frozen policy (`hrlnav train-p3`, on the paper's
# inputs for hrl-paper, on the target's nearest return beyond the paper), and each paper-design
# seed's failed validation trials are sorted by kind (`hrlnav eval --failures`, into failures/,
# with one row per trial in failures/trials.csv).
# The run trains in runs/cells/, which holds its checkpoint, so an interrupted spec resumes where
# it stopped; results/COLUMN/WORLD[-seed<k>]/ gets everything but the checkpoint, and a README.md
# that says how it was made; a spec given again trains only the sessions its curve.txt lacks.
# `hrlnav report` evaluates it on the table's trials.
# THREADS passes `train --threads` (every cell of the table: 1, two runs at a time on 2 cores).
# A candidate recipe for a column, searched on validation seeds, trains the same way beside the
# cell: CONFIG replaces the column's config and TAG names it, into runs/cells/COLUMN-TAG-WORLD…
# and results/ablations/COLUMN-TAG/WORLD[-seed<k>], so the table's folders stay as they are.
# Usage: [THREADS=1] [HRLNAV_BIN=path] [CONFIG=path TAG=name] scripts/cell-runs.sh "hrl-paper:rooms:5 5 5:1" …
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${HRLNAV_BIN:-./target/release/hrlnav}
export HRLNAV_BIN=$bin
for spec in "$@"; do
  IFS=: read -r column world sessions seed <<< "$spec"
  case $column in
    flat-paper) config=configs/$world-flat-paper.toml shield= ;;
    hrl-paper) config=configs/$world-hrl-paper.toml shield= ;;
    flat) config=configs/$world-flat-lidar-fast.toml shield=0.03 ;;
    hrl) config=configs/$world-hrl-fast.toml shield=0.03 ;;
    *) echo "cell-runs.sh: no column '$column' (flat-paper, hrl-paper, flat, hrl)" >&2; exit 2 ;;
  esac
  name=$column out_dir=results/$column
  if [ -n "${CONFIG:-}" ] || [ -n "${TAG:-}" ]; then
    [ -n "${CONFIG:-}" ] && [ -n "${TAG:-}" ] || { echo "cell-runs.sh: CONFIG and TAG go together (a candidate's recipe and its folders' name)" >&2; exit 2; }
    config=$CONFIG name=$column-$TAG out_dir=results/ablations/$column-$TAG
  fi
  [ -f "$config" ] || { echo "cell-runs.sh: $spec: no $config" >&2; exit 2; }
  suffix=
  [ "${seed:-0}" != 0 ] && suffix=-seed$seed
  run=runs/cells/$name-$world$suffix
  # The sessions that curve.txt does not record yet: a spec run again goes on where it stopped.
  done_sessions=0
  [ -f "$run/curve.txt" ] && done_sessions=$(wc -l < "$run/curve.txt")
  left=$(echo $sessions | tr ' ' '\n' | tail -n +$((done_sessions + 1)) | tr '\n' ' ')
  if [ -n "${left// /}" ]; then
    echo "$(date -u +%T) $run: sessions of $left minutes" >&2
    SHIELD=$shield SEED=${seed:-0} scripts/recipe-curve.sh "$config" "$run" "$left"
  fi
  p3=()
  # Mazes episodes run up to 1000 control steps against rooms' 500, so fewer of them give p3
  # as many positives.
  p3_episodes=6000
  [ "$world" = mazes ] && p3_episodes=2000
  case $column in
    hrl-paper) p3=(--target-sectors 0 --near-latent --no-far-latent --hidden 512 --updates 60000 --episodes "$p3_episodes" --drive-through --threshold-for stop) ;;
    hrl) p3=(--target-sectors 1 --target-range 0.5 --no-far-latent --episodes 1000 --validation-episodes 300 --updates 40000) ;;
  esac
  if [ ${#p3[@]} -gt 0 ] && [ ! -f "$run/train-p3.json" ]; then
    "$bin" train-p3 --run "$run" "${p3[@]}" > "$run/train-p3.json.part" 2>> "$run.train.log"
    mv "$run/train-p3.json.part" "$run/train-p3.json"
  fi
  # The paper design's failed trials by kind, on the validation trials (the table's stay unseen).
  case $column in *-paper) agent=${column%-paper} ;; *) agent= ;; esac
  if [ -n "$agent" ] && [ ! -f "$run/failures/failures.json" ]; then
    rm -rf "$run/failures"
    "$bin" eval --agent "$agent" --run "$run" --trials 200 --seed 2000000 --failures "$run/failures" --trials-csv "$run/failures/trials.csv" > /dev/null 2>> "$run.train.log"
  fi
  out=$out_dir/$world$suffix
  rm -rf "$out"
  mkdir -p "$out"
  for f in "$run"/*; do
    case "$(basename "$f")" in checkpoint.bpk | *.part) ;; *) cp -r "$f" "$out/" ;; esac
  done
  python3 scripts/cell-readme.py "$out" "$config" "$spec" "${p3[*]}" "${TAG:-}" > "$out/README.md.part"
  mv "$out/README.md.part" "$out/README.md"
done
