# One file, ~900 lines: one small function per section of docs/benchmarks.md sharing one Results object.
"""Turn the raw results of benchmarks/run.sh into docs/benchmarks.md and docs/benchmarks.png.

Inputs (RESULTS dir): bench_*.json (Google Benchmark, --benchmark_repetitions), native/bench_*.json (the same
with -march=native, optional), python.json (bench_python.py), env.json (machine, load samples),
rate_loop_{other,fifo}.json and rate_loop_note.txt (bench_rate_loop), read_bandwidth.txt and svd_load.txt
(benchmarks/experiments/), profile_*.txt (perf report).

Statistics: every C++ latency benchmark publishes per-call percentiles of its samples (bench_common.hpp); a value
in the tables is the median over the repetitions of that percentile. "CPU" columns use the thread's (or, for
calls that start threads, the process's) CPU clock; "wall" columns the steady clock, which on a loaded machine
also counts the time other processes held the core.

Layout: `Results` holds what was loaded and the helpers every section uses; each `section_*` function returns
the lines of one section of the report; `build_report` joins them (in SECTIONS order) and writes the files.
Only what the RESULTS dir determines is generated here: prose about one run's findings, this machine, and the
history measured by hand is in docs/benchmarks-notes.md (hand-written), which the report links to.

Usage: python benchmarks/report.py RESULTS_DIR [--md docs/benchmarks.md] [--png docs/benchmarks.png]
"""
from __future__ import annotations

import argparse
import functools
import json
import os
import statistics
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)

TARGETS = {"paper_p99_ns": 1e6, "update_p99_ns": 50e3, "batch_poses_per_s": 200e3}
NOTES = "docs/benchmarks-notes.md"  # the hand-written companion of the generated report
NAN = float("nan")


def _make_fields():
    """benchmarks/make_fields.py (the model specs), imported on first use: it imports torch and liesvf."""
    if HERE not in sys.path:
        sys.path.insert(0, HERE)
    import make_fields

    return make_fields


# ------------------------------------------------------------------------------------------------------------
# loading
def load_gbench(path):
    """name -> [run dicts, one per repetition] for the iteration runs of a Google Benchmark JSON file."""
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
    return statistics.median(vals) if vals else NAN


def load_json(path):
    if not os.path.exists(path):
        return {}
    with open(path) as f:
        return json.load(f)


def load_all(results):
    cpp = {}
    for n in ("bench_lie", "bench_field", "bench_controller", "bench_fma"):
        cpp.update(load_gbench(os.path.join(results, n + ".json")))
    native = {}
    for n in ("bench_field", "bench_controller"):
        native.update(load_gbench(os.path.join(results, "native", n + ".json")))
    py = load_json(os.path.join(results, "python.json"))
    env = load_json(os.path.join(results, "env.json"))
    return cpp, native, py, env


def load_rate_loops(results):
    """'other' / 'fifo' -> the bench_rate_loop JSON of that scheduling class, for the ones that ran."""
    rl = {}
    for tag in ("other", "fifo"):
        p = os.path.join(results, f"rate_loop_{tag}.json")
        if os.path.exists(p):
            rl[tag] = load_json(p)
    return rl


def load_read_bandwidth(results):
    """Working set in KiB -> GB/s, from benchmarks/experiments/read_bandwidth.cpp's output."""
    bwtab = {}
    for line in read_text(os.path.join(results, "read_bandwidth.txt")).splitlines():
        parts = line.replace(":", " ").split()
        if len(parts) >= 4 and parts[1] == "KiB":
            bwtab[int(parts[0])] = float(parts[2])
    return bwtab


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
    group, cfg = _make_fields().field_specs()[name]
    d = {"SO2": 1, "SO3": 3, "SE2": 3, "SE3": 6, "S2": 2}[group]
    return field_flops(d, [cfg["hidden"]] * cfg["layers"], cfg["steps"])


# ------------------------------------------------------------------------------------------------------------
# formatting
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


def ok(v, limit, below=True):
    """The verdict cell of a target: met when v <= limit (below) or v >= limit; nan = not measured."""
    if v != v:
        return "not measured"
    return "**met**" if (v <= limit if below else v >= limit) else "**not met**"


def lat_row(runs):
    return {k: med(runs, k) for k in ("cpu_p50_ns", "cpu_p99_ns", "p50_ns", "p99_ns")}


def read_profile(path):
    if not os.path.exists(path):
        return []
    out = []
    with open(path) as f:
        for line in f:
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
    with open(path) as f:
        for line in f:
            parts = line.split()
            if len(parts) >= 5 and ("tanh" in line or "expm1" in line or parts[-1] == "@plt"):
                total += float(parts[0].rstrip("%"))
    return f"{total:.0f} %"


def read_text(path):
    if not os.path.exists(path):
        return ""
    with open(path) as f:
        return f.read().strip()


def py_rows(py, **sel):
    return [r for r in py.get("rows", []) if all(r.get(k) == v for k, v in sel.items())]


def py_one(py, **sel):
    rows = py_rows(py, **sel)
    return rows[0] if rows else None


