"""Stable vector fields on Lie groups (torch): the bounded flow and the exact pullback.

The math is written once in docs/conventions.md ("The chart of a stable field", "The bounded flow and the
field"); this module implements it (with liesvf.field.chart, euler_flow, spline_flow, latent and file_format),
and ``liesvf.VectorField`` (C++) evaluates the exported file identically.

Shapes: ``B`` is the batch, ``d`` the tangent dimension (``liesvf.groups.TANGENT_DIM``), ``m`` the velocity
dimension (``VELOCITY_DIM``), poses are ``[B, *POSE_SHAPE[group]]``.
"""
from __future__ import annotations

import json
import math
import os
from typing import Optional, Sequence, Union

import numpy as np
import torch
from torch import nn

from ..groups import (GAMMA_MAX, LIPSCHITZ_ALPHA, POSE_SHAPE, POSITION_DIM, TANGENT_DIM, VELOCITY_DIM,
                      check_group)
from .._core import DomainError, ShapeError
from .chart import chart_differential, chart_log
from .euler_flow import EulerFlowMixin, SpectralLinear
from .file_format import FORMAT_NAME, FORMAT_VERSION, FORMAT_VERSION_SPEED, FORMAT_VERSION_SPLINE, atomic_write
from .latent import LatentDynamicsMixin
from .spline_flow import SplineCouplingFlow

FLOWS = ("euler", "spline")

ArrayLike = Union[np.ndarray, torch.Tensor, Sequence[float]]


