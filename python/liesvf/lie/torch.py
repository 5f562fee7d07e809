# One file, not one per group (~940 lines): the groups share the 0/0 series; SE(2), SE(3), S2 build on the SO maps.
r"""The Lie-group maps of docs/conventions.md in torch, for training.

Everything here is batched over leading dimensions (written :math:`*`; batch dimensions broadcast where a
function takes two arrays), works in float32 and float64, and is differentiable, double backward included,
with finite gradients at and near zero and near an angle of pi.

Conventions (docs/conventions.md): SE(3) twists are ``[v; w]`` (linear first), SE(2) twists ``[v_x, v_y, w]``,
an SO(2) tangent is a scalar ``theta`` (shape :math:`(*)`); ``Exp(xi + d) ~= Exp(J_l(xi) d) Exp(xi) ~=
Exp(xi) Exp(J_r(xi) d)``; ``J_l(xi) = Ad(Exp(xi)) J_r(xi)``; ``J_r(xi) = J_l(-xi)``; Log returns angles in
``[0, pi]`` (SO(2): ``(-pi, pi]``), at exactly pi the axis whose largest-magnitude component is positive.

Why the code looks the way it does: every coefficient that is ``0/0`` at zero (``sin(t)/t``, ``(1 - cos t)/t^2``,
...) is a function of ``t^2`` evaluated either by its Taylor series (small ``t``) or its closed form, and
each branch only ever sees inputs that are safe for it (the "double where"), so that the unused branch never
produces a NaN or inf that autograd would multiply by zero. The series are used up to ``t < 1`` with enough
terms for float64 round-off (truncation < 1e-19), which keeps the cancellation of the closed forms small for
both dtypes.

The chart of a stable field (:func:`chart_log`, :func:`chart_exp`, :func:`chart_differential`) is in the field
layer, :mod:`liesvf.field.chart` (as in C++); the names are re-exported here lazily, so ``lt.chart_log`` works.
"""
from __future__ import annotations

import functools
import math
import warnings
from fractions import Fraction
from typing import Callable, Sequence, Tuple

import torch
from torch import Tensor

from .._core import ShapeError
from ..groups import GROUPS  # the group table (liesvf.groups, read from C++)

__all__ = [
    "so2_hat", "so2_vee", "so2_exp", "so2_log", "so2_adjoint", "so2_left_jacobian", "so2_right_jacobian",
    "so2_left_jacobian_inv", "so2_right_jacobian_inv",
    "so3_hat", "so3_vee", "so3_exp", "so3_log", "so3_adjoint", "so3_left_jacobian", "so3_right_jacobian",
    "so3_left_jacobian_inv", "so3_right_jacobian_inv",
    "se2_hat", "se2_vee", "se2_exp", "se2_log", "se2_adjoint", "se2_left_jacobian", "se2_right_jacobian",
    "se2_left_jacobian_inv", "se2_right_jacobian_inv",
    "se3_hat", "se3_vee", "se3_exp", "se3_log", "se3_adjoint", "se3_q", "se3_left_jacobian",
    "se3_right_jacobian", "se3_left_jacobian_inv", "se3_right_jacobian_inv",
    "s2_base_rotation", "s2_tangent_basis", "s2_exp_at", "s2_log_at", "s2_exp_derivative",
    "SO2", "SO3", "SE2", "SE3", "S2",
    "chart_log", "chart_exp", "chart_differential", "GROUPS",
]

# ------------------------------------------------------------------------------------------------------------
# input checks and small helpers


def _renamed(**old_to_new: str):
    """Keeps a renamed keyword working, with a DeprecationWarning: the maps' arguments are named as in numpy
    (liesvf.lie: xi, X, M) since the one-vocabulary change; torch used w, r, h, m before."""

    def wrap(f):
        @functools.wraps(f)
        def accepting_old_names(*args, **kwargs):
            for old, new in old_to_new.items():
                if old in kwargs:
                    warnings.warn(f"{f.__name__}({old}=...) is deprecated: the argument is now {new}",
                                  DeprecationWarning, stacklevel=2)
                    kwargs[new] = kwargs.pop(old)
            return f(*args, **kwargs)

        return accepting_old_names

    return wrap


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


# ------------------------------------------------------------------------------------------------------------
# SO(2)


@_renamed(theta="xi")
def so2_hat(xi: Tensor) -> Tensor:
    r"""``hat(theta) = [[0, -theta], [theta, 0]]``.

    Arguments:
        xi: Angles, with shape :math:`(*)`.

    Returns:
        Skew matrices, with shape :math:`(*, 2, 2)`.
    """
    theta = _tensor(xi, "xi")
    o = torch.zeros_like(theta)
    return torch.stack([o, -theta, theta, o], dim=-1).reshape(theta.shape + (2, 2))


