"""The SE(2) peg models: ours and the prior (StableVectorField), the chart MLP and the joint-space field; training."""
from __future__ import annotations

import math
from typing import Optional

import numpy as np
import torch
from torch import nn

from .scene import Q_LOWER, Q_UPPER, _goal_q

MODELS = ("ours", "mlp", "joint", "inn", "prior")
BOUNDS = (4.0, 2.5)       # m: the SE(2) fields' workspace box half-widths (target frame)
#: The SE(2) fields' latent dynamics (StableVectorField's latent_rates / latent_speed, docs/conventions.md), per
#: model that has them, each chosen by :func:`tune` on the validation starts (never the evaluation starts) from
#: LATENT_CANDIDATES: slow latent x (the hole's axis) makes every trajectory end moving along the hole's axis; a
#: learned speed limit matches the demonstrations' constant cruise. The choice and its table: docs/results.md.
LATENT = {"ours": {"latent_rates": (1.0, 30.0, 30.0), "latent_speed": 1.0},
          "inn": {"latent_rates": (1.0, 10.0, 10.0), "latent_speed": 1.0},
          "prior": {"latent_rates": (1.0, 10.0, 10.0), "latent_speed": 1.0}}
#: Ours' flow family, chosen by :func:`tune` with its latent dynamics (docs/results.md): on this task the Euler
#: flow validated better than the library's default spline flow (84 % vs 75 % mean validation success).
OURS_FLOW = "euler"


class ChartMLP(nn.Module):
    """A plain MLP velocity field in the SE(2) chart of the target (no stability guarantee): ``z_dot = N(D^-1 z)``,
    mapped to ``[x_dot, y_dot, theta_dot]`` by the chart differential (docs/conventions.md)."""

    def __init__(self, target: np.ndarray, bounds=BOUNDS, hidden: int = 64, layers: int = 2):
        super().__init__()
        self.register_buffer("_target", torch.as_tensor(target, dtype=torch.float64))
        self.register_buffer("scale", torch.tensor(list(bounds) + [math.pi], dtype=torch.float64))
        sizes = [3] + [hidden] * layers + [3]
        mods = []
        for a, b in zip(sizes[:-1], sizes[1:]):
            mods += [nn.Linear(a, b), nn.Tanh()]
        self.net = nn.Sequential(*mods[:-1]).double()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        from ...field.chart import chart_differential, chart_log

        z = chart_log("SE2", x, self._target)
        a = chart_differential("SE2", z, self._target)
        return (a @ (self.net(z / self.scale) * self.scale).unsqueeze(-1)).squeeze(-1)


class JointSpaceField(nn.Module):
    """A stable field on R^5 at GOAL_Q (driven in joint space: ``q_dot = f(q)``): ``u = D^-1 (q - q_goal)``,
    latent ``y = D Phi(u)`` with ``y_dot = -kappa y``, ``Phi(u) = G(u) - G(0)`` a NICE coupling flow (additive
    coupling layers + a learned diagonal scale, liesvf.baselines' layers), pulled back exactly:
    ``q_dot = -kappa D J_Phi(u)^-1 Phi(u)``. Globally asymptotically stable at q_goal in R^5 (joint limits and
    collisions are not part of it). D: the half-ranges of the joint limits."""

    def __init__(self, goal_q: np.ndarray = None, hidden: int = 32, layers: int = 2, blocks: int = 4):
        super().__init__()
        from ...baselines import _Coupling, _MLPConditioner

        self.register_buffer("goal", torch.as_tensor(_goal_q() if goal_q is None else goal_q, dtype=torch.float64))
        self.register_buffer("scale", torch.as_tensor((Q_UPPER - Q_LOWER) / 2, dtype=torch.float64))
        d = 5
        layers_ = []
        for k in range(blocks):
            cond = [i for i in range(d) if i % 2 == k % 2]
            layers_.append(_Coupling(d, cond, _MLPConditioner(len(cond), d - len(cond), hidden, layers), False, 1.0))
        self.couplings = nn.ModuleList(layers_)
        self.log_scale = nn.Parameter(torch.zeros(d))
        self.log_kappa = nn.Parameter(torch.tensor(0.0))
        self.double()

    def _g(self, u, with_jacobian):
        jac = torch.eye(5, dtype=u.dtype).expand(*u.shape[:-1], 5, 5) if with_jacobian else None
        for layer in self.couplings:
            u, jac = layer(u, jac)
        e = torch.exp(self.log_scale)
        return u * e, (e[:, None] * jac if with_jacobian else None)

    def forward(self, q: torch.Tensor) -> torch.Tensor:
        u = (q - self.goal) / self.scale
        g0, _ = self._g(torch.zeros(1, 5, dtype=u.dtype), False)
        g, jac = self._g(u, True)
        f = g - g0[0]
        return -torch.exp(self.log_kappa) * self.scale * torch.linalg.solve(jac, f.unsqueeze(-1)).squeeze(-1)


def fit_regression(model: nn.Module, x: np.ndarray, v: np.ndarray, steps: int, seed: int, batch_size: int = 256,
                   lr: float = 5e-3) -> dict:
    """MSE regression of ``model(x)`` on ``v`` with liesvf.train.fit's optimiser and schedule (AdamW, warm-up,
    cosine), all samples used for training."""
    from ...train import regress

    torch.manual_seed(seed)
    xt, vt = torch.as_tensor(x, dtype=torch.float64), torch.as_tensor(v, dtype=torch.float64)
    model.train()
    seconds = regress(model, model.parameters(), xt, vt, steps, seed, batch_size, lr)
    model.eval()
    with torch.no_grad():
        mse = float(((model(xt) - vt) ** 2).mean())
    return {"seconds": seconds, "train_ratio": mse / float((vt ** 2).mean())}


def ours_field(target: np.ndarray, flow: Optional[str] = None, latent: Optional[dict] = None):
    """Our SE(2) field as the experiment configures it (untrained): the flow family ``flow`` (default OURS_FLOW;
    2 x 32 networks), the box BOUNDS, the latent dynamics ``latent`` (default LATENT["ours"])."""
    from ...field.model import StableVectorField

    flow = OURS_FLOW if flow is None else flow
    latent = LATENT["ours"] if latent is None else latent
    return StableVectorField("SE2", target=target, bounds=BOUNDS, hidden=32, flow=flow, **latent)


def prior_field(target: np.ndarray, latent: Optional[dict] = None):
    """The ``prior`` ablation: ours without the demonstrations. gamma ~ 1e-17 makes the flow the identity, so the
    field is the latent dynamics ``latent`` (default LATENT["prior"]) alone, kappa = v = 1: a hand-made field."""
    m = ours_field(target, flow="euler", latent=LATENT["prior"] if latent is None else latent)
    with torch.no_grad():
        m.gamma_logit.fill_(-40.0)
    return m
