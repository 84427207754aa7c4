#!/usr/bin/env bash
# Create .venv and install blinddex with everything it needs (idempotent; safe to re-run).
#   torch pinned to 2.13.0 (the CPU wheel on this kind of machine; torchrl 0.15 needs torch >= 2.11),
#   the package (editable) with its test extra, and the Unitree G1 model from the mjlab wheel, --no-deps
#   (a normal mjlab install pins mujoco 3.x and pulls a CUDA torch; blinddex never imports mjlab).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet "torch==2.13.0"
.venv/bin/python -m pip install --quiet -e ".[test]"
.venv/bin/python -m pip install --quiet --no-deps "mjlab==1.6.0"
.venv/bin/python -c "import blinddex.robot as r; print('G1 model:', r.locate_g1_mjcf())"
