"""SE(3) in torch, twists ``[v; w]`` (linear first): hat, vee, Exp, Log, Adjoint, Q and the Jacobians."""
from __future__ import annotations

import torch
from torch import Tensor

from ._common import _blocks, _check, _coeff_b, _coeff_c, _coeff_q2, _coeff_q3, _coeff_sinc, _eye, _homogeneous, _mv
from ._so3 import so3_hat, so3_left_jacobian, so3_left_jacobian_inv, so3_log, so3_vee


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
