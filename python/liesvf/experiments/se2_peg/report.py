"""The SE(2) peg report: the summary rows per model x data, the Markdown table and the plots."""
from __future__ import annotations

import os
from typing import List, Sequence

import numpy as np

from .evaluation import n_train
from .scene import BOXES, _goal_q, joint_points


def summarize_records(records: Sequence[dict], models: Sequence[str], percentages: Sequence[float],
                      seeds: int) -> List[dict]:
    """One row per model x data percentage: success / reached / collision rates (over starts and seeds) and the
    std of the success rate over seeds."""
    rows = []
    for model in models:
        for p in percentages:
            rs = [r for r in records if r["model"] == model and r["percent"] == p]
            if not rs:
                continue
            per_seed = [float(np.mean([r["success"] for r in rs if r["seed"] == s])) for s in range(seeds)]
            rows.append({"model": model, "percent": p, "runs": len(rs),
                         "successes": int(sum(r["success"] for r in rs)),
                         "success_rate": float(np.mean([r["success"] for r in rs])),
                         "success_rate_std": float(np.std(per_seed)), "success_rate_per_seed": per_seed,
                         "reached_rate": float(np.mean([r["reached"] for r in rs])),
                         "collision_rate": float(np.mean([r["collision"] for r in rs])),
                         "median_final_position_error": float(np.median([r["final_position_error"] for r in rs]))})
    return rows


def markdown(summary: Sequence[dict], percentages: Sequence[float], n_demos: int, seeds: int) -> str:
    """The results table: one row per model, one column per data percentage (success, reach, collision)."""
    from ..common import markdown_table

    header = ["model"] + [f"{p:g} % ({n_train(n_demos, p)})" for p in percentages]
    table = []
    for model in dict.fromkeys(r["model"] for r in summary):
        cells = [model]
        for p in percentages:
            r = next((r for r in summary if r["model"] == model and r["percent"] == p), None)
            if r is None:
                cells.append("-")
                continue
            cell = f"**{100 * r['success_rate']:.0f} %**"
            if seeds > 1:
                cell += f" ± {100 * r['success_rate_std']:.0f}"
            cell += f" (reach {100 * r['reached_rate']:.0f} %, coll. {100 * r['collision_rate']:.0f} %)"
            cells.append(cell)
        table.append(cells)
    return markdown_table(header, table)


def plot(results: dict, out: str) -> List[str]:
    """The PNG plots in ``out`` (success vs data; the tool paths over the scene); returns their paths."""
    from ...plots import pyplot

    plt = pyplot()
    from matplotlib.patches import Rectangle

    files = []
    os.makedirs(out, exist_ok=True)
    summary = results["summary"]
    models = list(dict.fromkeys(r["model"] for r in summary))
    fig, ax = plt.subplots(figsize=(6, 3.6))
    for model in models:
        rs = [r for r in summary if r["model"] == model]
        ax.errorbar([r["percent"] for r in rs], [r["success_rate"] for r in rs],
                    yerr=[r["success_rate_std"] for r in rs], marker="o", capsize=3, label=model)
    ax.set_xscale("log")
    ax.set_xlabel(f"training data [% of {results['settings']['n_demos']} demonstrations]")
    ax.set_ylabel("success rate")
    ax.set_ylim(-0.03, 1.03)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    files.append(os.path.join(out, "success_vs_data.png"))
    fig.savefig(files[-1], dpi=100)
    plt.close(fig)

    # tool paths (seed 0, all data) over the scene, one panel per model, with the arm at the goal
    top = max(r["percent"] for r in summary)
    jobs = [j for j in results["jobs_full"] if j["info"]["seed"] == 0 and j["info"]["percent"] == top]
    fig, axes = plt.subplots(1, len(jobs), figsize=(3.4 * len(jobs), 3.6), squeeze=False)
    demos = results.get("demo_paths", [])
    for ax, job in zip(axes[0], jobs):
        for b in BOXES:
            ax.add_patch(Rectangle((b[0], b[1]), b[2] - b[0], b[3] - b[1], color="tab:red", alpha=0.35, lw=0))
        for d in demos:
            ax.plot(*np.asarray(d).T, color="0.75", lw=0.5)
        recs = {r["index"]: r for r in results["records"] if r["model"] == job["info"]["model"]
                and r["seed"] == 0 and r["percent"] == top}
        for p in job["paths"]:
            ok = recs[p["index"]]["success"]
            ax.plot(*np.asarray(p["xy"]).T, color="tab:green" if ok else "tab:purple", lw=0.9)
            ax.plot(*np.asarray(p["xy"])[0], "o", color="k", ms=2)
        arm = joint_points(_goal_q())
        ax.plot(arm[:, 0], arm[:, 1], "-o", color="k", lw=1.5, ms=2)
        ax.set_xlim(-2.4, 2.1)
        ax.set_ylim(-2.4, 2.4)
        ax.set_aspect("equal")
        ax.set_title(f"{job['info']['model']} ({top:g} % data)", fontsize=9)
    fig.suptitle("tool paths (green: success, purple: failure), grey: demonstrations", fontsize=8)
    fig.tight_layout()
    files.append(os.path.join(out, "paths.png"))
    fig.savefig(files[-1], dpi=90)
    plt.close(fig)
    return files
