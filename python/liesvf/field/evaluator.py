"""Exported stable vector fields, evaluated in C++: ``liesvf.VectorField``.

``VectorField.load(path)`` reads a file written by ``liesvf.field.model.StableVectorField.export`` and re-checks its
Lipschitz certificate; evaluation runs in C++ (``cpp/include/liesvf/vector_field.hpp``), identical to the torch
model to rounding. Poses have the group's shape (``field.pose_shape``: SO2 2x2, SO3 3x3, SE2 3x3, SE3 4x4, S2 (3,)),
optionally with leading batch dimensions; velocities follow docs/conventions.md (SE3 ``[p_dot; omega_world]``,
S2 an ambient tangent 3-vector)::

    field = liesvf.VectorField.load("pour.safetensors")
    v = field(x)                      # one pose -> (m,)
    V = field.evaluate(X)             # (*, *pose_shape) -> (*, m), multi-threaded
    field.latent(x), field.potential(x), field.flow_jacobian(x)
    field(x, target=goal)             # any method: move the goal
    VelocityController(robot, field)  # SE3 fields convert to TaskSpaceField (or field.task_field())

Errors: ``OSError`` for a missing file, ``ValueError`` (``FormatError`` / ``ModelError``) for a bad one,
``ValueError`` (``ShapeError`` / ``DomainError``) for a pose of the wrong shape, NaN/inf or a non-rotation.
"""
from .._core import VectorField

__all__ = ["VectorField"]
