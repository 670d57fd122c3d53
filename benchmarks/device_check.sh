#!/usr/bin/env bash
# One script for a machine with a GPU (under 5 minutes: 120 s + 150 s at most): the Taichi kernels' parity tests under
# CUDA, then the wake evaluations at 10^4 and 10^5 panels, direct sums against the treecode, on
# CUDA, printed as one table. CPU stays the tested default; this checks that the same code runs
# and agrees on the GPU.
#
#   bash benchmarks/device_check.sh            # from the repository root, after `make install`
#   PYTHON=python3 bash benchmarks/device_check.sh
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON=${PYTHON:-.venv/bin/python}
[ -x "$PYTHON" ] || PYTHON=python3
ARCH=${ARCH:-cuda}
SIZES=${SIZES:-10000 100000}
echo "== parity tests (Taichi vs NumPy twins) under arch=$ARCH"
TBEM_TEST_ARCH=$ARCH timeout 120 "$PYTHON" -m pytest -q -p no:cacheprovider \
    tests/test_kernels_parity.py tests/test_treecode.py -k "parity or matches or small_theta or expansion" || {
    echo "parity tests FAILED under arch=$ARCH"; exit 1; }
echo "== wake evaluations under arch=$ARCH (direct vs treecode)"
# shellcheck disable=SC2086
timeout 150 "$PYTHON" benchmarks/bench_wake.py --arch "$ARCH" --sizes $SIZES --direct-max 100000
