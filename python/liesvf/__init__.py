"""liesvf: learning stable vector fields on Lie groups, with a real-time C++ velocity controller.

Conventions (twist order, Jacobians, frames, velocity per group): docs/conventions.md.
"""
from . import _core
from ._core import DomainError, Error, FormatError, IoError, ModelError, ShapeError
from . import lie
from .lie import S2, SE2, SE3, SO2, SO3
from .scene import Scene
from .field import ModulatedField, SE2FieldAdapter, SE3FieldAdapter, TaskSpaceField, VectorField, make_task_field
from .field.task_space import LogLinearField
from . import control
from .control.robot import JointLimits, Robot
from .control.controller import ControllerParams, Fault, VelocityController

__version__ = _core.__version__

__all__ = ["Error", "IoError", "FormatError", "ShapeError", "DomainError", "ModelError", "__version__"]
__all__ += ["Robot", "JointLimits"]
__all__ += ["lie", "SO2", "SO3", "SE2", "SE3", "S2"]
__all__ += ["Scene"]
__all__ += ["VelocityController", "ControllerParams", "Fault", "LogLinearField", "TaskSpaceField", "control"]
__all__ += ["VectorField", "ModulatedField", "SE2FieldAdapter", "SE3FieldAdapter", "make_task_field"]
