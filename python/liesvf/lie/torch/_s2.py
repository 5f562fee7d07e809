"""The sphere S2 in torch: the base rotation and tangent basis at a point, exp and log at a base point."""
from __future__ import annotations

import math

import torch
from torch import Tensor

from ._common import _check, _coeff_b, _coeff_e, _coeff_sinc, _eye, _mv, _t, _theta_over_sin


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


def _north_pole(like: Tensor) -> Tensor:
    return torch.zeros_like(like).index_fill(-1, torch.tensor([2], device=like.device), 1.0)
