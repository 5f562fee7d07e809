"""The spline coupling flow: a C1 bijection of the chart's domain onto itself with certified conditioning.

The math is written once in docs/conventions.md ("The spline coupling flow"); ``liesvf.VectorField`` (C++)
evaluates the exported file identically. In brief, in normalised coordinates ``u`` (the domain
``Omega = box(-1, 1)^np x ball(1)^nr``):

- layer ``l`` moves one coordinate ``i = l mod d`` and conditions on the others ``c``;
- along its fibre the coordinate is scaled to ``t = u_i / rho(c) in (-1, 1)`` (``rho = 1`` for a box coordinate,
  ``sqrt(1 - |u_R without i|^2)`` for a rotation coordinate: the fibre of a ball), moved by a monotone spline
  ``S`` of ``[-1, 1]`` and scaled back: ``u_i' = rho S(t)``;
- ``S' `` is the piecewise-linear interpolant, on ``K`` uniform bins, of knot slopes ``1, D_1 .. D_{K-1}, 1``
  with ``D = (K - 1) softmax(e)``, so ``S(-1) = -1``, ``S(1) = 1``, end slopes 1, ``S`` is C1 and
  ``e^{-2E} <= S' <= e^{2E}`` everywhere (``|e| <= E``);
- ``e = E beta(c) tanh(N(c))``: ``N`` an MLP of ``c`` with spectrally normalised weights times ``L_c`` (so
  ``Lip(N) <= L_c``) and ``beta`` a C1 factor that vanishes to second order on the faces of the conditioning
  coordinates, so every layer is the identity with ``J = I`` on the boundary and outside the domain.

Every layer is triangular: its Jacobian is the identity but for row ``i``, computed in closed form here
(no autograd), and its inverse is exact (a quadratic per bin).

Shapes: ``B`` batch, ``d`` the tangent dimension; ``u`` is ``[B, d]``.
"""
from __future__ import annotations

import math
from typing import List, Optional, Tuple

import torch
from torch import Tensor, nn

from .euler_flow import SpectralLinear

#: |d beta / d v| for one factor max(0, 1 - |v|^2)^2 is at most 4 |v| (1 - |v|^2) <= 8 / (3 sqrt 3).
BETA_FACTOR_SLOPE = 8.0 / (3.0 * math.sqrt(3.0))


