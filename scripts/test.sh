#!/usr/bin/env bash
# Installs what is missing, builds, and runs every test: C++ (CTest/GoogleTest) and Python (pytest).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$here"
bash scripts/setup.sh
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
echo "[test] C++ tests (ctest)"
ctest --test-dir build --output-on-failure -j 2
echo "[test] Python tests (pytest)"
# two workers, one test file each at a time (a file's module fixtures, e.g. the coupled runs, are made once)
.venv/bin/python -m pytest tests/python -q -n 2 --dist loadfile
