"""Learned fields composed with obstacle avoidance, evaluated in C++: ``liesvf.ModulatedField``.

``ModulatedField(field, scene, tool_radius=0.0, influence=0.1)`` (``cpp/include/liesvf/field/modulated_field.hpp``;
what it guarantees and where it does not: docs/composition.md): near the obstacles of a ``liesvf.Scene`` the tool
point's velocity towards them is removed, fully on their safe boundary (the scene's margin plus ``tool_radius``),
not at all beyond ``influence`` metres of clearance, where the learned field is unchanged; the rotation part stays
the field's. SE3, SE2 (the plane z = 0) and S2 (the scene in the sphere's ambient space). Poses as for
``VectorField``::

    mf = liesvf.ModulatedField(field, liesvf.Scene.load("scene.yaml"), tool_radius=0.02)
    v = mf(x)                               # [..., m] at poses [..., *pose_shape]
    mf.clearance(x)                         # metres to the nearest obstacle's safe boundary
    r = mf.rollout(x0, 0.01, 2000, tol=1e-3)  # VectorField.rollout's dict + min_clearance per start

Errors: ``ValueError`` (``ModelError``) for SO2 / SO3 fields or a target within an obstacle's margin,
(``DomainError``) for a negative ``tool_radius`` or an ``influence`` <= 0; poses as ``VectorField``.
"""
from .._core import ModulatedField

__all__ = ["ModulatedField"]
