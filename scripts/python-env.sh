#!/usr/bin/env bash
# The Python side's environment: a venv (HRLNAV_VENV, default .venv) with what the package's
# tests and examples use, from PyPI, and the package itself built from python/ (maturin, through
# pip). Safe to rerun: what is there is kept, the package is rebuilt.
set -euo pipefail
cd "$(dirname "$0")/.."
venv=${HRLNAV_VENV:-.venv}
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install -q --upgrade pip
fi
"$venv/bin/pip" install -q -r python/requirements-dev.txt
# Eclipse Cyclone DDS, the other DDS of the ROS 2 interoperability test (tests/ros2_cyclone.rs).
"$venv/bin/pip" install -q "cyclonedds>=0.10"
"$venv/bin/pip" install -q ./python
