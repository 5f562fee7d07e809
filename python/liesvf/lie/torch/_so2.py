"""SO(2) in torch: hat, vee, Exp, Log, Adjoint and Jacobians of a rotation angle."""
from __future__ import annotations

import math

import torch
from torch import Tensor

from ._common import _check, _ones11, _tensor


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


def so2_adjoint(X: Tensor) -> Tensor:
    r"""``Ad(R) = 1`` (SO(2) is abelian).

    Arguments:
        X: Rotation matrices, with shape :math:`(*, 2, 2)`.

    Returns:
        Ones, with shape :math:`(*, 1, 1)`.
    """
    r = _check(X, (2, 2), "X")
    return _ones11(r, r.shape[:-2])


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
