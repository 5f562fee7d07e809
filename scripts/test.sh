#!/usr/bin/env bash
# Runs every test (docs/reliability.md, "The test run"): installs what is missing (scripts/setup.sh, which builds
# the extension, the gtests and the apps in one tree, build/cpp), then pytest beside the C++ checks (ctest, the
# installed-package example, scripts/test_hardening.sh: sanitizers and fuzzing), the two sharing the two cores.
# Fails on any failure.
#   bash scripts/test.sh [--long] [pytest arguments]
#   --long   also the long runs afterwards (scripts/test_long.sh: the 10^7-step soak, 1.2M-input fuzzing, the
#            paper's experiments at full settings; hours)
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

# The C++ checks run in the background, logged to a file (printed when they end) so the two outputs do not mix.
mkdir -p build
CPP_LOG=build/cpp-checks.log
(
  set -euo pipefail
  C0=$(date +%s)
  cstamp() { echo "[cpp] $1 ($(( $(date +%s) - C0 )) s after the build)"; }
  cstamp "ctest"
  (cd build/cpp && ../../.venv/bin/ctest --output-on-failure -j 1)
  cstamp "installed-package example"
  bash scripts/check_example.sh build/cpp
  cstamp "hardening: sanitizers, fuzzing (scripts/test_hardening.sh)"
  bash scripts/test_hardening.sh
  cstamp "C++ checks passed"
) >"$CPP_LOG" 2>&1 &
CPP_PID=$!
trap 'kill "$CPP_PID" 2>/dev/null || true' EXIT

stamp "pytest (beside the C++ checks: $CPP_LOG)"
set +e
# One torch thread per pytest worker: two workers and the C++ builds beside them already fill the two cores, and
# torch's OpenMP threads spin when oversubscribed.
OMP_NUM_THREADS=${OMP_NUM_THREADS:-1} .venv/bin/python -m pytest -q tests/python -n "$JOBS" --dist worksteal \
  --durations=25 "${PYTEST_ARGS[@]}"
PYTEST_RC=$?
stamp "pytest done (exit $PYTEST_RC); waiting for the C++ checks"
wait "$CPP_PID"
CPP_RC=$?
set -e
trap - EXIT
cat "$CPP_LOG"
stamp "C++ checks done (exit $CPP_RC)"
if [ "$PYTEST_RC" -ne 0 ] || [ "$CPP_RC" -ne 0 ]; then
  echo "[test] FAILED: pytest exit $PYTEST_RC, C++ checks exit $CPP_RC"
  exit 1
fi
if [ "$LONG" = "1" ]; then
  stamp "long runs (scripts/test_long.sh)"
  bash scripts/test_long.sh
fi
stamp "all tests passed"
