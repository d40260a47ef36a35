#!/usr/bin/env bash
# Every test: the Rust contract tests (tests/), then the Python package's (python/tests, in the
# venv scripts/python-env.sh keeps).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo test --release
scripts/python-env.sh
"${HRLNAV_VENV:-.venv}/bin/python" -m pytest -q python/tests