@_renamed(m="M")
def so2_vee(M: Tensor) -> Tensor:
    r"""Inverse of :func:`so2_hat`: ``m[..., 1, 0]``.

    Arguments:
        M: Skew matrices, with shape :math:`(*, 2, 2)`.

    Returns:
        Angles, with shape :math:`(*)`.
    """
    m = _check(M, (2, 2), "M")
    return m[..., 1, 0]


def so2_exp(theta: Tensor) -> Tensor:
    r"""``Exp(theta) = [[cos, -sin], [sin, cos]]``.

    Arguments:
        theta: Angles, with shape :math:`(*)`.

    Returns:
        Rotation matrices, with shape :math:`(*, 2, 2)`.
    """
    theta = _tensor(theta, "theta")
    c, s = torch.cos(theta), torch.sin(theta)
    return torch.stack([c, -s, s, c], dim=-1).reshape(theta.shape + (2, 2))


@_renamed(r="R")
def so2_log(R: Tensor) -> Tensor:
    r"""``Log(R) = atan2(R10, R00)`` in :math:`(-\pi, \pi]` (exactly pi gives ``+pi``, also for ``R10 = -0``).

    Arguments:
        R: Rotation matrices, with shape :math:`(*, 2, 2)`.

    Returns:
        Angles, with shape :math:`(*)`.
    """
    r = _check(R, (2, 2), "R")
    s, c = r[..., 1, 0], r[..., 0, 0]
    theta = torch.atan2(s, c)
    return torch.where((s == 0) & (c < 0), torch.full_like(theta, math.pi), theta)


def _ones11(ref: Tensor, batch) -> Tensor:
    return torch.ones(tuple(batch) + (1, 1), dtype=ref.dtype, device=ref.device)


@_renamed(r="X")
def so2_adjoint(X: Tensor) -> Tensor:
    r"""``Ad(R) = 1`` (SO(2) is abelian).

    Arguments:
        X: Rotation matrices, with shape :math:`(*, 2, 2)`.

    Returns:
        Ones, with shape :math:`(*, 1, 1)`.
    """
    r = _check(X, (2, 2), "X")
    return _ones11(r, r.shape[:-2])


@_renamed(theta="xi")
def so2_left_jacobian(xi: Tensor) -> Tensor:
    r"""``J_l(theta) = 1``.

    Arguments:
        xi: Angles, with shape :math:`(*)`.

    Returns:
        Ones, with shape :math:`(*, 1, 1)`.
    """
    theta = _tensor(xi, "xi")
    return _ones11(theta, theta.shape)


so2_right_jacobian = so2_left_jacobian
so2_left_jacobian_inv = so2_left_jacobian
so2_right_jacobian_inv = so2_left_jacobian


# ------------------------------------------------------------------------------------------------------------
# SO(3)


@_renamed(w="xi")
def so3_hat(xi: Tensor) -> Tensor:
    r"""``hat(w) = [w]_x``, so that ``hat(w) u = w x u``.

    Arguments:
        xi: Vectors, with shape :math:`(*, 3)`.

    Returns:
        Skew matrices, with shape :math:`(*, 3, 3)`.
    """
    w = _check(xi, (3,), "xi")
    x, y, z = w.unbind(-1)
    o = torch.zeros_like(x)
    return torch.stack([o, -z, y, z, o, -x, -y, x, o], dim=-1).reshape(w.shape[:-1] + (3, 3))


@_renamed(m="M")
def so3_vee(M: Tensor) -> Tensor:
    r"""Inverse of :func:`so3_hat`: ``(m21, m02, m10)``.

    Arguments:
        M: Skew matrices, with shape :math:`(*, 3, 3)`.

    Returns:
        Vectors, with shape :math:`(*, 3)`.
    """
    m = _check(M, (3, 3), "M")
    return torch.stack([m[..., 2, 1], m[..., 0, 2], m[..., 1, 0]], dim=-1)


def _so3_poly(w: Tensor, a: Tensor, b: Tensor) -> Tensor:
    """``I + a [w] + b [w]^2`` with ``a``, ``b`` of shape ``[*]``."""
    k = so3_hat(w)
    return _eye(3, w) + a[..., None, None] * k + b[..., None, None] * (k @ k)


