"""The chart of a stable field in torch (docs/conventions.md, "The chart of a stable field"): :func:`chart_log`,
:func:`chart_exp` and :func:`chart_differential`.

The field layer's map between poses and chart coordinates at the target, built on the group maps of
:mod:`liesvf.lie.torch`: batched over leading dimensions, float32 and float64, differentiable like them.
"""
from __future__ import annotations

import torch
from torch import Tensor

from .._core import ModelError
from ..groups import GROUPS, POSE_SHAPE, TANGENT_DIM
from ..lie.torch import (s2_base_rotation, s2_exp_at, s2_exp_derivative, s2_log_at, so2_exp, so2_log, so3_exp,
                         so3_left_jacobian, so3_log)
from ..lie.torch._common import _blocks, _check, _homogeneous, _mv, _ones11, _t, _tensor

__all__ = ["chart_log", "chart_exp", "chart_differential"]


# ------------------------------------------------------------------------------------------------------------
# the chart of a stable field (docs/conventions.md, "The chart of a stable field")


def _like(ref: Tensor, x) -> Tensor:
    """``x`` as a tensor with the dtype and device of ``ref`` (targets are constants: cast them)."""
    return _tensor(x, "target").to(dtype=ref.dtype, device=ref.device)


def _group(group: str) -> str:
    if not isinstance(group, str) or group not in GROUPS:
        raise ModelError(f"unknown group {group!r}; expected one of {', '.join(GROUPS)}")
    return group


def chart_log(group: str, x: Tensor, target: Tensor) -> Tensor:
    r"""The chart ``z = chart(x)`` of a stable field with target ``H``.

    SO2, SO3: ``z = Log(R_H^T R)``; S2: ``z = log_{x_H}(x)``; SE2, SE3: ``z = [R_H^T (p - p_H); Log(R_H^T R)]``.

    Arguments:
        group: ``"SO2"``, ``"SO3"``, ``"SE2"``, ``"SE3"`` or ``"S2"``.
        x: Poses, with shape :math:`(*, 2, 2)`, :math:`(*, 3, 3)`, :math:`(*, 3, 3)`, :math:`(*, 4, 4)` or
            :math:`(*, 3)` respectively.
        target: The target pose, same pose shape (its batch dimensions broadcast); cast to the dtype of ``x``.

    Returns:
        Chart coordinates, with shape :math:`(*, d)`, ``d = 1, 3, 3, 6, 2``.
    """
    group = _group(group)
    x = _check(x, POSE_SHAPE[group], "x")
    target = _check(_like(x, target), POSE_SHAPE[group], "target")
    if group == "S2":
        return s2_log_at(x, target)
    n = POSE_SHAPE[group][0]
    if group in ("SO2", "SO3"):
        rel = _t(target) @ x
        return so2_log(rel)[..., None] if group == "SO2" else so3_log(rel)
    m = n - 1
    rh = target[..., :m, :m]
    zp = _mv(_t(rh), x[..., :m, m] - target[..., :m, m])
    rel = _t(rh) @ x[..., :m, :m]
    zr = so2_log(rel)[..., None] if group == "SE2" else so3_log(rel)
    batch = torch.broadcast_shapes(zp.shape[:-1], zr.shape[:-1])
    return torch.cat([zp.expand(batch + zp.shape[-1:]), zr.expand(batch + zr.shape[-1:])], dim=-1)


def chart_exp(group: str, z: Tensor, target: Tensor) -> Tensor:
    r"""The inverse of :func:`chart_log`: the pose at chart coordinates ``z``.

    SO2, SO3: ``R = R_H Exp(z)``; S2: ``x = exp_{x_H}(z)``; SE2, SE3: ``p = p_H + R_H z_p``,
    ``R = R_H Exp(z_r)``.

    Arguments:
        group: ``"SO2"``, ``"SO3"``, ``"SE2"``, ``"SE3"`` or ``"S2"``.
        z: Chart coordinates, with shape :math:`(*, d)`, ``d = 1, 3, 3, 6, 2``.
        target: The target pose (pose shape as in :func:`chart_log`); cast to the dtype of ``z``.

    Returns:
        Poses, with shape :math:`(*, \text{pose shape})`.
    """
    group = _group(group)
    z = _check(z, (TANGENT_DIM[group],), "z")
    target = _check(_like(z, target), POSE_SHAPE[group], "target")
    if group == "S2":
        return s2_exp_at(z, target)
    if group == "SO2":
        return target @ so2_exp(z[..., 0])
    if group == "SO3":
        return target @ so3_exp(z)
    m = 2 if group == "SE2" else 3
    rh = target[..., :m, :m]
    rot = so2_exp(z[..., m]) if group == "SE2" else so3_exp(z[..., m:])
    return _homogeneous(rh @ rot, target[..., :m, m] + _mv(rh, z[..., :m]))


def chart_differential(group: str, z: Tensor, target: Tensor) -> Tensor:
    r"""``A(z)``, mapping the chart velocity ``z_dot`` to the public velocity of docs/conventions.md:
    ``velocity = A z_dot`` along ``x = chart_exp(z)``.

    SO2: ``1`` (1x1); SO3: ``R_H J_l(z)`` (3x3, world-frame ``omega``); S2: ``R_b dE(z)`` (3x2, ambient
    ``x_dot``); SE2: ``blockdiag(R_H, 1)`` (3x3, ``[p_dot, theta_dot]``); SE3: ``blockdiag(R_H, R_H J_l(z_r))``
    (6x6, ``[p_dot; omega_world]``).

    Arguments:
        group: ``"SO2"``, ``"SO3"``, ``"SE2"``, ``"SE3"`` or ``"S2"``.
        z: Chart coordinates, with shape :math:`(*, d)`, ``d = 1, 3, 3, 6, 2``.
        target: The target pose (pose shape as in :func:`chart_log`); cast to the dtype of ``z``.

    Returns:
        Matrices, with shape :math:`(*, m, d)`, ``m = 1, 3, 3, 6, 3``.
    """
    group = _group(group)
    z = _check(z, (TANGENT_DIM[group],), "z")
    target = _check(_like(z, target), POSE_SHAPE[group], "target")
    batch = torch.broadcast_shapes(z.shape[:-1], target.shape[:-len(POSE_SHAPE[group])])
    if group == "SO2":
        return _ones11(z, batch)
    if group == "SO3":
        return (target @ so3_left_jacobian(z)).expand(batch + (3, 3))
    if group == "S2":
        return (s2_base_rotation(target) @ s2_exp_derivative(z)).expand(batch + (3, 2))
    if group == "SE2":
        rh = target[..., :2, :2].expand(batch + (2, 2))
        return _homogeneous(rh, torch.zeros(batch + (2,), dtype=z.dtype, device=z.device))
    rh = target[..., :3, :3].expand(batch + (3, 3))
    rj = (rh @ so3_left_jacobian(z[..., 3:])).expand(batch + (3, 3))
    zero = torch.zeros_like(rh)
    return _blocks([[rh, zero], [zero, rj]])
