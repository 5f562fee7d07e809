"""The torch twins' shared parts: tensor checks and small helpers, the 0/0 series coefficients."""
from __future__ import annotations

import math
from fractions import Fraction
from typing import Callable, Sequence, Tuple

import torch
from torch import Tensor

from ..._core import ShapeError

# ------------------------------------------------------------------------------------------------------------
# input checks and small helpers


def _tensor(x, name: str) -> Tensor:
    if not torch.is_tensor(x):
        x = torch.as_tensor(x)
    if not (x.is_floating_point() or x.is_complex()):
        x = x.to(torch.get_default_dtype())
    if x.is_complex():
        raise ValueError(f"{name}: complex tensors are not supported")
    return x


def _check(x, trailing: Tuple[int, ...], name: str) -> Tensor:
    x = _tensor(x, name)
    k = len(trailing)
    if x.dim() < k or tuple(x.shape[x.dim() - k:]) != trailing:
        want = "(*, " + ", ".join(str(t) for t in trailing) + ")"
        raise ShapeError(f"{name} must have shape {want}, got {tuple(x.shape)}")
    return x


def _eye(n: int, ref: Tensor) -> Tensor:
    return torch.eye(n, dtype=ref.dtype, device=ref.device)


def _mv(m: Tensor, v: Tensor) -> Tensor:
    return (m @ v.unsqueeze(-1)).squeeze(-1)


def _t(m: Tensor) -> Tensor:
    return m.transpose(-1, -2)


def _blocks(rows: Sequence[Sequence[Tensor]]) -> Tensor:
    return torch.cat([torch.cat(list(r), dim=-1) for r in rows], dim=-2)


def _homogeneous(r: Tensor, p: Tensor) -> Tensor:
    """``[[R, p], [0, 1]]`` from ``R [*, n, n]`` and ``p [*, n]`` (broadcast)."""
    n = r.shape[-1]
    batch = torch.broadcast_shapes(r.shape[:-2], p.shape[:-1])
    r = r.expand(batch + (n, n))
    p = p.expand(batch + (n,))
    bottom = torch.zeros(batch + (1, n + 1), dtype=r.dtype, device=r.device)
    bottom[..., 0, n] = 1.0
    return torch.cat([torch.cat([r, p.unsqueeze(-1)], dim=-1), bottom], dim=-2)


def _ones11(ref: Tensor, batch) -> Tensor:
    return torch.ones(tuple(batch) + (1, 1), dtype=ref.dtype, device=ref.device)


# ------------------------------------------------------------------------------------------------------------
# the 0/0 coefficients, as functions of t2 = theta^2, named as in C++ (lie::coeff::sinc, b, c, e, d, q2, q3 in
# cpp/include/liesvf/lie/common.hpp): _coeff_<name>(t2), its Taylor coefficients _<NAME>_SERIES

_SERIES_T2 = 1.0  # series for theta < 1; with _N terms the truncation is < 1e-19 there
_N = 12


def _fact(n: int) -> int:
    return math.factorial(n)


def _coefs(term: Callable[[int], Fraction]) -> Tuple[float, ...]:
    return tuple(float(term(k)) for k in range(_N))


def _bernoulli(n: int) -> Fraction:
    b = [Fraction(1)]
    for m in range(1, n + 1):
        b.append(-sum(math.comb(m + 1, k) * b[k] for k in range(m)) / (m + 1))
    return b[n]


