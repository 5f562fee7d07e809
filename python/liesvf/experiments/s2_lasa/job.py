"""One training job (shape x model x seed): train, measure, save the model and a record that a rerun can reuse."""
from __future__ import annotations

import json
import math
import os
import time
from typing import Any, Dict, Optional

import numpy as np
import torch

from .. import common
from .data import TARGET, demonstrations, sphere_demos
from .evaluation import chart, curve_area, exported, geodesic, random_starts, reproduce, stability_audit
from .models import init_dtype, make_model


def run_job(shape: str, model: str, seed: int, settings: Dict[str, Any], out: Optional[str] = None,
            plot: bool = False) -> Dict[str, Any]:
    """Train one model on one shape with one seed and measure it. Returns the run's metrics (JSON scalars) and,
    with ``plot``, arrays for the figures under ``"plot"``. The numbers do not depend on the caller's torch
    default dtype (the job runs under :func:`init_dtype`)."""
    with init_dtype():
        return _run_job(shape, model, seed, settings, out, plot)


def _run_job(shape, model, seed, settings, out, plot):
    from ...train import fit

    t0 = time.perf_counter()
    trajs, dts, scale = sphere_demos(shape, settings["theta_max"])
    demos = demonstrations(trajs, dts)
    m = make_model(model, settings, seed)
    n_params = sum(p.numel() for p in m.parameters())
    spline = model == "ours" and settings.get("flow", "euler") == "spline"
    lr = settings["spline_lr"] if spline else settings["lr"]
    res = fit(m, demos, steps=settings["iterations"], batch_size=settings["batch_size"], lr=lr,
              val_trajectories=[], seed=seed, progress=False)
    m.eval()
    integrated = exported(m) or m      # ours: its exported C++ field; the baselines: torch

    repro = reproduce(integrated, trajs, dts)
    sq = [geodesic(r, t) ** 2 for r, t in zip(repro, trajs)]
    mse = float(np.mean([s.mean() for s in sq]))
    area = float(np.mean([curve_area(chart(t), chart(r)) for r, t in zip(repro, trajs)]))
    repro_final = float(np.mean([geodesic(r[-1], np.asarray(TARGET)) for r in repro]))

    x0 = random_starts(settings["starts"], seed)
    reach, dist, paths = stability_audit(integrated, x0, settings["audit_dt"], settings["horizon"], settings["tol"],
                                         paths=_plot_rollouts(settings) if plot else None)
    failed = ~np.isfinite(reach)
    stuck = failed & (dist > math.pi - 0.1)

    result = {"shape": shape, "model": model, "seed": int(seed), "mse": mse, "area": area,
              "unstable_pct": 100.0 * float(failed.mean()), "stuck_antipode_pct": 100.0 * float(stuck.mean()),
              "median_reach_seconds": float(np.median(reach[np.isfinite(reach)])) if np.isfinite(reach).any()
              else float("nan"),
              "repro_final_distance": repro_final, "train_seconds": res.seconds,
              "final_train_mse": float(np.mean(res.train_mse[-20:])), "kappa": float(m.kappa.detach()),
              "parameters": int(n_params), "planar_scale": scale, "job_seconds": 0.0}
    if out:
        os.makedirs(os.path.join(out, "models"), exist_ok=True)
        base = os.path.join(out, "models", f"{shape}-{model}-s{seed}")
        if model in ("ours", "euler_flow"):
            m.export(base + ".safetensors")
        else:
            from ... import baselines
            baselines.save(m, base + ".pt")
    result["job_seconds"] = time.perf_counter() - t0
    if out:
        common.write_json(_record_path(out, shape, model, seed),
                          {"settings": settings, "code": code_fingerprint(), "result": result})
    if plot:
        result["plot"] = _plot_data(m, trajs, repro, x0, failed, paths)
    return result


def _record_path(out: str, shape: str, model: str, seed: int) -> str:
    return os.path.join(out, "runs", f"{shape}-{model}-s{seed}.json")


def code_fingerprint() -> str:
    """A hash of the sources that determine a job's numbers (a finished job is reused only if it matches): this
    package's, ``liesvf.baselines``, ``liesvf.train`` and the ``field``, ``data`` and ``lie`` packages."""
    import glob
    import hashlib

    from ... import baselines, train

    here = os.path.dirname(os.path.abspath(__file__))
    package = os.path.dirname(os.path.dirname(here))
    own = sorted(glob.glob(os.path.join(here, "*.py")))
    layers = [p for sub in ("field", "data", "lie")
              for p in sorted(glob.glob(os.path.join(package, sub, "**", "*.py"), recursive=True))]
    h = hashlib.sha256()
    for path in own + [baselines.__file__, train.__file__] + layers:
        with open(path, "rb") as f:
            h.update(f.read())
    return h.hexdigest()[:16]


def reusable(out: str, job: Dict[str, Any], fingerprint: str) -> Optional[Dict[str, Any]]:
    """The result recorded for ``job`` in ``out/runs`` if its settings and code fingerprint match, else None."""
    path = _record_path(out, job["shape"], job["model"], job["seed"])
    try:
        with open(path) as f:
            rec = json.load(f)
    except (OSError, ValueError):
        return None
    if rec.get("code") != fingerprint or rec.get("settings") != common.jsonable(job["settings"]):
        return None
    return rec.get("result")


def _plot_rollouts(settings, rollouts: int = 40):
    """(starts, steps, every) of the figures' rollouts: the first 40 audit starts over min(horizon, 30) s."""
    steps = int(round(min(settings["horizon"], 30.0) / settings["audit_dt"]))
    return rollouts, steps, max(1, steps // 300)


def _plot_data(model, trajs, repro, x0, failed, paths, grid: int = 41):
    lim = math.pi
    g = np.linspace(-lim, lim, grid)
    zx, zy = np.meshgrid(g, g)
    z = np.stack([zx.ravel(), zy.ravel()], -1)
    inside = np.linalg.norm(z, axis=1) < lim * 0.999
    with torch.no_grad():
        zd = model.chart_velocity(torch.as_tensor(z[inside], dtype=model.dtype)).numpy()
    vel = np.full_like(z, np.nan)
    vel[inside] = zd
    return {"grid": g, "chart_velocity": vel.reshape(grid, grid, 2), "demos": [t[::5] for t in trajs],
            "repro": [r[::5] for r in repro], "failed_starts": x0[failed], "rollouts": paths,
            "rollout_failed": failed[:paths.shape[1]]}
