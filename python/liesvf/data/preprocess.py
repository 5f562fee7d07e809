"""From raw recordings to training demonstrations: written once for every source (CSV, ROS bags, arrays).

A :class:`Recording` is what a reader returns: time stamps ``[T]`` (s, strictly increasing) and poses
``[T, *pose_shape]`` on one group, plus the name of its source for error messages. :func:`to_demonstrations` turns
a list of them into :class:`~liesvf.data.Demonstrations` with :class:`Preprocessing`:

1. **positions scaled** by ``position_scale`` (e.g. 0.001 for millimetres; every group with a translation);
2. **resampled** to one fixed step ``dt`` for all recordings (default: the median sample step over them):
   positions linearly, rotations along the geodesic ``R_k Exp(s Log(R_k^T R_k+1))`` and S2 points along the great
   circle, so a quaternion's sign (``q`` and ``-q`` are one rotation) cannot matter;
3. **velocities**: the step velocities of docs/conventions.md (``step_velocity``: the constant twist taking sample
   ``k`` to ``k + 1`` in ``dt``; SE(3) ``[p_dot; omega_world]``) smoothed by a Savitzky-Golay filter
   (``scipy.signal.savgol_filter``, polynomial ``order``, window ``window`` seconds rounded to an odd number of
   samples, shorter for a short recording; ``window = 0`` keeps the raw step velocities). Sample ``k``'s velocity
   is that of the step ``k -> k + 1``, as in :meth:`Demonstrations.from_trajectories`;
4. **standstill trimmed** at both ends: a step stands still when its speed is below ``trim`` times the
   recording's peak speed (linear and angular speed each relative to its own peak; a step moves when either
   part does; a part whose peak is under ``STILL_LINEAR`` m/s / ``STILL_ANGULAR`` rad/s never moves);
5. optionally **split at pauses**: an interior standstill of at least ``split_pause`` seconds ends one
   demonstration and starts the next (one recording holding several demonstrations, e.g. a bag).

A recording that is too short, not finite, whose time does not increase, or that never moves raises
:class:`DataError` naming the source.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import List, Optional, Sequence

import numpy as np

from .. import lie
from ..groups import POSE_SHAPE, POSITION_DIM, check_group
from .demonstrations import Demonstrations, step_velocity


class DataError(ValueError):
    """A demonstration file or recording that cannot be used; the message names the source and the problem."""


@dataclass
class Recording:
    """One recorded motion: ``time [T]`` in seconds (strictly increasing) and ``poses [T, *pose_shape]``."""

    source: str
    group: str
    time: np.ndarray
    poses: np.ndarray

    def __post_init__(self):
        self.group = check_group(self.group)
        self.time = np.asarray(self.time, dtype=np.float64)
        self.poses = np.asarray(self.poses, dtype=np.float64)
        shape = POSE_SHAPE[self.group]
        if self.time.ndim != 1 or self.poses.shape != (len(self.time),) + shape:
            raise DataError(f"{self.source}: expected time [T] and {self.group} poses [T, "
                            f"{', '.join(map(str, shape))}], got {list(self.time.shape)} and {list(self.poses.shape)}")
        check_time(self.time, self.source)
        if not np.all(np.isfinite(self.poses)):
            row = int(np.argmax(~np.isfinite(self.poses.reshape(len(self.poses), -1)).any(axis=1)))
            raise DataError(f"{self.source}: sample {row} has a NaN or infinite pose")


@dataclass(frozen=True)
class Preprocessing:
    """The preprocessing of :func:`to_demonstrations` (module docstring); every field is in SI units."""

    dt: Optional[float] = None
    window: float = 0.1
    order: int = 2
    trim: float = 0.02
    split_pause: Optional[float] = None
    position_scale: float = 1.0

    def __post_init__(self):
        if self.dt is not None and not (math.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"resampling dt must be positive, got {self.dt}")
        if not (math.isfinite(self.window) and self.window >= 0):
            raise ValueError(f"filter window must be >= 0 seconds, got {self.window}")
        if not (isinstance(self.order, int) and 0 <= self.order <= 5):
            raise ValueError(f"filter order must be an integer in [0, 5], got {self.order}")
        if not (0 <= self.trim < 1):
            raise ValueError(f"trim must be a fraction of the peak speed in [0, 1), got {self.trim}")
        if self.split_pause is not None and not (math.isfinite(self.split_pause) and self.split_pause > 0):
            raise ValueError(f"split_pause must be positive seconds, got {self.split_pause}")
        if not (math.isfinite(self.position_scale) and self.position_scale > 0):
            raise ValueError(f"position_scale must be positive, got {self.position_scale}")


def check_time(t: np.ndarray, source: str) -> None:
    """Raise :class:`DataError` unless ``t`` has >= 3 finite, strictly increasing stamps."""
    if len(t) < 3:
        raise DataError(f"{source}: {len(t)} sample(s); a demonstration needs at least 3")
    if not np.all(np.isfinite(t)):
        raise DataError(f"{source}: time stamp {int(np.argmax(~np.isfinite(t)))} is NaN or infinite")
    back = np.flatnonzero(np.diff(t) <= 0)
    if len(back):
        k = int(back[0])
        raise DataError(f"{source}: time does not increase at sample {k + 1} ({t[k]:.9g} s, then {t[k + 1]:.9g} s)")


def has_translation(group: str) -> bool:
    return POSITION_DIM[group] > 0


def _rotation_dim(group: str) -> int:
    """Rows of the rotation block: the position dimension for SE(n), the matrix size for SO(n)."""
    return POSITION_DIM[group] or POSE_SHAPE[group][0]


def scale_positions(group: str, poses: np.ndarray, scale: float) -> np.ndarray:
    if scale == 1.0 or not has_translation(group):
        return poses
    n = _rotation_dim(group)
    out = poses.copy()
    out[:, :n, n] *= scale
    return out


def interpolate(group: str, t: np.ndarray, poses: np.ndarray, t_new: np.ndarray) -> np.ndarray:
    """Poses at the times ``t_new`` (inside ``[t[0], t[-1]]``): positions linear, rotations / S2 geodesic."""
    k = np.clip(np.searchsorted(t, t_new, side="right") - 1, 0, len(t) - 2)
    s = (t_new - t[k]) / (t[k + 1] - t[k])
    a, b = poses[k], poses[k + 1]
    if group == "S2":
        return lie.S2.exp(s[:, None] * lie.S2.log(b, a), a)
    n = _rotation_dim(group)
    out = np.array(a)
    ra, rb = (a, b) if not has_translation(group) else (a[:, :n, :n], b[:, :n, :n])
    rel = np.swapaxes(ra, -1, -2) @ rb
    if n == 2:
        step = lie.SO2.exp(s * lie.SO2.log(rel))
    else:
        step = lie.SO3.exp(s[:, None] * lie.SO3.log(rel))
    rot = ra @ step
    if has_translation(group):
        out[:, :n, :n] = rot
        out[:, :n, n] = a[:, :n, n] + s[:, None] * (b[:, :n, n] - a[:, :n, n])
    else:
        out = rot
    return out


def resample(rec: Recording, dt: float) -> np.ndarray:
    """``rec``'s poses every ``dt`` seconds from its first stamp (the last sample at or before its end)."""
    count = int(math.floor((rec.time[-1] - rec.time[0]) / dt + 1e-9)) + 1
    return interpolate(rec.group, rec.time, rec.poses, rec.time[0] + dt * np.arange(count))