@_renamed(w="xi")
def so3_exp(xi: Tensor) -> Tensor:
    r"""``Exp(w) = I + sin(t)/t [w] + (1 - cos t)/t^2 [w]^2``, ``t = |w|`` (Rodrigues).

    Arguments:
        xi: Rotation vectors, with shape :math:`(*, 3)`.

    Returns:
        Rotation matrices, with shape :math:`(*, 3, 3)`.
    """
    w = _check(xi, (3,), "xi")
    t2 = (w * w).sum(-1)
    return _so3_poly(w, _coeff_sinc(t2), _coeff_b(t2))


@_renamed(r="X")
def so3_log(X: Tensor) -> Tensor:
    r"""Principal ``Log(R)``: the rotation vector of angle in :math:`[0, \pi]`.

    With ``a = vee(R - R^T)/2 = sin(t) n`` and ``c = (tr R - 1)/2 = cos t``: for ``c >= 0`` it is
    ``atan2(|a|, c)/|a| a``; for ``c < 0`` (near pi) the axis comes from the symmetric part
    ``(R + R^T)/2 - c I = (1 - c) n n^T`` (its largest diagonal entry), the sign from ``n . a``. At exactly pi
    (``a = 0``) the largest-magnitude component of ``n`` is positive (docs/conventions.md).

    Arguments:
        X: Rotation matrices, with shape :math:`(*, 3, 3)`.

    Returns:
        Rotation vectors, with shape :math:`(*, 3)`.
    """
    r = _check(X, (3, 3), "X")
    rt = _t(r)
    a = 0.5 * so3_vee(r - rt)
    c = 0.5 * (r.diagonal(dim1=-2, dim2=-1).sum(-1) - 1.0)
    s2 = (a * a).sum(-1)
    one = torch.ones_like(c)
    near_pi = c < 0

    w_reg = a * _theta_over_sin(s2, c, ~near_pi)[..., None]

    # near pi: theta from atan2 (accurate to round-off), axis from the symmetric part
    pos = near_pi & (s2 > 0)
    sp = torch.sqrt(torch.where(pos, s2, one))
    sp = torch.where(pos, sp, torch.zeros_like(sp))
    cp = torch.where(near_pi, c, -one)
    theta = torch.atan2(sp, cp)
    m = 0.5 * (r + rt) - cp[..., None, None] * _eye(3, r)
    diag = m.diagonal(dim1=-2, dim2=-1)
    i = diag.argmax(dim=-1, keepdim=True)  # [*, 1]; max diag >= (1 - c)/3 since tr m = 1 - c
    col = torch.take_along_dim(m, i[..., None, :].expand(m.shape[:-1] + (1,)), dim=-1).squeeze(-1)
    mii = torch.take_along_dim(diag, i, dim=-1).squeeze(-1)
    den = torch.where(near_pi, mii * (1.0 - cp), one)
    # col has a positive i-th entry, i the largest-magnitude component of n: flipping on n.a < 0 only keeps
    # that component positive at exactly pi (a = 0), as docs/conventions.md asks
    sign = torch.where((col * a).sum(-1) < 0, -one, one)
    w_pi = (theta * sign / torch.sqrt(den))[..., None] * col

    return torch.where(near_pi[..., None], w_pi, w_reg)


@_renamed(r="X")
def so3_adjoint(X: Tensor) -> Tensor:
    r"""``Ad(R) = R``.

    Arguments:
        X: Rotation matrices, with shape :math:`(*, 3, 3)`.

    Returns:
        The adjoint matrices, with shape :math:`(*, 3, 3)`.
    """
    return _check(X, (3, 3), "X").clone()


@_renamed(w="xi")
def so3_left_jacobian(xi: Tensor) -> Tensor:
    r"""``J_l(w) = I + (1 - cos t)/t^2 [w] + (t - sin t)/t^3 [w]^2``.

    Arguments:
        xi: Rotation vectors, with shape :math:`(*, 3)`.

    Returns:
        Jacobians, with shape :math:`(*, 3, 3)`.
    """
    w = _check(xi, (3,), "xi")
    t2 = (w * w).sum(-1)
    return _so3_poly(w, _coeff_b(t2), _coeff_c(t2))


@_renamed(w="xi")
def so3_right_jacobian(xi: Tensor) -> Tensor:
    r"""``J_r(w) = J_l(-w)``.

    Arguments:
        xi: Rotation vectors, with shape :math:`(*, 3)`.

    Returns:
        Jacobians, with shape :math:`(*, 3, 3)`.
    """
    return so3_left_jacobian(-_check(xi, (3,), "xi"))