# ------------------------------------------------------------------------------------------------------------
# the loaded results
class Results:
    """One RESULTS dir, loaded, and the helpers and derived numbers the sections share."""

    ok = staticmethod(ok)

    def __init__(self, results):
        self.dir = results
        self.cpp, self.native, self.py, self.env = load_all(results)
        self.rl = load_rate_loops(results)
        self.bwtab = load_read_bandwidth(results)
        self.peak = {k: max((r.get("GFLOPS", 0) for r in self.cpp.get(f"BM_Peak_{k}", [])), default=NAN)
                     for k in ("SSE2", "AVX2FMA", "AVX512")}
        measured = {k: v for k, v in self.peak.items() if v == v}
        best = max(measured, key=measured.get) if measured else None
        self.best_peak = measured[best] if best else NAN
        self.best_peak_isa = {"SSE2": "SSE2", "AVX2FMA": "AVX2 FMA", "AVX512": "AVX-512", None: "none"}[best]

    def path(self, name):
        return os.path.join(self.dir, name)

    def text(self, name):
        return read_text(self.path(name))

    def get(self, name, src=None):
        """Median over the repetitions of the CPU / wall p50 / p99 of one benchmark (default: the default build)."""
        return lat_row((self.cpp if src is None else src).get(name, []))

    def batch_rate(self, src, n, t):
        """Poses/s of Batch/se3_default/n/t: (wall, CPU-bound = poses x t / process CPU time of the batch)."""
        runs = src.get(f"Batch/se3_default/{n}/{t}/real_time", [])
        wall = med(runs, "p50_ns")
        cpu = med(runs, "cpu_p50_ns")  # process CPU time: both threads
        return n / (wall * 1e-9), n * t / (cpu * 1e-9)

    # the paper-size model: in the targets, the limits and the comparison with the reference
    @functools.cached_property
    def paper(self):
        return self.get("Velocity/se3_paper")

    @functools.cached_property
    def paper_native(self):
        return self.get("Velocity/se3_paper", self.native)

    @functools.cached_property
    def paper_flops(self):
        return spec_flops("se3_paper")

    @property
    def paper_gflops(self):
        return self.paper_flops / self.paper["cpu_p50_ns"]

    @property
    def paper_peak_fraction(self):
        return self.paper_gflops / self.best_peak


# ------------------------------------------------------------------------------------------------------------
# sections: each returns its lines
def section_title(r):
    return ["# liesvf benchmarks",
            "",
            "Generated by `bash benchmarks/run.sh` (benchmarks/README.md explains each benchmark); do not edit by hand.",
            ""]


def section_machine(r):
    env, py = r.env, r.py
    loads = env.get("load_samples", [])
    load_1m = [s["load1"] for s in loads]
    busy = [s["busy"] for s in loads if s.get("busy") is not None]
    L = ["## Machine and conditions",
         "",
         f"- CPU: {env.get('cpu_model', '?')} ({env.get('nproc', '?')} cores online; {env.get('flags_note', '')})",
         f"- Date: {env.get('date', '?')}; commit {env.get('commit', '?')}; compiler {env.get('compiler', '?')}; "
         f"torch {py.get('torch', '?')} (CPU capability {py.get('torch_cpu_capability', '?')})",
         "- Threads: 1 unless a row says otherwise (torch: `torch.set_num_threads(1)`); batches also with 2.",
         "- Builds: `build/bench` = the default Release flags (no `-march`: x86-64 baseline, as shipped); the "
         "evaluator's GEMM and tanh kernels are chosen at run time for the CPU (cpp/src/field/simd_kernels.cpp: "
         "AVX-512F, else AVX2 + FMA, else the portable Eigen path; `LIESVF_GEMM=portable|avx2` forces one). "
         "`build/bench/native` = `-DLIESVF_NATIVE=ON` (`-march=native`), "
         + ("measured in this run." if r.native else "not built in this run (`LIESVF_BENCH_NATIVE=0`): the run-time "
            "dispatch gives the default build the same vector units.")]
    if load_1m:
        L.append(f"- **Load**: the machine was shared with other engineers' builds. 1-minute load average during the "
                 f"run: median {statistics.median(load_1m):.1f}, range {min(load_1m):.1f}–{max(load_1m):.1f} on "
                 f"{env.get('nproc', '?')} cores"
                 + (f"; CPU busy (all processes) median {100 * statistics.median(busy):.0f} %" if busy else "") + ".")
        L.append("  Wall-clock percentiles therefore include time the benchmark waited for a core (preemption: the "
                 "wall p99 is mostly other people's builds). The **CPU** percentiles count only the time the call ran "
                 "and are the ones the targets are judged on; both are reported. Every C++ number is the median over "
                 f"{env.get('reps', '?')} repetitions of a per-call percentile.")
    L.append("")
    return L


def section_peak(r):
    L = ["## Single-core floating-point peak (measured, double)",
         "",
         "| kernel | GFLOP/s (best repetition, CPU time) |",
         "|---|---|"]
    names = {"SSE2": "SSE2 mul + add (all a build without `-march` can use)", "AVX2FMA": "AVX2 FMA (4 lanes)",
             "AVX512": "AVX-512 FMA (8 lanes)"}
    for k, label in names.items():
        value = f"{r.peak[k]:.1f}" if r.peak[k] == r.peak[k] else "not measured (the CPU lacks it)"
        peak = ": the machine's peak" if r.peak[k] == r.best_peak else ""  # never for nan
        L.append(f"| {label}{peak} | {value} |")
    L.append("")
    return L


