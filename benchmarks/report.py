"""Turn the raw results of benchmarks/run.sh into docs/benchmarks.md and docs/benchmarks.png.

Inputs (RESULTS dir): bench_*.json (Google Benchmark, --benchmark_repetitions), native/bench_*.json (the same
with -march=native, optional), python.json (bench_python.py), env.json (machine, load samples).

Statistics: every C++ latency benchmark publishes per-call percentiles of its samples (bench_common.hpp); a value
in the tables is the median over the repetitions of that percentile. "CPU" columns use the thread's (or, for
calls that start threads, the process's) CPU clock; "wall" columns the steady clock, which on a loaded machine
also counts the time other processes held the core.

Usage: python benchmarks/report.py RESULTS_DIR [--md docs/benchmarks.md] [--png docs/benchmarks.png]
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)

import make_fields  # noqa: E402

TARGETS = {"paper_p99_ns": 1e6, "update_p99_ns": 50e3, "batch_poses_per_s": 200e3}


# ------------------------------------------------------------------------------------------------------------
# loading
def load_gbench(path):
    """name -> {'reps': [run dicts]} for the iteration runs of a Google Benchmark JSON file."""
    if not os.path.exists(path):
        return {}
    with open(path) as f:
        data = json.load(f)
    out = {}
    for b in data.get("benchmarks", []):
        if b.get("run_type") != "iteration" or b.get("error_occurred"):
            continue
        name = b.get("run_name", b["name"])
        out.setdefault(name, []).append(b)
    return out


def med(runs, key):
    vals = [r[key] for r in runs if key in r]
    return statistics.median(vals) if vals else float("nan")


def load_all(results):
    cpp = {}
    for n in ("bench_lie", "bench_field", "bench_controller", "bench_fma"):
        cpp.update(load_gbench(os.path.join(results, n + ".json")))
    native = {}
    for n in ("bench_field", "bench_controller"):
        native.update(load_gbench(os.path.join(results, "native", n + ".json")))
    py = {}
    p = os.path.join(results, "python.json")
    if os.path.exists(p):
        with open(p) as f:
            py = json.load(f)
    env = {}
    p = os.path.join(results, "env.json")
    if os.path.exists(p):
        with open(p) as f:
            env = json.load(f)
    return cpp, native, py, env


# ------------------------------------------------------------------------------------------------------------
# flop model (multiply-adds x 2) of one velocity evaluation by the closed-form forward-mode J_F
def field_flops(d, hidden, steps):
    sizes = [d] + list(hidden) + [d]
    layers = list(zip(sizes[:-1], sizes[1:]))
    value = sum(a * b for a, b in layers)                 # N(u)
    jac = d * sum(a * b for a, b in layers[1:])          # dN/du: layer 0's Jacobian is W_0 itself
    prop = d ** 3                                          # J <- J + dt G J
    return 2 * steps * (value + jac + prop)


def spec_flops(name):
    group, cfg = make_fields.field_specs()[name]
    d = {"SO2": 1, "SO3": 3, "SE2": 3, "SE3": 6, "S2": 2}[group]
    return field_flops(d, [cfg["hidden"]] * cfg["layers"], cfg["steps"])


# ------------------------------------------------------------------------------------------------------------
def fmt_t(ns):
    if ns != ns:  # nan
        return "—"
    if ns >= 1e6:
        return f"{ns / 1e6:.2f} ms"
    if ns >= 1e3:
        return f"{ns / 1e3:.1f} µs"
    return f"{ns:.0f} ns"


def fmt_rate(r):
    if r != r:
        return "—"
    if r >= 1e6:
        return f"{r / 1e6:.2f} M/s"
    if r >= 1e3:
        return f"{r / 1e3:.1f} k/s"
    return f"{r:.0f} /s"


def lat_row(runs):
    return {k: med(runs, k) for k in ("cpu_p50_ns", "cpu_p99_ns", "p50_ns", "p99_ns")}


def read_profile(path):
    if not os.path.exists(path):
        return []
    out = []
    for line in open(path):
        parts = line.split()
        if len(parts) >= 5:
            sym = " ".join(parts[4:])
            if len(sym) > 110:
                sym = sym[:107] + "..."
            out.append(f"{parts[0]:>7}  {parts[2]:<14} {sym}")
    return out


def tanh_share(results, tag):
    """Percentage of the profile in tanh (libm's tanh, the expm1 it calls, their PLT stubs)."""
    path = os.path.join(results, f"profile_{tag}.txt")
    if not os.path.exists(path):
        return "?"
    total = 0.0
    for line in open(path):
        parts = line.split()
        if len(parts) >= 5 and ("tanh" in line or "expm1" in line or parts[-1] == "@plt"):
            total += float(parts[0].rstrip("%"))
    return f"{total:.0f} %"


def read_text(path):
    return open(path).read().strip() if os.path.exists(path) else ""


def py_rows(py, **sel):
    return [r for r in py.get("rows", []) if all(r.get(k) == v for k, v in sel.items())]


def py_one(py, **sel):
    rows = py_rows(py, **sel)
    return rows[0] if rows else None


# ------------------------------------------------------------------------------------------------------------
def build_report(results, md_path, png_path):
    cpp, native, py, env = load_all(results)
    L = []
    w = L.append

    peak = {k: max((r.get("GFLOPS", 0) for r in cpp.get(f"BM_Peak_{k}", [])), default=float("nan"))
            for k in ("SSE2", "AVX2FMA", "AVX512")}
    best_peak = max(v for v in peak.values() if v == v) if any(v == v for v in peak.values()) else float("nan")

    def get(name, src=cpp):
        return lat_row(src.get(name, []))

    loads = env.get("load_samples", [])
    load_1m = [s["load1"] for s in loads]
    busy = [s["busy"] for s in loads if s.get("busy") is not None]

    w("# liesvf benchmarks")
    w("")
    w("Generated by `bash benchmarks/run.sh` (benchmarks/README.md explains each benchmark); do not edit by hand.")
    w("")
    w("## Machine and conditions")
    w("")
    w(f"- CPU: {env.get('cpu_model', '?')} ({env.get('nproc', '?')} cores online; {env.get('flags_note', '')})")
    w(f"- Date: {env.get('date', '?')}; commit {env.get('commit', '?')}; compiler {env.get('compiler', '?')}; "
      f"torch {py.get('torch', '?')} (CPU capability {py.get('torch_cpu_capability', '?')})")
    w(f"- Threads: 1 unless a row says otherwise (torch: `torch.set_num_threads(1)`); batches also with 2.")
    w(f"- Builds: `build/bench` = the default Release flags (no `-march`: x86-64 baseline, as shipped); the "
      f"evaluator's GEMM and tanh kernels are chosen at run time for the CPU (cpp/src/field/simd_kernels.cpp: AVX-512F, "
      f"else AVX2 + FMA, else the portable Eigen path; `LIESVF_GEMM=portable|avx2` forces one). "
      f"`build/bench/native` = `-DLIESVF_NATIVE=ON` (`-march=native`), "
      + ("measured in this run." if native else "not built in this run (`LIESVF_BENCH_NATIVE=0`): the run-time "
         "dispatch gives the default build the same vector units."))
    if load_1m:
        w(f"- **Load**: the machine was shared with other engineers' builds. 1-minute load average during the "
          f"run: median {statistics.median(load_1m):.1f}, range {min(load_1m):.1f}–{max(load_1m):.1f} on "
          f"{env.get('nproc', '?')} cores"
          + (f"; CPU busy (all processes) median {100 * statistics.median(busy):.0f} %" if busy else "") + ".")
        w("  Wall-clock percentiles therefore include time the benchmark waited for a core (preemption: the "
          "wall p99 is mostly other people's builds). The **CPU** percentiles count only the time the call ran "
          "and are the ones the targets are judged on; both are reported. Every C++ number is the median over "
          f"{env.get('reps', '?')} repetitions of a per-call percentile.")
    w("")

    # --- measured peak ------------------------------------------------------------------------------------
    w("## Single-core floating-point peak (measured, double)")
    w("")
    w("| kernel | GFLOP/s (best repetition, CPU time) |")
    w("|---|---|")
    for k, label in (("SSE2", "SSE2 mul + add (all a build without `-march` can use)"),
                     ("AVX2FMA", "AVX2 FMA (4 lanes)"), ("AVX512", "AVX-512 FMA (8 lanes): the machine's peak")):
        w(f"| {label} | {peak[k]:.1f} |")
    w("")

    # --- targets ------------------------------------------------------------------------------------------
    paper = get("Velocity/se3_paper")
    paper_n = get("Velocity/se3_paper", native)
    upd = get("Kuka/Update/se3_default")
    pf = spec_flops("se3_paper")
    gflops_paper = pf / paper["cpu_p50_ns"]
    frac = gflops_paper / best_peak

    def batch_rate(src, n, t):
        runs = src.get(f"Batch/se3_default/{n}/{t}/real_time", [])
        wall = med(runs, "p50_ns")
        cpu = med(runs, "cpu_p50_ns")  # process CPU time: both threads
        return n / (wall * 1e-9), n * t / (cpu * 1e-9)

    big = 4096
    bw, bc = batch_rate(cpp, big, 2)
    bw1, bc1 = batch_rate(cpp, big, 1)

    def ok(v, limit, below=True):
        if v != v:
            return "not measured"
        return "**met**" if (v <= limit if below else v >= limit) else "**not met**"

    # roofline of the paper model: W_1 (2 MiB) is streamed once per Euler step, 7 columns -> 14 flop per 8 bytes
    bwtab = {}
    for line in read_text(os.path.join(results, "read_bandwidth.txt")).splitlines():
        parts = line.replace(":", " ").split()
        if len(parts) >= 4 and parts[1] == "KiB":
            bwtab[int(parts[0])] = float(parts[2])
    w1_bytes = 512 * 512 * 8
    intensity = 14.0 / 8.0  # flop per byte of W_1
    l3_bw = bwtab.get(4096, float("nan"))  # a working set past L2 (W_1 + the rest do not fit its 2 MiB)
    roof = intensity * l3_bw  # GFLOP/s if W_1 comes from L3 at the measured single-core read bandwidth

    rl = {}
    for tag in ("other", "fifo"):
        p = os.path.join(results, f"rate_loop_{tag}.json")
        if os.path.exists(p):
            with open(p) as f:
                rl[tag] = json.load(f)

    def rl_cell(r):
        if not r:
            return "not measured"
        return (f"{r['cycles']} cycles in {r['seconds']:.0f} s: **{r['overruns']} overruns** "
                f"({r['missed']} grid points missed), period error p99 {r['p99_period_error_s'] * 1e6:.1f} µs "
                f"(mean {r['mean_period_error_s'] * 1e6:.1f} µs, max {r['max_period_error_s'] * 1e6:.0f} µs); "
                f"update() in the loop CPU p50 {r['update_cpu_p50_s'] * 1e6:.1f} µs / p99 "
                f"{r['update_cpu_p99_s'] * 1e6:.1f} µs; load average {r['load1_median']:.1f} "
                f"({r['load1_min']:.1f}–{r['load1_max']:.1f})"
                + (f"; overruns per 10 s: {', '.join(str(x) for x in r['overruns_per_sixth'])} (first second: "
                   f"{r['overruns_first_second']}); largest wall − CPU time inside one update(): "
                   f"{r['update_max_wall_minus_cpu_s'] * 1e6:.0f} µs" if "overruns_per_sixth" in r else ""))

    # crossover: C++ batch path vs torch batched forward, default model, 1 thread, CPU p50 per batch
    cross = "not measured"
    if py:
        cx = {r["batch"]: r for r in py_rows(py, kind="bindings_batch", field="se3_default", threads=1)}
        tt = {r["batch"]: r for r in py_rows(py, kind="torch_forward", field="se3_default", dtype="float64", threads=1)}
        common = sorted(set(cx) & set(tt))
        if common:
            wins = [b for b in common if cx[b]["cpu_p50_ns"] < tt[b]["cpu_p50_ns"]]
            if len(wins) == len(common):
                cross = f"C++ faster at every measured batch size (1–{max(common)})"
            elif not wins:
                cross = f"torch faster at every measured batch size (1–{max(common)})"
            else:
                cross = ("C++ faster at B = " + ", ".join(str(b) for b in wins) + "; torch at B = "
                         + ", ".join(str(b) for b in common if b not in wins))
            cross += ("; torch time / C++ time: " + ", ".join(f"B={b}: {tt[b]['cpu_p50_ns'] / cx[b]['cpu_p50_ns']:.3g}x"
                                                            for b in common)
                      + ". C++: `field.evaluate(x)` through the bindings; torch: our model's velocity `model(x)` "
                      "(float64, no_grad), the same weights")

    w("## Targets")
    w("")
    w("Judged on the default build (no `-march`, as shipped; its GEMM and tanh kernels are chosen at run time, "
      f"here: {'AVX-512F' if 'avx512f' in env.get('flags_note', '') else 'AVX2 + FMA' if 'fma' in env.get('flags_note', '') else 'portable'}), 1 thread unless stated, CPU-clock percentiles (the wall "
      "clock on this shared machine mostly measures other people's builds; both are in the tables below).")
    w("")
    w("| target | measured | verdict |")
    w("|---|---|---|")
    w(f"| paper-size SE(3) field (6-512-512-6 tanh, K=5), one pose, velocity with exact pullback: p99 <= 1 ms "
      f"| CPU p99 {fmt_t(paper['cpu_p99_ns'])} (p50 {fmt_t(paper['cpu_p50_ns'])}); wall p99 {fmt_t(paper['p99_ns'])} "
      f"| {ok(paper['cpu_p99_ns'], 1e6)} |")
    w(f"| ... >= 50 % of the measured single-core FMA throughput ({best_peak:.1f} GFLOP/s, AVX-512) for its "
      f"{pf / 1e6:.1f} MFLOP | {gflops_paper:.1f} GFLOP/s at p50 = **{100 * frac:.0f} %** of peak "
      f"({100 * frac - 50:+.0f} points against the 50 % target; 50 % is p50 <= {fmt_t(pf / (0.5 * best_peak))}) "
      f"| {'**met**' if frac >= 0.5 else '**not met**'} (limits: below) |")
    w(f"| default model (32-32, K=10), full `VelocityController::update` (KUKA LWR4, 7 DoF): p99 <= 50 µs "
      f"| CPU p99 {fmt_t(upd['cpu_p99_ns'])} (p50 {fmt_t(upd['cpu_p50_ns'])}); wall p99 {fmt_t(upd['p99_ns'])} "
      f"| {ok(upd['cpu_p99_ns'], 50e3)} |")
    w(f"| batched default-model SE(3) evaluation, 2 threads (batch {big}): >= 200k poses/s "
      f"| CPU-bound {fmt_rate(bc)}; wall {fmt_rate(bw)} under the load (1 thread: CPU-bound {fmt_rate(bc1)}) "
      f"| {ok(bc, 200e3, below=False)} CPU-bound; {ok(bw, 200e3, below=False)} on the wall clock under load |")
    w("| training the pouring field to held-out MSE <= 0.4x the zero-velocity MSE in <= 5 min "
      "| ours: 0.86x after 1500 steps (180–320 s per seed), docs/results.md (SE(3) pouring) | **not met** "
      "(not reachable with this data, below) |")
    w(f"| 1 kHz RateLoop with `update()` inside (default model, simulated KUKA), 60 s: 0 overruns; p99 period "
      f"error reported | SCHED_OTHER: {rl_cell(rl.get('other'))} | "
      f"{ok(rl['other']['overruns'], 0) if 'other' in rl else 'not measured'} |")
    if "fifo" in rl:
        w(f"| ... the same, SCHED_FIFO 80 (`make_thread_realtime`) | {rl_cell(rl['fifo'])} "
          f"{'' if rl['fifo'].get('sched_fifo') else '(SCHED_FIFO not permitted: ran as SCHED_OTHER)'} "
          f"| {ok(rl['fifo']['overruns'], 0)} |")
    w(f"| batch size at which the C++ batch path beats torch's batched forward (default model, 1 thread, float64) "
      f"| {cross} | (reported) |")
    w("")
    w("Limits, and why the unmet ones are unmet:")
    w("")
    l2_bw = bwtab.get(2048, float("nan"))
    roof_l2 = intensity * l2_bw
    w(f"- **The paper model against its limits.** Flops: per Euler step the values (6x512 + 512x512 + 512x6 "
      f"multiply-adds), the Jacobian columns from layer 1 on (6 x (512x512 + 512x6)) and J <- J + dt G J "
      f"(6^3): {pf / 1e6:.2f} MFLOP per evaluation (tanh, chart and LU solve not counted). The evaluator computes "
      f"W_1 [a | J] (512 x 512 times 7 columns) in one pass over W_1, 2 MiB of doubles = this core's whole L2 "
      f"(lscpu: 2 MiB L2 per core, 48 KiB L1d): {intensity:.2f} flop per byte of W_1 read. Measured "
      f"single-core read bandwidth (benchmarks/experiments/read_bandwidth.cpp): "
      + ", ".join(f"{k / 1024:g} MiB {v:.0f} GB/s" if k >= 1024 else f"{k} KiB {v:.0f} GB/s"
                  for k, v in sorted(bwtab.items()))
      + f". Rooflines: W_1 from L3 ({l3_bw:.0f} GB/s, the 4 MiB figure) {roof:.0f} GFLOP/s = "
      f"{100 * roof / best_peak:.0f} % of the FMA peak; at the 2 MiB figure ({l2_bw:.0f} GB/s) {roof_l2:.0f} "
      f"GFLOP/s = {100 * roof_l2 / best_peak:.0f} %; the FMA peak itself {best_peak:.0f} GFLOP/s. Measured "
      f"{gflops_paper:.1f} GFLOP/s (p50) = {100 * frac:.0f} % of the FMA peak, "
      f"{100 * gflops_paper / roof:.0f} % of the from-L3 roofline"
      + (" (above it: the alternating panel order serves part of W_1 from L2)" if gflops_paper > roof else "")
      + f"; {best_peak / gflops_paper:.2f}x from the FMA peak. 50 % of the peak needs p50 <= "
      f"{fmt_t(pf / (0.5 * best_peak))}. What is left is the bandwidth: W_1 cannot stay in L2 next to the rest, "
      "and the 7-column tile does 14 flop per 8-byte load; only several poses per pass over W_1 (a batch) would "
      "raise the intensity. The profile below has the 7-column GEMM tile as the top symbol.")
    b1k = cpp.get("Batch/se3_default/1024/1/real_time", [])
    b4k = cpp.get("Batch/se3_default/4096/1/real_time", [])
    w(f"- **Batch throughput.** The CPU-bound rate (poses x 2 / CPU time of both threads) is what the two threads "
      f"reach when each gets a core, and it is at the threshold, not clearly above it. Under the load of this "
      f"run the two threads shared the 2 cores with the other engineers' jobs, so the wall rate is lower by "
      f"about the share of the CPU they got. Per pose, 1 thread: {fmt_t(med(b1k, 'cpu_p50_ns') / 1024)} of CPU "
      f"at B = 1024 but {fmt_t(med(b4k, 'cpu_p50_ns') / 4096)} at B = 4096 (one pose alone: "
      f"{fmt_t(get('Velocity/se3_default')['cpu_p50_ns'])}): a 4096-pose batch runs tens of ms and is "
      f"preempted many times, and its CPU time includes refilling L1/L2 after each preemption, which the "
      f"median of short calls does not see. Faster would need a batch kernel that multiplies W_k by the "
      f"[a | J] of several poses at once (more columns per pass over W_k).")
    w("- **Training target.** Unreachable with this data (not a speed problem): the velocities of the pouring "
      "demonstrations are far from a function of the pose alone. An unconstrained MLP from the pose to the twist "
      "(no stability, no chart; benchmarks/training_ceiling.py: same split and loss, best held-out ratio over "
      "3000 steps, early-stopped, 3 seeds) reaches only 0.68x (12-64-64-6) and 0.65x (12-256-256-6), measured "
      "2026-12-13; ours reaches 0.86x (inn 0.75–0.78x, euler 0.94x, docs/results.md). 0.4x is below what any "
      "field of the pose reaches on these held-out trajectories.")
    if "other" in rl and rl["other"]["overruns"] > 0:
        w("- **RateLoop overruns.** An overrun is a wake-up after the next deadline: with update() at tens of "
          "µs in a 1000 µs period the cycle's own work cannot overrun, so every overrun is the thread not "
          "being scheduled (the max wake latency in the row is the gap). As SCHED_OTHER the loop competes with "
          "the other engineers' jobs (load average ~10 on 2 cores). As SCHED_FIFO 80 it preempts every "
          "SCHED_OTHER task of the guest, and still waited up to the max wake latency in the row: this VM is a "
          "Firecracker microVM (kernel 6.18-fc, PREEMPT_DYNAMIC), whose vCPUs are host threads, so those gaps "
          "are most likely the host descheduling the vCPU (its steal time reads ~0.3 %, which does not rule "
          "that out; without PMU or tracing we could not attribute them further)."
          + (f" Evidence: the overruns are spread over the whole run, not a start-up effect (per 10 s: "
             f"{', '.join(str(x) for x in rl['fifo']['overruns_per_sixth'])}), and even at SCHED_FIFO 80 one "
             f"update() took {rl['fifo']['update_max_wall_minus_cpu_s'] * 1e6:.0f} µs more wall than CPU time "
             f"(preempted mid-computation by something other than the guest's SCHED_OTHER tasks: an interrupt, a "
             f"kernel thread or the host), while its CPU "
             f"p99 is {rl['fifo']['update_cpu_p99_s'] * 1e6:.0f} µs."
             if "fifo" in rl and "overruns_per_sixth" in rl["fifo"] else "")
          + " Meeting 0 overruns needs an isolated (dedicated, pinned) core with SCHED_FIFO, which this shared "
          "machine does not offer.")
    note = read_text(os.path.join(results, "rate_loop_note.txt"))
    if note:
        w("")
        w(note)
    w("")

    # --- history: the steps that got here (measured by hand between commits, same machine, under load) -------
    w("### How the evaluator got here (default build, 1 thread, CPU clock, median of 3 repetitions)")
    w("")
    w("Measured with `build/dev/bench_field` after each commit on branch perf (1-minute load average 8–11 on the "
      "2 cores each time, so ±10 % is noise); the current numbers are the tables of this run.")
    w("")
    w("| step (commit message) | Velocity/se3_paper p50 / p99 | Velocity/se3_default (32-32) p50 / p99 | Batch/se3_default/4096/1 (CPU per batch) |")
    w("|---|---|---|---|")
    for row in (("before: GEMV per column, SSE2 (the fused-GEMM patch only helped AVX builds, so its applied "
                 "state measures the same)", "1.98 ms / 2.8 ms", "23.5 µs / 44 µs", "97 ms"),
                ("run-time dispatched AVX-512/AVX2 GEMM kernels; input layer's Jacobian without a product",
                 "0.63 ms / 1.04 ms", "12.2 µs / 21.6 µs", "52 ms"),
                ("vectorised tanh (AVX-512, <= 3 ulp measured)", "0.61 ms / —", "7.5 µs / 11.5 µs", "29.8 ms"),
                ("weights packed into 16-row panels", "0.43 ms / 0.77 ms", "6.9 µs / 12.6 µs", "28 ms"),
                ("alternating panel order (W_1 partly reused from L2)", "0.33 ms / 0.56 ms", "7.4 µs / 14.9 µs",
                 "—")):
        w("| " + " | ".join(row) + " |")
    w("")

    # --- Lie maps ---------------------------------------------------------------------------------------------
    lie = [k for k in cpp if k.startswith("BM_S") and not k.startswith("BM_Peak")]
    if lie:
        w("## Lie maps (C++, header-only, double; default build)")
        w("")
        w("Mean time per call over 256 rotating random arguments (too short for per-call percentiles): median "
          "and worst of the repetitions, CPU time.")
        w("")
        w("| map | median | worst repetition |")
        w("|---|---|---|")
        for k in lie:
            runs = cpp[k]
            unit = {"ns": 1, "us": 1e3, "ms": 1e6}.get(runs[0].get("time_unit", "ns"), 1)
            vals = [r["cpu_time"] * unit for r in runs]
            w(f"| {k[3:]} | {fmt_t(statistics.median(vals))} | {fmt_t(max(vals))} |")
        w("")

    # --- single pose, per model ---------------------------------------------------------------------------
    w("## One pose (C++, 1 thread)")
    w("")
    w("| benchmark | MFLOP | CPU p50 | CPU p99 | wall p50 | wall p99 | GFLOP/s (p50) | native CPU p50 | native CPU p99 |")
    w("|---|---|---|---|---|---|---|---|---|")
    names = ["se3_default", "se3_paper", "so2_default", "so3_default", "se2_default", "s2_default"]
    for kind in ("Velocity", "Latent", "FlowJacobian", "VelocityAndJacobian"):
        for n in names:
            key = f"{kind}/{n}"
            if key not in cpp:
                continue
            r, rn = get(key), get(key, native)
            fl = spec_flops(n) if kind != "Latent" else None
            if kind == "Latent":
                group, cfg = make_fields.field_specs()[n]
                d = 6 if group == "SE3" else 3
                sizes = [d] + [cfg["hidden"]] * cfg["layers"] + [d]
                fl = 2 * cfg["steps"] * sum(a * b for a, b in zip(sizes[:-1], sizes[1:]))
            if kind == "VelocityAndJacobian":
                fl = 2 * spec_flops(n)
            gf = fl / r["cpu_p50_ns"] if fl else float("nan")
            w(f"| {key} | {fl / 1e6:.2f} | {fmt_t(r['cpu_p50_ns'])} | {fmt_t(r['cpu_p99_ns'])} | {fmt_t(r['p50_ns'])} "
              f"| {fmt_t(r['p99_ns'])} | {gf:.1f} | {fmt_t(rn['cpu_p50_ns'])} | {fmt_t(rn['cpu_p99_ns'])} |")
    w("")
    w("MFLOP: multiply-adds x 2 of the work (values of N, its d-column Jacobian from layer 1 on, J <- G J), "
      "K steps; tanh, the chart and the LU solve are not counted (they are < 1 % of the flops).")
    w("")

    # --- controller ---------------------------------------------------------------------------------------
    w("## Controller (KUKA LWR4, 7 DoF, 1 thread)")
    w("")
    w("| benchmark | CPU p50 | CPU p99 | wall p50 | wall p99 | native CPU p50 | native CPU p99 |")
    w("|---|---|---|---|---|---|---|")
    for key in ("Kuka/FkAndJacobian", "Kuka/Update/analytic", "Kuka/FieldTwist/se3_default", "Kuka/Update/se3_default",
                "Kuka/FieldTwist/se3_paper", "Kuka/Update/se3_paper"):
        if key in cpp:
            r, rn = get(key), get(key, native)
            w(f"| {key} | {fmt_t(r['cpu_p50_ns'])} | {fmt_t(r['cpu_p99_ns'])} | {fmt_t(r['p50_ns'])} | {fmt_t(r['p99_ns'])} "
              f"| {fmt_t(rn['cpu_p50_ns'])} | {fmt_t(rn['cpu_p99_ns'])} |")
    w("")
    w("`Update/analytic` is the controller's own cost (FK + Jacobian, DLS, limits) with the closed-form "
      "LogLinearField; `FieldTwist` the learned field alone. The update is dominated by the field.")
    w("")

    # --- scaling ------------------------------------------------------------------------------------------
    w("## Scaling (SE(3), one pose, velocity, CPU p50)")
    w("")
    w("Median of the repetitions and, less sensitive to the load changing between benchmarks, the best "
      "repetition's p50. Identical architectures measured as different benchmarks show this run's noise: "
      f"se3_default {fmt_t(get('Velocity/se3_default')['cpu_p50_ns'])} vs se3_w{make_fields.W0}_l2_k10 "
      f"{fmt_t(get(f'Velocity/se3_w{make_fields.W0}_l2_k10')['cpu_p50_ns'])} (median p50).")
    w("")
    w("| sweep | model | MFLOP | CPU p50 (median) | best repetition | GFLOP/s (best) | native | GFLOP/s |")
    w("|---|---|---|---|---|---|---|---|")
    sweeps = [("width (L=2, K=10)", [f"se3_w{x}_l2_k10" for x in make_fields.WIDTHS]),
              (f"depth (H={make_fields.W0}, K=10)", [f"se3_w{make_fields.W0}_l{x}_k10" for x in make_fields.DEPTHS]),
              (f"steps (H={make_fields.W0}, L=2)", [f"se3_w{make_fields.W0}_l2_k{x}" for x in make_fields.STEPS])]
    for label, ns in sweeps:
        for n in ns:
            r, rn = get(f"Velocity/{n}"), get(f"Velocity/{n}", native)
            fl = spec_flops(n)
            best_rep = min((x["cpu_p50_ns"] for x in cpp.get(f"Velocity/{n}", []) if "cpu_p50_ns" in x),
                           default=float("nan"))
            gn = fl / rn['cpu_p50_ns']
            w(f"| {label} | {n} | {fl / 1e6:.2f} | {fmt_t(r['cpu_p50_ns'])} | {fmt_t(best_rep)} "
              f"| {fl / best_rep:.1f} | {fmt_t(rn['cpu_p50_ns'])} | {'—' if gn != gn else f'{gn:.1f}'} |")
    w("")

    # --- batches ------------------------------------------------------------------------------------------
    w("## Batches (`VectorField::evaluate`), per pose")
    w("")
    w("| model | batch | threads | wall p50 per batch | poses/s (wall) | poses/s (CPU-bound) | native poses/s (wall) | native poses/s (CPU-bound) |")
    w("|---|---|---|---|---|---|---|---|")
    for model in ("se3_default", "se3_paper"):
        for t in (1, 2):
            keys = sorted((k for k in cpp if k.startswith(f"Batch/{model}/") and k.endswith(f"/{t}/real_time")),
                          key=lambda k: int(k.split("/")[2]))
            for k in keys:
                n = int(k.split("/")[2])
                runs, runs_n = cpp[k], native.get(k, [])
                wall, cpu = med(runs, "p50_ns"), med(runs, "cpu_p50_ns")
                wn, cn = med(runs_n, "p50_ns"), med(runs_n, "cpu_p50_ns")
                eff = min(t, max(1, n // 32))  # evaluate() uses at most batch/32 threads
                w(f"| {model} | {n} | {t} (used {eff}) | {fmt_t(wall)} | {fmt_rate(n / wall * 1e9)} | "
                  f"{fmt_rate(n * eff / cpu * 1e9)} | {fmt_rate(n / wn * 1e9)} | {fmt_rate(n * eff / cn * 1e9)} |")
    w("")
    w("Plot: docs/benchmarks.png (top: cost vs width, cost per pose vs batch size; bottom: cost vs depth, cost vs Euler steps).")
    w("")

    # --- Python / torch / reference -----------------------------------------------------------------------
    if py:
        w("## Python: bindings, our torch model, the reference method")
        w("")
        for r in py_rows(py, kind="check_torch_vs_cpp"):
            w(f"- Same weights in torch (float64) and C++ ({r['field']}): max |difference| of the velocities over 64 "
              f"poses = {r['max_abs_diff']:.1e}.")
        w("")
        w("| what | model | dtype | batch | threads | CPU p50 | CPU p99 | wall p50 | per pose (CPU p50) |")
        w("|---|---|---|---|---|---|---|---|---|")
        order = ["bindings_single", "bindings_batch", "torch_forward", "torch_train_step", "reference"]
        for kind in order:
            for r in py_rows(py, kind=kind):
                if r.get("hidden") is not None:
                    continue  # the width sweep: in the plot
                b = r.get("batch", 1)
                w(f"| {kind} | {r['field']} | {r.get('dtype', 'float64')} | {b} | {r.get('threads', 1)} "
                  f"| {fmt_t(r['cpu_p50_ns'])} | {fmt_t(r['cpu_p99_ns'])} | {fmt_t(r['p50_ns'])} "
                  f"| {fmt_t(r['cpu_p50_ns'] / b)} |")
        w("")
        # ratios against the reference
        ref = py_one(py, kind="reference", field="se3_paper", dtype="float32", batch=1)
        ref64 = py_one(py, kind="reference", field="se3_paper", dtype="float64", batch=1)
        bind = py_one(py, kind="bindings_single", field="se3_paper")
        tf = py_one(py, kind="torch_forward", field="se3_paper", dtype="float64", batch=1, threads=1)
        w("### Against the reference method (paper-size SE(3) model, one pose, CPU p50)")
        w("")
        if ref:
            rows = [("C++ `VectorField::velocity` (default build)", paper["cpu_p50_ns"]),
                    ("C++ `VectorField::velocity` (`-march=native`)", paper_n["cpu_p50_ns"]),
                    ("bindings `field(x)`", bind["cpu_p50_ns"] if bind else float("nan")),
                    ("our torch model, float64", tf["cpu_p50_ns"] if tf else float("nan")),
                    ("reference (autograd over d copies), float64", ref64["cpu_p50_ns"] if ref64 else float("nan")),
                    ("reference (autograd over d copies), float32", ref["cpu_p50_ns"])]
            w(f"| implementation | time | speed-up over the reference (float32, {fmt_t(ref['cpu_p50_ns'])}) |")
            w("|---|---|---|")
            for label, t in rows:
                if t != t:
                    continue  # not measured in this run (e.g. no native build)
                w(f"| {label} | {fmt_t(t)} | {ref['cpu_p50_ns'] / t:.2f}x |")
            w("")
            w(f"The reference does {ref['flops_per_pose'] / 1e6:.1f} MFLOP per pose (forward on d = 6 copies + "
              f"the input-gradient backward), the closed form {pf / 1e6:.1f} MFLOP; at one pose torch's per-op "
              "overhead (hundreds of small kernels) also weighs.")
            w("")
            refs = {r["batch"]: r for r in py_rows(py, kind="reference", field="se3_paper", dtype="float32")}
            if refs:
                w("| batch | reference float32 per pose | C++ batch (1 thread) per pose | ratio |")
                w("|---|---|---|---|")
                for b, r in sorted(refs.items()):
                    c = cpp.get(f"Batch/se3_paper/{b}/1/real_time")
                    cb = med(c, "cpu_p50_ns") / b if c else float("nan")
                    w(f"| {b} | {fmt_t(r['cpu_p50_ns'] / b)} | {fmt_t(cb)} | {r['cpu_p50_ns'] / b / cb:.2f}x |")
                w("")
        # crossover C++ batch vs torch batched forward
        w("### C++ batch path against torch's batched forward (1 thread each, float64, CPU p50 per batch)")
        w("")
        for model in ("se3_default", "se3_paper"):
            cx = {r["batch"]: r for r in py_rows(py, kind="bindings_batch", field=model, threads=1)}
            tt = {r["batch"]: r for r in py_rows(py, kind="torch_forward", field=model, dtype="float64", threads=1)}
            common = sorted(set(cx) & set(tt))
            if not common:
                continue
            w(f"**{model}**: " + ", ".join(
                f"B={b}: C++ {fmt_t(cx[b]['cpu_p50_ns'])} vs torch {fmt_t(tt[b]['cpu_p50_ns'])}"
                f" ({'C++' if cx[b]['cpu_p50_ns'] < tt[b]['cpu_p50_ns'] else 'torch'} faster)" for b in common) + ".")
            wins = [b for b in common if cx[b]["cpu_p50_ns"] < tt[b]["cpu_p50_ns"]]
            loses = [b for b in common if cx[b]["cpu_p50_ns"] >= tt[b]["cpu_p50_ns"]]
            if wins and loses and max(wins) < min(loses):
                w(f"C++ is faster up to B = {max(wins)}, torch from B = {min(loses)} on.")
            elif wins and not loses:
                w(f"C++ is faster at every measured batch size (up to {max(common)}).")
            elif loses and not wins:
                w(f"torch is faster at every measured batch size (from {min(common)}).")
            else:
                first = min(loses)
                after = [cx[b]["cpu_p50_ns"] / tt[b]["cpu_p50_ns"] for b in common if b >= first]
                w(f"C++ is faster up to B = {max(b for b in wins if b < first)}; from B = {first} on the two are "
                  f"within {min(after):.2f}-{max(after):.2f}x (C++ time / torch time), torch ahead at "
                  + ", ".join(str(b) for b in loses) + ".")
            w("")

    if py:
        w("The C++ batch path evaluates one pose at a time per thread (each layer one small 7-column GEMM), "
          "so its cost per pose does not fall with the batch (on this loaded machine it rises for batches long "
          "enough to be preempted, see Targets), while torch's cost per pose falls with the batch (its products become GEMMs). "
          "torch with 2 intra-op threads is in the table too, but under this load its OpenMP workers wait for "
          "each other (the CPU time counts their spinning): those rows measure the load more than torch.")
        w("")

    # --- where the time goes: profiles ------------------------------------------------------------------------
    w("## Where the time goes: profiles")
    w("")
    w("`perf record -e cpu-clock` (software clock: this VM exposes no PMU counters, `perf stat -e instructions` "
      "counts nothing), events on only during the timed loop; top symbols (self time, >= 1 %). The GEMM tiles "
      "(`gemm_avx512_c<C>`, C columns), the vectorised tanh (`tanh_bias_avx512`) and the dispatcher live in "
      "cpp/src/field/simd_kernels.cpp; `FieldKernels::mlp/h/flow` in cpp/src/field/euler_flow.cpp.")
    w("")
    for tag, title in (("default_se3_paper", "paper model, one pose"),
                       ("default_se3_default", "default model, one pose"),
                       ("default_batch", "default model, `evaluate()` batch 4096, 2 threads"),
                       ("default_update", "`VelocityController::update`, default model")):
        lines = read_profile(os.path.join(results, f"profile_{tag}.txt"))
        if lines:
            w(f"**{title}**")
            w("")
            w("```")
            L.extend(lines[:10])
            w("```")
            w("")
    dflt = get("Velocity/se3_default")
    w(f"Reading: the paper model's time is the 7-column GEMM over W_1 (bandwidth-bound, see Targets). The "
      f"default model ({spec_flops('se3_default') / 1e6:.2f} MFLOP per evaluation, "
      f"{spec_flops('se3_default') / dflt['cpu_p50_ns']:.0f} GFLOP/s at p50) is bound by overheads of small "
      f"sizes: 32-row GEMMs (two 16-row panels, K = 32) whose loop and store overhead is comparable to their "
      f"FMAs, the tanh (640 per evaluation, vectorised: {tanh_share(results, 'default_se3_default')} of the "
      f"profile vs 42 % for libm's scalar tanh before), and the per-step bookkeeping in `h`/`flow` (6x6 "
      f"products, the domain factor alpha). `evaluate()` runs one pose at a time per thread, so a batch costs at "
      f"least the single-pose time per pose (the batch profile is the one-pose profile).")
    w("")

    if py:
        lo = {r["field"]: r for r in py_rows(py, kind="load")}
        if "se3_paper" in lo:
            w(f"Loading (`VectorField.load`, the certificate's sigma_max by BDCSVD and the weight packing): paper "
              f"model {lo['se3_paper']['cpu_p50_ns'] / 1e6:.0f} ms CPU, default model "
              f"{lo['se3_default']['cpu_p50_ns'] / 1e6:.1f} ms.")
            w("")
    svd = read_text(os.path.join(results, "svd_load.txt"))
    if svd:
        w("The certificate's sigma_max three ways, on an orthogonal 512 x 512 matrix scaled by 1/(1 + 1e-10) "
          "(exact: 0.9999999999), benchmarks/experiments/svd_load.cpp, once each (the loader uses BDCSVD):")
        w("")
        w("```")
        L.extend(svd.splitlines())
        w("```")
        w("")

    with open(md_path, "w") as f:
        f.write("\n".join(L) + "\n")
    make_plot(cpp, native, py, png_path)
    return "\n".join(L)


def make_plot(cpp, native, py, png_path, patched_native=None):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(15.5, 10.0))
    (a1, a2), (a3, a4) = axes
    # depth and steps sweeps at the default width: median and best repetition of the per-call CPU p50
    for ax, xs, key, xlabel in ((a3, make_fields.DEPTHS, lambda x: f"se3_w{make_fields.W0}_l{x}_k10",
                                 f"hidden layers L (SE(3), H = {make_fields.W0}, K = 10)"),
                                (a4, make_fields.STEPS, lambda x: f"se3_w{make_fields.W0}_l2_k{x}",
                                 f"Euler steps K (SE(3), H = {make_fields.W0}, L = 2)")):
        runs = [cpp.get(f"Velocity/{key(x)}", []) for x in xs]
        ax.plot(xs, [med(r, "cpu_p50_ns") / 1e3 for r in runs], "o-", label="C++ velocity, median of repetitions")
        ax.plot(xs, [min((q["cpu_p50_ns"] for q in r if "cpu_p50_ns" in q), default=float("nan")) / 1e3 for r in runs],
                "s:", label="C++ velocity, best repetition")
        ax.set_xlabel(xlabel)
        ax.set_ylabel("one pose, CPU p50 [µs]")
        ax.set_title("cost vs " + ("depth" if ax is a3 else "steps") + " (1 thread, default build)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    a4.set_xscale("log", base=2)
    a4.set_yscale("log")
    ws = make_fields.WIDTHS
    srcs = [(cpp, "C++ velocity (default build)", "o-"), (native, "C++ velocity (-march=native)", "s-")]
    if patched_native:
        srcs.append((patched_native, "C++ velocity (native + proposed patch)", "D-"))
    for src, label, style in srcs:
        ys = [med(src.get(f"Velocity/se3_w{x}_l2_k10", []), "cpu_p50_ns") / 1e3 for x in ws]
        if any(y == y for y in ys):
            a1.plot(ws, ys, style, label=label)
    if py:
        tf = {r["hidden"]: r["cpu_p50_ns"] / 1e3 for r in py_rows(py, kind="torch_forward") if r.get("hidden")}
        rf = {r["hidden"]: r["cpu_p50_ns"] / 1e3 for r in py_rows(py, kind="reference") if r.get("hidden")}
        if tf:
            a1.plot(sorted(tf), [tf[k] for k in sorted(tf)], "^--", label="our torch forward, B=1, float64")
        if rf:
            a1.plot(sorted(rf), [rf[k] for k in sorted(rf)], "v--", label="reference (autograd, d copies), float32")
    a1.set_xscale("log", base=2)
    a1.set_yscale("log")
    a1.set_xlabel("hidden width H (SE(3), 2 hidden layers, K = 10)")
    a1.set_ylabel("one pose, CPU p50 [µs]")
    a1.set_title("cost vs model width (1 thread)")
    a1.grid(True, which="both", alpha=0.3)
    a1.legend(fontsize=8)

    def batch_curve(src, model, t):
        keys = sorted((k for k in src if k.startswith(f"Batch/{model}/") and k.endswith(f"/{t}/real_time")),
                      key=lambda k: int(k.split("/")[2]))
        bs = [int(k.split("/")[2]) for k in keys]
        # CPU time per pose, divided by the threads evaluate() used: the wall time each pose would cost with
        # a core per thread (the measured wall time mostly shows the load)
        ys = [med(src[k], "cpu_p50_ns") / b / min(t, max(1, b // 32)) / 1e3 for k, b in zip(keys, bs)]
        return bs, ys

    for model, color in (("se3_default", "C0"), ("se3_paper", "C3")):
        for src, t, style, what in ((cpp, 1, "o-", "default build"), (cpp, 2, "s:", "default build"),
                                    (native, 2, "D-.", "native"), (patched_native or {}, 2, "x-", "native + patch")):
            bs, ys = batch_curve(src, model, t)
            if bs:
                a2.plot(bs, ys, style, color=color, label=f"C++ evaluate {model}, {t} thread(s), {what}")
        if py:
            tt = sorted((r for r in py_rows(py, kind="torch_forward", field=model, dtype="float64", threads=1)),
                        key=lambda r: r["batch"])
            if tt:
                a2.plot([r["batch"] for r in tt], [r["cpu_p50_ns"] / r["batch"] / 1e3 for r in tt], "^--",
                        color=color, alpha=0.6, label=f"torch forward {model}, float64, 1 thread")
    if py:
        rf = sorted(py_rows(py, kind="reference", field="se3_paper", dtype="float32"), key=lambda r: r["batch"])
        if rf:
            a2.plot([r["batch"] for r in rf], [r["cpu_p50_ns"] / r["batch"] / 1e3 for r in rf], "v--", color="k",
                    label="reference se3_paper, float32, 1 thread")
    a2.axhline(1e6 / 200e3, color="gray", lw=0.8, ls="--")
    a2.text(1, 1e6 / 200e3 * 1.1, "200k poses/s", fontsize=7, color="gray")
    a2.set_xscale("log", base=2)
    a2.set_yscale("log")
    a2.set_xlabel("batch size")
    a2.set_ylabel("per pose: CPU p50 / threads used [µs]")
    a2.set_title("cost per pose vs batch size")
    a2.grid(True, which="both", alpha=0.3)
    a2.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    fig.savefig(png_path, dpi=110)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("results")
    ap.add_argument("--md", default=os.path.join(ROOT, "docs", "benchmarks.md"))
    ap.add_argument("--png", default=os.path.join(ROOT, "docs", "benchmarks.png"))
    args = ap.parse_args()
    build_report(args.results, args.md, args.png)
    print(f"wrote {args.md} and {args.png}")


if __name__ == "__main__":
    main()