class StableVectorField(EulerFlowMixin, LatentDynamicsMixin, nn.Module):
    """A vector field on a Lie group (or S2) that is globally asymptotically stable at ``target`` by construction.

    ``x -> z = chart(x) -> u = D^-1 z -> F(u)`` (K Euler steps of the bounded field ``h = alpha * psi``),
    latent ``y = D F(u)`` with dynamics ``y_dot = -kappa y``, pulled back exactly:
    ``z_dot = -kappa D J_F(u)^-1 F(u)``, then mapped to the public velocity (docs/conventions.md).

    Args:
        group: "SO2", "SO3", "SE2", "SE3" or "S2".
        target: goal pose (4x4 SE3, 3x3 SO3/SE2, 2x2 SO2, unit 3-vector S2); identity / north pole by default.
        bounds: SE2/SE3 only: half-widths in metres of the workspace box centred on the target, in the target
            frame; a scalar or one value per axis. Default 1 m.
        hidden: width of psi's hidden layers.
        layers: number of hidden layers of psi.
        steps: number of Euler steps K (dt = 1/K).
        latent_rates: relative rates ``r [d]`` of the latent axes (positive; scaled so that the slowest is 1):
            ``K = kappa diag(r)`` with the learned ``kappa``. Default: all 1, the paper's ``y_dot = -kappa y``.
            A stable linear system's trajectories enter the target along its slowest axis, so slow rates along
            one axis of the target frame (e.g. SE2 ``(1, 30, 30)``: x slow, y and the angle fast) make the field
            approach along that axis (a peg into its hole) however the flow is trained.
        latent_speed: None (default) for the paper's latent dynamics; a positive number (the initial value of the
            learned ``v``) for ``y_dot = -sigma(y) K y``, ``sigma = (1 + |K y|^2 / v^2)^-1/2``: the latent speed
            saturates at ``v`` far from the target (demonstrations that cruise at a constant speed), unchanged near
            it. Either keeps ``1/2 |y|^2`` a Lyapunov function: its rate is ``-sigma y^T K y < 0``.
        speed_factor: None (default) or ``(s_min, s_max)``: a learned smooth speed factor ``s(y)`` in that range
            (``liesvf.field.speed_factor``), ``y_dot = -s(y) sigma(y) K (y - y*)``: the same latent paths and Lyapunov
            function, learned timing (``hidden`` x ``layers`` is its MLP's size).
        flow: "spline" (default: one-coordinate spline coupling layers with certified slopes, ``liesvf.field.spline_flow``;
            ``hidden`` x ``layers`` is each conditioner's size) or "euler" (K Euler steps of a Lipschitz-capped
            residual field, ``steps``; the earlier default, kept). ``y`` is measured from the latent equilibrium
            ``y* = D F(0)`` (0 for Euler). Why spline is the default: docs/results.md.
        spline_layers: number of coupling layers (default ``max(10, 2 d)``); spline_bins: bins per spline;
        spline_log_slope: E, every spline slope in ``[e^-2E, e^2E]``; spline_lipschitz: L_c, each conditioner's
            Lipschitz bound.

    ``forward(x)``: poses ``(B, *pose_shape)`` -> velocities ``(B, m)``.

    Example::

        field = StableVectorField("SE3", target=H_goal, bounds=0.5)   # spline flow, the default
        V = field(X)                              # (B, 4, 4) -> (B, 6) = [p_dot; omega] (docs/conventions.md)
        liesvf.train.fit(field, demos, steps=3000)
        field.export("pour.safetensors")          # liesvf.VectorField.load(...) evaluates it in C++
    """

    def __init__(self, group: str, target: Optional[ArrayLike] = None, bounds: Optional[ArrayLike] = None,
                 hidden: int = 32, layers: int = 2, steps: int = 10,
                 latent_rates: Optional[ArrayLike] = None, latent_speed: Optional[float] = None,
                 speed_factor: Optional[Sequence[float]] = None,
                 flow: str = "spline", spline_layers: Optional[int] = None, spline_bins: int = 16,
                 spline_log_slope: float = 1.0, spline_lipschitz: float = 5.0):
        super().__init__()
        self.group = check_group(group)
        if flow not in FLOWS:
            raise ValueError(f"flow must be one of {', '.join(FLOWS)}, got {flow!r}")
        self.flow_type = flow
        if int(hidden) < 1 or int(layers) < 1 or int(steps) < 1:
            raise ValueError(f"hidden, layers and steps must be >= 1 (got {hidden}, {layers}, {steps})")
        self.hidden, self.layers, self.steps = int(hidden), int(layers), int(steps)
        self.dim = TANGENT_DIM[self.group]
        self.velocity_dim = VELOCITY_DIM[self.group]
        self.npos = POSITION_DIM[self.group]
        self.dt = 1.0 / self.steps
        self.lipschitz_alpha = LIPSCHITZ_ALPHA[self.group]

        # Kept in float64 whatever the module's dtype: a float32 target would not be a rotation to 1e-12.
        self._target = _as_target(self.group, target)
        if self.npos:
            b = np.broadcast_to(np.asarray(1.0 if bounds is None else bounds, dtype=np.float64), (self.npos,))
            if not np.all(np.isfinite(b)) or np.any(b <= 0):
                raise ValueError(f"bounds must be positive and finite, got {bounds!r}")
            self.bounds = tuple(float(v) for v in b)
        else:
            if bounds is not None:
                raise ValueError(f"bounds only apply to SE2/SE3, not {self.group}")
            self.bounds = ()
        self._chart_scale = torch.tensor(list(self.bounds) + [math.pi] * (self.dim - self.npos), dtype=torch.float64)

        if flow == "euler":
            sizes = [self.dim] + [self.hidden] * self.layers + [self.dim]
            self.psi = nn.ModuleList(SpectralLinear(a, b) for a, b in zip(sizes[:-1], sizes[1:]))
            self.gamma_logit = nn.Parameter(torch.tensor(0.0))  # gamma = GAMMA_MAX * sigmoid(.)
        else:
            nl = max(10, 2 * self.dim) if spline_layers is None else int(spline_layers)
            self.spline = SplineCouplingFlow(self.dim, self.npos, nl, bins=int(spline_bins), hidden=self.hidden,
                                             depth=self.layers, log_slope=float(spline_log_slope),
                                             lipschitz=float(spline_lipschitz))
        self._init_latent_dynamics(latent_rates, latent_speed, speed_factor)
        if flow == "spline" and self.dim - self.npos >= 2 and len(set(self._rates_list[self.npos:])) > 1:
            # -K (y - y*) keeps the rotation ball invariant only if K is a multiple of I on the ball's axes
            raise ValueError("the spline flow needs equal latent rates on the rotation axes "
                             f"({self._rates_list[self.npos:]})")

    # ---------------------------------------------------------------------------------------------------
    # parameters derived from the raw ones
    @property
    def dtype(self) -> torch.dtype:
        return self.log_kappa.dtype

    @property
    def target(self) -> torch.Tensor:
        """The goal pose in the module's dtype."""
        return self._target.to(self.dtype)

    @property
    def chart_scale(self) -> torch.Tensor:
        """D: the diagonal [d] of chart units per normalised unit (bounds in metres, then pi)."""
        return self._chart_scale.to(self.dtype)

    # ---------------------------------------------------------------------------------------------------
    # the bounded flow in normalised coordinates u = D^-1 z
    def flow(self, u: torch.Tensor, with_jacobian: bool = True):
        """F(u) [B, d] and J_F(u) [B, d, d] (None if not asked for) in normalised coordinates."""
        if self.flow_type == "spline":
            return self.spline(u, with_jacobian)
        weights = self._weights()
        offset = self._mlp(torch.zeros(1, self.dim, dtype=u.dtype), weights)[0]
        s = self.psi_scale()
        jac = None
        if with_jacobian:
            jac = torch.eye(self.dim, dtype=u.dtype).expand(*u.shape[:-1], self.dim, self.dim)
        for _ in range(self.steps):
            h, grad_h = self._h_and_grad(u, weights, offset, s)
            if with_jacobian:
                jac = jac + self.dt * grad_h @ jac
            u = u + self.dt * h
        return u, jac

    def inverse_flow(self, y_u: torch.Tensor, tol: float = 1e-13, max_iter: int = 1000) -> torch.Tensor:
        """F^-1 in normalised coordinates by the fixed-point iteration u <- u_next - dt h(u) per step.

        Converges because dt Lip(h) <= gamma < 1 (contraction). The spline flow is inverted exactly (``tol`` and
        ``max_iter`` are ignored). Shapes: ``[B, d] -> [B, d]``.
        """
        if self.flow_type == "spline":
            return self.spline.inverse(y_u)
        weights = self._weights()
        offset = self._mlp(torch.zeros(1, self.dim, dtype=y_u.dtype), weights)[0]
        s = self.psi_scale()
        u_next = y_u
        for _ in range(self.steps):
            u = u_next.clone()
            for _ in range(max_iter):
                h, _ = self._h_and_grad(u, weights, offset, s)
                u_new = u_next - self.dt * h
                done = (u_new - u).abs().max() <= tol
                u = u_new
                if done:
                    break
            u_next = u
        return u_next

    # ---------------------------------------------------------------------------------------------------
    # the public API on poses
    def chart(self, x: torch.Tensor) -> torch.Tensor:
        """z = chart(x) [B, d] (docs/conventions.md)."""
        x = torch.as_tensor(x, dtype=self.dtype)
        return chart_log(self.group, x, self.target)

    def flow_equilibrium(self) -> torch.Tensor:
        """F(0) [d], the latent equilibrium in normalised units (exactly 0 for the Euler flow)."""
        return self.flow(torch.zeros(1, self.dim, dtype=self.dtype), with_jacobian=False)[0][0]

    def chart_velocity(self, z: torch.Tensor) -> torch.Tensor:
        """Chart velocity z_dot [B, d] at chart coordinates z [B, d]."""
        u = z / self.chart_scale
        if self.flow_type == "spline":   # F(0) in the same call (one pass of small ops, not two)
            fu, jac = self.flow(torch.cat([u.reshape(-1, self.dim), u.new_zeros(1, self.dim)]))
            fu = (fu[:-1] - fu[-1]).reshape(u.shape)
            jac = jac[:-1].reshape(*u.shape, self.dim)
        else:
            fu, jac = self.flow(u)
            fu = fu - self.flow_equilibrium()
        u_dot = torch.linalg.solve(jac, self.latent_velocity_normalised(fu).unsqueeze(-1)).squeeze(-1)
        return u_dot * self.chart_scale

    def velocity_from_chart(self, z: torch.Tensor) -> torch.Tensor:
        """Public velocity [B, m] at chart coordinates z [B, d]."""
        a = chart_differential(self.group, z, self.target)
        return (a @ self.chart_velocity(z).unsqueeze(-1)).squeeze(-1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Velocities [B, m] at poses [B, *pose_shape] in the convention of docs/conventions.md."""
        return self.velocity_from_chart(self.chart(x))

    def latent(self, x: torch.Tensor) -> torch.Tensor:
        """y - y* = D (F(D^-1 chart(x)) - F(0)) [B, d]: zero exactly at the target; y = z outside the domain."""
        fu, _ = self.flow(self.chart(x) / self.chart_scale, with_jacobian=False)
        return (fu - self.flow_equilibrium()) * self.chart_scale

    def potential(self, x: torch.Tensor) -> torch.Tensor:
        """1/2 |y - y*|^2 [B]: a Lyapunov function of the field (d/dt = -sigma (y - y*)^T K (y - y*))."""
        y = self.latent(x)
        return 0.5 * (y * y).sum(-1)

    # ---------------------------------------------------------------------------------------------------
    def config(self) -> dict:
        """Constructor arguments (JSON-serialisable), enough to rebuild the module."""
        out = {"group": self.group, "target": self._target.numpy().tolist(),
               "bounds": list(self.bounds) or None, "hidden": self.hidden, "layers": self.layers,
               "steps": self.steps, **self._latent_config(), "flow": self.flow_type}
        if self.flow_type == "spline":
            sp = self.spline
            out.update(spline_layers=sp.layers, spline_bins=sp.bins, spline_log_slope=sp.log_slope,
                       spline_lipschitz=sp.lipschitz)
        return out

    def export(self, path: Union[str, os.PathLike]) -> None:
        """Write the effective (normalised) float64 weights + metadata as safetensors, atomically.

        The file is what ``liesvf.VectorField.load`` (C++) evaluates; layout in docs/conventions.md.
        """
        from safetensors.torch import save_file

        from .._core import __version__

        model = StableVectorField(**self.config()).double()
        model.load_state_dict({k: v.double() for k, v in self.state_dict().items()})
        model._target = self._target.clone()
        model.eval()
        with torch.no_grad():
            tensors = {}
            if self.flow_type == "euler":
                for i, (w, b) in enumerate(model._weights()):
                    tensors[f"psi.{i}.weight"] = w.contiguous()
                    tensors[f"psi.{i}.bias"] = b.detach().clone().contiguous()
                tensors["psi_scale"] = model.psi_scale().reshape(1).clone()
            else:
                for layer in range(model.spline.layers):
                    for k, (w, b) in enumerate(model.spline.effective_weights(layer)):
                        if w is not None:
                            tensors[f"flow.{layer}.cond.{k}.weight"] = w.detach().clone().contiguous()
                        tensors[f"flow.{layer}.cond.{k}.bias"] = b.detach().clone().contiguous()
            tensors["target"] = self._target.clone().contiguous()
            tensors["chart_scale"] = model.chart_scale.clone().contiguous()
            rates = model.latent_rates.detach()
            # one rate for every axis is stored as [1] (the paper's field), else one per axis [d]
            tensors["kappa"] = (rates[:1] if model.isotropic else rates).clone().contiguous()
            if model.latent_speed is not None:
                tensors["latent_speed"] = model.latent_speed.detach().reshape(1).clone()
            if model.speed_factor is not None:
                tensors.update(model.speed_factor.tensors())
            for name, t in tensors.items():
                if not torch.isfinite(t).all():
                    raise ValueError(f"cannot export: tensor {name} is not finite")
        common = {"format": FORMAT_NAME, "group": self.group, "activation": "tanh",
                  "hidden": ",".join([str(self.hidden)] * self.layers),
                  "bounds": ",".join(repr(b) for b in self.bounds),
                  "liesvf_version": __version__, "config": json.dumps(self.config())}
        if self.flow_type == "euler":
            metadata = {
                **common, "format_version": str(FORMAT_VERSION),
                "steps": str(self.steps), "dt": repr(self.dt), "gamma": repr(model.gamma.item()),
                "gamma_max": repr(GAMMA_MAX), "lipschitz_alpha": repr(self.lipschitz_alpha)}
        else:
            sp = model.spline
            cert = sp.certificate()
            metadata = {
                **common, "format_version": str(FORMAT_VERSION_SPLINE), "flow": "spline",
                "flow_layers": str(sp.layers), "spline_bins": str(sp.bins),
                "spline_log_slope": repr(sp.log_slope), "conditioner_lipschitz": repr(sp.lipschitz),
                **{f"bound_{k}": repr(v) for k, v in cert.items()}}
            if self.dim == 1:
                metadata["hidden"] = ""
        if self.speed_factor is not None:   # older readers then say "upgrade" instead of "unexpected tensor"
            metadata["format_version"] = str(FORMAT_VERSION_SPEED)
        atomic_write(path, lambda tmp: save_file(tensors, tmp, metadata=metadata))


def _as_target(group: str, target: Optional[ArrayLike]) -> torch.Tensor:
    shape = POSE_SHAPE[group]
    if target is None:
        t = np.zeros(3) if group == "S2" else np.eye(shape[0])
        if group == "S2":
            t[2] = 1.0
    else:
        t = target.detach().cpu().double().numpy() if isinstance(target, torch.Tensor) else np.asarray(target, float)
    if t.shape != shape:
        raise ShapeError(f"{group} target must have shape {shape}, got {t.shape}")
    if not np.all(np.isfinite(t)):
        raise DomainError(f"{group} target contains NaN or inf")
    if group == "S2":
        if abs(np.linalg.norm(t) - 1.0) > 1e-6:
            raise DomainError("S2 target must be a unit 3-vector")
        t = t / np.linalg.norm(t)
    else:
        n = 2 if group in ("SO2", "SE2") else 3
        r = t[:n, :n]
        if np.abs(r.T @ r - np.eye(n)).max() > 1e-6 or abs(np.linalg.det(r) - 1.0) > 1e-6:
            raise DomainError(f"{group} target rotation is not orthonormal with det +1")
        if group in ("SE2", "SE3") and np.abs(t[n, :] - np.r_[np.zeros(n), 1.0]).max() > 1e-12:
            raise DomainError(f"{group} target last row must be [0 ... 0 1]")
    return torch.tensor(t, dtype=torch.float64)
