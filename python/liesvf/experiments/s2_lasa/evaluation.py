"""A trained model on the sphere: explicit Euler rollouts, reproductions of the demos, their errors, the audit."""
from __future__ import annotations

from typing import List, Optional, Sequence, Tuple

import numpy as np
import torch

from ... import lie
from .data import TARGET


def velocity(model, x: torch.Tensor) -> torch.Tensor:
    """The field at unit vectors ``x [B, 3]``; non-finite rows are replaced by 0."""
    with torch.no_grad():
        v = model(x)
    ok = torch.isfinite(v).all(-1, keepdim=True)
    return torch.where(ok, v, torch.zeros((), dtype=v.dtype))


def s2_step(x: torch.Tensor, v: torch.Tensor, dt) -> torch.Tensor:
    """``exp_x(v dt)`` for ambient tangent velocities ``v`` (projected onto the tangent plane first); ``dt`` a
    scalar or ``[B, 1]``."""
    w = v * dt
    w = w - (w * x).sum(-1, keepdim=True) * x
    n = torch.linalg.vector_norm(w, dim=-1, keepdim=True)
    sinc = torch.where(n > 1e-12, torch.sin(n) / torch.where(n > 1e-12, n, torch.ones_like(n)), torch.ones_like(n))
    y = torch.cos(n) * x + sinc * w
    return y / torch.linalg.vector_norm(y, dim=-1, keepdim=True)


#: Longest geodesic step (rad) of one Euler sub-step: a step of ``dt`` is split where the field is fast.
MAX_STEP = 0.05
#: At most this many sub-steps per step (speeds above MAX_SUBSTEPS * MAX_STEP / dt are slowed to that).
MAX_SUBSTEPS = 1000


def advance(model, x: torch.Tensor, dt) -> torch.Tensor:
    """Move ``x [B, 3]`` along the field for ``dt`` (a scalar or ``[B, 1]``) by explicit Euler sub-steps of at most
    :data:`MAX_STEP` rad each.

    Why: where an unbounded flow is badly conditioned the field can be hundreds of rad/s; one plain Euler step
    of 0.02 s then jumps (a step of exactly 2 pi maps a point to itself: a spurious fixed point of the
    discrete map). Sub-steps follow the continuous field instead; where the field is slow nothing changes.
    """
    remaining = torch.as_tensor(dt, dtype=x.dtype).expand(len(x), 1).clone()
    rows = torch.arange(len(x))
    eps = 1e-12 * float(remaining.abs().max()) if len(x) else 0.0
    x = x.clone()
    for _ in range(MAX_SUBSTEPS):
        xr = x[rows]
        v = velocity(model, xr)
        speed = torch.linalg.vector_norm(v, dim=-1, keepdim=True)
        h = torch.minimum(remaining[rows], MAX_STEP / torch.clamp(speed, min=1e-300))
        x[rows] = s2_step(xr, v, h)
        remaining[rows] -= h
        rows = rows[(remaining[rows] > eps).squeeze(-1)]
        if len(rows) == 0:
            break
    return x


def exported(model):
    """Our field (a ``StableVectorField``) as its exported C++ ``VectorField``; None for the baselines (torch
    only). The integration below then runs in C++ (``VectorField.rollout``, the same sub-steps), to rounding the
    torch one (tests/python/test_exp_s2_lasa.py)."""
    import os
    import tempfile

    from ...baselines import CouplingFlowField
    from ...field import VectorField

    if isinstance(model, CouplingFlowField) or not hasattr(model, "export"):
        return None
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "field.safetensors")
        model.export(path)
        return VectorField.load(path)


def _cpp_rollout(field, x0, dt, steps, **kw):
    """``field.rollout`` with :func:`advance`'s sub-steps, on one thread (the experiment runs jobs in parallel)."""
    return field.rollout(np.asarray(x0, dtype=np.float64), float(dt), int(steps), max_step=MAX_STEP,
                         max_substeps=MAX_SUBSTEPS, threads=1, **kw)


def rollout(model, x0: np.ndarray, dt, steps: int, keep_every: int = 0):
    """Integrate from ``x0 [B, 3]`` for ``steps`` steps of ``dt`` (a scalar or one per row ``[B]``) with
    :func:`advance`: (final ``[B, 3]``, path ``[S, B, 3]`` or None). ``keep_every = k > 0`` keeps every k-th state
    (and the start). ``model``: a torch model, or a ``VectorField`` (:func:`exported`), integrated in C++.
    """
    if hasattr(model, "rollout"):
        dts = np.broadcast_to(np.asarray(dt, dtype=np.float64), (len(x0),))
        runs = [_cpp_rollout(model, x0[i], dts[i], steps, keep_every=keep_every) for i in range(len(x0))]
        final = np.stack([r["final"] for r in runs])
        return final, (np.stack([r["path"] for r in runs], 1) if keep_every else None)
    x = torch.as_tensor(np.asarray(x0, dtype=np.float64), dtype=model.dtype)
    dt = np.asarray(dt, dtype=np.float64)
    dt = float(dt) if dt.ndim == 0 else torch.as_tensor(dt, dtype=model.dtype)[:, None]
    path = [x.numpy().copy()] if keep_every else None
    for k in range(steps):
        x = advance(model, x, dt)
        if keep_every and (k + 1) % keep_every == 0:
            path.append(x.numpy().copy())
    return x.numpy(), (np.stack(path) if keep_every else None)


