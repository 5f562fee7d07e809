"""Task-space fields for the velocity controller (C++): the SE3 / SE2 adapters of a VectorField and the analytic
log-linear field (cpp/include/liesvf/field/task_field.hpp, task_adapters.hpp, analytic_field.hpp).

``make_task_field(field)`` wraps an SE3 VectorField as a TaskSpaceField (``VectorField.task_field()`` does the same).
"""
from .._core import LogLinearField, SE2FieldAdapter, SE3FieldAdapter, TaskSpaceField, make_task_field

__all__ = ["TaskSpaceField", "SE3FieldAdapter", "SE2FieldAdapter", "make_task_field", "LogLinearField"]