def rl_cell(rl):
    """The measured cell of a RateLoop target row (rl: one bench_rate_loop JSON, or None)."""
    if not rl:
        return "not measured"
    return (f"{rl['cycles']} cycles in {rl['seconds']:.0f} s: **{rl['overruns']} overruns** "
            f"({rl['missed']} grid points missed), period error p99 {rl['p99_period_error_s'] * 1e6:.1f} µs "
            f"(mean {rl['mean_period_error_s'] * 1e6:.1f} µs, max {rl['max_period_error_s'] * 1e6:.0f} µs); "
            f"update() in the loop CPU p50 {rl['update_cpu_p50_s'] * 1e6:.1f} µs / p99 "
            f"{rl['update_cpu_p99_s'] * 1e6:.1f} µs; load average {rl['load1_median']:.1f} "
            f"({rl['load1_min']:.1f}–{rl['load1_max']:.1f})"
            + (f"; overruns per 10 s: {', '.join(str(x) for x in rl['overruns_per_sixth'])} (first second: "
               f"{rl['overruns_first_second']}); largest wall − CPU time inside one update(): "
               f"{rl['update_max_wall_minus_cpu_s'] * 1e6:.0f} µs" if "overruns_per_sixth" in rl else ""))


def crossover_summary(r):
    """C++ batch path vs torch batched forward, default model, 1 thread, CPU p50 per batch: the target's cell."""
    py = r.py
    if not py:
        return "not measured"
    cx = {x["batch"]: x for x in py_rows(py, kind="bindings_batch", field="se3_default", threads=1)}
    tt = {x["batch"]: x for x in py_rows(py, kind="torch_forward", field="se3_default", dtype="float64", threads=1)}
    common = sorted(set(cx) & set(tt))
    if not common:
        return "not measured"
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
    return cross


BIG_BATCH = 4096  # the batch of the throughput target
W1_INTENSITY = 14.0 / 8.0  # flop per byte of W_1: the paper model's W_1 is streamed once per Euler step, 7 columns


def section_targets(r):
    env, rl, mf = r.env, r.rl, _make_fields()
    paper, pf, best_peak = r.paper, r.paper_flops, r.best_peak
    gflops_paper, frac = r.paper_gflops, r.paper_peak_fraction
    upd = r.get("Kuka/Update/se3_default")
    bw, bc = r.batch_rate(r.cpp, BIG_BATCH, 2)
    bw1, bc1 = r.batch_rate(r.cpp, BIG_BATCH, 1)
    flags = env.get("flags_note", "")
    isa = "AVX-512F" if "avx512f" in flags else "AVX2 + FMA" if "fma" in flags else "portable"
    L = ["## Targets",
         "",
         "Judged on the default build (no `-march`, as shipped; its GEMM and tanh kernels are chosen at run time, "
         f"here: {isa}), 1 thread unless stated, CPU-clock percentiles (the wall "
         "clock on this shared machine mostly measures other people's builds; both are in the tables below).",
         "",
         "| target | measured | verdict |",
         "|---|---|---|",
         f"| paper-size SE(3) field (6-512-512-6 tanh, K=5), one pose, velocity with exact pullback: p99 <= 1 ms "
         f"| CPU p99 {fmt_t(paper['cpu_p99_ns'])} (p50 {fmt_t(paper['cpu_p50_ns'])}); wall p99 {fmt_t(paper['p99_ns'])} "
         f"| {ok(paper['cpu_p99_ns'], TARGETS['paper_p99_ns'])} |",
         f"| ... >= 50 % of the measured single-core FMA throughput ({best_peak:.1f} GFLOP/s, {r.best_peak_isa}) for its "
         f"{pf / 1e6:.1f} MFLOP | {gflops_paper:.1f} GFLOP/s at p50 = **{100 * frac:.0f} %** of peak "
         f"({100 * frac - 50:+.0f} points against the 50 % target; 50 % is p50 <= {fmt_t(pf / (0.5 * best_peak))}) "
         f"| {ok(frac, 0.5, below=False)} (limits: below) |",
         f"| default model ({mf.model_label(mf.DEFAULT)}), full `VelocityController::update` (KUKA LWR4, 7 DoF): "
         f"p99 <= 50 µs "
         f"| CPU p99 {fmt_t(upd['cpu_p99_ns'])} (p50 {fmt_t(upd['cpu_p50_ns'])}); wall p99 {fmt_t(upd['p99_ns'])} "
         f"| {ok(upd['cpu_p99_ns'], TARGETS['update_p99_ns'])} |",
         f"| batched default-model SE(3) evaluation, 2 threads (batch {BIG_BATCH}): >= 200k poses/s "
         f"| CPU-bound {fmt_rate(bc)}; wall {fmt_rate(bw)} under the load (1 thread: CPU-bound {fmt_rate(bc1)}) "
         f"| {ok(bc, TARGETS['batch_poses_per_s'], below=False)} CPU-bound; "
         f"{ok(bw, TARGETS['batch_poses_per_s'], below=False)} on the wall clock under load |",
         f"| 1 kHz RateLoop with `update()` inside (default model, simulated KUKA), 60 s: 0 overruns; p99 period "
         f"error reported | SCHED_OTHER: {rl_cell(rl.get('other'))} | "
         f"{ok(rl['other']['overruns'], 0) if 'other' in rl else 'not measured'} |"]
    if "fifo" in rl:
        L.append(f"| ... the same, SCHED_FIFO 80 (`make_thread_realtime`) | {rl_cell(rl['fifo'])} "
                 f"{'' if rl['fifo'].get('sched_fifo') else '(SCHED_FIFO not permitted: ran as SCHED_OTHER)'} "
                 f"| {ok(rl['fifo']['overruns'], 0)} |")
    L.append(f"| batch size at which the C++ batch path beats torch's batched forward (default model, 1 thread, "
             f"float64) | {crossover_summary(r)} | (reported) |")
    L += ["", "Limits, and why the unmet ones are unmet:", ""]
    L += _limit_paper(r) + _limit_batch(r) + _limit_rate_loop(r)
    note = r.text("rate_loop_note.txt")
    if note:
        L += ["", note]
    L.append("")
    return L


