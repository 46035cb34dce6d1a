#!/usr/bin/env bash
# Creates .venv and installs acpl into it. torch==2.13.0 (a CPU build) goes in
# first so that no dependency pulls a multi-GB CUDA build. Every dependency is pinned to the
# versions the committed numbers were measured with (scripts/constraints.txt; session 20 found
# unpinned upgrades moved the quick run's tables).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
[ -x .venv/bin/python ] || "$PY" -m venv .venv
.venv/bin/python -m pip install -q --disable-pip-version-check torch==2.13.0 2>&1 | grep -v "^WARNING: Location" || true
.venv/bin/python -m pip install -q --disable-pip-version-check -c scripts/constraints.txt -e ".[dev]" 2>&1 | grep -v "^WARNING: Location" || true
.venv/bin/python -c "import acpl, torch, mujoco, mink" || { echo "setup: acpl did not install" >&2; exit 1; }
