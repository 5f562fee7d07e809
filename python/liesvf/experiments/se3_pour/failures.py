"""Why a closed-loop run did not arrive: the controller's diagnostics at its end and the failure classes."""
from __future__ import annotations

from typing import Optional

import numpy as np

from ... import _core
from ...demo import SUCCESS_POSITION, SUCCESS_ROTATION

#: Failure classes, in the order they are tested (see :func:`classify`).
FAILURE_CLASSES = ("fault", "joint_limit", "singularity", "field_equilibrium", "field_discontinuity",
                   "arm_local_minimum", "still_moving")
#: The classes that the arm (not the field) explains.
ARM_CLASSES = ("joint_limit", "singularity", "arm_local_minimum")


def diagnose(robot, field, traj: dict, rows: int, **params) -> dict:
    """The controller's diagnostics at the last ``rows`` rows of a trajectory (update is stateless but for the
    target, so a fresh controller reproduces them exactly)."""
    dt = float(traj["t"][1] - traj["t"][0])
    c = _core.VelocityController(robot, field, None, period=dt, **params)
    c.set_target(traj["final_target"], 0.0)
    d = {"sigma_min": [], "locked": [], "twist": [], "limit_scale": []}
    for k in range(len(traj["t"]) - rows, len(traj["t"])):
        c.update(traj["q"][k], float(traj["t"][k]))
        d["sigma_min"].append(c.min_singular_value)
        d["locked"].append(c.locked_joints)
        d["twist"].append(c.task_twist)
        d["limit_scale"].append(c.limit_scale)
    return {k: np.asarray(v, float) for k, v in d.items()}


def classify(robot, traj: dict, diag: dict, singular_threshold: float = 0.05) -> Optional[str]:
    """None for a success, else the first FAILURE_CLASSES entry that explains the end of the run.

    Over the diagnostic window (the last rows): fault: the controller faulted; joint_limit: a joint is locked at
    its position limit (within one period's travel of it, with the command pushing outward) at the end;
    singularity: the Jacobian's smallest singular value stays below the damping threshold; field_equilibrium: the
    field itself has (almost) stopped away from the target (its rate |twist| / error < 0.01 /s, both for position
    and rotation); field_discontinuity: the twist keeps reversing (cos < 0 between consecutive rows in > 20 % of
    the window); arm_local_minimum: the field asks for motion but the arm's tool velocity J qdot is < 5 % of it;
    still_moving: none of these (the arm follows the field but has not arrived in time).
    """
    ep, er = float(traj["position_error"][-1]), float(traj["rotation_error"][-1])
    if ep < SUCCESS_POSITION and er < SUCCESS_ROTATION:
        return None
    rows = len(diag["sigma_min"])
    if np.any(np.asarray(traj["fault"][-rows:]) != "none"):
        return "fault"
    if diag["locked"][-1] > 0:
        return "joint_limit"
    if np.max(diag["sigma_min"]) < singular_threshold:
        return "singularity"
    tw = diag["twist"]
    v, w = np.linalg.norm(tw[-1, :3]), np.linalg.norm(tw[-1, 3:])
    if v < 0.01 * max(ep, 1e-12) and w < 0.01 * max(er, 1e-12):
        return "field_equilibrium"
    norms = np.linalg.norm(tw[1:], axis=-1) * np.linalg.norm(tw[:-1], axis=-1)
    cos = np.sum(tw[1:] * tw[:-1], -1) / np.maximum(norms, 1e-300)
    if np.mean(cos < 0) > 0.2:
        return "field_discontinuity"
    q, cmd = traj["q"][-1], traj["command"][-1]
    achieved = robot.jacobian(q) @ cmd
    if np.linalg.norm(achieved) < 0.05 * np.linalg.norm(tw[-1]):
        return "arm_local_minimum"
    return "still_moving"
