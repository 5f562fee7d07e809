"""The entry point: the settings, every model x seed run, and results.json, results.md and the plots written."""
from __future__ import annotations

import os
import time
from typing import List, Optional, Sequence

from ...demo import SUCCESS_POSITION, SUCCESS_ROTATION
from ..common import check_run_arguments, environment, write_json, write_text
from ..executor import run_jobs
from ..pouring_task import PAPER_HOME_POSTURE
from .closed_loop import CONTROLLER
from .figures import plot
from .job import run_job
from .models import EXTRA_MODELS, MODELS
from .report import results_text, summarize_records

SETTINGS = {
    # rate: the controller period is 1 / rate, for every model; seconds: simulated time per start.
    # rollout_rate: explicit Euler steps per second of the task-space rollout of the field alone.
    # audit_starts: the stability audit of the exported field (liesvf check: random starts on the whole group,
    # 20 s of explicit Euler at 20 Hz).
    "full": {"train_steps": 1500, "n_random": 200, "seconds": 20.0, "rate": 200.0, "rollout_rate": 50.0,
             "audit_starts": 10000},
    "quick": {"train_steps": 250, "n_random": 40, "seconds": 12.0, "rate": 200.0, "rollout_rate": 50.0,
              "audit_starts": 300},
}


def run(out: str, quick: bool = False, shapes: Optional[List[str]] = None, seeds: int = 1,
        backend: str = "local", models: Sequence[str] = MODELS, settings: Optional[dict] = None) -> dict:
    """The experiment entry point (liesvf.experiments): train + evaluate every model x seed, write the outputs."""
    check_run_arguments("se3-pour", shapes, seeds, models, MODELS + EXTRA_MODELS)
    cfg = dict(SETTINGS["quick" if quick else "full"], **(settings or {}))
    os.makedirs(out, exist_ok=True)
    t0 = time.perf_counter()
    jobs = [dict(model=m, seed=s, out=out, **cfg) for s in range(int(seeds)) for m in models]
    done = run_jobs(run_job, jobs, backend=backend)
    wall = time.perf_counter() - t0
    records = [r for j in done for r in j["records"]]
    summary = summarize_records(records, models, int(seeds))
    results = {"experiment": "se3-pour", "quick": bool(quick), "seeds": int(seeds), "settings": cfg,
               "controller": {"home": PAPER_HOME_POSTURE.tolist(), "nullspace_gain": CONTROLLER["nullspace_gain"]},
               "success_position": SUCCESS_POSITION, "success_rotation": SUCCESS_ROTATION,
               "wall_seconds": wall, "environment": environment(), "jobs": done, "summary": summary,
               "records": records}
    files = plot(results, out)
    text = results_text(done, summary, quick, seeds, cfg, wall, files)
    results["jobs"] = [{"info": j["info"]} for j in done]   # paths only go into the plots
    write_json(os.path.join(out, "results.json"), results)
    write_text(os.path.join(out, "results.md"), text)
    print(text)
    return results