@_renamed(w="xi")
def so3_left_jacobian_inv(xi: Tensor) -> Tensor:
    r"""``J_l(w)^-1 = I - [w]/2 + (1 - (t/2) cot(t/2))/t^2 [w]^2`` (exact; finite through pi).

    Arguments:
        xi: Rotation vectors (angle < 2 pi), with shape :math:`(*, 3)`.

    Returns:
        Inverse Jacobians, with shape :math:`(*, 3, 3)`.
    """
    w = _check(xi, (3,), "xi")
    t2 = (w * w).sum(-1)
    return _so3_poly(w, torch.full_like(t2, -0.5), _coeff_d(t2))


@_renamed(w="xi")
def so3_right_jacobian_inv(xi: Tensor) -> Tensor:
    r"""``J_r(w)^-1 = J_l(-w)^-1``.

    Arguments:
        xi: Rotation vectors (angle < 2 pi), with shape :math:`(*, 3)`.

    Returns:
        Inverse Jacobians, with shape :math:`(*, 3, 3)`.
    """
    return so3_left_jacobian_inv(-_check(xi, (3,), "xi"))


# ------------------------------------------------------------------------------------------------------------
# SE(2): twists [v_x, v_y, w]


def se2_hat(xi: Tensor) -> Tensor:
    r"""``hat([v, w]) = [[0, -w, v_x], [w, 0, v_y], [0, 0, 0]]``.

    Arguments:
        xi: Twists ``[v_x, v_y, w]``, with shape :math:`(*, 3)`.

    Returns:
        Matrices, with shape :math:`(*, 3, 3)`.
    """
    xi = _check(xi, (3,), "xi")
    vx, vy, w = xi.unbind(-1)
    o = torch.zeros_like(w)
    return torch.stack([o, -w, vx, w, o, vy, o, o, o], dim=-1).reshape(xi.shape[:-1] + (3, 3))


@_renamed(m="M")
def se2_vee(M: Tensor) -> Tensor:
    r"""Inverse of :func:`se2_hat`: ``(m02, m12, m10)``.

    Arguments:
        M: Matrices, with shape :math:`(*, 3, 3)`.

    Returns:
        Twists, with shape :math:`(*, 3)`.
    """
    m = _check(M, (3, 3), "M")
    return torch.stack([m[..., 0, 2], m[..., 1, 2], m[..., 1, 0]], dim=-1)


def _rot2(a: Tensor, b: Tensor) -> Tensor:
    """``[[a, -b], [b, a]]`` for ``a``, ``b`` of shape ``[*]``."""
    return torch.stack([a, -b, b, a], dim=-1).reshape(a.shape + (2, 2))


def _se2_v(w: Tensor) -> Tensor:
    t2 = w * w
    return _rot2(_coeff_sinc(t2), w * _coeff_b(t2))


def _se2_v_inv(w: Tensor) -> Tensor:
    """``V(w)^-1 = [[a, w/2], [-w/2, a]]``, ``a = (w/2) cot(w/2)``."""
    t2 = w * w
    return _rot2(1.0 - t2 * _coeff_d(t2), -0.5 * w)


def se2_exp(xi: Tensor) -> Tensor:
    r"""``Exp([v, w]) = [[R(w), V(w) v], [0, 1]]``, ``V = [[sin w/w, -(1 - cos w)/w], [(1 - cos w)/w, sin w/w]]``.

    Arguments:
        xi: Twists ``[v_x, v_y, w]``, with shape :math:`(*, 3)`.

    Returns:
        Homogeneous matrices, with shape :math:`(*, 3, 3)`.
    """
    xi = _check(xi, (3,), "xi")
    w = xi[..., 2]
    return _homogeneous(so2_exp(w), _mv(_se2_v(w), xi[..., :2]))


@_renamed(h="X")
def se2_log(X: Tensor) -> Tensor:
    r"""Principal ``Log(H) = [V(w)^-1 p, w]``, ``w = atan2(R10, R00)`` in :math:`(-\pi, \pi]`.

    Arguments:
        X: Homogeneous matrices, with shape :math:`(*, 3, 3)`.

    Returns:
        Twists ``[v_x, v_y, w]``, with shape :math:`(*, 3)`.
    """
    h = _check(X, (3, 3), "X")
    w = so2_log(h[..., :2, :2])
    v = _mv(_se2_v_inv(w), h[..., :2, 2])
    return torch.cat([v, w[..., None]], dim=-1)


