#!/usr/bin/env bash
# One prepared run on a machine with a hardware GPU (the device tool's 15 minutes, all phases
# together): build; the GPU tests; the simulator bench at 1k-64k envs (observations copied to
# the host, and grids left on the device); the rooms hierarchy trained with --device gpu for
# a fixed wall budget (configs/rooms-hrl-gpu.toml), then evaluated on 200 validation trials
# (seeds 2000000 + i, disjoint from the table's). Everything lands in ${OUT:-results/gpu}:
# bench.jsonl (one JSON line per bench), gpu-tests.txt, train.txt, the run folder and eval.json.
set -uo pipefail
cd "$(dirname "$0")/.."
out="${OUT:-results/gpu}"
minutes="${TRAIN_MINUTES:-1}"
mkdir -p "$out"
phase() { echo "== $1 at $(date +%T)"; }
phase build
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv > "$out/nvidia-smi.csv" 2>&1
ls /usr/share/vulkan/icd.d /etc/vulkan/icd.d > "$out/vulkan-icds.txt" 2>&1
cargo build --release 2>&1 | tail -3
phase "gpu tests"
HRLNAV_REQUIRE_GPU=1 timeout 300 cargo test --release gpu -- --nocapture > "$out/gpu-tests.txt" 2>&1
echo "gpu tests: rc $?"; grep -E "test result: ok. [1-9]|FAILED|panicked" "$out/gpu-tests.txt"
phase bench
for envs in 1024 4096 16384 65536; do
  for extra in "" "--device-grids"; do
    timeout 120 ./target/release/hrlnav bench --env mazes --envs "$envs" --steps 50 --backend gpu --json $extra \
      2>> "$out/bench-stderr.txt" | tee -a "$out/bench.jsonl"
  done
done
./target/release/hrlnav bench --env mazes --envs 4096 --steps 50 --backend cpu --json | tee -a "$out/bench.jsonl"
phase "train rooms hierarchy on the GPU for $minutes min"
rm -rf "$out/rooms-hrl-gpu"
timeout $((minutes * 60 + 120)) ./target/release/hrlnav train --config configs/rooms-hrl-gpu.toml --out "$out/rooms-hrl-gpu" \
  --device gpu --minutes "$minutes" > "$out/train.txt" 2>&1
echo "train: rc $?"; tail -3 "$out/train.txt"
phase eval
./target/release/hrlnav eval --agent hrl --run "$out/rooms-hrl-gpu" --trials 200 --seed 2000000 --shield-margin 0.03 --json \
  | tee "$out/eval.json"
rm -f "$out/rooms-hrl-gpu/checkpoint.bpk" # hundreds of MB of replay; policy.bpk and metrics.csv stay
phase done