class SplineCouplingFlow(nn.Module):
    """``F: Omega -> Omega`` as ``layers`` one-coordinate spline coupling layers (docs/conventions.md).

    Args:
        dim: tangent dimension d (1 to 6).
        npos: number of box coordinates (the first ``npos``); the others form the rotation ball.
        layers: number of coupling layers (coordinate ``l mod d`` moves in layer ``l``).
        bins: number of uniform bins K of each spline (>= 2).
        hidden: conditioner width; ``depth`` hidden layers of it (d = 1: no conditioner, the spline is free).
        log_slope: E: every spline's slope is in ``[e^{-2E}, e^{2E}]``.
        lipschitz: L_c: the Lipschitz bound of every conditioner network N.

    ``forward(u)``: ``[B, d] -> (F(u) [B, d], J_F(u) [B, d, d] or None)``.
    """

    def __init__(self, dim: int, npos: int, layers: int, bins: int = 16, hidden: int = 32, depth: int = 2,
                 log_slope: float = 1.0, lipschitz: float = 5.0):
        super().__init__()
        if not (1 <= dim <= 6) or not (0 <= npos <= dim):
            raise ValueError(f"bad dimensions d = {dim}, npos = {npos}")
        if int(layers) < 1 or int(bins) < 2 or int(hidden) < 1 or int(depth) < 1:
            raise ValueError(f"layers, hidden, depth must be >= 1 and bins >= 2 (got {layers}, {hidden}, {depth}, "
                             f"{bins})")
        if not (math.isfinite(log_slope) and log_slope >= 0) or not (math.isfinite(lipschitz) and lipschitz > 0):
            raise ValueError(f"log_slope must be >= 0 and lipschitz > 0 (got {log_slope}, {lipschitz})")
        self.dim, self.npos = int(dim), int(npos)
        self.layers, self.bins = int(layers), int(bins)
        self.hidden, self.depth = int(hidden), int(depth)
        self.log_slope, self.lipschitz = float(log_slope), float(lipschitz)
        self.width = 2.0 / self.bins
        nout = self.bins - 1
        conds = []
        for _ in range(self.layers):
            if self.dim == 1:
                conds.append(nn.ParameterList([nn.Parameter(torch.zeros(nout))]))
                continue
            sizes = [self.dim - 1] + [self.hidden] * self.depth + [nout]
            net = nn.ModuleList(SpectralLinear(a, b) for a, b in zip(sizes[:-1], sizes[1:]))
            # start at the identity map: the output layer's weights small, its bias zero
            with torch.no_grad():
                net[-1].weight.mul_(1e-2)
            conds.append(net)
        self.conditioners = nn.ModuleList(conds)
        # per layer: the conditioning coordinates (increasing index) and how many of them are box coordinates
        self._others = [torch.tensor([j for j in range(self.dim) if j != layer % self.dim], dtype=torch.long)
                        for layer in range(self.layers)]
        self._box_others = [self.npos - (1 if layer % self.dim < self.npos else 0) for layer in range(self.layers)]
        self._left_knots = -1.0 + self.width * torch.arange(0, self.bins - 1, dtype=torch.float64)  # x_{m-1}

    # ---------------------------------------------------------------------------------------------------
    def coordinate(self, layer: int) -> int:
        return layer % self.dim

    def effective_weights(self, layer: int) -> List[Tuple[Optional[Tensor], Tensor]]:
        """(W, b) of conditioner ``layer`` as exported: W spectrally normalised; ``[(None, b)]`` when d = 1."""
        net = self.conditioners[layer]
        if self.dim == 1:
            return [(None, net[0])]
        return [(lin.effective_weight(), lin.bias) for lin in net]

    def _conditioner(self, c: Tensor, weights):
        """N(c) [B, K-1] and, for the reverse pass, the hidden activations."""
        w0, b0 = weights[0]
        if w0 is None:
            return (self.lipschitz * b0).expand(c.shape[0], -1).to(c.dtype), []
        acts = []
        a = c
        for w, b in weights[:-1]:
            a = torch.tanh(a @ w.t() + b)
            acts.append(a)
        w, b = weights[-1]
        return self.lipschitz * (a @ w.t() + b), acts

    def _conditioner_vjp(self, v: Tensor, weights, acts) -> Tensor:
        """v^T dN/dc [B, d-1] for v [B, K-1] (reverse mode through the tanh layers)."""
        g = self.lipschitz * (v @ weights[-1][0])
        for (w, _), a in zip(reversed(weights[:-1]), reversed(acts)):
            g = (g * (1.0 - a * a)) @ w
        return g

    def _beta_rho(self, c: Tensor, layer: int):
        """beta [B], d beta/dc [B, d-1], rho [B], d rho/dc [B, d-1] at the conditioning coordinates ``c``.

        ``c`` lists the other coordinates in increasing index: first the ``nb`` box ones, then the rotation ones.
        """
        nb, rot = self._box_others[layer], c.shape[1] - self._box_others[layer]
        cb, cr = c[:, :nb], c[:, nb:]
        fb = torch.clamp(1.0 - cb * cb, min=0.0)                 # [B, nb]
        fb2 = fb * fb
        box = fb2.prod(-1) if nb else c.new_ones(c.shape[0])
        if rot:
            q = torch.clamp(1.0 - (cr * cr).sum(-1), min=0.0)
            q2 = q * q
        else:
            q = q2 = c.new_ones(c.shape[0])
        beta = box * q2
        grads = []
        if nb:
            # prod_{m != j} fb2_m without dividing (no 0/0 on a face)
            if nb == 1:
                excl = torch.ones_like(fb2)
            else:
                left = torch.cumprod(torch.cat([torch.ones_like(fb2[:, :1]), fb2[:, :-1]], -1), -1)
                right = torch.cumprod(torch.cat([torch.ones_like(fb2[:, :1]), fb2.flip(-1)[:, :-1]], -1), -1).flip(-1)
                excl = left * right
            grads.append(-4.0 * cb * fb * excl * q2[:, None])
        if rot:
            grads.append(-4.0 * cr * (q * box)[:, None])
        grad_beta = torch.cat(grads, -1) if grads else c.new_zeros(c.shape[0], 0)
        if self.coordinate(layer) >= self.npos and rot:
            rho = torch.sqrt(q)
            safe = torch.where(rho > 0, rho, torch.ones((), dtype=c.dtype))
            grad_rho = torch.cat([torch.zeros_like(cb), -cr / safe[:, None]], -1)
        else:
            rho, grad_rho = torch.ones_like(beta), None
        return beta, grad_beta, rho, grad_rho

    def _knots(self, e: Tensor):
        """Knot slopes Dk [B, K+1] (ends 1), softmax p [B, K-1], knot values y [B, K+1]."""
        p = torch.softmax(e, -1)
        ones = torch.ones(e.shape[0], 1, dtype=e.dtype)
        dk = torch.cat([ones, (self.bins - 1) * p, ones], -1)
        seg = 0.5 * self.width * (dk[:, :-1] + dk[:, 1:])
        y = torch.cat([-ones, -1.0 + torch.cumsum(seg, -1)], -1)
        return dk, p, y

    def _spline(self, t: Tensor, dk: Tensor, y: Tensor):
        """S(t), S'(t) [B] (S = t outside [-1, 1])."""
        w, K = self.width, self.bins
        inside = t.abs() < 1.0
        tc = torch.clamp(t, -1.0, 1.0)
        k = torch.clamp(torch.floor((tc + 1.0) / w).long(), 0, K - 1)
        tau = (tc - (-1.0 + k.to(t.dtype) * w)) / w
        d0 = dk.gather(1, k[:, None])[:, 0]
        d1 = dk.gather(1, (k + 1)[:, None])[:, 0]
        yk = y.gather(1, k[:, None])[:, 0]
        s = yk + w * (d0 * tau + 0.5 * (d1 - d0) * tau * tau)
        ds = d0 + (d1 - d0) * tau
        one = torch.ones((), dtype=t.dtype)
        return torch.where(inside, s, t), torch.where(inside, ds, one)

    def _dspline_de(self, t: Tensor, dk: Tensor, p: Tensor) -> Tensor:
        """a = dS(t)/de [B, K-1]: a_k = D_k phi_k - p_k sum_m D_m phi_m, phi_m = dS/dD_m (zero outside [-1, 1])."""
        w = self.width
        r = (torch.clamp(t, -1.0, 1.0)[:, None] - self._left_knots.to(t.dtype)) / w
        lo, hi = torch.clamp(r, 0.0, 1.0), torch.clamp(r - 1.0, 0.0, 1.0)
        phi = w * (0.5 * lo * lo + hi - 0.5 * hi * hi)             # w Q(r), Q the integral of the hat
        dphi = dk[:, 1:-1] * phi
        return dphi - p * dphi.sum(-1, keepdim=True)

    def _layer(self, u: Tensor, layer: int, with_row: bool):
        """The layer's output u' [B, d] and row i of its Jacobian [B, d] (None if not asked for)."""
        i = self.coordinate(layer)
        c = u.index_select(1, self._others[layer])
        weights = self.effective_weights(layer)
        beta, grad_beta, rho, grad_rho = self._beta_rho(c, layer)
        n, acts = self._conditioner(c, weights)
        th = torch.tanh(n)
        dk, p, y = self._knots(self.log_slope * beta[:, None] * th)
        ui = u[:, i]
        active = (rho > 0) & (beta > 0)     # beta = 0: the identity spline, applied bit for bit
        safe_rho = torch.where(active, rho, torch.ones((), dtype=u.dtype))
        t = ui / safe_rho
        moved = active & (t.abs() < 1.0)    # |t| >= 1: outside the domain, u_i is left bit for bit
        s, ds = self._spline(t, dk, y)
        new_i = torch.where(moved, safe_rho * s, ui)
        out = torch.cat([u[:, :i], new_i[:, None], u[:, i + 1:]], -1)
        if not with_row:
            return out, None
        a = self._dspline_de(t, dk, p)                                      # [B, K-1]
        # d e_k / dc = E (tanh N_k grad beta + beta sech^2 N_k dN_k/dc)
        row = (self.log_slope * (a * th).sum(-1))[:, None] * grad_beta
        if self.dim > 1:
            row = row + self._conditioner_vjp(self.log_slope * beta[:, None] * a * (1.0 - th * th), weights, acts)
        row = safe_rho[:, None] * row
        if grad_rho is not None:
            row = row + (s - t * ds)[:, None] * grad_rho
        zero, one = torch.zeros((), dtype=u.dtype), torch.ones((), dtype=u.dtype)
        row = torch.where(moved[:, None], row, zero)
        diag = torch.where(moved, ds, one)
        return out, torch.cat([row[:, :i], diag[:, None], row[:, i:]], -1)

    def forward(self, u: Tensor, with_jacobian: bool = True):
        """F(u) [B, d] and J_F(u) [B, d, d] (None if not asked for)."""
        shape = u.shape
        u = u.reshape(-1, self.dim)
        jac = torch.eye(self.dim, dtype=u.dtype).expand(u.shape[0], self.dim, self.dim) if with_jacobian else None
        for layer in range(self.layers):
            u, row = self._layer(u, layer, with_jacobian)
            if with_jacobian:
                i = self.coordinate(layer)
                new_row = (row[:, None, :] @ jac)[:, 0]
                jac = torch.cat([jac[:, :i], new_row[:, None], jac[:, i + 1:]], 1)
        return u.reshape(shape), (jac.reshape(*shape[:-1], self.dim, self.dim) if with_jacobian else None)

    def inverse(self, v: Tensor) -> Tensor:
        """F^-1 exactly: each layer's spline inverted bin by bin (a quadratic). ``[B, d] -> [B, d]``."""
        shape = v.shape
        v = v.reshape(-1, self.dim)
        w, K = self.width, self.bins
        for layer in reversed(range(self.layers)):
            i = self.coordinate(layer)
            c = v.index_select(1, self._others[layer])
            weights = self.effective_weights(layer)
            beta, _, rho, _ = self._beta_rho(c, layer)
            n, _ = self._conditioner(c, weights)
            dk, _, y = self._knots(self.log_slope * beta[:, None] * torch.tanh(n))
            active = (rho > 0) & (beta > 0)
            safe_rho = torch.where(active, rho, torch.ones((), dtype=v.dtype))
            s = torch.where(active, v[:, i] / safe_rho, v[:, i])
            inside = s.abs() < 1.0
            sc = torch.clamp(s, -1.0, 1.0)
            k = torch.clamp((y[:, 1:-1] <= sc[:, None]).sum(-1), 0, K - 1)   # bins whose left knot value <= s
            d0 = dk.gather(1, k[:, None])[:, 0]
            d1 = dk.gather(1, (k + 1)[:, None])[:, 0]
            delta = torch.clamp(sc - y.gather(1, k[:, None])[:, 0], min=0.0)
            qa, qb = 0.5 * w * (d1 - d0), w * d0
            tau = 2.0 * delta / (qb + torch.sqrt(torch.clamp(qb * qb + 4.0 * qa * delta, min=0.0)))
            t = torch.where(inside, -1.0 + w * k.to(v.dtype) + w * tau, s)
            new_i = torch.where(active & inside, safe_rho * t, v[:, i])
            v = torch.cat([v[:, :i], new_i[:, None], v[:, i + 1:]], -1)
        return v.reshape(shape)

    # ---------------------------------------------------------------------------------------------------
    def certificate(self) -> dict:
        """The conditioning bounds of docs/conventions.md ("Conditioning certificate").

        ``slope_min/max``: every layer's diagonal slope; ``det_min/max``: |det J_F|; ``sigma_min/max``: the
        singular values of J_F over the whole domain.
        """
        return spline_certificate(self.dim, self.npos, self.layers, self.log_slope, self.lipschitz)


