"""The compared models (ours, the Euler-angle field, the pose MLP) and their training on the pouring demos."""
from __future__ import annotations

import math
import os

import numpy as np
import torch
from torch import nn

from ..pouring_task import pouring_task

MODELS = ("ours", "ours_euler", "euler", "inn", "mlp")
EXTRA_MODELS = ("ours_no_speed",)
#: The models that are a StableVectorField, exported and evaluated in C++.
OURS = ("ours", "ours_euler", "ours_no_speed")
SPEED_FACTOR = (1.0 / 3.0, 3.0)             # ours' range of the learned speed factor s(y)
FIELD_HIDDEN = 64                           # ours and euler: psi's width (fixed here: docs/results.md used 64)


# ----------------------------------------------------------------------------------------------------------------
# the Euler-angle baseline
def rpy_from_matrix(R: torch.Tensor) -> torch.Tensor:
    """(roll, pitch, yaw) ``(*, 3)`` with R = Rz(yaw) Ry(pitch) Rx(roll); principal values, pitch in [-pi/2, pi/2]."""
    roll = torch.atan2(R[..., 2, 1], R[..., 2, 2])
    pitch = torch.atan2(-R[..., 2, 0], torch.sqrt(R[..., 0, 0] ** 2 + R[..., 1, 0] ** 2))
    yaw = torch.atan2(R[..., 1, 0], R[..., 0, 0])
    return torch.stack([roll, pitch, yaw], -1)


def euler_rate_matrix(rpy: torch.Tensor) -> torch.Tensor:
    """E ``(*, 3, 3)``: world angular velocity = E (roll_dot, pitch_dot, yaw_dot); det E = cos(pitch)."""
    a, b, c = rpy.unbind(-1)
    cb, sb, cc, sc = torch.cos(b), torch.sin(b), torch.cos(c), torch.sin(c)
    zero, one = torch.zeros_like(a), torch.ones_like(a)
    # columns: Rz(c) Ry(b) e_x (roll axis), Rz(c) e_y (pitch axis), e_z (yaw axis)
    return torch.stack([torch.stack([cc * cb, -sc, zero], -1),
                        torch.stack([sc * cb, cc, zero], -1),
                        torch.stack([-sb, zero, one], -1)], -2)


def wrap_angle(x: torch.Tensor) -> torch.Tensor:
    """To (-pi, pi]."""
    return math.pi - torch.remainder(math.pi - x, 2.0 * math.pi)


def euler_coordinates(X: torch.Tensor, H: torch.Tensor) -> torch.Tensor:
    """e = [R_H^T (p - p_H); wrap(rpy(R) - rpy(R_H))] ``[B, 6]`` of poses ``[B, 4, 4]`` (targets H broadcast)."""
    H = H.to(X.dtype).expand_as(X)
    RH = H[..., :3, :3]
    ep = (RH.transpose(-1, -2) @ (X[..., :3, 3] - H[..., :3, 3]).unsqueeze(-1)).squeeze(-1)
    er = wrap_angle(rpy_from_matrix(X[..., :3, :3]) - rpy_from_matrix(RH))
    return torch.cat([ep, er], -1)


class EulerAngleField(nn.Module):
    """A stable field on R^6 in position + rpy coordinates, mapped to ``[p_dot; omega_world]`` (se3_pour docstring).

    The R^6 field is StableVectorField's bounded flow and exact pullback (``chart_velocity``) applied to the Euler
    coordinates instead of our chart: ``e_dot = -kappa D J_F(u)^-1 F(u)``, ``u = D^-1 e``.
    """

    def __init__(self, target, bounds, hidden: int = FIELD_HIDDEN, layers: int = 2, steps: int = 10):
        super().__init__()
        from ...field.model import StableVectorField

        self.core = StableVectorField("SE3", target=target, bounds=bounds, hidden=hidden, layers=layers, steps=steps,
                                      flow="euler")

    @property
    def target(self) -> torch.Tensor:
        return self.core._target

    def velocity(self, X: torch.Tensor, H: torch.Tensor) -> torch.Tensor:
        """``[p_dot; omega_world]`` ``[B, 6]`` at poses ``[B, 4, 4]`` toward targets H."""
        H = H.to(X.dtype).expand_as(X)
        e_dot = self.core.chart_velocity(euler_coordinates(X, H))
        p_dot = (H[..., :3, :3] @ e_dot[..., :3].unsqueeze(-1)).squeeze(-1)
        omega = (euler_rate_matrix(rpy_from_matrix(X[..., :3, :3])) @ e_dot[..., 3:].unsqueeze(-1)).squeeze(-1)
        return torch.cat([p_dot, omega], -1)


