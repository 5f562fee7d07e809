"""Measuring a field: the stability audit from random starts and the reproduction of demonstrations.

**Audit.** Stability audit of a field: integrate it on the group from random starts and measure who reaches the target.

Convergence is judged by the distance to the target *on the group* (not by the field's own latent, which a
broken flow could send to zero away from the target). :func:`avoidance_audit` does the same for a field composed
with obstacle avoidance (``liesvf.ModulatedField``): collisions, arrivals, saddles and slowdown.

**Reproduction.** How well a field reproduces demonstrations: roll it out from each demonstration's first pose and compare.

Metrics (per demonstration, then averaged): ``path`` = mean over the demonstration's samples of the distance to
the nearest point of the rollout (positions: metres for SE(n); geodesic radians for the rotation groups and S2);
``position`` / ``rotation`` = mean error at equal times (metres / radians). The rollout uses explicit steps of the
demonstration's own ``dt`` (:func:`integrate_step`, no sub-steps), for as many samples as it has.

The *straight-line prior* is the field with no learned flow: the chart error at the target decays as
``z(t) = z(0) exp(-kappa t)`` (docs/conventions.md), a straight line in the chart.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from . import lie
from .groups import check_group

VelocityFn = Callable[[np.ndarray], np.ndarray]


def default_audit_seconds(kappa: float, tol: float, latent_speed: float = math.inf,
                          extent: float = math.pi) -> float:
    """The latent decays as exp(-kappa t) from at most ~``extent`` (the chart's size): ln(extent / tol) / kappa is
    when it is within ``tol``; three times that leaves room for the flow's stretch near the target (slow S2 fields,
    kappa ~0.45, need ~30 s). A latent speed limit v adds the time to cover the extent at that speed (3 extent / v)."""
    travel = 3.0 * extent / latent_speed if math.isfinite(latent_speed) else 0.0
    return max(20.0, 3.0 * math.log(max(extent, math.pi) / tol) / kappa + travel)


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
                f"({self.failures} failed, {self.non_finite} non-finite) within {self.seconds_simulated:g} s at a "
                f"fixed step dt = {self.dt:g} s; worst error where they stopped {self.worst_position_error:.2e} m, "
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
          velocity: Optional[Callable[[np.ndarray], np.ndarray]] = None, threads: int = 0) -> AuditResult:
    """Integrate ``field`` (a liesvf.VectorField) from random starts by explicit steps of exactly ``dt`` (no
    sub-steps: what a controller at that rate does) for ``seconds``, and count those that do not come within
    ``tol`` (metres and radians) of the target. A start stops where it first comes within ``tol``; one whose
    velocity becomes non-finite is frozen there and counted as a failure.

    The field's own C++ rollout (``field.rollout``, on ``threads`` threads, 0: all cores) integrates; with
    ``velocity`` (a function of the poses ``[B, *shape]``), this module steps it in numpy instead
    (:func:`integrate_step`, the same steps and the same stop)."""
    group = field.group
    target = np.asarray(field.target)
    x = random_poses(group, starts, target, field_bounds(field), seed) if x0 is None else np.array(x0)
    steps = int(round(seconds / dt))
    if velocity is None:
        r = field.rollout(x, dt, steps, tol=tol, threads=threads)
        x, bad, max_speed = r["final"], r["non_finite"], float(r["max_speed"].max(initial=0.0))
    else:
        x, bad, max_speed = _numpy_audit(group, velocity, x, target, dt, steps, tol)
    pos, rot = distance_to_target(group, x, target)
    ok = (pos < tol) & (rot < tol) & ~bad
    lat = np.linalg.norm(field.latent(x), axis=-1) if hasattr(field, "latent") else np.zeros(len(x))
    return AuditResult(int(len(x)), int((~ok).sum()), float(pos.max()), float(rot.max()),
                       float(lat.max()), steps * dt, dt=float(dt), max_speed=max_speed, non_finite=int(bad.sum()))


@dataclass
class AvoidanceAudit:
    """:func:`avoidance_audit`'s counts: every start outside the obstacles, run with and without the obstacles."""
    starts: int                 # starts run (outside every obstacle's margin)
    left_out: int               # random starts that already lay within an obstacle's margin (not run)
    collisions: int             # paths that came within an obstacle's margin (min clearance < 0)
    reached: int                # came within tol of the target
    saddles: int                # stopped elsewhere: speed < SADDLE_SPEED where the path ended
    min_clearance: float        # the least clearance met on any path (m)
    reached_free: int           # the same starts without the obstacles: reached
    crossed_free: int           # of the first `sampled` starts, paths of the field alone that enter a margin
    sampled: int                # (their states every 10 steps: a brief crossing between two may be missed)
    worst_slowdown: float       # max over the starts that reached both ways of (time with) / (time without)
    median_slowdown: float
    seconds_simulated: float
    dt: float
    max_step: float             # the longest sub-step (0: plain steps of dt)

    def summary(self) -> str:
        return (f"{self.reached}/{self.starts} starts outside the obstacles reached the target within "
                f"{self.seconds_simulated:g} s (without the obstacles: {self.reached_free}; of the first "
                f"{self.sampled}, {self.crossed_free} of those paths went through an obstacle); {self.collisions} "
                f"entered an obstacle's margin (least clearance {self.min_clearance:.3g} m); {self.saddles} stopped "
                f"at a saddle; slowdown against the field alone: median {self.median_slowdown:.3g}x, worst "
                f"{self.worst_slowdown:.3g}x; {self.left_out} random starts inside the margins left out; dt = "
                f"{self.dt:g} s" + (f", sub-steps of at most {self.max_step:g}" if self.max_step > 0 else ""))