def spline_certificate(dim: int, npos: int, layers: int, log_slope: float, lipschitz: float) -> dict:
    """Bounds on J_F of a spline coupling flow from its structure (docs/conventions.md; re-checked in C++)."""
    E, Lc = float(log_slope), float(lipschitz)
    s_max = math.exp(2.0 * E)
    s_min = 1.0 / s_max
    nrot = dim - npos
    sig_max, sig_min = 1.0, 1.0
    for layer in range(layers):
        i = layer % dim
        if dim == 1:
            lo, hi = s_min, s_max
        else:
            nfactors = (npos - (1 if i < npos else 0)) + (1 if (nrot - (1 if i >= npos else 0)) > 0 else 0)
            shear = 4.0 * E * (BETA_FACTOR_SLOPE * math.sqrt(nfactors) + Lc)
            if i >= npos and nrot >= 2:
                shear += 2.0 * E * s_max
            # J_l is I but for row i = (g, s); its singular values are 1 (d - 2 times) and those of the 2x2
            # [[1, 0], [|g|, s]]: sigma_max^2 + sigma_min^2 = 1 + |g|^2 + s^2, sigma_max sigma_min = s.
            hi = _sigma_max_2x2(shear, s_max)
            lo = s_min / _sigma_max_2x2(shear, s_min)
        sig_max *= hi
        sig_min *= lo
    return {"slope_min": s_min, "slope_max": s_max, "det_min": s_min ** layers, "det_max": s_max ** layers,
            "sigma_min": sig_min, "sigma_max": sig_max}


def _sigma_max_2x2(shear: float, slope: float) -> float:
    """Largest singular value of [[1, 0], [shear, slope]] (increasing in both arguments)."""
    t = 1.0 + shear * shear + slope * slope
    return math.sqrt(0.5 * (t + math.sqrt(max(t * t - 4.0 * slope * slope, 0.0))))
