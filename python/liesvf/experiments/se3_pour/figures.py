"""The PNG plots of a run: tool paths, error curves and success rates per model and start set."""
from __future__ import annotations

import os
from typing import List

import numpy as np

from ...demo import SUCCESS_POSITION, SUCCESS_ROTATION
from ..pouring_task import pouring_task
from .starts import START_SETS


def plot(results: dict, out: str) -> List[str]:
    """``paths.png``, ``errors.png`` and ``success.png`` in ``out`` from a run's results (its jobs with their
    paths, seed 0); returns the files."""
    from ...plots import pyplot

    plt = pyplot()

    task = pouring_task()
    paths = [p for j in results["jobs"] if j["info"]["seed"] == 0 for p in
             ({**q, "model": j["info"]["model"]} for q in j["paths"])]
    models = list(dict.fromkeys(p["model"] for p in paths))
    files = []
    os.makedirs(out, exist_ok=True)

    # tool paths: one panel per model, close / far / random starts (seed 0), demonstrations in grey
    colors = {"close": "tab:blue", "far": "tab:orange", "random": "tab:green", "push": "tab:purple",
              "target_change": "tab:brown"}
    fig = plt.figure(figsize=(5 * len(models), 5))
    for k, model in enumerate(models):
        ax = fig.add_subplot(1, len(models), k + 1, projection="3d")
        for i, traj in enumerate(task.demos.trajectories):
            ax.plot(*traj[:, :3, 3].T, color="0.8", lw=0.5)
        for name in ("close", "far", "random"):
            for i, p in enumerate(x for x in paths if x["model"] == model and x["set"] == name):
                ax.plot(*np.asarray(p["pose"])[:, :3].T, color=colors[name], lw=0.9, label=name if i == 0 else None)
        ax.scatter(*task.target[:3, 3], marker="*", s=150, color="k")
        ax.set_title(f"{model}: tool paths")
        ax.legend(fontsize=7)
    fig.tight_layout()
    files.append(os.path.join(out, "paths.png"))
    fig.savefig(files[-1], dpi=100)
    plt.close(fig)

    # error curves: models x start sets
    fig, axes = plt.subplots(len(models), len(START_SETS), figsize=(3.2 * len(START_SETS), 2.6 * len(models)),
                             squeeze=False, sharex=True, sharey=True)
    for a, model in enumerate(models):
        for b, name in enumerate(START_SETS):
            ax = axes[a, b]
            for p in (x for x in paths if x["model"] == model and x["set"] == name):
                ax.semilogy(p["t"], np.maximum(p["position_error"], 1e-6), color="tab:blue", lw=0.6)
                ax.semilogy(p["t"], np.maximum(p["rotation_error"], 1e-6), color="tab:red", lw=0.6)
            ax.axhline(SUCCESS_POSITION, color="tab:blue", ls=":", lw=0.8)
            ax.axhline(SUCCESS_ROTATION, color="tab:red", ls=":", lw=0.8)
            ax.set_title(f"{model} / {name}", fontsize=8)
            if b == 0:
                ax.set_ylabel("error: m (blue), rad (red)", fontsize=7)
            if a == len(models) - 1:
                ax.set_xlabel("t [s]")
    fig.tight_layout()
    files.append(os.path.join(out, "errors.png"))
    fig.savefig(files[-1], dpi=100)
    plt.close(fig)

    # success rates
    fig, ax = plt.subplots(figsize=(8, 3.5))
    width = 0.8 / max(1, len(models))
    for k, model in enumerate(models):
        rows = [next((r for r in results["summary"] if r["model"] == model and r["set"] == s), None)
                for s in START_SETS]
        ax.bar(np.arange(len(START_SETS)) + k * width, [r["success_rate"] if r else 0 for r in rows], width,
               yerr=[r["success_rate_std"] if r else 0 for r in rows], label=model)
    ax.set_xticks(np.arange(len(START_SETS)) + 0.4 - width / 2, START_SETS)
    ax.set_ylabel("success rate")
    ax.set_ylim(0, 1.05)
    ax.legend(fontsize=8)
    fig.tight_layout()
    files.append(os.path.join(out, "success.png"))
    fig.savefig(files[-1], dpi=100)
    plt.close(fig)
    return files