def _limit_paper(r):
    """The paper model against the FMA peak and the rooflines of the measured read bandwidth."""
    pf, best_peak, bwtab = r.paper_flops, r.best_peak, r.bwtab
    gflops_paper, frac = r.paper_gflops, r.paper_peak_fraction
    l3_bw = bwtab.get(4096, NAN)  # a working set past L2 (W_1 + the rest do not fit its 2 MiB)
    roof = W1_INTENSITY * l3_bw  # GFLOP/s if W_1 comes from L3 at the measured single-core read bandwidth
    l2_bw = bwtab.get(2048, NAN)
    roof_l2 = W1_INTENSITY * l2_bw
    return [
        f"- **The paper model against its limits.** Flops: per Euler step the values (6x512 + 512x512 + 512x6 "
        f"multiply-adds), the Jacobian columns from layer 1 on (6 x (512x512 + 512x6)) and J <- J + dt G J "
        f"(6^3): {pf / 1e6:.2f} MFLOP per evaluation (tanh, chart and LU solve not counted). The evaluator computes "
        f"W_1 [a | J] (512 x 512 times 7 columns) in one pass over W_1, 2 MiB of doubles = this core's whole L2 "
        f"(lscpu: 2 MiB L2 per core, 48 KiB L1d): {W1_INTENSITY:.2f} flop per byte of W_1 read. Measured "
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
        "raise the intensity."]


def _limit_batch(r):
    b1k = r.cpp.get("Batch/se3_default/1024/1/real_time", [])
    b4k = r.cpp.get("Batch/se3_default/4096/1/real_time", [])
    return [
        f"- **Batch throughput.** The CPU-bound rate (poses x 2 / CPU time of both threads) is what the two threads "
        f"reach when each gets a core. Per pose, 1 thread: {fmt_t(med(b1k, 'cpu_p50_ns') / 1024)} of CPU "
        f"at B = 1024 but {fmt_t(med(b4k, 'cpu_p50_ns') / 4096)} at B = 4096 (one pose alone: "
        f"{fmt_t(r.get('Velocity/se3_default')['cpu_p50_ns'])}): a 4096-pose batch runs tens of ms and is "
        f"preempted many times, and its CPU time includes refilling L1/L2 after each preemption, which the "
        f"median of short calls does not see. Faster would need a batch kernel that multiplies W_k by the "
        f"[a | J] of several poses at once (more columns per pass over W_k)."]


def _limit_rate_loop(r):
    """What an overrun is, and the overrun timing of the SCHED_FIFO run; only when SCHED_OTHER overran."""
    rl = r.rl
    if not ("other" in rl and rl["other"]["overruns"] > 0):
        return []
    fifo = rl.get("fifo")
    evidence = ""
    if fifo and "overruns_per_sixth" in fifo:
        # the spread over time is shown by whichever run overran (SCHED_FIFO may have 0 in every sixth)
        spread = fifo if fifo["overruns"] > 0 else rl["other"]
        which = "SCHED_FIFO 80" if spread is fifo else "SCHED_OTHER"
        evidence = (f" Evidence: the overruns are spread over the whole run, not a start-up effect ({which}, per "
                    f"10 s: {', '.join(str(x) for x in spread.get('overruns_per_sixth', []))}), and even at "
                    f"SCHED_FIFO 80 one "
                    f"update() took {fifo['update_max_wall_minus_cpu_s'] * 1e6:.0f} µs more wall than CPU time "
                    f"(preempted mid-computation by something other than the guest's SCHED_OTHER tasks: an "
                    f"interrupt, a kernel thread or the host), while its CPU "
                    f"p99 is {fifo['update_cpu_p99_s'] * 1e6:.0f} µs.")
    return ["- **RateLoop overruns.** An overrun is a wake-up after the next deadline: with update() at tens of "
            "µs in a 1000 µs period the cycle's own work cannot overrun, so every overrun is the thread not "
            "being scheduled (the max wake latency in the row is the gap)." + evidence]


