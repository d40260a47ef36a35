#!/usr/bin/env bash
# Fig. 4's runs: every setup that has a config in configs/fig4/, in both worlds, seeds 0-2,
# into results/fig4/<setup>/<world>/seed<k>/; a run already there is resumed (to its
# train.steps), so the script can be stopped and started again. Then `hrlnav fig4`.
# Usage: [WORLDS="rooms"] scripts/fig4-runs.sh [setup ...]
#   (default: every configs/fig4/<world>-<setup>.toml, in both worlds; one world per call lets
#   two calls share the machine, each on one thread)
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${HRLNAV:-target/release/hrlnav}
setups=("$@")
if [ ${#setups[@]} -eq 0 ]; then
    mapfile -t setups < <(ls configs/fig4/ | sed -n 's/^rooms-\(.*\)\.toml$/\1/p')
fi
for setup in "${setups[@]}"; do
    for world in ${WORLDS:-rooms mazes}; do
        for seed in 0 1 2; do
            out=results/fig4/$setup/$world/seed$seed
            if [ -f "$out/checkpoint.bpk" ]; then
                "$bin" train --resume "$out" ${THREADS:+--threads "$THREADS"}
            else
                "$bin" train --config "configs/fig4/$world-$setup.toml" --out "$out" --seed "$seed" ${THREADS:+--threads "$THREADS"}
            fi
        done
    done
done
"$bin" fig4 --runs results/fig4
