"""The real-time velocity controller (C++): ``VelocityController``, ``ControllerParams``, ``Fault``
(cpp/include/liesvf/control/controller.hpp; its rate loop, rate_loop.hpp, runs inside ``simulate``)."""
from .._core import ControllerParams, Fault, VelocityController

__all__ = ["VelocityController", "ControllerParams", "Fault"]
