#!/usr/bin/env bash
# Ours and Stable-Baselines3 on Pendulum, 20k steps, alternating in one command so both
# see the same machine. Needs the peers venv (../shared/peers/README.md) at $PEERS.
set -u
cd "$(dirname "$0")/../.."
PEERS="${PEERS:-/work/.peers}"
for s in "$@"; do
  ./target/release/hrlnav td3 --task pendulum --steps 20000 --seed "$s" --json
  "$PEERS/bin/python" ../shared/peers/sb3_td3_pendulum.py 20000 "$s" 2>/dev/null
done
