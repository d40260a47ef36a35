#!/usr/bin/env bash
# The Python package's tests (python/tests), in the venv scripts/python-env.sh keeps: the second
# half of the README's test command, after `cargo test --release`.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/python-env.sh
"${HRLNAV_VENV:-.venv}/bin/python" -m pytest -q python/tests
