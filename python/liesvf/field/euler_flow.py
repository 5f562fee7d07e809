"""The Euler flow (torch): ``F(u)`` as K explicit Euler steps of the bounded field ``h = alpha * psi``.

``SpectralLinear`` (also the spline conditioners' layer) keeps ``Lip(psi)`` certified; :class:`EulerFlowMixin`
holds the Euler-flow methods of ``liesvf.field.model.StableVectorField`` (``flow(...)`` there dispatches between
this flow and the spline flow). The math: docs/conventions.md ("The bounded flow and the field").
"""
from __future__ import annotations

from typing import Optional

import torch
from torch import nn

from ..groups import GAMMA_MAX


class SpectralLinear(nn.Module):
    """Affine layer ``a -> W a + b`` whose weight is divided by its largest singular value.

    In training mode sigma_max is tracked by one power iteration per call (cheap, as in
    ``torch.nn.utils.spectral_norm``); in eval mode it is computed exactly (SVD, cached per weight version),
    so the exported weights have spectral norm 1 to rounding and the Lipschitz certificate is exact.

    Shapes: input ``[B, in_features]`` -> ``[B, out_features]``.
    """

    def __init__(self, in_features: int, out_features: int):
        super().__init__()
        self.weight = nn.Parameter(torch.empty(out_features, in_features))
        self.bias = nn.Parameter(torch.zeros(out_features))
        nn.init.orthogonal_(self.weight)
        self.register_buffer("_u", nn.functional.normalize(torch.randn(out_features), dim=0))
        self._exact_cache: Optional[tuple] = None

    def sigma(self) -> torch.Tensor:
        """Largest singular value of the raw weight (an estimate in training mode, exact in eval mode)."""
        w = self.weight
        if self.training:
            with torch.no_grad():
                v = nn.functional.normalize(w.t().mv(self._u), dim=0)
                u = nn.functional.normalize(w.mv(v), dim=0)
                self._u.copy_(u)
            return torch.dot(u, w.mv(v))
        if torch.is_grad_enabled() and w.requires_grad:
            return torch.linalg.matrix_norm(w, ord=2)  # never cache a tensor that carries a graph
        key = (w._version, w.data_ptr(), w.dtype)
        if self._exact_cache is None or self._exact_cache[0] != key:
            self._exact_cache = (key, torch.linalg.matrix_norm(w, ord=2))
        return self._exact_cache[1]

    def effective_weight(self) -> torch.Tensor:
        """``W / sigma_max(W)``: shape ``[out, in]``, spectral norm 1."""
        return self.weight / self.sigma()


class EulerFlowMixin:
    """The Euler flow's parts of StableVectorField (``psi``, ``gamma_logit``, ``dt``, ``npos``,
    ``lipschitz_alpha`` are set by its constructor)."""

    # ---------------------------------------------------------------------------------------------------
    # parameters derived from the raw ones
    @property
    def gamma(self) -> torch.Tensor:
        """dt * Lip(h) is bounded by this, always < GAMMA_MAX."""
        return GAMMA_MAX * torch.sigmoid(self.gamma_logit)

    def psi_scale(self) -> torch.Tensor:
        """s = gamma / (dt L_alpha), so that dt Lip(h) <= gamma."""
        return self.gamma / (self.dt * self.lipschitz_alpha)

    def _weights(self):
        return [(layer.effective_weight(), layer.bias) for layer in self.psi]

    # ---------------------------------------------------------------------------------------------------
    # the bounded flow in normalised coordinates u = D^-1 z
    @staticmethod
    def _mlp(u, weights):
        a = u
        for w, b in weights[:-1]:
            a = torch.tanh(a @ w.t() + b)
        w, b = weights[-1]
        return a @ w.t() + b

    def alpha(self, u: torch.Tensor):
        """alpha(u) [B] and grad alpha(u) [B, d]; zero on and outside the domain's boundary."""
        up, ur = u[..., : self.npos], u[..., self.npos:]
        a_ori = 1.0 - (ur * ur).sum(-1)
        inside = a_ori > 0
        g_ori = -2.0 * ur
        if self.npos:
            f = 1.0 - up * up                       # per-axis factors [B, n]
            inside = inside & (f > 0).all(-1)
            f = torch.clamp(f, min=0.0)
            a_pos = f.prod(-1)
            # d/du_i prod_j f_j = -2 u_i prod_{j != i} f_j (no division, so no 0/0 at a face)
            others = torch.stack([torch.cat([f[..., :i], f[..., i + 1:]], -1).prod(-1)
                                  for i in range(self.npos)], -1)
            g_pos = -2.0 * up * others
            a = a_pos * a_ori
            g = torch.cat([g_pos * a_ori[..., None], a_pos[..., None] * g_ori], -1)
        else:
            a, g = a_ori, g_ori
        zero = torch.zeros((), dtype=u.dtype)
        return torch.where(inside, a, zero), torch.where(inside[..., None], g, zero)

    def _h_and_grad(self, u, weights, offset, s):
        """h(u) [B, d] and its Jacobian [B, d, d] in closed form (tanh' = 1 - tanh^2)."""
        a = u
        jac = None
        for w, b in weights[:-1]:
            a = torch.tanh(a @ w.t() + b)
            lin = w if jac is None else w @ jac
            jac = (1.0 - a * a)[..., :, None] * lin
        w, b = weights[-1]
        psi = s * (a @ w.t() + b - offset)
        grad_psi = s * (w @ jac)
        al, grad_al = self.alpha(u)
        h = al[..., None] * psi
        grad_h = al[..., None, None] * grad_psi + psi[..., :, None] * grad_al[..., None, :]
        return h, grad_h
