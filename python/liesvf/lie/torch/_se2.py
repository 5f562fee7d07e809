"""SE(2) in torch, twists ``[v_x, v_y, w]``: hat, vee, Exp, Log, Adjoint and the Jacobians and their inverses."""
from __future__ import annotations

import torch
from torch import Tensor

from ._common import _check, _coeff_b, _coeff_c, _coeff_d, _coeff_sinc, _homogeneous, _mv
from ._so2 import so2_exp, so2_log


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