#: An avoidance audit's path that ends slower than this (m/s and rad/s) away from the target met a saddle.
SADDLE_SPEED = 1e-6


def avoidance_audit(modulated, starts: int = 10000, seconds: float = 20.0, dt: float = 0.01, tol: float = 1e-3,
                    seed: int = 0, x0: Optional[np.ndarray] = None, threads: int = 0,
                    max_step: Optional[float] = None) -> AvoidanceAudit:
    """Integrate a ``liesvf.ModulatedField`` from random starts (as :func:`audit` draws them; those within an
    obstacle's margin are left out and counted) and the same starts along its learned field alone, both in C++
    (``rollout``, steps of ``dt``, each start stopping where it first comes within ``tol``): collisions (the least
    clearance on a path < 0), arrivals, saddles (stopped elsewhere) and the slowdown of the arrival times.

    ``max_step`` (default: a quarter of the modulation's influence): a step of ``dt`` is split where the field is
    fast, so that no sub-step moves farther than that (docs/composition.md: a step shorter than half the influence
    cannot cross an obstacle's boundary); 0: plain steps of ``dt``."""
    field = modulated.field
    target = np.asarray(field.target)
    x = random_poses(field.group, starts, target, field_bounds(field), seed) if x0 is None else np.array(x0)
    outside = np.asarray(modulated.clearance(x)) > 0
    x = x[outside]
    steps = int(round(seconds / dt))
    h = modulated.influence / 4 if max_step is None else float(max_step)
    r = modulated.rollout(x, dt, steps, tol=tol, threads=threads, max_step=h)
    # the field alone: the first `sampled` starts keep their states every 10 steps (the crossings), the rest not;
    # each start is integrated on its own, so splitting the batch changes no number
    sampled = min(len(x), 2000)
    first = field.rollout(x[:sampled], dt, steps, tol=tol, threads=threads, max_step=h, keep_every=10)
    rest = field.rollout(x[sampled:], dt, steps, tol=tol, threads=threads, max_step=h)
    free_arrival = np.concatenate([first["arrival_time"], rest["arrival_time"]])
    reached = np.isfinite(r["arrival_time"])
    speed = np.linalg.norm(modulated.evaluate(r["final"], threads=threads), axis=-1) if len(x) else np.zeros(0)
    saddle = ~reached & ~r["non_finite"] & (speed < SADDLE_SPEED)
    crossed = 0
    if sampled:
        path = first["path"]
        clear = np.asarray(modulated.clearance(path.reshape((-1,) + x.shape[1:]))).reshape(path.shape[:2])
        crossed = int((clear < 0).any(0).sum())
    both = reached & np.isfinite(free_arrival) & (free_arrival > 0)
    ratio = r["arrival_time"][both] / free_arrival[both]
    return AvoidanceAudit(starts=int(len(x)), left_out=int((~outside).sum()),
                          collisions=int((r["min_clearance"] < 0).sum()), reached=int(reached.sum()),
                          saddles=int(saddle.sum()), min_clearance=float(r["min_clearance"].min(initial=np.inf)),
                          reached_free=int(np.isfinite(free_arrival).sum()), crossed_free=crossed,
                          sampled=sampled,
                          worst_slowdown=float(ratio.max(initial=1.0)),
                          median_slowdown=float(np.median(ratio)) if len(ratio) else 1.0,
                          seconds_simulated=steps * dt, dt=float(dt), max_step=h)


def _numpy_audit(group, velocity, x, target, dt, steps, tol):
    """:func:`audit`'s integration for a velocity function: (final poses, non-finite flags, largest speed)."""
    bad = np.zeros(len(x), dtype=bool)
    active = np.ones(len(x), dtype=bool)
    pos, rot = distance_to_target(group, x, target)
    active &= ~((pos < tol) & (rot < tol))
    max_speed = 0.0
    for _ in range(steps):
        idx = np.flatnonzero(active)
        if len(idx) == 0:
            break
        v = velocity(x[idx])
        finite = np.isfinite(v).all(-1)
        bad[idx[~finite]] = True
        active[idx[~finite]] = False
        idx, v = idx[finite], v[finite]
        if len(idx):
            max_speed = max(max_speed, float(np.linalg.norm(v, axis=-1).max()))
            x[idx] = integrate_step(group, x[idx], v, dt)
            pos, rot = distance_to_target(group, x[idx], target)
            active[idx[(pos < tol) & (rot < tol)]] = False
    return x, bad, max_speed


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
    import torch  # the chart is torch code; imported here so the audit (liesvf check) stays light

    from .field.chart import chart_exp, chart_log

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
    rollouts (model -> one ``[T, *shape]`` per trajectory). A model is a velocity function of poses
    ``[B, *shape]`` (stepped here, :func:`rollout`) or a ``liesvf.VectorField`` (its C++ rollout, towards its
    stored target)."""
    out: Dict[str, Reproduction] = {}
    paths: Dict[str, List[np.ndarray]] = {}
    for name, fn in models.items():
        if hasattr(fn, "rollout"):     # a VectorField: every demonstration in one C++ rollout, to the longest
            x0 = np.stack([np.asarray(t[0], dtype=np.float64) for t in trajectories])
            path = fn.rollout(x0, dt, max(len(t) for t in trajectories) - 1, keep_every=1)["path"]
            paths[name] = [path[:len(t), i] for i, t in enumerate(trajectories)]
        else:
            paths[name] = [rollout(group, fn, t[:1], dt, len(t) - 1)[:, 0] for t in trajectories]
        out[name] = _mean([compare(group, t, r) for t, r in zip(trajectories, paths[name])])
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
