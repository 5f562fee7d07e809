"""Lie groups SO(2), SO(3), SE(2), SE(3) and the sphere S2 (numpy API; torch twins in liesvf.lie.torch).

Numpy in, numpy out (float64), backed by the C++ core (``liesvf._core.lie``, cpp/include/liesvf/lie). Every
function takes one element or a batch with leading dimensions ``(*)``; functions of two arrays broadcast their
batch dimensions. Conventions (docs/conventions.md):

- tangents: SO(2) ``theta`` (a scalar, shape ``(*)``); SO(3) ``omega`` ``(*, 3)``; SE(2)
  ``[v_x, v_y, omega]`` ``(*, 3)``; SE(3) ``[v; omega]`` ``(*, 6)`` (linear first, as KDL and Pinocchio);
- poses: SO(2) ``(*, 2, 2)``, SO(3) ``(*, 3, 3)``, SE(2) ``(*, 3, 3)``, SE(3) ``(*, 4, 4)`` (homogeneous);
- ``Exp(xi + d) ~= Exp(xi) Exp(J_r(xi) d) ~= Exp(J_l(xi) d) Exp(xi)``, ``J_l = Ad(Exp(xi)) J_r``
  (Pinocchio's ``Jexp`` is ``J_r``, its ``Jlog`` is ``J_r^-1``); SO(2)'s Ad and Jacobians are ones ``(*, 1, 1)``;
- Log: rotation angle in ``[0, pi]`` (SO(2): ``(-pi, pi]``); at exactly pi the axis whose largest-magnitude
  component is positive.

Bad input raises ValueError: ``liesvf.ShapeError`` for a wrong trailing shape, ``liesvf.DomainError`` for NaN/inf,
a rotation that is not orthonormal with det 1 (tolerance ``DEFAULT_TOLERANCE`` = 1e-6 on ``|R^T R - I|`` and
``|det R - 1|``), a homogeneous bottom row that is not ``[0 ... 0 1]``, or an S2 point with ``||x| - 1| > 1e-6``.
"""
from __future__ import annotations

import numpy as np

from .. import _core
from .._core import DomainError, ShapeError

_L = _core.lie

DEFAULT_TOLERANCE: float = _L.DEFAULT_TOLERANCE

__all__ = ["SO2", "SO3", "SE2", "SE3", "S2", "DEFAULT_TOLERANCE"]


def _arr(x, fn: str, name: str) -> np.ndarray:
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise DomainError(f"{fn}: {name} must be convertible to a float64 array ({e})") from None
    return a


def _scalar(a: np.ndarray):
    """A 0-d result as a numpy float64 scalar, else the array."""
    return a[()] if a.ndim == 0 else a


def _unary(f, fn: str, name: str, x):
    return f(_arr(x, fn, name))


def _binary(f, fn: str, an: str, a, ea: int, bn: str, b, eb: int):
    """Broadcasts the batch dimensions of a (element ndim ea) and b (element ndim eb), then calls f."""
    a = _arr(a, fn, an)
    b = _arr(b, fn, bn)
    if a.ndim >= ea and b.ndim >= eb:  # else the C++ side reports the shape error
        ba, bb = a.shape[: a.ndim - ea], b.shape[: b.ndim - eb]
        if ba != bb:
            try:
                batch = np.broadcast_shapes(ba, bb)
            except ValueError:
                raise ShapeError(
                    f"{fn}: batch shapes of {an} {a.shape} and {bn} {b.shape} do not broadcast") from None
            a = np.broadcast_to(a, batch + a.shape[a.ndim - ea:])
            b = np.broadcast_to(b, batch + b.shape[b.ndim - eb:])
    return f(a, b)


