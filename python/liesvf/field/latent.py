"""The latent dynamics (torch): ``y_dot = -s(y) sigma(y) K (y - y*)``, ``K = kappa diag(r)``.

:class:`LatentDynamicsMixin` holds the latent-dynamics methods of ``liesvf.field.model.StableVectorField``: the
learned rate ``kappa``, the fixed relative rates ``r``, the optional speed limit ``v`` (``sigma``) and speed factor
``s`` (liesvf.field.speed_factor). docs/conventions.md, "Latent dynamics".
"""
from __future__ import annotations

import math
from typing import Optional

import numpy as np
import torch
from torch import nn

from .speed_factor import SpeedFactor


class LatentDynamicsMixin:
    """The latent dynamics' parts of StableVectorField (``dim``, ``group``, ``hidden``, ``layers``, ``dtype`` and
    ``chart_scale`` come from it)."""

    def _init_latent_dynamics(self, latent_rates, latent_speed, speed_factor=None) -> None:
        """kappa (learned), the fixed relative rates r, the optional learned speed limit v and speed factor s."""
        self.log_kappa = nn.Parameter(torch.tensor(0.0))    # kappa = exp(.) > 0
        r = np.ones(self.dim) if latent_rates is None else np.asarray(latent_rates, dtype=np.float64).reshape(-1)
        if r.shape != (self.dim,) or not np.all(np.isfinite(r)) or np.any(r <= 0):
            raise ValueError(f"latent_rates must be {self.dim} positive finite numbers for {self.group}, "
                             f"got {latent_rates!r}")
        self._rates_list = (r / r.min()).tolist()
        # not in the state_dict: fixed by the constructor (config), so older checkpoints load unchanged
        self.register_buffer("_rates", torch.as_tensor(self._rates_list, dtype=torch.float64), persistent=False)
        self.latent_speed_init = None
        if latent_speed is not None:
            v = float(latent_speed)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"latent_speed must be positive and finite, got {latent_speed!r}")
            self.latent_speed_init = v
            self.log_latent_speed = nn.Parameter(torch.tensor(math.log(v)))
        self.speed_factor = (None if speed_factor is None
                             else SpeedFactor(self.dim, speed_factor, hidden=self.hidden, layers=self.layers))

    # ---------------------------------------------------------------------------------------------------
    # parameters derived from the raw ones
    @property
    def kappa(self) -> torch.Tensor:
        """The slowest latent rate (> 0): y_dot = -kappa y with the default latent dynamics."""
        return torch.exp(self.log_kappa)

    @property
    def isotropic(self) -> bool:
        """Whether every latent axis has the same rate (K = kappa I, the paper's latent system)."""
        return all(r == 1.0 for r in self._rates_list)

    @property
    def latent_rates(self) -> torch.Tensor:
        """K [d]: the latent rate of each axis, ``kappa r`` (the slowest is ``kappa``)."""
        return self.kappa * self._rates.to(self.dtype)

    @property
    def latent_speed(self) -> Optional[torch.Tensor]:
        """v, the latent speed limit, or None (no limit)."""
        return torch.exp(self.log_latent_speed) if self.latent_speed_init is not None else None

    def latent_velocity_normalised(self, fu: torch.Tensor) -> torch.Tensor:
        """``D^-1 y_dot = -s(y) sigma(y) K (F(u) - F(0))`` [B, d] at ``fu = F(u) - F(0)`` [B, d] (the latent
        displacement from the equilibrium, normalised: ``y - y* = D fu``; K, D diagonal)."""
        kf = self.latent_rates * fu
        v = self.latent_speed
        if v is not None:
            ky = kf * self.chart_scale
            kf = kf / torch.sqrt(1.0 + (ky * ky).sum(-1, keepdim=True) / (v * v))
        if self.speed_factor is not None:
            kf = kf * self.speed_factor(fu)
        return -kf

    def _latent_config(self) -> dict:
        """The latent-dynamics arguments, only where they are not the defaults (older configs stay valid)."""
        out = {}
        if not self.isotropic:
            out["latent_rates"] = list(self._rates_list)
        if self.latent_speed_init is not None:
            out["latent_speed"] = self.latent_speed_init
        if self.speed_factor is not None:
            out["speed_factor"] = list(self.speed_factor.speed_range)
        return out
