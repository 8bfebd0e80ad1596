#!/usr/bin/env bash
# The GPU check of issue 17, one command on a GPU machine: no install, no network (numba with its CUDA
# target, numpy, scipy, pandas and matplotlib already there).  Results go to $OUT (default results/gpu).
# Under 8 minutes on one GPU: the checks and timings take about a minute, the N = 7100 drop the rest.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT="${OUT:-results/gpu}"
mkdir -p "$OUT"
PYTHONPATH=. timeout 470 python bench/device_check.py --out "$OUT" "$@"