_DOCS = {
    "exp": ("xi", "Exp: tangent {T} -> pose {P} (the matrix exponential of hat)."),
    "log": ("X", "Log (principal value; the inverse of exp inside the chart): pose {P} -> tangent {T}. {LOG}"),
    "hat": ("xi", "hat: tangent {T} -> Lie-algebra matrix {P}."),
    "vee": ("M", "vee, the inverse of hat: {P} -> tangent {T} (antisymmetric part of the rotation block)."),
    "adjoint": ("X", "Ad(X): pose {P} -> {J}, with hat(Ad(X) xi) = X hat(xi) X^-1."),
    "left_jacobian": ("xi", "J_l(xi): tangent {T} -> {J}; Exp(xi + d) ~= Exp(J_l d) Exp(xi)."),
    "right_jacobian": ("xi", "J_r(xi) = J_l(-xi): tangent {T} -> {J}; Exp(xi + d) ~= Exp(xi) Exp(J_r d)."),
    "left_jacobian_inv": ("xi", "J_l(xi)^-1 (closed form): tangent {T} -> {J}."),
    "right_jacobian_inv": ("xi", "J_r(xi)^-1 (closed form): tangent {T} -> {J}."),
    "inverse": ("X", "X^-1: pose {P} -> pose {P}."),
}
_RAISES = "\n\nRaises ValueError (liesvf.ShapeError / liesvf.DomainError) on bad input."


def _shapes(name: str) -> dict:
    """The docstring vocabulary of group ``name``, from its C++ struct's facts (``_core.lie.GROUPS``)."""
    f = _L.GROUPS[name]
    d, n, k = f["dof"], f["pose_rows"], f["rot_dim"]
    tangent = f["tangent_name"] + (" (*)" if d == 1 else f" (*, {d})")
    if f["tangent_layout"] != f["tangent_name"]:
        tangent += f" = {f['tangent_layout']}"
    log = ("Angle in (-pi, pi]." if f["rot_dof"] == 1 else
           "Rotation angle in [0, pi]; at exactly pi the axis's largest-magnitude component is positive.")
    return dict(T=tangent, P=f"{f['pose_name']} (*, {n}, {n})", J="ones (*, 1, 1)" if d == 1 else f"(*, {d}, {d})",
                X=f"p (*, {k})", LOG=log)


def _group(cls):
    """Adds the static methods every group shares (those the class body does not define itself), backed by
    ``_core.lie.<name>_<map>``, with docstrings from the group's facts (``_core.lie.GROUPS``, from C++)."""
    p, sh = cls.__name__.lower(), _shapes(cls.__name__)
    if cls.__doc__ is None:
        cls.__doc__ = ("{name}: tangent ``{T}``, pose ``{P}`` ({kind}), Ad and Jacobians ``{J}``; ``act`` maps points "
                       "``{X}``.").format(name=cls.__name__, kind="homogeneous" if _L.GROUPS[cls.__name__]["rigid"]
                                          else "a rotation", **sh)
    for name, (arg, text) in _DOCS.items():
        if name in cls.__dict__:
            continue

        def make(f=getattr(_L, f"{p}_{name}"), fn=f"{cls.__name__}.{name}", arg=arg):
            # one definition per argument name, so that keyword calls (SE3.exp(xi=...)) work
            if arg == "xi":
                def method(xi):
                    return _unary(f, fn, "xi", xi)
            elif arg == "X":
                def method(X):
                    return _unary(f, fn, "X", X)
            else:
                def method(M):
                    return _unary(f, fn, "M", M)
            return method

        m = make()
        m.__name__, m.__qualname__ = name, f"{cls.__name__}.{name}"
        m.__doc__ = text.format(**sh) + _RAISES
        setattr(cls, name, staticmethod(m))
    compose_f, act_f, valid_f = (getattr(_L, f"{p}_{n}") for n in ("compose", "act", "is_valid"))
    pose_nd, point_nd = 2, 1

    def compose(A, B):
        return _binary(compose_f, f"{cls.__name__}.compose", "A", A, pose_nd, "B", B, pose_nd)

    def act(X, p):
        return _binary(act_f, f"{cls.__name__}.act", "X", X, pose_nd, "p", p, point_nd)

    def is_valid(X, tol: float = DEFAULT_TOLERANCE):
        return _scalar(valid_f(_arr(X, f"{cls.__name__}.is_valid", "X"), float(tol)))

    compose.__doc__ = "A B: poses {P}, {P} (batch dimensions broadcast) -> {P}.".format(**sh) + _RAISES
    act.__doc__ = ("X acting on a point: pose {P}, point {X} (batch dimensions broadcast) -> point {X}."
                   .format(**sh) + _RAISES)
    is_valid.__doc__ = ("True (bool, or a bool array (*)) where X is a finite group element within tol "
                        "(|R^T R - I|, |det R - 1|, homogeneous bottom row).")
    for m in (compose, act, is_valid):
        m.__qualname__ = f"{cls.__name__}.{m.__name__}"
        setattr(cls, m.__name__, staticmethod(m))
    return cls


