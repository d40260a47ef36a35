#!/usr/bin/env bash
# One prepared run on a machine with a hardware GPU: build, GPU parity tests, then the
# bench at 1k, 4k, 16k and 64k envs, with observations copied to the host and with grids
# left on the device. Results: one JSON line per run in ${OUT:-results/gpu}/bench.jsonl.
set -uo pipefail
cd "$(dirname "$0")/.."
out="${OUT:-results/gpu}"
mkdir -p "$out"
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv > "$out/nvidia-smi.csv" 2>&1
ls /usr/share/vulkan/icd.d /etc/vulkan/icd.d > "$out/vulkan-icds.txt" 2>&1
cargo build --release 2>&1 | tail -3
HRLNAV_REQUIRE_GPU=1 cargo test --release gpu -- --nocapture > "$out/gpu-tests.txt" 2>&1
echo "gpu tests: rc $?"; grep -E "agree|test result: ok. [1-9]|FAILED|panicked" "$out/gpu-tests.txt"
for envs in 1024 4096 16384 65536; do
  for extra in "" "--device-grids"; do
    timeout 120 ./target/release/hrlnav bench --env mazes --envs "$envs" --steps 50 --backend gpu --json $extra \
      2>> "$out/bench-stderr.txt" | tee -a "$out/bench.jsonl"
  done
done
./target/release/hrlnav bench --env mazes --envs 4096 --steps 50 --backend cpu --json | tee -a "$out/bench.jsonl"
