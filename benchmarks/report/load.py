"""Reading the raw result files of a RESULTS dir (missing files read as empty)."""
# Inputs (RESULTS dir): bench_*.json (Google Benchmark, --benchmark_repetitions), native/bench_*.json (the same
# with -march=native, optional), python.json (bench_python.py), env.json (machine, load samples),
# rate_loop_{other,fifo}.json and rate_loop_note.txt (bench_rate_loop), read_bandwidth.txt and svd_load.txt
# (benchmarks/experiments/), profile_*.txt (perf report).
import json
import os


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


def read_text(path):
    if not os.path.exists(path):
        return ""
    with open(path) as f:
        return f.read().strip()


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