@_group
class SO2:
    """SO(2): tangent ``theta`` (a scalar, ``(*)``), pose ``R (*, 2, 2)``; Ad and the Jacobians are ones
    ``(*, 1, 1)``. Where the result is an angle, a single element comes back as a scalar (``np.float64``)."""

    @staticmethod
    def exp(theta):
        """Exp: angle ``theta`` (scalar or ``(*)``) -> ``R (*, 2, 2) = [[cos, -sin], [sin, cos]]``.

        Raises ValueError (DomainError) for NaN/inf."""
        return _unary(_L.so2_exp, "SO2.exp", "theta", theta)

    @staticmethod
    def log(R):
        """Log: ``R (*, 2, 2)`` -> angle ``(*)`` in ``(-pi, pi]`` (``atan2(R10, R00)``, ``+pi`` at pi); a single
        rotation gives a scalar. Raises ValueError for a wrong shape, NaN/inf or a non-rotation."""
        return _scalar(_unary(_L.so2_log, "SO2.log", "R", R))

    @staticmethod
    def vee(M):
        """vee: ``M (*, 2, 2)`` -> ``theta (*)`` = ``(M10 - M01) / 2`` (a scalar for a single matrix)."""
        return _scalar(_unary(_L.so2_vee, "SO2.vee", "M", M))


# The other groups need nothing of their own: their maps, names and shapes all come from C++.
SO3, SE2, SE3 = (_group(type(name, (), {"__module__": __name__})) for name in ("SO3", "SE2", "SE3"))


class S2:
    """The unit sphere S2 (not a group). Points ``x (*, 3)`` (unit), tangent coordinates ``v (*, 2)`` at a base
    point ``b`` in the basis ``(e1(b), e2(b))`` = the first two columns of ``R_b``, the minimal rotation taking
    ``e_z`` to ``b`` (``diag(1, -1, -1)`` at the south pole). Points must be unit within 1e-6 (ValueError)."""

    @staticmethod
    def exp(v, base=None):
        """``exp_b(v) = R_b [sin|v| v/|v|; cos|v|]``: ``v (*, 2)``, ``base (*, 3)`` (default: the north pole
        ``e_z``; batch dimensions broadcast) -> unit ``x (*, 3)``."""
        if base is None:
            return _unary(_L.s2_exp, "S2.exp", "v", v)
        return _binary(_L.s2_exp_at, "S2.exp", "v", v, 1, "base", base, 1)

    @staticmethod
    def log(x, base=None):
        """``log_b(x)``, the inverse of exp: ``x (*, 3)``, ``base (*, 3)`` (default ``e_z``) -> ``v (*, 2)`` with
        ``|v|`` in ``[0, pi]``; ``(pi, 0)`` at the antipode exactly."""
        if base is None:
            return _unary(_L.s2_log, "S2.log", "x", x)
        return _binary(_L.s2_log_at, "S2.log", "x", x, 1, "base", base, 1)

    @staticmethod
    def tangent_basis(base):
        """``[e1, e2]``: ``base (*, 3)`` -> ``(*, 3, 2)``, the first two columns of ``R_b`` (orthonormal, tangent
        at ``base``)."""
        return _unary(_L.s2_tangent_basis, "S2.tangent_basis", "base", base)

    @staticmethod
    def base_rotation(base):
        """``R_b``: ``base (*, 3)`` -> ``(*, 3, 3)`` (third column ``base``)."""
        return _unary(_L.s2_base_rotation, "S2.base_rotation", "base", base)

    @staticmethod
    def exp_derivative(v):
        """The derivative of ``v -> [sin|v| v/|v|; cos|v|]``: ``v (*, 2)`` -> ``(*, 3, 2)``."""
        return _unary(_L.s2_exp_derivative, "S2.exp_derivative", "v", v)

    @staticmethod
    def is_valid(x, tol: float = DEFAULT_TOLERANCE):
        """True (bool, or bool array ``(*)``) where x is finite with ``||x| - 1| <= tol``."""
        return _scalar(_L.s2_is_valid(_arr(x, "S2.is_valid", "x"), float(tol)))