def section_history(r):
    """The evaluator's history was measured by hand between commits: it is in the notes, linked from here."""
    return [f"Not generated: the training target (not measured by run.sh), what one run's findings on this "
            f"machine were taken to mean (the RateLoop overruns, the VM) and how the evaluator got here "
            f"(measured by hand between commits) are in [{NOTES}]({os.path.basename(NOTES)}) (hand-written).",
            ""]


def section_lie(r):
    lie = [k for k in r.cpp if k.startswith("BM_S") and not k.startswith("BM_Peak")]
    if not lie:
        return []
    L = ["## Lie maps (C++, header-only, double; default build)",
         "",
         "Mean time per call over 256 rotating random arguments (too short for per-call percentiles): median "
         "and worst of the repetitions, CPU time.",
         "",
         "| map | median | worst repetition |",
         "|---|---|---|"]
    for k in lie:
        runs = r.cpp[k]
        unit = {"ns": 1, "us": 1e3, "ms": 1e6}.get(runs[0].get("time_unit", "ns"), 1)
        vals = [x["cpu_time"] * unit for x in runs]
        L.append(f"| {k[3:]} | {fmt_t(statistics.median(vals))} | {fmt_t(max(vals))} |")
    L.append("")
    return L


def latent_flops(name):
    """Multiply-adds x 2 of F alone (values of N, K steps), no Jacobian."""
    group, cfg = _make_fields().field_specs()[name]
    d = 6 if group == "SE3" else 3
    sizes = [d] + [cfg["hidden"]] * cfg["layers"] + [d]
    return 2 * cfg["steps"] * sum(a * b for a, b in zip(sizes[:-1], sizes[1:]))


def section_single_pose(r):
    L = ["## One pose (C++, 1 thread)",
         "",
         "| benchmark | MFLOP | CPU p50 | CPU p99 | wall p50 | wall p99 | GFLOP/s (p50) | native CPU p50 | native CPU p99 |",
         "|---|---|---|---|---|---|---|---|---|"]
    names = ["se3_default", "se3_paper", "so2_default", "so3_default", "se2_default", "s2_default"]
    for kind in ("Velocity", "Latent", "FlowJacobian", "VelocityAndJacobian"):
        for n in names:
            key = f"{kind}/{n}"
            if key not in r.cpp:
                continue
            row, rn = r.get(key), r.get(key, r.native)
            if kind == "Latent":
                fl = latent_flops(n)
            elif kind == "VelocityAndJacobian":
                fl = 2 * spec_flops(n)
            else:
                fl = spec_flops(n)
            gf = fl / row["cpu_p50_ns"] if fl else NAN
            L.append(f"| {key} | {fl / 1e6:.2f} | {fmt_t(row['cpu_p50_ns'])} | {fmt_t(row['cpu_p99_ns'])} "
                     f"| {fmt_t(row['p50_ns'])} | {fmt_t(row['p99_ns'])} | {gf:.1f} | {fmt_t(rn['cpu_p50_ns'])} "
                     f"| {fmt_t(rn['cpu_p99_ns'])} |")
    L += ["",
          "MFLOP: multiply-adds x 2 of the work (values of N, its d-column Jacobian from layer 1 on, J <- G J), "
          "K steps; tanh, the chart and the LU solve are not counted (they are < 1 % of the flops).",
          ""]
    return L


def section_controller(r):
    L = ["## Controller (KUKA LWR4, 7 DoF, 1 thread)",
         "",
         "| benchmark | CPU p50 | CPU p99 | wall p50 | wall p99 | native CPU p50 | native CPU p99 |",
         "|---|---|---|---|---|---|---|"]
    mf = _make_fields()
    for key in ("Kuka/FkAndJacobian", "Kuka/Update/analytic", "Kuka/FieldTwist/se3_default", "Kuka/Update/se3_default",
                "Kuka/FieldTwist/se3_euler", "Kuka/Update/se3_euler", "Kuka/FieldTwist/se3_paper",
                "Kuka/Update/se3_paper"):
        if key in r.cpp:
            row, rn = r.get(key), r.get(key, r.native)
            L.append(f"| {key} | {fmt_t(row['cpu_p50_ns'])} | {fmt_t(row['cpu_p99_ns'])} | {fmt_t(row['p50_ns'])} "
                     f"| {fmt_t(row['p99_ns'])} | {fmt_t(rn['cpu_p50_ns'])} | {fmt_t(rn['cpu_p99_ns'])} |")
    L += ["",
          "`Update/analytic` is the controller's own cost (FK + Jacobian, DLS, limits) with the closed-form "
          "LogLinearField; `FieldTwist` the learned field alone. Models: `se3_default` = the library's default "
          f"({mf.model_label(mf.DEFAULT)}), `se3_euler` = the same with the Euler flow "
          f"({mf.model_label(mf.EULER)}), `se3_paper` = the paper's ({mf.model_label(mf.PAPER)}).",
          ""]
    return L


