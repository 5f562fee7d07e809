#!/usr/bin/env bash
# Runs every test (docs/reliability.md, "The test run"): installs what is missing (scripts/setup.sh, which builds
# the extension, the gtests and the apps in one tree, build/cpp), then ctest, pytest, the installed-package example
# and scripts/test_hardening.sh (sanitizers and fuzzing). Fails on any failure.
#   bash scripts/test.sh [--long] [pytest arguments]
#   --long   also the long runs afterwards (scripts/test_long.sh: the 10^7-step soak, 1.2M-input fuzzing, the
#            experiments' result tests at quick settings (pytest -m experiment), the paper's experiments at full
#            settings; hours)
# One stage at a time: the soaks bound the CPU time of the worst updates, which anything running beside them skews
# (measured: pytest beside the C++ checks took longer than in turn, and the ASan soak's p99.99 went over budget).
# Within the pytest stage, one worker per core (pytest-xdist), each with one torch thread (OMP_NUM_THREADS=1: two
# workers of two threads each only time-slice), the long tests first (tests/python/conftest.py).
set -euo pipefail
cd "$(dirname "$0")/.."
LONG=0
PYTEST_ARGS=()
for arg in "$@"; do
  if [ "$arg" = "--long" ]; then LONG=1; else PYTEST_ARGS+=("$arg"); fi
done
JOBS=${JOBS:-$(nproc)}
export JOBS
T0=$(date +%s)
stamp() { echo "[test] $1 ($(( $(date +%s) - T0 )) s)"; }

stamp "setup and build (build/cpp: extension, gtests, apps)"
LIESVF_BUILD_DIR=build/cpp LIESVF_BUILD_TESTS=1 bash scripts/setup.sh
stamp "ctest"
(cd build/cpp && ../../.venv/bin/ctest --output-on-failure -j "$JOBS")
stamp "pytest"
# (-m "not experiment": the experiments' results at quick settings, minutes each, run with --long.)
OMP_NUM_THREADS=1 .venv/bin/python -m pytest -q tests/python -n "$JOBS" --dist worksteal --durations=25 \
  -m "not experiment" "${PYTEST_ARGS[@]}"
stamp "installed-package example"
bash scripts/check_example.sh build/cpp
stamp "hardening: sanitizers, fuzzing (scripts/test_hardening.sh)"
bash scripts/test_hardening.sh
if [ "$LONG" = "1" ]; then
  stamp "long runs (scripts/test_long.sh)"
  bash scripts/test_long.sh
fi
stamp "all tests passed"
