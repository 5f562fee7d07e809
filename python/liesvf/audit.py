"""Stability audit of a field: integrate it on the group from random starts and measure who reaches the target.

Convergence is judged by the distance to the target *on the group* (not by the field's own latent, which a
broken flow could send to zero away from the target).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional, Sequence

import numpy as np

from . import lie
from .groups import check_group


def integrate_step(group: str, x: np.ndarray, v: np.ndarray, dt: float) -> np.ndarray:
    """One explicit step on the group with velocity v (public convention): ``x [B, *shape], v [B, m] -> x'``.

    SO2/SO3: R' = Exp(w dt) R (world frame); SE2/SE3: p' = p + p_dot dt, R' = Exp(w dt) R; S2: x' = exp_x(v dt).
    """
    group = check_group(group)
    if group == "S2":
        basis = lie.S2.tangent_basis(x)                          # [B, 3, 2]
        return lie.S2.exp(np.einsum("bij,bi->bj", basis, v) * dt, x)
    if group == "SO2":
        return lie.SO2.exp(v[:, 0] * dt) @ x
    if group == "SO3":
        return lie.SO3.exp(v * dt) @ x
    n = 2 if group == "SE2" else 3
    out = x.copy()
    out[:, :n, n] += v[:, :n] * dt
    rot = lie.SO2.exp(v[:, n] * dt) if n == 2 else lie.SO3.exp(v[:, n:] * dt)
    out[:, :n, :n] = rot @ x[:, :n, :n]
    return out


def distance_to_target(group: str, x: np.ndarray, target: np.ndarray):
    """(position error [B] in metres or 0, rotation/geodesic error [B] in radians)."""
    group = check_group(group)
    b = len(x)
    if group == "S2":
        return np.zeros(b), np.arccos(np.clip(x @ target, -1.0, 1.0))
    if group == "SO2":
        return np.zeros(b), np.abs(lie.SO2.log(target.T[None] @ x))
    if group == "SO3":
        return np.zeros(b), np.linalg.norm(lie.SO3.log(target.T[None] @ x), axis=-1)
    n = 2 if group == "SE2" else 3
    pos = np.linalg.norm(x[:, :n, n] - target[:n, n], axis=-1)
    rel = target[:n, :n].T[None] @ x[:, :n, :n]
    rot = np.abs(lie.SO2.log(rel)) if n == 2 else np.linalg.norm(lie.SO3.log(rel), axis=-1)
    return pos, rot


def random_poses(group: str, count: int, target: np.ndarray, bounds: Sequence[float] = (), seed: int = 0):
    """Random starts: uniform on the rotation part (Haar / uniform on S2), uniform in the box around the target."""
    group = check_group(group)
    rng = np.random.default_rng(seed)
    if group == "S2":
        v = rng.normal(size=(count, 3))
        return v / np.linalg.norm(v, axis=1, keepdims=True)
    if group in ("SO2", "SE2"):
        rot = lie.SO2.exp(rng.uniform(-np.pi, np.pi, size=count))
    else:
        q = rng.normal(size=(count, 4))
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        w, xq, yq, zq = q.T
        rot = np.stack([
            np.stack([1 - 2 * (yq**2 + zq**2), 2 * (xq * yq - zq * w), 2 * (xq * zq + yq * w)], -1),
            np.stack([2 * (xq * yq + zq * w), 1 - 2 * (xq**2 + zq**2), 2 * (yq * zq - xq * w)], -1),
            np.stack([2 * (xq * zq - yq * w), 2 * (yq * zq + xq * w), 1 - 2 * (xq**2 + yq**2)], -1)], -2)
    if group in ("SO2", "SO3"):
        return rot
    n = 2 if group == "SE2" else 3
    x = np.tile(np.eye(n + 1), (count, 1, 1))
    x[:, :n, :n] = rot
    local = rng.uniform(-1.0, 1.0, size=(count, n)) * np.asarray(bounds, dtype=float)
    x[:, :n, n] = target[:n, n] + local @ target[:n, :n].T
    return x


@dataclass
class AuditResult:
    starts: int
    failures: int
    worst_position_error: float
    worst_rotation_error: float
    worst_latent: float
    seconds_simulated: float
    dt: float = 0.0
    max_speed: float = 0.0       # the largest |velocity| met on any path at any step
    non_finite: int = 0          # starts whose velocity became NaN/inf (counted as failures)

    def summary(self) -> str:
        return (f"{self.starts - self.failures}/{self.starts} random starts reached the target "
                f"({self.failures} failed, {self.non_finite} non-finite) after {self.seconds_simulated:g} s at a "
                f"fixed step dt = {self.dt:g} s; worst final error {self.worst_position_error:.2e} m, "
                f"{self.worst_rotation_error:.2e} rad; worst |latent| {self.worst_latent:.2e}; largest speed "
                f"{self.max_speed:.3g}")


def field_bounds(field) -> np.ndarray:
    """The workspace box half-widths (metres, target frame) of an SE(n) field: the first n entries of its chart
    scale D = diag(bounds, pi, ...) (docs/conventions.md); empty for the other groups."""
    if field.group not in ("SE2", "SE3"):
        return np.zeros(0)
    n = 2 if field.group == "SE2" else 3
    return np.asarray(field.chart_scale, dtype=float)[:n]


def audit(field, starts: int = 10000, seconds: float = 20.0, dt: float = 0.01, tol: float = 1e-3,
          seed: int = 0, x0: Optional[np.ndarray] = None,
          velocity: Optional[Callable[[np.ndarray], np.ndarray]] = None) -> AuditResult:
    """Integrate ``field`` (a liesvf.VectorField) from random starts by explicit steps of exactly ``dt`` (no
    sub-steps: what a controller at that rate does) and count those that do not end within ``tol`` (metres and
    radians) of the target. A start whose velocity becomes non-finite is frozen there and counted as a failure."""
    group = field.group
    target = np.asarray(field.target)
    x = random_poses(group, starts, target, field_bounds(field), seed) if x0 is None else np.array(x0)
    velocity = velocity or field.evaluate
    steps = int(round(seconds / dt))
    bad = np.zeros(len(x), dtype=bool)
    max_speed = 0.0
    for _ in range(steps):
        v = velocity(x)
        finite = np.isfinite(v).all(-1)
        bad |= ~finite
        v = np.where(bad[:, None], 0.0, v)
        max_speed = max(max_speed, float(np.linalg.norm(v, axis=-1).max(initial=0.0)))
        x = integrate_step(group, x, v, dt)
    pos, rot = distance_to_target(group, x, target)
    ok = (pos < tol) & (rot < tol) & ~bad
    lat = np.linalg.norm(field.latent(x), axis=-1) if hasattr(field, "latent") else np.zeros(len(x))
    return AuditResult(int(len(x)), int((~ok).sum()), float(pos.max()), float(rot.max()),
                       float(lat.max()), steps * dt, dt=float(dt), max_speed=max_speed, non_finite=int(bad.sum()))
