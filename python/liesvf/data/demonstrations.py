"""Demonstration data: (pose, velocity) pairs on a group, built from arrays or from trajectories.

Velocities are always in the public convention of docs/conventions.md (SE3: ``[p_dot; omega_world]``).
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import List, Optional, Sequence

import numpy as np

from .. import lie
from ..groups import POSE_SHAPE, VELOCITY_DIM, check_group


#: The rotational coordinates of each group's chart (docs/conventions.md): those that jump at the chart's cut.
_ROTATION_COORDINATES = {"SO2": slice(0, 1), "SO3": slice(0, 3), "SE2": slice(2, 3), "SE3": slice(3, 6),
                         "S2": slice(0, 2)}


@dataclass
class Demonstrations:
    """Poses ``[N, *pose_shape]``, velocities ``[N, m]`` and the trajectory each sample belongs to ``[N]``.

    ``trajectories`` keeps the raw pose sequences (for plots and reproduction metrics) when known.
    """

    group: str
    poses: np.ndarray
    velocities: np.ndarray
    trajectory_index: np.ndarray
    dt: Optional[float] = None
    trajectories: List[np.ndarray] = field(default_factory=list)

    def __post_init__(self):
        self.group = check_group(self.group)
        self.poses = np.ascontiguousarray(self.poses, dtype=np.float64)
        self.velocities = np.ascontiguousarray(self.velocities, dtype=np.float64)
        self.trajectory_index = np.asarray(self.trajectory_index, dtype=np.int64)
        shape, m = POSE_SHAPE[self.group], VELOCITY_DIM[self.group]
        n = len(self.poses)
        if self.poses.shape[1:] != shape:
            raise ValueError(f"{self.group} poses must have shape [N, {', '.join(map(str, shape))}], "
                             f"got {list(self.poses.shape)}")
        if self.velocities.shape != (n, m):
            raise ValueError(f"{self.group} velocities must have shape [{n}, {m}], got {list(self.velocities.shape)}")
        if self.trajectory_index.shape != (n,):
            raise ValueError(f"trajectory_index must have shape [{n}], got {list(self.trajectory_index.shape)}")
        if n == 0:
            raise ValueError("no demonstration samples")
        for name, arr in (("poses", self.poses), ("velocities", self.velocities)):
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"demonstration {name} contain NaN or inf")

    def __len__(self) -> int:
        return len(self.poses)

    @property
    def num_trajectories(self) -> int:
        return int(self.trajectory_index.max()) + 1

    def subset(self, trajectories: Sequence[int]) -> "Demonstrations":
        """The samples of the given trajectories (renumbered 0..k-1)."""
        trajectories = list(trajectories)
        mask = np.isin(self.trajectory_index, trajectories)
        remap = {t: i for i, t in enumerate(trajectories)}
        return Demonstrations(self.group, self.poses[mask], self.velocities[mask],
                              np.array([remap[t] for t in self.trajectory_index[mask]]), self.dt,
                              [self.trajectories[t] for t in trajectories] if self.trajectories else [])

    def cut_crossings(self, target) -> List[int]:
        """The trajectories that cross the cut of the chart at ``target`` between two consecutive samples.

        The cut is where the rotation from the target reaches pi (SO2/SE2: relative yaw +-pi; SO3/SE3: angle pi;
        S2: the antipode); there the rotational chart coordinates (docs/conventions.md) jump by more than pi. No
        field of the method follows such a segment: its flow fixes the chart's boundary, so its trajectories
        never cross the cut, and the segment's velocities conflict with the field's. :func:`liesvf.train.fit`
        warns about them. ``target``: the field's target pose (pose shape)."""
        import torch

        from ..field.chart import chart_log

        z = chart_log(self.group, torch.as_tensor(self.poses), torch.as_tensor(np.asarray(target, float))).numpy()
        rot = z[:, _ROTATION_COORDINATES[self.group]]
        jump = np.linalg.norm(np.diff(rot, axis=0), axis=1) > np.pi
        same = self.trajectory_index[1:] == self.trajectory_index[:-1]
        return sorted({int(t) for t in self.trajectory_index[1:][jump & same]})

    @classmethod
    def from_trajectories(cls, group: str, trajectories: Sequence[np.ndarray], dt: float) -> "Demonstrations":
        """Finite-difference velocities of pose sequences ``[T_i, *pose_shape]`` sampled every ``dt`` seconds.

        The velocity of sample t is that of the step t -> t+1 (so each trajectory's last pose is dropped).
        """
        group = check_group(group)
        if not (dt > 0 and np.isfinite(dt)):
            raise ValueError(f"dt must be positive, got {dt}")
        poses, vels, index, kept = [], [], [], []
        for i, traj in enumerate(trajectories):
            traj = np.asarray(traj, dtype=np.float64)
            if traj.ndim != 1 + len(POSE_SHAPE[group]) or traj.shape[1:] != POSE_SHAPE[group] or len(traj) < 2:
                raise ValueError(f"trajectory {i}: expected [T >= 2, {', '.join(map(str, POSE_SHAPE[group]))}], "
                                 f"got {list(traj.shape)}")
            poses.append(traj[:-1])
            vels.append(step_velocity(group, traj[:-1], traj[1:], dt))
            index.append(np.full(len(traj) - 1, i))
            kept.append(traj)
        return cls(group, np.concatenate(poses), np.concatenate(vels), np.concatenate(index), dt, kept)