def section_scaling(r):
    mf = _make_fields()
    L = ["## Scaling (SE(3), one pose, velocity, CPU p50)",
         "",
         "Median of the repetitions and, less sensitive to the load changing between benchmarks, the best "
         "repetition's p50. Identical architectures measured as different benchmarks show this run's noise: "
         f"se3_default {fmt_t(r.get('Velocity/se3_default')['cpu_p50_ns'])} vs se3_w{mf.W0}_l2_k10 "
         f"{fmt_t(r.get(f'Velocity/se3_w{mf.W0}_l2_k10')['cpu_p50_ns'])} (median p50).",
         "",
         "| sweep | model | MFLOP | CPU p50 (median) | best repetition | GFLOP/s (best) | native | GFLOP/s |",
         "|---|---|---|---|---|---|---|---|"]
    sweeps = [("width (L=2, K=10)", [f"se3_w{x}_l2_k10" for x in mf.WIDTHS]),
              (f"depth (H={mf.W0}, K=10)", [f"se3_w{mf.W0}_l{x}_k10" for x in mf.DEPTHS]),
              (f"steps (H={mf.W0}, L=2)", [f"se3_w{mf.W0}_l2_k{x}" for x in mf.STEPS])]
    for label, ns in sweeps:
        for n in ns:
            row, rn = r.get(f"Velocity/{n}"), r.get(f"Velocity/{n}", r.native)
            fl = spec_flops(n)
            best_rep = min((x["cpu_p50_ns"] for x in r.cpp.get(f"Velocity/{n}", []) if "cpu_p50_ns" in x),
                           default=NAN)
            gn = fl / rn["cpu_p50_ns"]
            L.append(f"| {label} | {n} | {fl / 1e6:.2f} | {fmt_t(row['cpu_p50_ns'])} | {fmt_t(best_rep)} "
                     f"| {fl / best_rep:.1f} | {fmt_t(rn['cpu_p50_ns'])} | {'—' if gn != gn else f'{gn:.1f}'} |")
    L.append("")
    return L


def batch_keys(src, model, t):
    """The Batch/<model>/<batch>/<t>/real_time benchmarks in src, by batch size."""
    return sorted((k for k in src if k.startswith(f"Batch/{model}/") and k.endswith(f"/{t}/real_time")),
                  key=lambda k: int(k.split("/")[2]))