@_renamed(h="X")
def se2_adjoint(X: Tensor) -> Tensor:
    r"""``Ad(H) = [[R, (p_y, -p_x)^T], [0, 1]]``.

    Arguments:
        X: Homogeneous matrices, with shape :math:`(*, 3, 3)`.

    Returns:
        Adjoint matrices, with shape :math:`(*, 3, 3)`.
    """
    h = _check(X, (3, 3), "X")
    col = torch.stack([h[..., 1, 2], -h[..., 0, 2]], dim=-1)
    return _homogeneous(h[..., :2, :2], col)


def se2_left_jacobian(xi: Tensor) -> Tensor:
    r"""``J_l = [[V(w), c], [0, 1]]``, ``c = [P v_x + B v_y, -B v_x + P v_y]``,
    ``P = (w - sin w)/w^2``, ``B = (1 - cos w)/w^2``.

    Arguments:
        xi: Twists ``[v_x, v_y, w]``, with shape :math:`(*, 3)`.

    Returns:
        Jacobians, with shape :math:`(*, 3, 3)`.
    """
    xi = _check(xi, (3,), "xi")
    vx, vy, w = xi.unbind(-1)
    t2 = w * w
    a, b, p = _coeff_sinc(t2), _coeff_b(t2), w * _coeff_c(t2)
    col = torch.stack([p * vx + b * vy, -b * vx + p * vy], dim=-1)
    return _homogeneous(_rot2(a, w * b), col)


def se2_right_jacobian(xi: Tensor) -> Tensor:
    r"""``J_r(xi) = J_l(-xi)``.

    Arguments:
        xi: Twists ``[v_x, v_y, w]``, with shape :math:`(*, 3)`.

    Returns:
        Jacobians, with shape :math:`(*, 3, 3)`.
    """
    return se2_left_jacobian(-_check(xi, (3,), "xi"))


def se2_left_jacobian_inv(xi: Tensor) -> Tensor:
    r"""``J_l^-1 = [[V^-1, -V^-1 c], [0, 1]]`` (exact, closed form).

    Arguments:
        xi: Twists ``[v_x, v_y, w]`` (``|w| < 2 pi``), with shape :math:`(*, 3)`.

    Returns:
        Inverse Jacobians, with shape :math:`(*, 3, 3)`.
    """
    xi = _check(xi, (3,), "xi")
    vx, vy, w = xi.unbind(-1)
    t2 = w * w
    b, p = _coeff_b(t2), w * _coeff_c(t2)
    col = torch.stack([p * vx + b * vy, -b * vx + p * vy], dim=-1)
    vinv = _se2_v_inv(w)
    return _homogeneous(vinv, -_mv(vinv, col))


def se2_right_jacobian_inv(xi: Tensor) -> Tensor:
    r"""``J_r(xi)^-1 = J_l(-xi)^-1``.

    Arguments:
        xi: Twists ``[v_x, v_y, w]`` (``|w| < 2 pi``), with shape :math:`(*, 3)`.

    Returns:
        Inverse Jacobians, with shape :math:`(*, 3, 3)`.
    """
    return se2_left_jacobian_inv(-_check(xi, (3,), "xi"))


# ------------------------------------------------------------------------------------------------------------
# SE(3): twists [v; w] (linear first)


def se3_hat(xi: Tensor) -> Tensor:
    r"""``hat([v; w]) = [[[w]_x, v], [0, 0]]``.

    Arguments:
        xi: Twists ``[v; w]``, with shape :math:`(*, 6)`.

    Returns:
        Matrices, with shape :math:`(*, 4, 4)`.
    """
    xi = _check(xi, (6,), "xi")
    top = torch.cat([so3_hat(xi[..., 3:]), xi[..., :3, None]], dim=-1)
    return torch.cat([top, torch.zeros_like(top[..., :1, :])], dim=-2)


@_renamed(m="M")
def se3_vee(M: Tensor) -> Tensor:
    r"""Inverse of :func:`se3_hat`.

    Arguments:
        M: Matrices, with shape :math:`(*, 4, 4)`.

    Returns:
        Twists ``[v; w]``, with shape :math:`(*, 6)`.
    """
    m = _check(M, (4, 4), "M")
    return torch.cat([m[..., :3, 3], so3_vee(m[..., :3, :3])], dim=-1)


