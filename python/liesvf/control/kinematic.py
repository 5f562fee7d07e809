"""Closed-loop simulation of the C++ velocity controller (liesvf.VelocityController) on a kinematic arm.

The loop runs in C++ without pacing and with the GIL released (cpp/include/liesvf/sim.hpp). Poses are in the
robot's base frame; the field's twist is [p_dot; omega_world] (docs/conventions.md).
"""
import numpy as np

from .. import _core

__all__ = ["simulate"]


def simulate(robot, field, q0, rate=500.0, seconds=5.0, *, target=None, lag=0.0, noise=0.0, velocity_noise=0.0,
             seed=0, clamp=True, pushes=(), target_changes=(), stop_on_fault=False, params=None, **overrides):
    """Run ``round(seconds * rate) + 1`` control steps of VelocityController + a kinematic simulator.

    robot: liesvf.Robot. field: a TaskSpaceField (e.g. liesvf.LogLinearField). q0: (dof,) start.
    target: 4x4 target handed to the controller at t = 0 (default: the field's own target).
    lag: actuator time constant [s]; noise: measurement noise std on q [rad]; velocity_noise: on the executed
    velocity [rad/s]; seed: noise seed; clamp: clamp q to the URDF limits in the simulator.
    pushes: [(t, dq), ...] joint offsets applied at time t; target_changes: [(t, H), ...] set_target at time t.
    params / overrides: ControllerParams (``period`` defaults to 1 / rate).

    Returns a dict of arrays with one row per step, evaluated on the true q before the command is applied:
    t (N,), q (N, dof), pose (N, 6) = xyz + rotation vector, command (N, dof), position_error (N,) [m],
    rotation_error (N,) [rad] (w.r.t. that step's target), cycle_time (N,) [s] of update(), fault (N,) names
    ("none" when healthy), target (N, 4, 4).
    """
    rate = float(rate)
    if not (np.isfinite(rate) and rate > 0):
        raise ValueError("simulate: rate must be finite and > 0")
    overrides.setdefault("period", 1.0 / rate)
    controller = _core.VelocityController(robot, field, params, **overrides)
    if target is not None:
        controller.set_target(np.asarray(target, dtype=np.float64), 0.0)
    pushes = [(float(t), np.asarray(dq, dtype=np.float64)) for t, dq in pushes]
    target_changes = [(float(t), np.asarray(H, dtype=np.float64)) for t, H in target_changes]
    out = _core._simulate(controller, robot, np.asarray(q0, dtype=np.float64), rate, float(seconds), float(lag),
                          float(noise), float(velocity_noise), int(seed), bool(clamp), pushes, target_changes,
                          bool(stop_on_fault))
    out["fault"] = np.asarray(out["fault"], dtype=str)
    return out