def section_batches(r):
    L = ["## Batches (`VectorField::evaluate`), per pose",
         "",
         "| model | batch | threads | wall p50 per batch | poses/s (wall) | poses/s (CPU-bound) | native poses/s (wall) | native poses/s (CPU-bound) |",
         "|---|---|---|---|---|---|---|---|"]
    for model in ("se3_default", "se3_paper"):
        for t in (1, 2):
            for k in batch_keys(r.cpp, model, t):
                n = int(k.split("/")[2])
                runs, runs_n = r.cpp[k], r.native.get(k, [])
                wall, cpu = med(runs, "p50_ns"), med(runs, "cpu_p50_ns")
                wn, cn = med(runs_n, "p50_ns"), med(runs_n, "cpu_p50_ns")
                eff = min(t, max(1, n // 32))  # evaluate() uses at most batch/32 threads
                L.append(f"| {model} | {n} | {t} (used {eff}) | {fmt_t(wall)} | {fmt_rate(n / wall * 1e9)} | "
                         f"{fmt_rate(n * eff / cpu * 1e9)} | {fmt_rate(n / wn * 1e9)} | {fmt_rate(n * eff / cn * 1e9)} |")
    L += ["",
          "Plot: docs/benchmarks.png (top: cost vs width, cost per pose vs batch size; bottom: cost vs depth, cost vs "
          "Euler steps).",
          ""]
    return L


def section_python(r):
    """Python: the bindings, our torch model, the reference method, and the C++ / torch crossover."""
    py = r.py
    if not py:
        return []
    L = ["## Python: bindings, our torch model, the reference method", ""]
    for x in py_rows(py, kind="check_torch_vs_cpp"):
        L.append(f"- Same weights in torch (float64) and C++ ({x['field']}): max |difference| of the velocities "
                 f"over 64 poses = {x['max_abs_diff']:.1e}.")
    L += ["",
          "| what | model | dtype | batch | threads | CPU p50 | CPU p99 | wall p50 | per pose (CPU p50) |",
          "|---|---|---|---|---|---|---|---|---|"]
    for kind in ("bindings_single", "bindings_batch", "torch_forward", "torch_train_step", "reference"):
        for x in py_rows(py, kind=kind):
            if x.get("hidden") is not None:
                continue  # the width sweep: in the plot
            b = x.get("batch", 1)
            L.append(f"| {kind} | {x['field']} | {x.get('dtype', 'float64')} | {b} | {x.get('threads', 1)} "
                     f"| {fmt_t(x['cpu_p50_ns'])} | {fmt_t(x['cpu_p99_ns'])} | {fmt_t(x['p50_ns'])} "
                     f"| {fmt_t(x['cpu_p50_ns'] / b)} |")
    L.append("")
    L += _python_reference(r) + _python_crossover(r)
    L += ["The C++ batch path evaluates one pose at a time per thread (each layer one small 7-column GEMM), "
          "so its cost per pose does not fall with the batch, while torch's cost per pose falls with the batch "
          "(its products become GEMMs).",
          ""]
    return L


def _python_reference(r):
    """Against the reference method: one pose, and per pose by batch size."""
    py, paper = r.py, r.paper
    ref = py_one(py, kind="reference", field="se3_paper", dtype="float32", batch=1)
    ref64 = py_one(py, kind="reference", field="se3_paper", dtype="float64", batch=1)
    bind = py_one(py, kind="bindings_single", field="se3_paper")
    tf = py_one(py, kind="torch_forward", field="se3_paper", dtype="float64", batch=1, threads=1)
    L = ["### Against the reference method (paper-size SE(3) model, one pose, CPU p50)", ""]
    if not ref:
        return L
    rows = [("C++ `VectorField::velocity` (default build)", paper["cpu_p50_ns"]),
            ("C++ `VectorField::velocity` (`-march=native`)", r.paper_native["cpu_p50_ns"]),
            ("bindings `field(x)`", bind["cpu_p50_ns"] if bind else NAN),
            ("our torch model, float64", tf["cpu_p50_ns"] if tf else NAN),
            ("reference (autograd over d copies), float64", ref64["cpu_p50_ns"] if ref64 else NAN),
            ("reference (autograd over d copies), float32", ref["cpu_p50_ns"])]
    L += [f"| implementation | time | speed-up over the reference (float32, {fmt_t(ref['cpu_p50_ns'])}) |",
          "|---|---|---|"]
    for label, t in rows:
        if t != t:
            continue  # not measured in this run (e.g. no native build)
        L.append(f"| {label} | {fmt_t(t)} | {ref['cpu_p50_ns'] / t:.2f}x |")
    L += ["",
          f"The reference does {ref['flops_per_pose'] / 1e6:.1f} MFLOP per pose (forward on d = 6 copies + "
          f"the input-gradient backward), the closed form {r.paper_flops / 1e6:.1f} MFLOP; at one pose torch's "
          "per-op overhead (hundreds of small kernels) also weighs.",
          ""]
    refs = {x["batch"]: x for x in py_rows(py, kind="reference", field="se3_paper", dtype="float32")}
    if refs:
        L += ["| batch | reference float32 per pose | C++ batch (1 thread) per pose | ratio |",
              "|---|---|---|---|"]
        for b, x in sorted(refs.items()):
            c = r.cpp.get(f"Batch/se3_paper/{b}/1/real_time")
            cb = med(c, "cpu_p50_ns") / b if c else NAN
            L.append(f"| {b} | {fmt_t(x['cpu_p50_ns'] / b)} | {fmt_t(cb)} | {x['cpu_p50_ns'] / b / cb:.2f}x |")
        L.append("")
    return L


def _python_crossover(r):
    """C++ batch path vs torch's batched forward, per model."""
    py = r.py
    L = ["### C++ batch path against torch's batched forward (1 thread each, float64, CPU p50 per batch)", ""]
    for model in ("se3_default", "se3_paper"):
        cx = {x["batch"]: x for x in py_rows(py, kind="bindings_batch", field=model, threads=1)}
        tt = {x["batch"]: x for x in py_rows(py, kind="torch_forward", field=model, dtype="float64", threads=1)}
        common = sorted(set(cx) & set(tt))
        if not common:
            continue
        L.append(f"**{model}**: " + ", ".join(
            f"B={b}: C++ {fmt_t(cx[b]['cpu_p50_ns'])} vs torch {fmt_t(tt[b]['cpu_p50_ns'])}"
            f" ({'C++' if cx[b]['cpu_p50_ns'] < tt[b]['cpu_p50_ns'] else 'torch'} faster)" for b in common) + ".")
        wins = [b for b in common if cx[b]["cpu_p50_ns"] < tt[b]["cpu_p50_ns"]]
        loses = [b for b in common if cx[b]["cpu_p50_ns"] >= tt[b]["cpu_p50_ns"]]
        if wins and loses and max(wins) < min(loses):
            L.append(f"C++ is faster up to B = {max(wins)}, torch from B = {min(loses)} on.")
        elif wins and not loses:
            L.append(f"C++ is faster at every measured batch size (up to {max(common)}).")
        elif loses and not wins:
            L.append(f"torch is faster at every measured batch size (from {min(common)}).")
        else:
            first = min(loses)
            after = [cx[b]["cpu_p50_ns"] / tt[b]["cpu_p50_ns"] for b in common if b >= first]
            L.append(f"C++ is faster up to B = {max(b for b in wins if b < first)}; from B = {first} on the two are "
                     f"within {min(after):.2f}-{max(after):.2f}x (C++ time / torch time), torch ahead at "
                     + ", ".join(str(b) for b in loses) + ".")
        L.append("")
    return L


PROFILES = (("default_se3_paper", "paper model, one pose"),
            ("default_se3_default", "default model, one pose"),
            ("default_batch", "default model, `evaluate()` batch 4096, 2 threads"),
            ("default_update", "`VelocityController::update`, default model"))


def section_profiles(r):
    """Where the time goes: the perf profiles, and the load-time costs."""
    L = ["## Where the time goes: profiles",
         "",
         "`perf record -e cpu-clock` (software clock), events on only during the timed loop; top symbols (self "
         "time, >= 1 %). The GEMM tiles (`gemm_avx512_c<C>`, C columns), the vectorised tanh (`tanh_bias_avx512`) "
         "and the dispatcher live in cpp/src/field/simd_kernels.cpp; `FieldKernels::mlp/h/flow` in "
         "cpp/src/field/euler_flow.cpp.",
         ""]
    for tag, title in PROFILES:
        lines = read_profile(r.path(f"profile_{tag}.txt"))
        if lines:
            L += [f"**{title}**", "", "```"] + lines[:10] + ["```", ""]
    dflt = r.get("Velocity/se3_default")
    fl = spec_flops("se3_default")
    L += [f"Reading: the paper model's time is the 7-column GEMM over W_1 (bandwidth-bound, see Targets). The "
          f"default model ({fl / 1e6:.2f} MFLOP per evaluation, "
          f"{fl / dflt['cpu_p50_ns']:.0f} GFLOP/s at p50) is bound by overheads of small "
          f"sizes: 32-row GEMMs (two 16-row panels, K = 32) whose loop and store overhead is comparable to their "
          f"FMAs, the tanh (640 per evaluation, vectorised: {tanh_share(r.dir, 'default_se3_default')} of the "
          f"profile vs 42 % for libm's scalar tanh before), and the per-step bookkeeping in `h`/`flow` (6x6 "
          f"products, the domain factor alpha). `evaluate()` runs one pose at a time per thread, so a batch costs at "
          f"least the single-pose time per pose (the batch profile is the one-pose profile).",
          ""]
    if r.py:
        lo = {x["field"]: x for x in py_rows(r.py, kind="load")}
        if "se3_paper" in lo:
            L += [f"Loading (`VectorField.load`, the certificate's sigma_max by BDCSVD and the weight packing): paper "
                  f"model {lo['se3_paper']['cpu_p50_ns'] / 1e6:.0f} ms CPU, default model "
                  f"{lo['se3_default']['cpu_p50_ns'] / 1e6:.1f} ms.",
                  ""]
    svd = r.text("svd_load.txt")
    if svd:
        L += ["The certificate's sigma_max three ways, on an orthogonal 512 x 512 matrix scaled by 1/(1 + 1e-10) "
              "(exact: 0.9999999999), benchmarks/experiments/svd_load.cpp, once each (the loader uses BDCSVD):",
              "", "```"] + svd.splitlines() + ["```", ""]
    return L


SECTIONS = (section_title, section_machine, section_peak, section_targets, section_history, section_lie,
            section_single_pose, section_controller, section_scaling, section_batches, section_python,
            section_profiles)


def render(results):
    """The markdown of the report of a RESULTS dir (a path or a loaded Results)."""
    r = results if isinstance(results, Results) else Results(results)
    lines = []
    for section in SECTIONS:
        lines += section(r)
    return "\n".join(lines)


def _replace_atomically(path, write):
    """write(tmp_path) into a temporary file next to path, then rename it over path (keeping path's mode)."""
    d = os.path.dirname(os.path.abspath(path))
    base, ext = os.path.splitext(os.path.basename(path))
    fd, tmp = tempfile.mkstemp(prefix=f".{base}.", suffix=ext, dir=d)  # same suffix: savefig picks the format by it
    os.close(fd)
    try:
        write(tmp)
        os.chmod(tmp, os.stat(path).st_mode & 0o7777 if os.path.exists(path) else 0o644)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def build_report(results, md_path, png_path):
    r = Results(results)
    text = render(r)

    def write_md(tmp):
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(text + "\n")

    _replace_atomically(md_path, write_md)
    _replace_atomically(png_path, lambda tmp: make_plot(r.cpp, r.native, r.py, tmp))
    return text


def _measured_lines(ax):
    """The labelled curves of ax with at least one positive value (not the reference lines)."""
    return [ln for ln in ax.get_lines() if not ln.get_label().startswith("_")
            and any(v == v and v > 0 for v in ln.get_ydata())]


def _log_scales(ax):
    """Log-log axes (x base 2), or, when nothing was measured for them, a note (log scales need data > 0)."""
    if _measured_lines(ax):
        ax.set_xscale("log", base=2)
        ax.set_yscale("log")
    else:
        ax.text(0.5, 0.5, "not measured", transform=ax.transAxes, ha="center", va="center", color="gray")


def _legend(ax, **kw):
    if _measured_lines(ax):
        ax.legend(**kw)


def make_plot(cpp, native, py, png_path, patched_native=None):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    make_fields = _make_fields()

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
        _legend(ax, fontsize=8)
    _log_scales(a4)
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
    _log_scales(a1)
    a1.set_xlabel("hidden width H (SE(3), 2 hidden layers, K = 10)")
    a1.set_ylabel("one pose, CPU p50 [µs]")
    a1.set_title("cost vs model width (1 thread)")
    a1.grid(True, which="both", alpha=0.3)
    _legend(a1, fontsize=8)

    def batch_curve(src, model, t):
        keys = batch_keys(src, model, t)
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
    a2.axhline(1e9 / TARGETS["batch_poses_per_s"] / 1e3, color="gray", lw=0.8, ls="--")
    a2.text(1, 1e9 / TARGETS["batch_poses_per_s"] / 1e3 * 1.1, "200k poses/s", fontsize=7, color="gray")
    _log_scales(a2)
    a2.set_xlabel("batch size")
    a2.set_ylabel("per pose: CPU p50 / threads used [µs]")
    a2.set_title("cost per pose vs batch size")
    a2.grid(True, which="both", alpha=0.3)
    _legend(a2, fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    fig.savefig(png_path, dpi=110)
    plt.close(fig)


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