def smooth(v: np.ndarray, dt: float, window: float, order: int) -> np.ndarray:
    """Savitzky-Golay smoothing of ``v [N, m]`` along time (window in seconds -> odd samples, > order)."""
    samples = int(round(window / dt)) | 1
    samples = min(samples, len(v) if len(v) % 2 else len(v) - 1)
    if window == 0 or samples <= order:
        return v
    from scipy.signal import savgol_filter

    return savgol_filter(v, samples, order, axis=0, mode="interp")


#: Below these peak speeds a part of the motion (linear m/s, angular rad/s) counts as standing still throughout:
#: sensor noise on a demo that never turns must not decide where its motion starts.
STILL_LINEAR, STILL_ANGULAR = 1e-3, 1e-2


def moving(group: str, v: np.ndarray, fraction: float) -> np.ndarray:
    """Which steps of the velocities ``v [N, m]`` move: a part's speed (linear, angular) above ``fraction`` of
    that part's peak, for the parts whose peak is above the ``STILL_*`` floor."""
    n_lin = POSITION_DIM[group]
    parts = [(v[:, :n_lin], STILL_LINEAR)] if n_lin else []
    parts.append((v[:, n_lin:], STILL_ANGULAR))
    out = np.zeros(len(v), dtype=bool)
    for p, floor in parts:
        speed = np.linalg.norm(p, axis=1)
        peak = speed.max()
        if peak > floor:
            out |= speed > fraction * peak
    return out


def segments(is_moving: np.ndarray, dt: float, split_pause: Optional[float]) -> List[tuple]:
    """Step ranges ``[a, b)`` from the first to the last moving step, cut at interior pauses >= split_pause."""
    idx = np.flatnonzero(is_moving)
    if len(idx) == 0:
        return []
    if split_pause is None:
        return [(int(idx[0]), int(idx[-1]) + 1)]
    gaps = np.flatnonzero(np.diff(idx) - 1 >= split_pause / dt - 1e-9)
    starts = np.concatenate([[idx[0]], idx[gaps + 1]])
    ends = np.concatenate([idx[gaps], [idx[-1]]]) + 1
    return [(int(a), int(b)) for a, b in zip(starts, ends)]


def median_step(recordings: Sequence[Recording]) -> float:
    return float(np.median(np.concatenate([np.diff(r.time) for r in recordings])))


def to_demonstrations(recordings: Sequence[Recording], prep: Preprocessing = Preprocessing()) -> Demonstrations:
    """Recordings of one group -> :class:`Demonstrations` (module docstring). Keeps each demo's poses (with its
    last pose) in ``trajectories``."""
    recordings = list(recordings)
    if not recordings:
        raise DataError("no recordings")
    groups = {r.group for r in recordings}
    if len(groups) != 1:
        raise DataError(f"recordings on different groups: {sorted(groups)}")
    group = recordings[0].group
    dt = prep.dt if prep.dt is not None else median_step(recordings)
    poses, vels, index, trajs = [], [], [], []
    for rec in recordings:
        x = resample(Recording(rec.source, group, rec.time, scale_positions(group, rec.poses, prep.position_scale)), dt)
        if len(x) < 3:
            raise DataError(f"{rec.source}: {rec.time[-1] - rec.time[0]:.3g} s long, under 3 samples at dt = {dt:g} s")
        v = smooth(step_velocity(group, x[:-1], x[1:], dt), dt, prep.window, prep.order)
        pieces = segments(moving(group, v, prep.trim), dt, prep.split_pause)
        pieces = [(a, b) for a, b in pieces if b - a >= 2]
        if not pieces:
            raise DataError(f"{rec.source}: the recording never moves (every speed below {prep.trim:g} of its peak)")
        for a, b in pieces:
            poses.append(x[a:b])
            vels.append(v[a:b])
            index.append(np.full(b - a, len(trajs)))
            trajs.append(x[a:b + 1])
    return Demonstrations(group, np.concatenate(poses), np.concatenate(vels), np.concatenate(index), dt, trajs)
