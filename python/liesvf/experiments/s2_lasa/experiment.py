"""The entry point: the grid shape x model x seed run (reusing finished jobs), results.json, table.md, figures."""
from __future__ import annotations

import os
import time
from typing import Any, Dict, List, Optional, Sequence

from .. import common
from ..executor import run_jobs
from .data import DEFAULT_SHAPES, QUICK_SHAPES, TARGET, available_shapes
from .figures import plot
from .job import code_fingerprint, reusable, run_job
from .models import EXTRA_MODELS, MODELS
from .report import summaries, tables
from .settings import FULL, NAME, QUICK

PLOT_SHAPES = 3          # plots for the first shapes of the run (seed 0)


def run(out: str, quick: bool = False, shapes: Optional[Sequence[str]] = None, seeds: int = 1,
        backend: str = "local", *, models: Sequence[str] = MODELS, overrides: Optional[Dict[str, Any]] = None,
        workers: Optional[int] = None, plots: bool = True, progress: bool = True,
        reuse: bool = True, first_seed: int = 0) -> Dict[str, Any]:
    """Run the grid shape x model x seed, write ``out/results.json``, ``out/table.md`` and the plots.

    ``overrides`` replaces entries of the QUICK/FULL settings (e.g. ``{"iterations": 50}`` for a smoke test).
    The seeds are ``first_seed .. first_seed + seeds - 1`` (a job's numbers depend on its seed only, so seeds run
    apart and combined by :func:`merge.merge` equal one run of them all).
    Every finished job leaves ``out/runs/<shape>-<model>-s<seed>.json``; with ``reuse`` a rerun into the same
    ``out`` takes those whose settings and code fingerprint match instead of recomputing them (jobs that make
    plots always run), so an interrupted full run can be continued by running the same command again.
    """
    t0 = time.perf_counter()
    settings = dict(QUICK if quick else FULL)
    for k, v in (overrides or {}).items():
        if k not in settings:
            raise ValueError(f"unknown setting {k!r}; expected one of {', '.join(settings)}")
        settings[k] = type(settings[k])(v)
    if int(seeds) < 1:
        raise ValueError(f"seeds must be >= 1, got {seeds}")
    if int(first_seed) < 0:
        raise ValueError(f"first_seed must be >= 0, got {first_seed}")
    shapes = list(shapes) if shapes else list(QUICK_SHAPES if quick else DEFAULT_SHAPES)
    known = set(available_shapes())
    bad = [s for s in shapes if s not in known]
    if bad:
        raise ValueError(f"unknown LASA shape(s) {', '.join(bad)}; available: {', '.join(sorted(known))}")
    for m in models:
        if m not in MODELS + EXTRA_MODELS:
            raise ValueError(f"unknown model {m!r}; expected one of {', '.join(MODELS + EXTRA_MODELS)}")
    os.makedirs(out, exist_ok=True)
    plot_shapes = set(shapes[:PLOT_SHAPES]) if plots else set()
    seed_ids = range(int(first_seed), int(first_seed) + int(seeds))
    jobs = [dict(shape=s, model=m, seed=k, settings=settings, out=out, plot=(s in plot_shapes and k == seed_ids[0]))
            for s in shapes for k in seed_ids for m in models]
    fingerprint = code_fingerprint()
    results: List[Optional[Dict[str, Any]]] = [None] * len(jobs)
    if reuse:
        for i, job in enumerate(jobs):
            if not job["plot"]:
                results[i] = reusable(out, job, fingerprint)
    todo = [i for i, r in enumerate(results) if r is None]
    if progress and len(todo) < len(jobs):
        print(f"s2-lasa: reusing {len(jobs) - len(todo)} finished job(s) from {os.path.join(out, 'runs')}")
    for i, r in zip(todo, run_jobs(run_job, [jobs[i] for i in todo], backend=backend, workers=workers,
                                   progress=progress)):
        results[i] = r

    plot_data = {}
    runs = []
    for r in results:
        r = dict(r)
        pd = r.pop("plot", None)
        if pd is not None:
            plot_data.setdefault(r["shape"], {})[r["model"]] = pd
        runs.append(r)
    summary, per_shape = summaries(runs, shapes)
    wall = time.perf_counter() - t0
    doc = {"experiment": NAME, "quick": bool(quick), "backend": backend, "shapes": shapes, "models": list(models),
           "seeds": int(seeds), "first_seed": int(first_seed), "settings": settings,
           "mapping": {"target": list(TARGET), "theta_max": settings["theta_max"],
                       "map": "x = exp_target(c p), c = theta_max / max |p| over the shape's demos"},
           "metrics": {"mse": "rad^2, squared geodesic error at equal times, mean over samples and demos",
                       "area": "rad^2, area between demo and reproduction in the chart at the target, mean over demos",
                       "unstable_pct": f"% of {settings['starts']} uniform random starts farther than "
                                       f"{settings['tol']} rad from the target after {settings['horizon']} s",
                       "stuck_antipode_pct": "% of starts that end within 0.1 rad of the antipode"},
           "runs": runs, "summary": summary, "per_shape": per_shape, "wall_seconds": wall,
           "environment": common.environment()}
    common.write_json(os.path.join(out, "results.json"), doc)
    common.write_text(os.path.join(out, "table.md"), tables(doc))
    if plot_data:
        plot(out, plot_data)
    doc["wall_seconds"] = time.perf_counter() - t0
    common.write_json(os.path.join(out, "results.json"), doc)
    return doc