def se3_exp(xi: Tensor) -> Tensor:
    r"""``Exp([v; w]) = [[Exp(w), J_l^SO3(w) v], [0, 1]]``.

    Arguments:
        xi: Twists ``[v; w]``, with shape :math:`(*, 6)`.

    Returns:
        Homogeneous matrices, with shape :math:`(*, 4, 4)`.
    """
    xi = _check(xi, (6,), "xi")
    w = xi[..., 3:]
    t2 = (w * w).sum(-1)
    k = so3_hat(w)
    k2 = k @ k
    eye = _eye(3, xi)
    b = _coeff_b(t2)[..., None, None]
    r = eye + _coeff_sinc(t2)[..., None, None] * k + b * k2
    v = eye + b * k + _coeff_c(t2)[..., None, None] * k2
    return _homogeneous(r, _mv(v, xi[..., :3]))


@_renamed(h="X")
def se3_log(X: Tensor) -> Tensor:
    r"""Principal ``Log(H) = [J_l^SO3(w)^-1 p; w]``, ``w = Log(R)`` (:func:`so3_log`).

    Arguments:
        X: Homogeneous matrices, with shape :math:`(*, 4, 4)`.

    Returns:
        Twists ``[v; w]``, with shape :math:`(*, 6)`.
    """
    h = _check(X, (4, 4), "X")
    w = so3_log(h[..., :3, :3])
    return torch.cat([_mv(so3_left_jacobian_inv(w), h[..., :3, 3]), w], dim=-1)


@_renamed(h="X")
def se3_adjoint(X: Tensor) -> Tensor:
    r"""``Ad(H) = [[R, [p]_x R], [0, R]]`` (maps a body twist ``[v; w]`` to the spatial twist).

    Arguments:
        X: Homogeneous matrices, with shape :math:`(*, 4, 4)`.

    Returns:
        Adjoint matrices, with shape :math:`(*, 6, 6)`.
    """
    h = _check(X, (4, 4), "X")
    r = h[..., :3, :3]
    return _blocks([[r, so3_hat(h[..., :3, 3]) @ r], [torch.zeros_like(r), r]])


def se3_q(xi: Tensor) -> Tensor:
    r"""Barfoot's ``Q(v, w)``, the upper-right block of the SE(3) left Jacobian.

    ``Q = [v]/2 + C ([w][v] + [v][w] + [w][v][w]) + G ([w]^2[v] + [v][w]^2 - 3[w][v][w])
    + H ([w][v][w]^2 + [w]^2[v][w])`` with ``C = (t - sin t)/t^3``, ``G = (t^2 + 2 cos t - 2)/(2 t^4)``,
    ``H = (2t - 3 sin t + t cos t)/(2 t^5)``, ``t = |w|``.

    Arguments:
        xi: Twists ``[v; w]``, with shape :math:`(*, 6)`.

    Returns:
        Matrices, with shape :math:`(*, 3, 3)`.
    """
    xi = _check(xi, (6,), "xi")
    w = xi[..., 3:]
    t2 = (w * w).sum(-1)
    kv, kw = so3_hat(xi[..., :3]), so3_hat(w)
    wv, vw = kw @ kv, kv @ kw
    wvw = wv @ kw
    c = _coeff_c(t2)[..., None, None]
    g = _coeff_q2(t2)[..., None, None]
    hh = _coeff_q3(t2)[..., None, None]
    return (0.5 * kv + c * (wv + vw + wvw) + g * (kw @ wv + vw @ kw - 3.0 * wvw)
            + hh * (wvw @ kw + kw @ wvw))


def se3_left_jacobian(xi: Tensor) -> Tensor:
    r"""``J_l = [[J_l^SO3(w), Q(v, w)], [0, J_l^SO3(w)]]``.

    Arguments:
        xi: Twists ``[v; w]``, with shape :math:`(*, 6)`.

    Returns:
        Jacobians, with shape :math:`(*, 6, 6)`.
    """
    xi = _check(xi, (6,), "xi")
    j = so3_left_jacobian(xi[..., 3:])
    return _blocks([[j, se3_q(xi)], [torch.zeros_like(j), j]])


def se3_right_jacobian(xi: Tensor) -> Tensor:
    r"""``J_r(xi) = J_l(-xi)``.

    Arguments:
        xi: Twists ``[v; w]``, with shape :math:`(*, 6)`.

    Returns:
        Jacobians, with shape :math:`(*, 6, 6)`.
    """
    return se3_left_jacobian(-_check(xi, (6,), "xi"))


