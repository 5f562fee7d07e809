#!/usr/bin/env bash
# One command for all liesvf benchmarks (benchmarks/README.md):
#   bash benchmarks/run.sh
# builds build/bench (-DLIESVF_BENCHMARKS=ON, default Release flags) and build/bench/native (-DLIESVF_NATIVE=ON),
# writes the weight files (build/bench/fields), runs the C++ benchmarks (Google Benchmark, repetitions), the
# Python benchmarks (bindings, torch, the reference method), a perf profile of the hot paths, the experiment of
# benchmarks/patches/*.patch applied to a copy of the sources (build/bench/patched), then writes
# docs/benchmarks.md and docs/benchmarks.png from build/bench/results.
#
# Environment: LIESVF_BENCH_REPS (default 5), LIESVF_BENCH_MIN_TIME (seconds per repetition, default 0.3),
# LIESVF_BENCH_NATIVE=0 (skip the -march=native build), LIESVF_BENCH_PATCH=0 (skip the patch experiment),
# LIESVF_BENCH_QUICK=1 (a smoke run: 2 repetitions, short timings, fewer Python sizes),
# LIESVF_BENCH_PYTHON_MODULE=0 (do not rebuild liesvf._core: use the one in python/liesvf).
# Builds use one job (-j1; LIESVF_BENCH_JOBS=2 for two): the machine is shared.
set -euo pipefail

