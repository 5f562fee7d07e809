#!/usr/bin/env bash
# Reliability checks run by CI after scripts/test.sh's own tests (docs/reliability.md):
#   1. ASan + UBSan build (build/asan, clang++-14) of the whole gtest suite, run with ctest: any finding fails.
#   2. ThreadSanitizer build (build/tsan, clang++-14) of the concurrency tests, tests/cpp/test_concurrency.cpp (controller
#      set_target/update hand-over, RealtimeBuffer, the multi-threaded batch evaluation of an Euler and of a spline
#      field): any data race fails.
#   3. libFuzzer run of the field-file loader (build/fuzz, clang++-14) for LIESVF_FUZZ_SECONDS (default 60) on a
#      scratch copy of the checked-in corpus tests/fuzz/corpus (never written to; an Euler and a spline export
#      per group, tests/fuzz/make_corpus.py): any crash, leak, sanitizer report, timeout or out-of-memory fails.
# Knobs: JOBS (build parallelism, default nproc), LIESVF_FUZZ_SECONDS, LIESVF_SOAK_STEPS (soak steps under ASan,
# default 200000: the soak test needs >= 10 targets of 20000 steps), LIESVF_HARDENING (the parts to run, default
# "asan tsan fuzz"), LIESVF_HARDENING_SKIP=1 (skip everything, for quick local runs of scripts/test.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
if [ "${LIESVF_HARDENING_SKIP:-0}" = "1" ]; then
  echo "[hardening] skipped (LIESVF_HARDENING_SKIP=1)"
  exit 0
fi
JOBS=${JOBS:-$(nproc)}
FUZZ_SECONDS=${LIESVF_FUZZ_SECONDS:-60}
PARTS=" ${LIESVF_HARDENING:-asan tsan fuzz} "
want() { [[ "$PARTS" == *" $1 "* ]]; }
ROOT=$(pwd)
CMAKE="$ROOT/.venv/bin/cmake"
CTEST="$ROOT/.venv/bin/ctest"
NINJA="$ROOT/.venv/bin/ninja"
# Sanitizer builds: clang++-14, which compiles these sources faster than gcc (2 cores: the TSan tree 92 s, gcc 116 s;
# the ASan tree 309 s, gcc 463 s before the Lie suite was split), RelWithDebInfo tuned to -O1 -g1 (line tables only): half the compile
# time of -O2 -g, and still file:line in every report.
SAN_FLAGS=(-DCMAKE_CXX_COMPILER=clang++-14 -DCMAKE_BUILD_TYPE=RelWithDebInfo
           "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1 -g1 -DNDEBUG")
T0=$(date +%s)
stamp() { echo "[hardening] $1 ($(( $(date +%s) - T0 )) s)"; }

# clang + its sanitizer/fuzzer runtimes (Debian 12: clang-14, libclang-rt-14-dev); setup.sh installs them too.
if { ! command -v clang++-14 >/dev/null 2>&1 || ! dpkg -s libclang-rt-14-dev >/dev/null 2>&1; }; then
  echo "[hardening] apt-get install clang-14 libclang-rt-14-dev"
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq clang-14 libclang-rt-14-dev >/dev/null
fi

# halt_on_error: the first report fails the process (UBSan is also built with -fno-sanitize-recover=all).
export ASAN_OPTIONS="halt_on_error=1:abort_on_error=1:detect_leaks=1:detect_stack_use_after_return=1:strict_string_checks=1"
export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1"
export TSAN_OPTIONS="halt_on_error=1:second_deadlock_stack=1"

# --- 1. ASan + UBSan: the whole gtest suite ------------------------------------------------------------------
if want asan; then
stamp "ASan+UBSan build (build/asan)"
"$CMAKE" -S . -B build/asan -G Ninja -DCMAKE_MAKE_PROGRAM="$NINJA" "${SAN_FLAGS[@]}" \
  -DLIESVF_SANITIZE=ON -DLIESVF_TESTS=ON -DLIESVF_APPS=OFF -DLIESVF_PYTHON=OFF >/dev/null
"$CMAKE" --build build/asan -j "$JOBS"
stamp "ASan+UBSan ctest"
# The soak runs among the others: under a sanitizer it checks memory, faults and convergence over its steps, and
# reports the update's CPU time without bounding it (tests/cpp/control/test_soak.cpp; the Release ctest bounds it).
(cd build/asan && LIESVF_SOAK_STEPS=${LIESVF_SOAK_STEPS:-200000} "$CTEST" --output-on-failure -j "$JOBS" -L cpp)
fi

# --- 2. ThreadSanitizer: the concurrent tests only -------------------------------------------------------------
if want tsan; then
stamp "TSan build (build/tsan: test_concurrency)"
"$CMAKE" -S . -B build/tsan -G Ninja -DCMAKE_MAKE_PROGRAM="$NINJA" "${SAN_FLAGS[@]}" \
  -DLIESVF_TSAN=ON -DLIESVF_TESTS=ON -DLIESVF_APPS=OFF -DLIESVF_PYTHON=OFF >/dev/null
"$CMAKE" --build build/tsan -j "$JOBS" --target test_concurrency
stamp "TSan run"
build/tsan/test_concurrency
fi

# --- 3. libFuzzer: the field-file loader --------------------------------------------------------------------
if want fuzz; then
stamp "fuzz build (build/fuzz, clang++-14)"
"$CMAKE" -S . -B build/fuzz -G Ninja -DCMAKE_MAKE_PROGRAM="$NINJA" "${SAN_FLAGS[@]}" -DLIESVF_FUZZ=ON -DLIESVF_TESTS=OFF -DLIESVF_APPS=OFF -DLIESVF_PYTHON=OFF >/dev/null
"$CMAKE" --build build/fuzz -j "$JOBS" --target fuzz_safetensors
stamp "fuzz run (${FUZZ_SECONDS} s)"
WORK=build/fuzz/ci
rm -rf "$WORK"
mkdir -p "$WORK/corpus" "$WORK/artifacts"
cp tests/fuzz/corpus/* "$WORK/corpus/"
set +e
build/fuzz/fuzz_safetensors -max_total_time="$FUZZ_SECONDS" -max_len=4096 -rss_limit_mb=1024 -timeout=10 \
  -print_final_stats=1 -dict=tests/fuzz/safetensors.dict -artifact_prefix="$WORK/artifacts/" \
  "$WORK/corpus" >"$WORK/fuzz.log" 2>&1
rc=$?
set -e
execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$WORK/fuzz.log" | tail -1)
cov=$(grep -o 'cov: [0-9]*' "$WORK/fuzz.log" | tail -1 || true)
if [ "$rc" -ne 0 ] || [ -n "$(ls -A "$WORK/artifacts")" ]; then
  tail -n 60 "$WORK/fuzz.log"
  echo "[hardening] FUZZER FAILED (rc $rc); reproducer(s) in $WORK/artifacts:" $(ls "$WORK/artifacts")
  exit 1
fi
echo "[hardening] fuzz: ${execs:-?} executions in ${FUZZ_SECONDS} s, ${cov:-cov: ?} edges, 0 crashes"
fi
stamp "hardening checks passed:${PARTS% }"
