"""Moving a pose along a velocity (exact motion per group) and integrating a VectorField: :func:`move`,
:func:`rollout` (numpy)."""
from __future__ import annotations

from typing import Optional

import numpy as np

from ..lie import SO2, SO3
from .evaluator import VectorField

__all__ = ["move", "rollout"]


def move(group: str, x, v, dt: float) -> np.ndarray:
    """The pose reached from ``x`` after ``dt`` along the constant public velocity ``v`` (exact motion).

    SO2/SE2 rotate by ``theta_dot dt``, SO3/SE3 by ``Exp(omega dt)`` on the left (world-frame omega), SE
    positions move by ``p_dot dt``, S2 follows the great circle through ``x`` with initial velocity ``v``.
    Shapes: ``x (*, *pose_shape)`` poses of the group, ``v (*, m)`` their velocities; returns new poses.
    """
    x = np.array(x, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    if group == "SO2":
        return SO2.exp(v[..., 0] * dt) @ x
    if group == "SO3":
        return SO3.exp(v * dt) @ x
    if group == "SE2":
        x[..., :2, :2] = SO2.exp(v[..., 2] * dt) @ x[..., :2, :2]
        x[..., :2, 2] += v[..., :2] * dt
        return x
    if group == "SE3":
        x[..., :3, :3] = SO3.exp(v[..., 3:] * dt) @ x[..., :3, :3]
        x[..., :3, 3] += v[..., :3] * dt
        return x
    if group == "S2":
        s = np.linalg.norm(v, axis=-1, keepdims=True)
        still = s == 0.0
        s_safe = np.where(still, 1.0, s)
        y = np.cos(s_safe * dt) * x + np.sin(s_safe * dt) * (v / s_safe)
        return np.where(still, x, y / np.linalg.norm(y, axis=-1, keepdims=True))
    raise ValueError(f"unknown group {group!r}")


def rollout(field: VectorField, x0, dt: float, steps: int, target: Optional[np.ndarray] = None) -> np.ndarray:
    """Integrate the field from ``x0 (*, *pose_shape)`` (one start, or a batch evaluated together) with ``steps``
    explicit steps of length ``dt``: a VectorField by its C++ rollout (``VectorField.rollout``), any other
    field (a callable ``field(x, target=...)`` with a ``group``) by :func:`move` per step here.

    Returns the poses ``[steps + 1, *, *pose_shape]``, ``x0`` first.
    """
    if not (dt > 0) or int(steps) < 0:
        raise ValueError("rollout: dt must be > 0 and steps >= 0")
    if isinstance(field, VectorField):
        return field.rollout(np.asarray(x0, dtype=np.float64), dt, int(steps), keep_every=1, target=target)["path"]
    xs = [np.array(x0, dtype=np.float64)]
    for _ in range(int(steps)):
        v = field(xs[-1], target=target)
        xs.append(move(field.group, xs[-1], v, dt))
    return np.stack(xs)
