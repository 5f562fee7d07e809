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

The maps live in private submodules, one per group (``_so2``, ``_so3``, ``_se2``, ``_se3``, ``_s2``, on the
shared helpers and series of ``_common``); this package is their one public path. The chart of a stable field
(``chart_log``, ``chart_exp``, ``chart_differential``) is in the field layer, :mod:`liesvf.field.chart` (as in C++).
"""
from __future__ import annotations

from torch import Tensor

from ._common import _check
from ._s2 import _north_pole, _s2_e, s2_base_rotation, s2_exp_at, s2_exp_derivative, s2_log_at, s2_tangent_basis
from ._se2 import (se2_adjoint, se2_exp, se2_hat, se2_left_jacobian, se2_left_jacobian_inv, se2_log,
                   se2_right_jacobian, se2_right_jacobian_inv, se2_vee)
from ._se3 import (se3_adjoint, se3_exp, se3_hat, se3_left_jacobian, se3_left_jacobian_inv, se3_log, se3_q,
                   se3_right_jacobian, se3_right_jacobian_inv, se3_vee)
from ._so2 import (so2_adjoint, so2_exp, so2_hat, so2_left_jacobian, so2_left_jacobian_inv, so2_log,
                   so2_right_jacobian, so2_right_jacobian_inv, so2_vee)
from ._so3 import (so3_adjoint, so3_exp, so3_hat, so3_left_jacobian, so3_left_jacobian_inv, so3_log,
                   so3_right_jacobian, so3_right_jacobian_inv, so3_vee)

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
]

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
