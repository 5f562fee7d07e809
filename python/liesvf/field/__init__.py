"""The field layer: stable vector fields on the groups of liesvf.lie (as cpp/include/liesvf/field in C++).

- :mod:`~liesvf.field.evaluator`: ``VectorField``, an exported field evaluated in C++;
- :mod:`~liesvf.field.modulated`: ``ModulatedField``, a ``VectorField`` composed with a scene's obstacle avoidance;
- :mod:`~liesvf.field.task_space`: ``TaskSpaceField``, the adapters ``SE3FieldAdapter`` and ``SE2FieldAdapter``,
  ``make_task_field``, ``LogLinearField``;
- :mod:`~liesvf.field.motion`: ``move`` and ``rollout`` (numpy);
- torch, for training and export (imported on first use, not by ``import liesvf``): :mod:`~liesvf.field.model`
  (``StableVectorField``), :mod:`~liesvf.field.chart`, :mod:`~liesvf.field.euler_flow`,
  :mod:`~liesvf.field.spline_flow`, :mod:`~liesvf.field.latent`, :mod:`~liesvf.field.speed_factor`,
  :mod:`~liesvf.field.file_format`.
"""
from .evaluator import VectorField
from .modulated import ModulatedField
from .motion import move, rollout
from .task_space import SE2FieldAdapter, SE3FieldAdapter, TaskSpaceField, make_task_field

__all__ = ["VectorField", "ModulatedField", "TaskSpaceField", "SE3FieldAdapter", "SE2FieldAdapter", "make_task_field",
           "move", "rollout"]
