#!/usr/bin/env bash
# The long runs, kept out of every test run (docs/reliability.md, "How to run"); `bash scripts/test.sh --long`
# runs them after everything else, on the trees it built (build/cpp, build/fuzz):
#   1. the soak: 10^7 controller updates (Release), every one allocation-free and within its bound;
#   2. 1.2M fuzzer inputs for the field-file loader (ASan + UBSan), on a scratch copy of the checked-in corpus;
#   3. the experiments' result tests at quick settings (pytest -m experiment: what docs/results.md claims of the
#      quick runs; ~10 min on 2 cores);
#   4. the paper's three experiments at full settings (liesvf experiment ..., out/long/; hours on 2 cores).
# LIESVF_LONG (default "soak fuzz quick experiments") picks the parts.
set -euo pipefail
cd "$(dirname "$0")/.."
PARTS=" ${LIESVF_LONG:-soak fuzz quick experiments} "
want() { [[ "$PARTS" == *" $1 "* ]]; }
T0=$(date +%s)
stamp() { echo "[long] $1 ($(( $(date +%s) - T0 )) s)"; }
for tree in build/cpp/test_soak build/fuzz/fuzz_safetensors; do
  [ -x "$tree" ] || { echo "[long] $tree is missing: run bash scripts/test.sh first"; exit 1; }
done

if want soak; then
  stamp "soak: 10^7 steps (build/cpp/test_soak)"
  LIESVF_SOAK_STEPS=10000000 build/cpp/test_soak
fi

if want fuzz; then
  stamp "fuzz: 1.2M inputs (build/fuzz/fuzz_safetensors)"
  WORK=build/fuzz/long
  rm -rf "$WORK"
  mkdir -p "$WORK/corpus" "$WORK/artifacts"
  cp tests/fuzz/corpus/* "$WORK/corpus/"
  export ASAN_OPTIONS="halt_on_error=1:abort_on_error=1:detect_leaks=1"
  build/fuzz/fuzz_safetensors -runs=1200000 -seed=12345 -max_len=4096 -rss_limit_mb=1024 -timeout=10 \
    -print_final_stats=1 -dict=tests/fuzz/safetensors.dict -artifact_prefix="$WORK/artifacts/" "$WORK/corpus"
  if [ -n "$(ls -A "$WORK/artifacts")" ]; then
    echo "[long] FUZZER FOUND INPUTS: $WORK/artifacts"; exit 1
  fi
fi

if want quick; then
  stamp "the experiments' result tests at quick settings (pytest -m experiment)"
  OMP_NUM_THREADS=1 .venv/bin/python -m pytest -q tests/python -n "${JOBS:-$(nproc)}" --dist worksteal -m experiment
fi

if want experiments; then
  for exp in se2-peg se3-pour s2-lasa; do
    stamp "experiment $exp at full settings (out/long/$exp)"
    .venv/bin/liesvf experiment "$exp" --out "out/long/$exp"
  done
fi
stamp "long runs passed:${PARTS% }"
