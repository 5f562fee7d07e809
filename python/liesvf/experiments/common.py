"""Helpers shared by the experiment modules: results.json, mean +- std summaries, Markdown tables, timing.

A run is a flat dict of JSON scalars (``{"shape": ..., "model": ..., "seed": ..., "<metric>": float, ...}``);
:func:`summarize` groups runs by a key and reduces each metric to mean / std / n over the group (std with
``ddof = 0``; a non-finite value counts in ``n_nonfinite`` and is left out of mean and std).
"""
from __future__ import annotations

import json
import math
import os
import platform
import time
from typing import Any, Callable, Dict, Iterable, List, Optional, Sequence

import numpy as np

from ..field.file_format import atomic_write


def jsonable(obj: Any) -> Any:
    """``obj`` with numpy scalars/arrays turned into Python values and non-finite floats into None."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    return obj


def write_json(path: str, obj: Any) -> None:
    """Write ``jsonable(obj)`` (indented, strict JSON: no NaN) atomically."""
    text = json.dumps(jsonable(obj), indent=1, allow_nan=False)

    def write(tmp):
        with open(tmp, "w") as f:
            f.write(text + "\n")

    atomic_write(path, write)
    _readable(path)


def _readable(path: str) -> None:
    # atomic_write goes through mkstemp (mode 0600); results are meant to be shared: honour the umask instead
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(path, 0o666 & ~umask)


def write_text(path: str, text: str) -> None:
    def write(tmp):
        with open(tmp, "w") as f:
            f.write(text)

    atomic_write(path, write)
    _readable(path)


def summarize(runs: Sequence[Dict[str, Any]], metrics: Sequence[str], by: str = "model") -> Dict[str, Dict[str, dict]]:
    """``{group value: {metric: {"mean", "std", "n", "n_nonfinite"}}}``, groups in first-seen order."""
    groups: Dict[str, List[dict]] = {}
    for run in runs:
        groups.setdefault(run[by], []).append(run)
    out: Dict[str, Dict[str, dict]] = {}
    for key, members in groups.items():
        out[key] = {}
        for m in metrics:
            vals = np.array([np.nan if r.get(m) is None else float(r[m]) for r in members])
            ok = np.isfinite(vals)
            out[key][m] = {"mean": float(vals[ok].mean()) if ok.any() else float("nan"),
                           "std": float(vals[ok].std()) if ok.any() else float("nan"),
                           "n": int(ok.sum()), "n_nonfinite": int((~ok).sum())}
    return out


def format_mean_std(stat: dict, fmt: str = "{:.3g}") -> str:
    """``"mean +- std"`` (``"n/a"`` when no finite value); notes how many values were not finite."""
    if not stat or stat.get("n", 0) == 0:
        return "n/a"
    text = f"{fmt.format(stat['mean'])} ± {fmt.format(stat['std'])}"
    if stat.get("n_nonfinite"):
        text += f" ({stat['n_nonfinite']} non-finite)"
    return text


def markdown_table(header: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    """A GitHub-flavoured Markdown table."""
    lines = ["| " + " | ".join(str(h) for h in header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def environment() -> dict:
    """What the numbers were measured on (for results.json)."""
    import torch

    from .. import __version__

    return {"liesvf": __version__, "torch": torch.__version__, "numpy": np.__version__,
            "python": platform.python_version(), "machine": platform.machine(), "cpus": os.cpu_count(),
            "time": time.strftime("%Y-%m-%d %H:%M:%S")}


class Stopwatch:
    """``with Stopwatch() as t: ...; t.seconds``."""

    def __enter__(self):
        self._t0 = time.perf_counter()
        self.seconds = 0.0
        return self

    def __exit__(self, *exc):
        self.seconds = time.perf_counter() - self._t0
        return False


def timed(fn: Callable[[], Any]):
    """``(fn(), seconds)``."""
    t0 = time.perf_counter()
    value = fn()
    return value, time.perf_counter() - t0


def check_run_arguments(experiment: str, shapes, seeds: int, models: Sequence[str], known_models: Sequence[str]):
    """The argument checks shared by the experiments without shapes (se2-peg, se3-pour): ValueError if wrong."""
    if shapes:
        raise ValueError(f"{experiment} has no shapes (--shapes is for s2-lasa)")
    if int(seeds) < 1:
        raise ValueError("seeds must be >= 1")
    for m in models:
        if m not in known_models:
            raise ValueError(f"unknown model {m!r}; expected one of {', '.join(known_models)}")
