"""The numbers behind the tables: medians over repetitions and the flop model of the benchmarked fields."""
# Every C++ latency benchmark publishes per-call percentiles of its samples (bench_common.hpp); a value in the
# tables is the median over the repetitions of that percentile. "CPU" columns use the thread's (or, for calls that
# start threads, the process's) CPU clock; "wall" columns the steady clock, which on a loaded machine also counts
# the time other processes held the core.
import os
import statistics
import sys

BENCHMARKS = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))  # benchmarks/: make_fields.py
NAN = float("nan")


def import_make_fields():
    """benchmarks/make_fields.py (the model specs), imported on first use: it imports torch and liesvf."""
    if BENCHMARKS not in sys.path:
        sys.path.insert(0, BENCHMARKS)
    import make_fields

    return make_fields


def med(runs, key):
    vals = [r[key] for r in runs if key in r]
    return statistics.median(vals) if vals else NAN


def lat_row(runs):
    return {k: med(runs, k) for k in ("cpu_p50_ns", "cpu_p99_ns", "p50_ns", "p99_ns")}


# flop model (multiply-adds x 2) of one velocity evaluation by the closed-form forward-mode J_F
def field_flops(d, hidden, steps):
    sizes = [d] + list(hidden) + [d]
    layers = list(zip(sizes[:-1], sizes[1:]))
    value = sum(a * b for a, b in layers)                 # N(u)
    jac = d * sum(a * b for a, b in layers[1:])          # dN/du: layer 0's Jacobian is W_0 itself
    prop = d ** 3                                          # J <- J + dt G J
    return 2 * steps * (value + jac + prop)


def spec_flops(name):
    group, cfg = import_make_fields().field_specs()[name]
    d = {"SO2": 1, "SO3": 3, "SE2": 3, "SE3": 6, "S2": 2}[group]
    return field_flops(d, [cfg["hidden"]] * cfg["layers"], cfg["steps"])


def latent_flops(name):
    """Multiply-adds x 2 of F alone (values of N, K steps), no Jacobian."""
    group, cfg = import_make_fields().field_specs()[name]
    d = 6 if group == "SE3" else 3
    sizes = [d] + [cfg["hidden"]] * cfg["layers"] + [d]
    return 2 * cfg["steps"] * sum(a * b for a, b in zip(sizes[:-1], sizes[1:]))
