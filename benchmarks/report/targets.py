"""The Targets section: each target's measurement and verdict, and the limits of the unmet ones."""
from .cells import fmt_rate, fmt_t, ok
from .results import py_rows
from .stats import NAN, import_make_fields, med

TARGETS = {"paper_p99_ns": 1e6, "update_p99_ns": 50e3, "batch_poses_per_s": 200e3}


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
    env, rl, mf = r.env, r.rl, import_make_fields()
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
