#!/usr/bin/env bash
# Fig. 4's runs: every setup that has a config in configs/fig4/, in both worlds, seeds 0-2,
# into results/fig4/<setup>/<world>/seed<k>/; a run already there is resumed (to its
# train.steps), so the script can be stopped and started again. Then `hrlnav fig4`.
# Usage: [WORLDS="rooms"] [FIXED=1] scripts/fig4-runs.sh [setup ...]
#   (default: every configs/fig4/<world>-<setup>.toml, in both worlds; one world per call lets
#   two calls share the machine, each on one thread)
# FIXED=1 trains on the fixed task distribution instead of the curriculum (each config with
# `[schedule] start_max_geodesic = inf`: no curriculum, every episode drawn as evaluation
# draws it) into results/fig4-fixed/.
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${HRLNAV:-target/release/hrlnav}
setups=("$@")
root=results/fig4
[ "${FIXED:-0}" = 1 ] && root=results/fig4-fixed
if [ ${#setups[@]} -eq 0 ]; then
    mapfile -t setups < <(ls configs/fig4/ | sed -n 's/^rooms-\(.*\)\.toml$/\1/p')
fi
for setup in "${setups[@]}"; do
    for world in ${WORLDS:-rooms mazes}; do
        for seed in 0 1 2; do
            out=$root/$setup/$world/seed$seed
            config=configs/fig4/$world-$setup.toml
            if [ "${FIXED:-0}" = 1 ]; then
                mkdir -p runs/fig4-fixed
                config=runs/fig4-fixed/$world-$setup.toml
                { cat "configs/fig4/$world-$setup.toml"; printf '\n[schedule]\nstart_max_geodesic = inf\n'; } > "$config"
            fi
            if [ -f "$out/checkpoint.bpk" ]; then
                "$bin" train --resume "$out" ${THREADS:+--threads "$THREADS"}
            else
                "$bin" train --config "$config" --out "$out" --seed "$seed" ${THREADS:+--threads "$THREADS"}
            fi
        done
    done
done
"$bin" fig4 --runs "$root"
