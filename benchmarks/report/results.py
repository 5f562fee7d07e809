"""One RESULTS dir, loaded: the selections and derived numbers every section shares."""
import functools
import os

from .cells import ok
from .load import load_all, load_rate_loops, load_read_bandwidth, read_text
from .stats import NAN, lat_row, med, spec_flops


def py_rows(py, **sel):
    return [r for r in py.get("rows", []) if all(r.get(k) == v for k, v in sel.items())]


def py_one(py, **sel):
    rows = py_rows(py, **sel)
    return rows[0] if rows else None


def batch_keys(src, model, t):
    """The Batch/<model>/<batch>/<t>/real_time benchmarks in src, by batch size."""
    return sorted((k for k in src if k.startswith(f"Batch/{model}/") and k.endswith(f"/{t}/real_time")),
                  key=lambda k: int(k.split("/")[2]))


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