# The whole script is one function, parsed before it runs: editing this file during a run cannot derail it.
main() {
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$ROOT"
# A fresh machine: the same apt packages, .venv and Python dependencies as the tests (scripts/setup.sh; it also
# reinstalls the package, a few minutes; PYTHON=... skips it).
[ -n "${PYTHON:-}" ] || bash scripts/setup.sh
PY=${PYTHON:-$ROOT/.venv/bin/python}
CMAKE=${CMAKE:-$ROOT/.venv/bin/cmake}
NINJA=${NINJA:-$ROOT/.venv/bin/ninja}
BUILD=build/bench
RES=$BUILD/results
REPS=${LIESVF_BENCH_REPS:-5}
MIN_TIME=${LIESVF_BENCH_MIN_TIME:-0.3}
QUICK=${LIESVF_BENCH_QUICK:-0}
JOBS=${LIESVF_BENCH_JOBS:-1}  # build jobs (the machine is shared: 1 by default, at most 2)
if [[ "$QUICK" == 1 ]]; then REPS=2; MIN_TIME=0.05; fi
export LIESVF_BENCH_FIELDS=$ROOT/$BUILD/fields

mkdir -p "$RES"
rm -f "$RES"/*.json "$RES"/native/*.json "$RES"/patched/*.json "$RES"/profile_*.txt 2>/dev/null || true
mkdir -p "$RES/native" "$RES/patched"

# --- load sampler: 1-minute load average and the CPU busy fraction (all processes), every 5 s -----------------
"$PY" - "$RES/load_samples.jsonl" <<'EOF' &
import json, sys, time
def stat():
    v = [int(x) for x in open("/proc/stat").readline().split()[1:]]
    return sum(v), v[3] + v[4]  # total, idle + iowait
with open(sys.argv[1], "w") as f:
    t0, i0 = stat()
    while True:
        time.sleep(5)
        t1, i1 = stat()
        busy = 1 - (i1 - i0) / max(1, t1 - t0)
        t0, i0 = t1, i1
        f.write(json.dumps({"t": time.time(), "load1": float(open("/proc/loadavg").read().split()[0]),
                            "busy": busy}) + "\n")
        f.flush()
EOF
SAMPLER=$!
trap 'kill $SAMPLER 2>/dev/null || true' EXIT

log() { echo "[run.sh $(date +%T)] $*"; }

# --- build -------------------------------------------------------------------------------------------------------
configure() {  # dir, extra args
  local dir=$1; shift
  "$CMAKE" -S . -B "$dir" -G Ninja -DCMAKE_MAKE_PROGRAM="$NINJA" -DCMAKE_BUILD_TYPE=Release -DLIESVF_BENCHMARKS=ON "$@" >/dev/null
}
BENCHES="bench_lie bench_field bench_controller bench_fma"
log "building $BUILD"
PYBIND_DIR=$("$PY" -m pybind11 --cmakedir)
configure "$BUILD" -DLIESVF_PYTHON=ON -Dpybind11_DIR="$PYBIND_DIR"
"$CMAKE" --build "$BUILD" -j"$JOBS" --target $BENCHES bench_rate_loop
PYMOD="prebuilt python/liesvf/_core (not rebuilt)"
if [[ "${LIESVF_BENCH_PYTHON_MODULE:-1}" == 1 ]]; then
  # The developer build writes the module next to the sources (python/liesvf/_core*.so), as the team's builds do.
  if "$CMAKE" --build "$BUILD" -j"$JOBS" --target _core; then PYMOD="built from this tree ($BUILD)"; else
    log "WARNING: liesvf._core did not build (someone mid-edit?); using the existing python/liesvf/_core"; fi
fi
if [[ "${LIESVF_BENCH_NATIVE:-1}" == 1 ]]; then
  log "building $BUILD/native (-march=native)"
  configure "$BUILD/native" -DLIESVF_NATIVE=ON -DLIESVF_TESTS=OFF -DLIESVF_APPS=OFF
  "$CMAKE" --build "$BUILD/native" -j"$JOBS" --target bench_field bench_controller
fi

# --- weight files --------------------------------------------------------------------------------------------
log "writing the fields"
"$PY" benchmarks/make_fields.py "$LIESVF_BENCH_FIELDS"

# --- environment -----------------------------------------------------------------------------------------------
"$PY" - "$RES/env_static.json" "$REPS" "$MIN_TIME" "$PYMOD" <<'EOF'
import json, os, subprocess, sys, datetime
def sh(cmd):
    try:
        return subprocess.run(cmd, shell=True, capture_output=True, text=True).stdout.strip()
    except Exception:
        return "?"
model = sh("lscpu | sed -n 's/^Model name: *//p'")
flags = sh("grep -m1 '^flags' /proc/cpuinfo")
isa = [f for f in ("avx2", "fma", "avx512f") if f" {f}" in flags]
json.dump({"cpu_model": model, "nproc": os.cpu_count(), "date": datetime.datetime.now().astimezone().isoformat(timespec="minutes"),
           "commit": sh("git rev-parse --short HEAD") + (" + uncommitted changes" if sh("git status --porcelain") else ""),
           "compiler": sh("c++ --version | head -1"), "flags_note": "ISA: " + ", ".join(isa),
           "reps": int(sys.argv[2]), "min_time": float(sys.argv[3]), "python_module": sys.argv[4],
           "lscpu": sh("lscpu")}, open(sys.argv[1], "w"), indent=1)
EOF

# --- C++ benchmarks ---------------------------------------------------------------------------------------------
run_bench() {  # binary, output json
  "$1" --benchmark_repetitions="$REPS" --benchmark_min_time="$MIN_TIME" --benchmark_format=console \
       --benchmark_out="$2" --benchmark_out_format=json --benchmark_report_aggregates_only=false | \
    grep -v -E '_(mean|median|stddev|cv) ' || true
}
for b in $BENCHES; do
  log "running $b"
  run_bench "$BUILD/$b" "$RES/$b.json"
done
if [[ "${LIESVF_BENCH_NATIVE:-1}" == 1 ]]; then
  for b in bench_field bench_controller; do
    log "running native/$b"
    run_bench "$BUILD/native/$b" "$RES/native/$b.json"
  done
fi

# --- the 1 kHz loop: RateLoop + VelocityController::update (default field) + the simulated KUKA, for
# LIESVF_BENCH_RATE_SECONDS (60) seconds, as an ordinary thread and (if permitted) SCHED_FIFO ----------------
RATE_S=${LIESVF_BENCH_RATE_SECONDS:-60}
if [[ "$QUICK" == 1 ]]; then RATE_S=5; fi
log "running bench_rate_loop (${RATE_S} s, SCHED_OTHER)"
"$BUILD/bench_rate_loop" --seconds "$RATE_S" --json "$RES/rate_loop_other.json" || log "WARNING: bench_rate_loop failed"
log "running bench_rate_loop (${RATE_S} s, SCHED_FIFO 80 if permitted)"
"$BUILD/bench_rate_loop" --seconds "$RATE_S" --rt-priority 80 --json "$RES/rate_loop_fifo.json" || log "WARNING: bench_rate_loop failed"

# --- profiles (why a target is missed): perf with the software clock (no PMU in this VM), events switched on by
# the first timed loop (bench_common.hpp, perf_enable_once), so the fields' loading is not in the profile ---------
profile() {  # binary, filter, output
  local fifo="$RES/perf.ctl"
  rm -f "$fifo"; mkfifo "$fifo"
  LIESVF_BENCH_PERF_CTL="$fifo" perf record -q -e cpu-clock -D -1 --control="fifo:$fifo" -o "$RES/perf.data" \
    "$1" --benchmark_filter="$2" --benchmark_min_time=2 >/dev/null 2>&1 || true
  perf report -i "$RES/perf.data" --no-children --stdio --percent-limit 1 2>/dev/null | grep -E '^ +[0-9]' > "$3" || true
  rm -f "$fifo" "$RES/perf.data" "$RES/perf.data.old"
}
if command -v perf >/dev/null; then
  for f in se3_default se3_paper; do
    log "perf: Velocity/$f"
    profile "$BUILD/bench_field" "Velocity/$f\$" "$RES/profile_default_$f.txt"
    if [[ -x "$BUILD/native/bench_field" ]]; then
      profile "$BUILD/native/bench_field" "Velocity/$f\$" "$RES/profile_native_$f.txt"
    fi
  done
  log "perf: Batch/se3_default/4096/2"
  profile "$BUILD/bench_field" "Batch/se3_default/4096/2" "$RES/profile_default_batch.txt"
  log "perf: Kuka/Update/se3_default"
  profile "$BUILD/bench_controller" "Kuka/Update/se3_default" "$RES/profile_default_update.txt"
fi

# --- the patch experiment: benchmarks/patches/*.patch on a copy of the sources -----------------------------------
if [[ "${LIESVF_BENCH_PATCH:-1}" == 1 ]] && ls benchmarks/patches/*.patch >/dev/null 2>&1; then
  P=$BUILD/patched
  rm -rf "$P/tree"
  mkdir -p "$P/tree"
  cp -r CMakeLists.txt cmake cpp benchmarks urdf tests "$P/tree/"
  ok=1
  for p in benchmarks/patches/*.patch; do
    (cd "$P/tree" && patch -p1 --quiet < "$ROOT/$p") || { log "WARNING: $p does not apply any more"; ok=0; }
  done
  if [[ $ok == 1 ]]; then
    for variant in default native; do
      extra=(-DLIESVF_NATIVE=OFF)
      if [[ $variant == native ]]; then extra=(-DLIESVF_NATIVE=ON); fi
      log "building the patched copy ($variant)"
      "$CMAKE" -S "$P/tree" -B "$P/$variant" -G Ninja -DCMAKE_MAKE_PROGRAM="$NINJA" -DCMAKE_BUILD_TYPE=Release \
        -DLIESVF_BENCHMARKS=ON -DLIESVF_APPS=OFF "${extra[@]}" >/dev/null
      "$CMAKE" --build "$P/$variant" -j"$JOBS" --target bench_field bench_controller test_evaluator
      # The owner's tests must still pass on the patched evaluator.
      if "$P/$variant/test_evaluator" > "$RES/patched/test_evaluator_$variant.txt" 2>&1; then
        echo pass > "$RES/patched/tests_$variant.txt"; else echo FAIL > "$RES/patched/tests_$variant.txt"; fi
      log "running the patched copy ($variant)"
      run_bench "$P/$variant/bench_field" "$RES/patched/bench_field_$variant.json"
      run_bench "$P/$variant/bench_controller" "$RES/patched/bench_controller_$variant.json"
      if command -v perf >/dev/null; then
        for f in se3_default se3_paper; do
          profile "$P/$variant/bench_field" "Velocity/$f\$" "$RES/patched/profile_${variant}_$f.txt"
        done
      fi
    done
  fi
fi

# --- load time: the certificate's SVD, JacobiSVD vs BDCSVD vs eigenvalues of W^T W ------------------------------
log "svd_load experiment"
c++ -O2 -DNDEBUG -std=c++17 -I/usr/include/eigen3 benchmarks/experiments/svd_load.cpp -o "$BUILD/svd_load" && \
  "$BUILD/svd_load" > "$RES/svd_load.txt" || log "WARNING: svd_load failed"

# --- single-core read bandwidth by working-set size (the paper model's roofline) ------------------------------
log "read_bandwidth experiment"
c++ -O3 -march=native -std=c++17 benchmarks/experiments/read_bandwidth.cpp -o "$BUILD/read_bandwidth" && \
  "$BUILD/read_bandwidth" > "$RES/read_bandwidth.txt" || log "WARNING: read_bandwidth failed"

# --- Python --------------------------------------------------------------------------------------------------------
log "running the Python benchmarks"
PYARGS=()
if [[ "$QUICK" == 1 ]]; then PYARGS=(--quick); fi
PYTHONPATH=python "$PY" benchmarks/bench_python.py "$RES/python.json" "${PYARGS[@]}"

# --- report --------------------------------------------------------------------------------------------------------
kill $SAMPLER 2>/dev/null || true
"$PY" - "$RES" <<'EOF'
import json, os, sys
res = sys.argv[1]
env = json.load(open(os.path.join(res, "env_static.json")))
env["load_samples"] = [json.loads(l) for l in open(os.path.join(res, "load_samples.jsonl")) if l.strip()]
json.dump(env, open(os.path.join(res, "env.json"), "w"), indent=1)
EOF
PYTHONPATH=benchmarks "$PY" -m report "$RES"  # benchmarks/report/
log "done: docs/benchmarks.md, docs/benchmarks.png (raw results in $RES)"
}

main "$@"