def se3_left_jacobian_inv(xi: Tensor) -> Tensor:
    r"""``J_l^-1 = [[J^-1, -J^-1 Q J^-1], [0, J^-1]]``, ``J = J_l^SO3(w)`` (exact, closed form).

    Arguments:
        xi: Twists ``[v; w]`` (angle < 2 pi), with shape :math:`(*, 6)`.

    Returns:
        Inverse Jacobians, with shape :math:`(*, 6, 6)`.
    """
    xi = _check(xi, (6,), "xi")
    ji = so3_left_jacobian_inv(xi[..., 3:])
    return _blocks([[ji, -(ji @ se3_q(xi) @ ji)], [torch.zeros_like(ji), ji]])


def se3_right_jacobian_inv(xi: Tensor) -> Tensor:
    r"""``J_r(xi)^-1 = J_l(-xi)^-1``.

    Arguments:
        xi: Twists ``[v; w]`` (angle < 2 pi), with shape :math:`(*, 6)`.

    Returns:
        Inverse Jacobians, with shape :math:`(*, 6, 6)`.
    """
    return se3_left_jacobian_inv(-_check(xi, (6,), "xi"))


# ------------------------------------------------------------------------------------------------------------
# S2


def s2_base_rotation(base: Tensor) -> Tensor:
    r"""``R_b``: the minimal rotation taking the north pole ``e_z`` to ``b`` (about ``e_z x b``);
    ``diag(1, -1, -1)`` at the south pole exactly.

    ``R_b = [[1 - q b_x^2, -q b_x b_y, b_x], [-q b_x b_y, 1 - q b_y^2, b_y], [-b_x, -b_y, b_z]]`` with
    ``q = 1/(1 + b_z)``, computed as ``(1 - b_z)/(b_x^2 + b_y^2)`` when ``b_z < 0`` (no cancellation).
    ``b`` is normalised first (as in C++), so a slightly non-unit base still gives a rotation.

    Arguments:
        base: Unit vectors (nonzero), with shape :math:`(*, 3)`.

    Returns:
        Rotation matrices, with shape :math:`(*, 3, 3)`.
    """
    b = _check(base, (3,), "base")
    b = b / torch.linalg.vector_norm(b, dim=-1, keepdim=True)
    bx, by, bz = b.unbind(-1)
    one = torch.ones_like(bz)
    rs = bx * bx + by * by
    north = bz >= 0
    south = ~north & (rs == 0)
    den = torch.where(north, 1.0 + bz, torch.where(south, one, rs))
    fac = torch.where(north, one, 1.0 - bz)
    qxx, qxy, qyy = fac * (bx * bx) / den, fac * (bx * by) / den, fac * (by * by) / den
    r = torch.stack([1.0 - qxx, -qxy, bx, -qxy, 1.0 - qyy, by, -bx, -by, bz], dim=-1)
    r = r.reshape(b.shape[:-1] + (3, 3))
    pole = torch.diag(torch.tensor([1.0, -1.0, -1.0], dtype=b.dtype, device=b.device))
    return torch.where(south[..., None, None], pole, r)


def s2_tangent_basis(base: Tensor) -> Tensor:
    r"""``(e1(b), e2(b))``: the first two columns of ``R_b`` (:func:`s2_base_rotation`).

    Arguments:
        base: Unit vectors, with shape :math:`(*, 3)`.

    Returns:
        Orthonormal tangent bases, with shape :math:`(*, 3, 2)`.
    """
    return s2_base_rotation(base)[..., :, :2]


def _s2_e(v: Tensor) -> Tensor:
    """``E(v) = [sin|v| v/|v|; cos|v|]``."""
    t2 = (v * v).sum(-1)
    return torch.cat([_coeff_sinc(t2)[..., None] * v, (1.0 - t2 * _coeff_b(t2))[..., None]], dim=-1)


def s2_exp_derivative(v: Tensor) -> Tensor:
    r"""``dE(v)``, the derivative of ``E(v) = [sin|v| v/|v|; cos|v|]``:
    ``[[A I - F v v^T], [-A v^T]]``, ``A = sin t/t``, ``F = (sin t - t cos t)/t^3``, ``t = |v|``.

    Arguments:
        v: Tangent coordinates, with shape :math:`(*, 2)`.

    Returns:
        Derivatives, with shape :math:`(*, 3, 2)`.
    """
    v = _check(v, (2,), "v")
    t2 = (v * v).sum(-1)
    a = _coeff_sinc(t2)[..., None, None]
    top = a * _eye(2, v) - _coeff_e(t2)[..., None, None] * (v[..., :, None] * v[..., None, :])
    return torch.cat([top, -a * v[..., None, :]], dim=-2)


