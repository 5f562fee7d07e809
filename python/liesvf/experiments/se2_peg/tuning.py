"""The SE(2) peg tuning: each model's latent dynamics (and ours' flow) chosen on the validation starts."""
from __future__ import annotations

import os
import time
from typing import Dict, List, Optional, Sequence

import numpy as np

from .evaluation import SETTINGS, VALIDATION_SEED, run_job
from .planning import load_demonstrations

#: What :func:`tune` chooses from: the rate of y and the angle relative to x (1: the paper's isotropic rates),
#: with or without the learned speed limit.
LATENT_CANDIDATES = [{"latent_rates": (1.0, r, r), **({"latent_speed": 1.0} if v else {})}
                     for r in (1.0, 3.0, 10.0, 30.0) for v in (False, True)]
#: The tuning protocol: the 100 shipped demonstrations, these fractions, VALIDATION_STARTS starts of their own seed.
TUNE_PERCENTAGES = (10, 100)
VALIDATION_STARTS = 50


def tune(out: str, models: Sequence[str] = ("ours", "inn", "prior"), candidates: Sequence[dict] = None,
         percentages: Sequence[float] = TUNE_PERCENTAGES, n_starts: int = VALIDATION_STARTS,
         train_steps: int = SETTINGS["full"]["train_steps"], seconds: float = SETTINGS["full"]["seconds"],
         backend: str = "local", workers: Optional[int] = None, flows: Sequence[str] = ("spline", "euler")) -> dict:
    """Choose each model's latent dynamics (and ours' flow family, from ``flows``) on the **validation** starts
    (:func:`.evaluation.validation_starts`): every candidate of ``candidates`` (default LATENT_CANDIDATES; for
    ours x ``flows``) x ``percentages`` of the 100 shipped demonstrations; the choice maximises the mean success
    over the percentages (ties: the earlier candidate). Writes ``out/tuning.json`` and ``out/tuning.md``; returns
    ``{"choice": {model: candidate}, "table": ...}``. (The prior has no data: one job per candidate.)"""
    from ..common import write_json, write_text
    from ..executor import run_jobs

    candidates = list(LATENT_CANDIDATES if candidates is None else candidates)
    per_model = {m: ([dict(c, flow=f) for f in flows for c in candidates] if m == "ours" else candidates)
                 for m in models}
    os.makedirs(out, exist_ok=True)
    data = load_demonstrations(100)
    base = dict(seed=0, n_demos=100, n_starts=int(n_starts), train_steps=int(train_steps), seconds=float(seconds),
                rate=SETTINGS["full"]["rate"], out=out, cache=data["path"], split="validation")
    jobs = [dict(base, model=m, percent=float(p), latent=c) for m in models for c in per_model[m]
            for p in (percentages if m != "prior" else percentages[-1:])]
    t0 = time.perf_counter()
    done = run_jobs(run_job, jobs, backend=backend, workers=workers)
    success: Dict[str, List[List[float]]] = {m: [[] for _ in per_model[m]] for m in models}
    for job, res in zip(jobs, done):
        ok = float(np.mean([r["success"] for r in res["records"]]))
        success[job["model"]][per_model[job["model"]].index(job["latent"])].append(ok)
    choice, rows = {}, []
    for m in models:
        means = [float(np.mean(v)) for v in success[m]]
        best = max(range(len(means)), key=lambda i: (round(means[i], 9), -i))   # ties: the earlier one
        choice[m] = per_model[m][best]
        for i, c in enumerate(per_model[m]):
            rows.append({"model": m, "latent": {k: list(v) if isinstance(v, tuple) else v for k, v in c.items()},
                         "index": i, "success": success[m][i], "mean": means[i], "chosen": i == best})
    wall = time.perf_counter() - t0

    def label(c):
        r = c.get("latent_rates", (1.0, 1.0, 1.0))
        return (f"rates (1, {r[1]:g}, {r[2]:g})" + (", speed limit" if "latent_speed" in c else "")
                + (f", {c['flow']} flow" if "flow" in c else ""))

    lines = [f"# SE(2) peg: latent dynamics chosen on {n_starts} validation starts (seed {VALIDATION_SEED})\n",
             "| model | latent dynamics | " + " | ".join(f"{p:g} %" for p in percentages) + " | mean |",
             "|---|---|" + "---|" * (len(percentages) + 1)]
    for r in rows:   # the prior has no data: its one value stands for every column
        vals = r["success"] if len(r["success"]) == len(percentages) else r["success"] * len(percentages)
        cells = [f"{100 * v:.0f} %" for v in vals]
        mark = "**" if r["chosen"] else ""
        lines.append(f"| {r['model']} | {mark}{label(per_model[r['model']][r['index']])}{mark} | " + " | ".join(cells)
                     + f" | {100 * r['mean']:.1f} % |")
    lines.append(f"\n{len(jobs)} jobs, {wall:.0f} s wall; {train_steps} training steps, {seconds:g} s per start.")
    text = "\n".join(lines) + "\n"
    result = {"choice": {m: {k: list(v) if isinstance(v, tuple) else v for k, v in c.items()}
                         for m, c in choice.items()},
              "table": rows, "n_starts": int(n_starts), "validation_seed": VALIDATION_SEED,
              "percentages": list(percentages), "train_steps": int(train_steps), "wall_seconds": wall}
    write_json(os.path.join(out, "tuning.json"), result)
    write_text(os.path.join(out, "tuning.md"), text)
    print(text)
    return result