def euler_training_data(demos, target: np.ndarray):
    """Euler coordinates e ``[N, 6]`` of the demos and their rates (the step t -> t+1, as Demonstrations)."""
    es, rates, index = [], [], []
    H = torch.as_tensor(target, dtype=torch.float64)
    for i, traj in enumerate(demos.trajectories):
        e = euler_coordinates(torch.as_tensor(traj, dtype=torch.float64), H)
        d = e[1:] - e[:-1]
        d[:, 3:] = wrap_angle(d[:, 3:])          # an angle that wraps moves by its short step, not by 2 pi
        es.append(e[:-1])
        rates.append(d / demos.dt)
        index.append(torch.full((len(d),), i))
    return torch.cat(es), torch.cat(rates), torch.cat(index)


def fit_euler(model: EulerAngleField, demos, steps: int, seed: int, batch_size: int = 256, lr: float = 5e-3) -> dict:
    """Behavioural cloning in Euler coordinates (MSE on e_dot), with liesvf.train.fit's optimiser and schedule."""
    from ...train import default_validation_trajectories, regress

    e, rate, index = euler_training_data(demos, model.target.numpy())
    val_ids = torch.tensor(default_validation_trajectories(demos.num_trajectories))
    val = torch.isin(index, val_ids)
    core = model.core
    torch.manual_seed(seed)
    et, rt = e[~val].to(core.dtype), rate[~val].to(core.dtype)
    core.train()
    seconds = regress(core.chart_velocity, core.parameters(), et, rt, steps, seed, batch_size, lr)
    core.eval()
    with torch.no_grad():
        ev, rv = e[val].to(core.dtype), rate[val].to(core.dtype)
        val_mse = float(((core.chart_velocity(ev) - rv) ** 2).mean())
        zero = float((rv ** 2).mean())
    return {"seconds": seconds, "val_ratio": val_mse / zero,
            "rate_p99": float(rate[:, 3:].abs().max(-1).values.quantile(0.99))}


class PoseMLP(nn.Module):
    """Unconstrained twist ``[p_dot; omega]`` of the pose: standardised (position, 9 rotation entries) -> 64 tanh
    -> 64 tanh -> 6. Not stable; the accuracy reference."""

    def __init__(self, poses: np.ndarray, width: int = 64):
        super().__init__()
        f = self.features(torch.as_tensor(poses, dtype=torch.float64))
        self.register_buffer("mean", f.mean(0))
        self.register_buffer("std", f.std(0) + 1e-9)
        self.net = nn.Sequential(nn.Linear(12, width), nn.Tanh(), nn.Linear(width, width), nn.Tanh(),
                                 nn.Linear(width, 6))

    @staticmethod
    def features(X: torch.Tensor) -> torch.Tensor:
        return torch.cat([X[..., :3, 3], X[..., :3, :3].reshape(*X.shape[:-2], 9)], -1)

    def velocity(self, X: torch.Tensor, H: torch.Tensor = None) -> torch.Tensor:
        return self.net((self.features(X.to(self.mean.dtype)) - self.mean) / self.std)


def fit_mlp(model: PoseMLP, demos, steps: int, seed: int, batch_size: int = 256, lr: float = 5e-3) -> dict:
    """Behavioural cloning of the pose MLP: liesvf.train.fit's split, loss, optimiser and schedule."""
    from ...train import default_validation_trajectories, regress

    val_ids = default_validation_trajectories(demos.num_trajectories)
    val = np.isin(demos.trajectory_index, val_ids)
    X = torch.as_tensor(demos.poses, dtype=torch.float64)
    V = torch.as_tensor(demos.velocities, dtype=torch.float64)
    torch.manual_seed(seed)
    model.double()
    seconds = regress(model.velocity, model.parameters(), X[~val], V[~val], steps, seed, batch_size, lr)
    model.eval()
    with torch.no_grad():
        val_mse = float(((model.velocity(X[val]) - V[val]) ** 2).mean())
    return {"seconds": seconds, "val_ratio": val_mse / float((V[val] ** 2).mean())}


# ----------------------------------------------------------------------------------------------------------------
# ours
def train_ours(model: str, seed: int, train_steps: int, path: str, task=None):
    """Train one of ``OURS`` on the pouring demos with ``seed`` and export it to ``path``; the TrainResult."""
    from ...field.model import StableVectorField
    from ...train import fit

    task = task or pouring_task()
    torch.manual_seed(seed)
    m = StableVectorField("SE3", target=task.target, bounds=task.bounds, hidden=FIELD_HIDDEN,
                          flow="euler" if model == "ours_euler" else "spline",
                          speed_factor=SPEED_FACTOR if model == "ours" else None)
    res = fit(m, task.demos, steps=train_steps, seed=seed, progress=False)
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    m.export(path)
    return res
