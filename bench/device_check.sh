#!/usr/bin/env bash
# The GPU check of issue 17, one command on a GPU machine: no install, no network (numba with its CUDA
# target, numpy, scipy, pandas and matplotlib already there).  Results go to $OUT (default results/gpu).
# Under 8 minutes on one GPU: the checks and timings take about a minute, the N = 7100 drop the rest.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT="${OUT:-results/gpu}"
mkdir -p "$OUT"
# the interpreter: $PYTHON if set, else the project's .venv if there is one, else python3 (a bare `python`
# is missing outside an activated venv on many machines)
PY="${PYTHON:-}"
if [ -z "$PY" ]; then
  if [ -x .venv/bin/python ]; then PY=.venv/bin/python; else PY="$(command -v python3 || command -v python)"; fi
fi
PYTHONPATH=. timeout 470 "$PY" bench/device_check.py --out "$OUT" "$@"
