"""The robot model (C++, KDL chain from a URDF): ``Robot``, ``JointLimits`` (cpp/include/liesvf/control/robot.hpp)."""
from .._core import JointLimits, Robot

__all__ = ["Robot", "JointLimits"]