# sin(t)/t, (1 - cos t)/t^2, (t - sin t)/t^3, (sin t - t cos t)/t^3
_SINC_SERIES = _coefs(lambda k: Fraction((-1) ** k, _fact(2 * k + 1)))
_B_SERIES = _coefs(lambda k: Fraction((-1) ** k, _fact(2 * k + 2)))
_C_SERIES = _coefs(lambda k: Fraction((-1) ** k, _fact(2 * k + 3)))
_E_SERIES = _coefs(lambda k: Fraction((-1) ** k * (2 * k + 2), _fact(2 * k + 3)))
# Barfoot's Q coefficients: (t^2 + 2 cos t - 2)/(2 t^4), (2t - 3 sin t + t cos t)/(2 t^5)
_Q2_SERIES = _coefs(lambda k: Fraction((-1) ** k, _fact(2 * k + 4)))
_Q3_SERIES = _coefs(lambda k: Fraction((-1) ** k * (k + 1), _fact(2 * k + 5)))
# (1 - (t/2) cot(t/2))/t^2 = -sum_{n>=1} (-1)^n B_2n t^(2n-2)/(2n)!  (B: Bernoulli numbers; radius 2 pi)
_D_SERIES = _coefs(lambda k: -((-1) ** (k + 1)) * _bernoulli(2 * k + 2) / _fact(2 * k + 2))
# atan(x)/x, for the SO(3) / S2 log at small angles (used for x^2 < 0.01: truncation < 1e-19)
_LOG_X2 = 0.01
_ATAN = tuple(float(Fraction((-1) ** k, 2 * k + 1)) for k in range(10))


def _horner(x: Tensor, coefs: Sequence[float]) -> Tensor:
    out = torch.full_like(x, coefs[-1])
    for c in reversed(coefs[:-1]):
        out = out * x + c
    return out


def _coef(t2: Tensor, coefs: Sequence[float], closed: Callable[[Tensor], Tensor]) -> Tensor:
    """Series for small ``t2``, ``closed(theta)`` otherwise; each branch sees only safe inputs."""
    small = t2 < _SERIES_T2
    ts = torch.where(small, t2, torch.zeros_like(t2))
    tb = torch.where(small, torch.ones_like(t2), t2)
    return torch.where(small, _horner(ts, coefs), closed(torch.sqrt(tb)))


def _coeff_sinc(t2):
    return _coef(t2, _SINC_SERIES, lambda t: torch.sin(t) / t)


def _coeff_b(t2):
    # 2 sin^2(t/2) has no cancellation, unlike 1 - cos t
    return _coef(t2, _B_SERIES, lambda t: 2.0 * torch.sin(0.5 * t) ** 2 / (t * t))


def _coeff_c(t2):
    return _coef(t2, _C_SERIES, lambda t: (t - torch.sin(t)) / t ** 3)


def _coeff_e(t2):
    return _coef(t2, _E_SERIES, lambda t: (torch.sin(t) - t * torch.cos(t)) / t ** 3)


def _coeff_q2(t2):
    return _coef(t2, _Q2_SERIES, lambda t: (0.5 * t * t - 2.0 * torch.sin(0.5 * t) ** 2) / t ** 4)


def _coeff_q3(t2):
    return _coef(t2, _Q3_SERIES, lambda t: (2.0 * t - 3.0 * torch.sin(t) + t * torch.cos(t)) / (2.0 * t ** 5))


def _coeff_d(t2):
    # cot form: finite through pi (singular only at 2 pi)
    return _coef(t2, _D_SERIES, lambda t: (1.0 - 0.5 * t * torch.cos(0.5 * t) / torch.sin(0.5 * t)) / (t * t))


def _theta_over_sin(s2: Tensor, c: Tensor, use: Tensor) -> Tensor:
    """``atan2(s, c)/s`` with ``s = sqrt(s2)``, for the entries selected by ``use`` (others: garbage, finite).

    For a rotation ``s = sin(theta)``, ``c = cos(theta)``. Small angles (``c > 0``, ``s/c`` small) go through
    the series of ``atan(x)/x``, ``x = s/c``, which is smooth in ``s2`` at 0.
    """
    one = torch.ones_like(c)
    small = use & (c > 0) & (s2 < _LOG_X2 * c * c)
    regular = use & ~small & (s2 > 0)
    cs = torch.where(small, c, one)
    x2 = torch.where(small, s2, torch.zeros_like(s2)) / (cs * cs)
    k_small = _horner(x2, _ATAN) / cs
    sr = torch.sqrt(torch.where(regular, s2, one))
    k_reg = torch.atan2(sr, torch.where(regular, c, one)) / sr
    return torch.where(small, k_small, k_reg)
