"""SO(3) in torch: hat, vee, Exp, Log (accurate near pi), Adjoint and the Jacobians and their inverses."""
from __future__ import annotations

import torch
from torch import Tensor

from ._common import _check, _coeff_b, _coeff_c, _coeff_d, _coeff_sinc, _eye, _t, _theta_over_sin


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


def so3_adjoint(X: Tensor) -> Tensor:
    r"""``Ad(R) = R``.

    Arguments:
        X: Rotation matrices, with shape :math:`(*, 3, 3)`.

    Returns:
        The adjoint matrices, with shape :math:`(*, 3, 3)`.
    """
    return _check(X, (3, 3), "X").clone()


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


def so3_right_jacobian(xi: Tensor) -> Tensor:
    r"""``J_r(w) = J_l(-w)``.

    Arguments:
        xi: Rotation vectors, with shape :math:`(*, 3)`.

    Returns:
        Jacobians, with shape :math:`(*, 3, 3)`.
    """
    return so3_left_jacobian(-_check(xi, (3,), "xi"))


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


def so3_right_jacobian_inv(xi: Tensor) -> Tensor:
    r"""``J_r(w)^-1 = J_l(-w)^-1``.

    Arguments:
        xi: Rotation vectors (angle < 2 pi), with shape :math:`(*, 3)`.

    Returns:
        Inverse Jacobians, with shape :math:`(*, 3, 3)`.
    """
    return so3_left_jacobian_inv(-_check(xi, (3,), "xi"))
