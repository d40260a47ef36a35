#!/usr/bin/env bash
# Whether two hrlnav binaries behave the same (a refactor's check): a 20k-step mazes hierarchy
# with every feature beyond the paper (scripts/same-behaviour.toml) at 1 and 2 threads, its
# learning columns of metrics.csv compared (timing columns left out), then the same
# evaluations with both, their JSON (timing left out) and per-trial CSVs compared.
# usage: scripts/same-behaviour.sh OLD_BINARY NEW_BINARY OUT_DIR [TRIALS]   (run from the repo root)
set -euo pipefail
old=$1 new=$2 out=$3 trials=${4:-64}
mkdir -p "$out"
compare_metrics() {
  python3 - "$1" "$2" <<'PY'
import csv, sys
timing = {"env_steps_per_sec", "updates_per_sec", "wall_s", "sim_s", "encode_s", "learn_s", "plan_s",
          "l1_updates_per_sec", "l2_updates_per_sec", "l3_updates_per_sec"}
a, b = (list(csv.DictReader(open(p))) for p in sys.argv[1:3])
cols = [c for c in a[0] if c not in timing]
diff = [(ra["step"], c) for ra, rb in zip(a, b) for c in cols if ra[c] != rb.get(c)]
print(f"{len(a)} / {len(b)} rows, {len(cols)} learning columns, {len(diff)} differences {diff[:5]}")
PY
}
for t in 1 2; do
  for b in old new; do
    bin=$old; [ $b = new ] && bin=$new
    rm -rf "$out/train-$b-t$t"
    "$bin" train --config scripts/same-behaviour.toml --out "$out/train-$b-t$t" --threads $t > "$out/train-$b-t$t.log" 2>&1
  done
  echo "train, $t thread(s): $(compare_metrics "$out/train-old-t$t/metrics.csv" "$out/train-new-t$t/metrics.csv")"
done
while read -r name args; do
  for b in old new; do
    bin=$old; [ $b = new ] && bin=$new
    # shellcheck disable=SC2086
    "$bin" eval $args --trials "$trials" --seed 1000000 --json --trials-csv "$out/$name.$b.csv" 2>/dev/null \
      | python3 -c "import json,sys; d=json.load(sys.stdin); [d.pop(k, None) for k in ('wall_s', 'env_steps_per_sec')]; print(json.dumps(d, sort_keys=True))" > "$out/$name.$b.json"
  done
  if cmp -s "$out/$name.old.csv" "$out/$name.new.csv" && cmp -s "$out/$name.old.json" "$out/$name.new.json"; then
    echo "eval $name: identical"
  else
    echo "eval $name: DIFFERENT"
  fi
done <<'LIST'
hrl-rooms --agent hrl --run results/hrl/rooms --shield-margin 0.03
hrl-mazes --agent hrl --run results/hrl/mazes --shield-margin 0.03
hrl-paper-rooms --agent hrl --run results/hrl-paper/rooms
hrl-paper-mazes --agent hrl --run results/hrl-paper/mazes
hrl-paper-rooms-p3 --agent hrl --run results/hrl-paper/rooms --stop p3
hrl-rooms-p3 --agent hrl --run results/hrl/rooms --stop p3 --shield-margin 0.03
flat-rooms --agent flat --run results/flat/rooms --shield-margin 0.03
flat-paper-mazes --agent flat --run results/flat-paper/mazes
LIST
