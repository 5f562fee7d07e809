"""How well a field reproduces demonstrations: roll it out from each demonstration's first pose and compare.

Metrics (per demonstration, then averaged): ``path`` = mean over the demonstration's samples of the distance to
the nearest point of the rollout (positions: metres for SE(n); geodesic radians for the rotation groups and S2);
``position`` / ``rotation`` = mean error at equal times (metres / radians). The rollout uses explicit steps of the
demonstration's own ``dt`` (``liesvf.audit.integrate_step``, no sub-steps), for as many samples as it has.

The *straight-line prior* is the field with no learned flow: the chart error at the target decays as
``z(t) = z(0) exp(-kappa t)`` (docs/conventions.md), a straight line in the chart.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np
import torch

from .audit import distance_to_target, integrate_step
from .groups import check_group
from .field.chart import chart_exp, chart_log

VelocityFn = Callable[[np.ndarray], np.ndarray]


@dataclass
class Reproduction:
    path: float        # mean nearest-point distance (m for SE(n), rad otherwise)
    position: float    # mean equal-time position error (m; 0 for rotation-only groups)
    rotation: float    # mean equal-time rotation / geodesic error (rad)

    def __str__(self) -> str:
        return f"path {self.path:.4f}, equal-time {self.position:.4f} m / {self.rotation:.4f} rad"


def rollout(group: str, velocity: VelocityFn, x0: np.ndarray, dt: float, steps: int) -> np.ndarray:
    """Poses ``[steps + 1, B, *shape]`` from ``x0 [B, *shape]`` by explicit steps of ``dt``."""
    path = [np.array(x0, dtype=np.float64)]
    for _ in range(int(steps)):
        path.append(integrate_step(group, path[-1], velocity(path[-1]), dt))
    return np.stack(path)


def straight_line_prior(group: str, target: np.ndarray, x0: np.ndarray, kappa: float, times: np.ndarray):
    """Poses ``[T, B, *shape]``: ``chart^-1(chart(x0) exp(-kappa t))`` at the target."""
    group = check_group(group)
    H = torch.as_tensor(np.asarray(target, dtype=np.float64))
    z0 = chart_log(group, torch.as_tensor(np.asarray(x0, dtype=np.float64)), H)
    decay = torch.exp(-float(kappa) * torch.as_tensor(np.asarray(times, dtype=np.float64)))
    z = decay[:, None, None] * z0[None]
    return chart_exp(group, z.reshape(-1, z0.shape[-1]), H).reshape(len(times), *x0.shape).numpy()


def _positions(group: str, x: np.ndarray) -> np.ndarray:
    if group in ("SE2", "SE3"):
        n = 2 if group == "SE2" else 3
        return x[..., :n, n]
    return None


def compare(group: str, demo: np.ndarray, repro: np.ndarray) -> Reproduction:
    """Errors of one reproduction ``[T, *shape]`` against its demonstration ``[T, *shape]`` (same times)."""
    group = check_group(group)
    pos, rot = [], []
    for d, r in zip(demo, repro):
        p, q = distance_to_target(group, r[None], d)
        pos.append(float(p[0]))
        rot.append(float(q[0]))
    pd, pr = _positions(group, demo), _positions(group, repro)
    if pd is not None:
        near = np.linalg.norm(pd[:, None, :] - pr[None, :, :], axis=-1).min(axis=1)
    else:   # geodesic distance of every demo sample to every rollout sample
        near = np.array([min(distance_to_target(group, repro, d)[1]) for d in demo])
    return Reproduction(float(near.mean()), float(np.mean(pos)), float(np.mean(rot)))


def reproduce_demonstrations(group: str, models: Dict[str, VelocityFn], trajectories: Sequence[np.ndarray],
                             dt: float, prior_kappa: Optional[float] = None, target: Optional[np.ndarray] = None
                             ) -> Tuple[Dict[str, Reproduction], Dict[str, List[np.ndarray]]]:
    """Mean errors of each model (and, with ``prior_kappa`` and ``target``, of the straight-line prior, as
    ``"prior"``) over the ``trajectories``, each rolled out from its first pose for its own length; and the
    rollouts (model -> one ``[T, *shape]`` per trajectory)."""
    out: Dict[str, Reproduction] = {}
    paths: Dict[str, List[np.ndarray]] = {}
    for name, fn in models.items():
        reps = []
        paths[name] = []
        for traj in trajectories:
            r = rollout(group, fn, traj[:1], dt, len(traj) - 1)[:, 0]
            paths[name].append(r)
            reps.append(compare(group, traj, r))
        out[name] = _mean(reps)
    if prior_kappa is not None:
        reps = []
        paths["prior"] = []
        for traj in trajectories:
            r = straight_line_prior(group, target, traj[:1], prior_kappa, dt * np.arange(len(traj)))[:, 0]
            paths["prior"].append(r)
            reps.append(compare(group, traj, r))
        out["prior"] = _mean(reps)
    return out, paths


def _mean(reps: Sequence[Reproduction]) -> Reproduction:
    return Reproduction(float(np.mean([r.path for r in reps])), float(np.mean([r.position for r in reps])),
                        float(np.mean([r.rotation for r in reps])))
