"""The learned speed factor ``s(y)`` of the latent dynamics ``y_dot = -s(y) sigma(y) K (y - y*)`` (torch).

A positive scalar field only rescales time along the latent straight lines towards ``y*``: the paths, the
equilibrium, the invariance of the box and the Lyapunov function ``1/2 |y - y*|^2`` (its rate is multiplied by
``s > 0``) are those of the field without it. What it adds is *timing*: a demonstration that starts slowly and
speeds up, or brakes before the goal, is reproduced at equal times. Bounded on both sides by construction, so the
field's speed and stiffness stay within ``[s_min, s_max]`` times those of the field without it
(docs/conventions.md, "Latent dynamics"). The C++ evaluator computes it by the same operations.
"""
from __future__ import annotations

import math
from typing import Sequence, Tuple

import torch
from torch import nn


def check_speed_range(speed_range: Sequence[float]) -> Tuple[float, float]:
    """``(s_min, s_max)`` as floats, with ``0 < s_min < s_max < inf``; ValueError otherwise."""
    try:
        lo, hi = (float(v) for v in speed_range)
    except (TypeError, ValueError):
        raise ValueError(f"speed_factor must be two numbers (s_min, s_max), got {speed_range!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
        raise ValueError(f"speed_factor needs 0 < s_min < s_max < inf, got {speed_range!r}")
    return lo, hi


class SpeedFactor(nn.Module):
    """``s(w) = exp(c + r tanh(n(w)))`` in ``[s_min, s_max]``: ``c``, ``r`` the midpoint and half-width of
    ``[ln s_min, ln s_max]``, ``n`` a tanh MLP ``dim -> hidden x layers -> 1``.

    Its input ``w`` is the normalised latent displacement ``D^-1 (y - y*)`` ``[*, dim]``; ``forward`` returns
    ``s`` ``[*, 1]``. It starts at ``s = 1`` everywhere (clipped into the range): the last layer's weight is zero.
    """

    def __init__(self, dim: int, speed_range: Sequence[float], hidden: int = 32, layers: int = 2):
        super().__init__()
        self.speed_range = check_speed_range(speed_range)
        lo, hi = (math.log(v) for v in self.speed_range)
        self.log_mid, self.log_half = 0.5 * (lo + hi), 0.5 * (hi - lo)
        sizes = [int(dim)] + [int(hidden)] * int(layers) + [1]
        self.net = nn.ModuleList(nn.Linear(a, b) for a, b in zip(sizes[:-1], sizes[1:]))
        with torch.no_grad():
            self.net[-1].weight.zero_()
            self.net[-1].bias.fill_(math.atanh(max(-0.99, min(0.99, -self.log_mid / self.log_half))))

    def forward(self, w: torch.Tensor) -> torch.Tensor:
        a = w
        for layer in self.net[:-1]:
            a = torch.tanh(layer(a))
        n = self.net[-1](a)
        return torch.exp(self.log_mid + self.log_half * torch.tanh(n))

    def tensors(self, prefix: str = "speed") -> dict:
        """The exported tensors: ``{prefix}.{k}.weight [out, in]``, ``{prefix}.{k}.bias [out]`` (float64) and
        ``speed_range [2]``."""
        out = {}
        for k, layer in enumerate(self.net):
            out[f"{prefix}.{k}.weight"] = layer.weight.detach().double().clone().contiguous()
            out[f"{prefix}.{k}.bias"] = layer.bias.detach().double().clone().contiguous()
        out["speed_range"] = torch.tensor(self.speed_range, dtype=torch.float64)
        return out
