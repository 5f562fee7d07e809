"""The control layer: the robot, the real-time velocity controller and its simulators (as cpp/include/liesvf/control
in C++); it uses the field layer's task-space fields.

- :mod:`~liesvf.control.robot`: ``Robot``, ``JointLimits``; :mod:`~liesvf.control.controller`: ``VelocityController``,
  ``ControllerParams``, ``Fault`` (C++);
- :mod:`~liesvf.control.kinematic`: ``simulate``, the controller against a kinematic arm (C++ loop);
- :mod:`~liesvf.control.mujoco`: ``simulate_mujoco``, against MuJoCo's dynamics (the ``sim`` extra; imported on use);
- :mod:`~liesvf.control.robots`: the robot registry, ``model(name)``.
"""
from .kinematic import simulate

__all__ = ["simulate"]