def step_velocity(group: str, x0: np.ndarray, x1: np.ndarray, dt: float) -> np.ndarray:
    """Constant velocity [N, m] (public convention) that takes x0 to x1 in time dt."""
    group = check_group(group)
    if group == "SO2":
        return (lie.SO2.log(x1 @ np.swapaxes(x0, -1, -2)) / dt).reshape(-1, 1)
    if group == "S2":
        v = lie.S2.log(x1, x0)                               # [N, 2] in the basis at x0
        return np.einsum("nij,nj->ni", lie.S2.tangent_basis(x0), v) / dt
    n = 2 if group in ("SO2", "SE2") else 3
    if group == "SO3":
        return lie.SO3.log(x1 @ np.swapaxes(x0, -1, -2)) / dt
    r0, r1 = x0[:, :n, :n], x1[:, :n, :n]
    p_dot = (x1[:, :n, n] - x0[:, :n, n]) / dt
    rot = lie.SO2.log(r1 @ np.swapaxes(r0, -1, -2)).reshape(-1, 1) if n == 2 else lie.SO3.log(r1 @ np.swapaxes(r0, -1, -2))
    return np.concatenate([p_dot, rot / dt], axis=1)


def rpy_to_matrix(rpy: np.ndarray) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll) for rpy ``(*, 3)`` = (roll, pitch, yaw) -> ``(*, 3, 3)``."""
    a, b, c = np.moveaxis(np.asarray(rpy, dtype=np.float64), -1, 0)
    ca, sa, cb, sb, cc, sc = np.cos(a), np.sin(a), np.cos(b), np.sin(b), np.cos(c), np.sin(c)
    r = np.empty(a.shape + (3, 3))
    r[..., 0, 0] = cc * cb
    r[..., 0, 1] = cc * sb * sa - sc * ca
    r[..., 0, 2] = cc * sb * ca + sc * sa
    r[..., 1, 0] = sc * cb
    r[..., 1, 1] = sc * sb * sa + cc * ca
    r[..., 1, 2] = sc * sb * ca - cc * sa
    r[..., 2, 0] = -sb
    r[..., 2, 1] = cb * sa
    r[..., 2, 2] = cb * ca
    return r


def se3_mean(poses: np.ndarray, iterations: int = 50, tol: float = 1e-14) -> np.ndarray:
    """Mean on SE(3): iterate x <- x Exp(mean_i Log(x^-1 g_i)) from the first pose. ``[N, 4, 4] -> [4, 4]``."""
    poses = np.asarray(poses, dtype=np.float64)
    x = poses[0].copy()
    for _ in range(iterations):
        delta = lie.SE3.log(lie.SE3.inverse(x)[None] @ poses).mean(axis=0)
        x = x @ lie.SE3.exp(delta)
        if np.linalg.norm(delta) < tol:
            break
    return x


def default_pouring_path() -> str:
    """The pouring demonstrations shipped with liesvf (a copy of shared/data/pouring_demos.npz)."""
    return os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "resources", "pouring_demos.npz")


def load_pouring(path: Optional[str] = None) -> Demonstrations:
    """The paper's SE(3) pouring demonstrations: 63 trajectories, xyz + rpy, dt = 0.01 s."""
    path = path or default_pouring_path()
    with np.load(path, allow_pickle=False) as f:
        for key in ("xyz_rpy", "lengths", "dt"):
            if key not in f:
                raise ValueError(f"{path}: not a pouring file (missing {key!r})")
        xyz_rpy, lengths, dt = f["xyz_rpy"], f["lengths"].astype(np.int64), float(f["dt"])
    if xyz_rpy.ndim != 2 or xyz_rpy.shape[1] != 6 or lengths.sum() != len(xyz_rpy):
        raise ValueError(f"{path}: xyz_rpy {xyz_rpy.shape} does not match lengths (sum {lengths.sum()})")
    poses = np.tile(np.eye(4), (len(xyz_rpy), 1, 1))
    poses[:, :3, :3] = rpy_to_matrix(xyz_rpy[:, 3:])
    poses[:, :3, 3] = xyz_rpy[:, :3]
    trajs = np.split(poses, np.cumsum(lengths)[:-1])
    return Demonstrations.from_trajectories("SE3", trajs, dt)


def load_npz(path: str, group: Optional[str] = None) -> Demonstrations:
    """Load demonstrations from a .npz with either ``poses`` + ``velocities`` (+ ``trajectory_index``),
    ``poses`` + ``lengths`` + ``dt`` (trajectories, concatenated), or the pouring layout (``xyz_rpy``)."""
    if not os.path.exists(path):
        raise FileNotFoundError(f"no such data file: {path}")
    with np.load(path, allow_pickle=False) as f:
        keys = set(f.files)
        if "xyz_rpy" in keys:
            return load_pouring(path)
        if group is None:
            group = str(f["group"]) if "group" in keys else None
        if group is None:
            raise ValueError(f"{path}: say which group the poses are on (--group)")
        if "poses" not in keys:
            raise ValueError(f"{path}: expected a 'poses' array (keys: {sorted(keys)})")
        poses = f["poses"]
        if "velocities" in keys:
            idx = f["trajectory_index"] if "trajectory_index" in keys else np.zeros(len(poses), int)
            return Demonstrations(group, poses, f["velocities"], idx, float(f["dt"]) if "dt" in keys else None)
        if "lengths" in keys and "dt" in keys:
            trajs = np.split(poses, np.cumsum(f["lengths"].astype(np.int64))[:-1])
            return Demonstrations.from_trajectories(group, trajs, float(f["dt"]))
    raise ValueError(f"{path}: needs 'velocities', or 'lengths' and 'dt', next to 'poses'")