def s2_exp_at(v: Tensor, base: Tensor) -> Tensor:
    r"""``exp_b(v) = R_b [sin|v| v/|v|; cos|v|]``.

    Arguments:
        v: Tangent coordinates at ``base`` (in the basis of :func:`s2_tangent_basis`), with shape :math:`(*, 2)`.
        base: Unit vectors, with shape :math:`(*, 3)`.

    Returns:
        Unit vectors, with shape :math:`(*, 3)`.
    """
    v = _check(v, (2,), "v")
    base = _check(base, (3,), "base")
    return _mv(s2_base_rotation(base), _s2_e(v))


def s2_log_at(x: Tensor, base: Tensor) -> Tensor:
    r"""``log_b(x)``, the inverse of :func:`s2_exp_at`: ``|v| in [0, pi]``; ``(pi, 0)`` at the antipode.

    Arguments:
        x: Unit vectors, with shape :math:`(*, 3)`.
        base: Unit vectors, with shape :math:`(*, 3)`.

    Returns:
        Tangent coordinates at ``base``, with shape :math:`(*, 2)`.
    """
    x = _check(x, (3,), "x")
    base = _check(base, (3,), "base")
    y = _mv(_t(s2_base_rotation(base)), x)
    yt, c = y[..., :2], y[..., 2]
    s2 = (yt * yt).sum(-1)
    antipode = (s2 == 0) & (c < 0)
    v = yt * _theta_over_sin(s2, c, ~antipode)[..., None]
    pi = torch.stack([torch.full_like(c, math.pi), torch.zeros_like(c)], dim=-1)
    return torch.where(antipode[..., None], pi, v)


# ------------------------------------------------------------------------------------------------------------
# one vocabulary: the maps above under the names of liesvf.lie (numpy) and of C++ (lie::SO3::left_jacobian):
# lt.SO3.left_jacobian is lt.so3_left_jacobian, lt.S2.exp(v, base) is lt.s2_exp_at(v, base)

_GROUP_MAPS = ("hat", "vee", "exp", "log", "adjoint", "left_jacobian", "right_jacobian", "left_jacobian_inv",
               "right_jacobian_inv")


def _group_namespace(name: str) -> type:
    prefix = name.lower()
    body = {m: staticmethod(globals()[f"{prefix}_{m}"]) for m in _GROUP_MAPS}
    body["__doc__"] = (f"{name}'s maps in torch, named as ``liesvf.lie.{name}`` (numpy) and ``lie::{name}`` (C++): "
                       f"``{name}.exp`` is :func:`{prefix}_exp`, and so on for {', '.join(_GROUP_MAPS)}.")
    body["__module__"] = __name__
    return type(name, (), body)


SO2, SO3, SE2, SE3 = (_group_namespace(n) for n in ("SO2", "SO3", "SE2", "SE3"))


def _north_pole(like: Tensor) -> Tensor:
    return torch.zeros_like(like).index_fill(-1, torch.tensor([2], device=like.device), 1.0)


class S2:
    """S2's maps in torch, named and ordered as ``liesvf.lie.S2`` (numpy) and ``s2::exp(v, base)`` (C++): the
    tangent or point first, the base point last (default: the north pole ``e_z``)."""

    @staticmethod
    def exp(v: Tensor, base: Tensor | None = None) -> Tensor:
        """:func:`s2_exp_at`; ``v`` :math:`(*, 2)`, ``base`` :math:`(*, 3)` (default ``e_z``) -> :math:`(*, 3)`."""
        v = _check(v, (2,), "v")
        return _s2_e(v) if base is None else s2_exp_at(v, base)

    @staticmethod
    def log(x: Tensor, base: Tensor | None = None) -> Tensor:
        """:func:`s2_log_at`; ``x`` :math:`(*, 3)`, ``base`` :math:`(*, 3)` (default ``e_z``) -> :math:`(*, 2)`."""
        x = _check(x, (3,), "x")
        return s2_log_at(x, _north_pole(x) if base is None else base)

    tangent_basis = staticmethod(s2_tangent_basis)
    base_rotation = staticmethod(s2_base_rotation)
    exp_derivative = staticmethod(s2_exp_derivative)


# ------------------------------------------------------------------------------------------------------------
# moved to liesvf.field.chart; kept so existing imports work (lazily, PEP 562: the Lie layer does not import the
# field layer when it is imported)

_MOVED_TO_FIELD_CHART = ("chart_log", "chart_exp", "chart_differential", "_group", "_POSE", "_DIM", "_like")


def __getattr__(name: str):
    if name in _MOVED_TO_FIELD_CHART:
        from ..field import chart

        value = getattr(chart, name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_MOVED_TO_FIELD_CHART))
