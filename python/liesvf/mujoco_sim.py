"""Moved to liesvf.control.mujoco; kept so existing imports work."""
from .control.mujoco import (MujocoArm, PhysicsParams, _efforts, _origin, _require, _rpy_aligning_z, mujoco_urdf,
                             simulate_mujoco)

__all__ = ["MujocoArm", "PhysicsParams", "mujoco_urdf", "simulate_mujoco"]
