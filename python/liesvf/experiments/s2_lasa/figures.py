"""The figures of a run: the chart at the target with streamlines, and the sphere with demos and rollouts."""
from __future__ import annotations

import os
from typing import Dict, List

import numpy as np

from .data import TARGET
from .evaluation import chart
from .models import MODEL_LABELS, MODELS

_COLORS = {"ours": "tab:blue", "affine": "tab:orange", "rff": "tab:green", "euler_flow": "tab:purple"}


def plot(out: str, plot_data: Dict[str, Dict[str, dict]]) -> List[str]:
    """``fields_<shape>.png`` and ``sphere_<shape>.png`` for each shape in ``plot_data``; returns the paths."""
    from ...plots import pyplot, draw_chart_disc, draw_sphere

    plt = pyplot()

    paths = []
    for shape, per_model in plot_data.items():
        names = [m for m in MODELS if m in per_model]
        fig, axes = plt.subplots(1, len(names), figsize=(5 * len(names), 5), squeeze=False)
        for ax, name in zip(axes[0], names):
            d = per_model[name]
            draw_chart_disc(ax, d["grid"], d["chart_velocity"])
            for demo in d["demos"]:
                c = chart(demo)
                ax.plot(c[:, 0], c[:, 1], color="k", lw=2.0, alpha=0.5)
            for rep in d["repro"]:
                c = chart(rep)
                ax.plot(c[:, 0], c[:, 1], color=_COLORS.get(name, "tab:red"), lw=1.2)
            if len(d["failed_starts"]):
                c = chart(d["failed_starts"])
                ax.plot(c[:, 0], c[:, 1], "rx", ms=3, alpha=0.6)
            ax.set_xlim(-3.3, 3.3)
            ax.set_ylim(-3.3, 3.3)
            ax.set_title(f"{MODEL_LABELS.get(name, name)}\n{len(d['failed_starts'])} failed starts (red x)",
                         fontsize=9)
            ax.set_xlabel("log at target, e1 (rad)")
        axes[0][0].set_ylabel("e2 (rad); circle = antipode")
        fig.suptitle(f"{shape} on S2: the chart at the target (azimuthal equidistant), streamlines of z_dot")
        fig.tight_layout()
        p = os.path.join(out, f"fields_{shape}.png")
        fig.savefig(p, dpi=90)
        plt.close(fig)
        paths.append(p)

        fig = plt.figure(figsize=(4.5 * len(names), 4.8))
        for i, name in enumerate(names):
            d = per_model[name]
            ax = fig.add_subplot(1, len(names), i + 1, projection="3d")
            draw_sphere(ax)
            for demo in d["demos"]:
                ax.plot(*demo.T, color="k", lw=2, alpha=0.5)
            for rep in d["repro"]:
                ax.plot(*rep.T, color=_COLORS.get(name, "tab:red"), lw=1.2)
            paths_ = d["rollouts"]
            for j in range(paths_.shape[1]):
                bad = bool(d["rollout_failed"][j])
                ax.plot(*paths_[:, j].T, color="tab:red" if bad else "tab:green", lw=0.6, alpha=0.7)
            ax.scatter(*np.asarray(TARGET), color="k", marker="*", s=60)
            ax.set_title(f"{MODEL_LABELS.get(name, name)}\nrollouts: green reach the target, red do not",
                         fontsize=9)
        fig.suptitle(f"{shape} on S2 (target: the star at the north pole)")
        fig.subplots_adjust(left=0.0, right=1.0, bottom=0.0, top=0.85, wspace=0.0)
        p = os.path.join(out, f"sphere_{shape}.png")
        fig.savefig(p, dpi=90)
        plt.close(fig)
        paths.append(p)
    return paths
