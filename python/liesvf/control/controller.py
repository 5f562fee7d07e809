"""The real-time velocity controller (C++): ``VelocityController``, ``ControllerParams``, ``Fault``
(cpp/include/liesvf/control/controller.hpp; its rate loop, rate_loop.hpp, runs inside ``simulate``).

Example::

    robot = liesvf.Robot.from_urdf("panda.urdf", "panda_link0", "panda_hand")
    field = liesvf.VectorField.load("pour.safetensors")      # an SE3 field (a TaskSpaceField through it)
    ctrl = liesvf.VelocityController(robot, field, period=0.002)   # configure: not real-time
    qdot = ctrl.update(q)                                     # each cycle: (dof,) -> (dof,), zeros on a fault
"""
from .._core import ControllerParams, Fault, VelocityController

__all__ = ["VelocityController", "ControllerParams", "Fault"]