def stability_audit(model, x0: np.ndarray, dt: float, horizon: float, tol: float,
                    target: Sequence[float] = TARGET, paths: Optional[Tuple[int, int, int]] = None):
    """Integrate from every start until it comes within ``tol`` of the target or ``horizon`` seconds pass:
    (the time it first got within ``tol``, inf if never ``[B]``; the distance where it stopped ``[B]``; the
    kept paths or None).

    A start that reached the target is no longer integrated (the metric is "reaches within the horizon").
    ``paths = (n, steps, every)``, ``steps <= horizon / dt``, keeps the first ``n`` starts' paths ``[S, n, 3]``:
    the start and every ``every``-th state of the first ``steps`` steps (a start that arrived stays where it
    arrived): the figures' rollouts, without integrating them a second time. ``model``: a torch model, or a
    ``VectorField`` (:func:`exported`), integrated in C++ (the kept paths by a second rollout of their starts).
    """
    if hasattr(model, "rollout"):
        steps = int(round(horizon / dt))
        r = _cpp_rollout(model, x0, dt, steps, tol=tol)
        kept = None
        if paths:
            n_kept, kept_steps, every = paths
            kept = _cpp_rollout(model, x0[:n_kept], dt, kept_steps, tol=tol, keep_every=every)["path"]
        return r["arrival_time"], geodesic(r["final"], np.asarray(target, dtype=np.float64)), kept
    x = torch.as_tensor(np.asarray(x0, dtype=np.float64), dtype=model.dtype).clone()
    t = np.asarray(target, dtype=np.float64)
    reach = np.full(len(x), np.inf)
    reach[geodesic(x.numpy(), t) < tol] = 0.0
    active = np.flatnonzero(~np.isfinite(reach))
    n_kept, kept_steps, every = paths or (0, 0, 1)
    kept = [x[:n_kept].numpy().copy()]
    for k in range(int(round(horizon / dt))):
        if len(active) == 0 and k >= kept_steps:
            break
        if len(active):
            xa = advance(model, x[active], dt)
            x[active] = xa
            done = geodesic(xa.numpy(), t) < tol
            reach[active[done]] = (k + 1) * dt
            active = active[~done]
        if k < kept_steps and (k + 1) % every == 0:
            kept.append(x[:n_kept].numpy().copy())
    return reach, geodesic(x.numpy(), t), (np.stack(kept) if paths else None)


def geodesic(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Angle between unit vectors (broadcast over leading dimensions)."""
    # atan2 form: accurate at small and at large angles (arccos is not near 0)
    cross = np.linalg.norm(np.cross(x, y), axis=-1)
    return np.arctan2(cross, (x * y).sum(-1))


def curve_area(a: np.ndarray, b: np.ndarray) -> float:
    """Area between two planar curves ``[N, 2]``, ``[M, 2]``: the outline a + reversed b made valid."""
    from shapely import make_valid
    from shapely.geometry import Polygon

    ring = np.concatenate([a, b[::-1]])
    if not np.all(np.isfinite(ring)):
        return float("nan")
    return float(make_valid(Polygon(ring)).area)


def reproduce(model, trajs: Sequence[np.ndarray], dts: Sequence[float]) -> List[np.ndarray]:
    """Each demo reproduced from its first sample with its own ``dt``, time-aligned with it: ``[T, 3]`` each."""
    lengths = {len(t) for t in trajs}
    if len(lengths) != 1:  # one batched rollout needs equal lengths (LASA: 1000 each); else one by one
        return [reproduce(model, [t], [dt])[0] for t, dt in zip(trajs, dts)]
    x0 = np.stack([t[0] for t in trajs])
    _, path = rollout(model, x0, np.asarray(dts), lengths.pop() - 1, keep_every=1)
    return [path[:, i] for i in range(len(trajs))]


def chart(x: np.ndarray, target: Sequence[float] = TARGET) -> np.ndarray:
    x = np.asarray(x, dtype=np.float64)
    return lie.S2.log(x, np.broadcast_to(np.asarray(target, dtype=np.float64), x.shape))


def random_starts(count: int, seed: int) -> np.ndarray:
    """Uniform on S2 (normalised Gaussians); the same for every model at a given seed."""
    rng = np.random.default_rng(10_000 + int(seed))
    v = rng.normal(size=(int(count), 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)
