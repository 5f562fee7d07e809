"""The closed loop: the C++ VelocityController stepped in lockstep for a batched Python field, and the field alone."""
from __future__ import annotations

from typing import List, Sequence

import numpy as np

from ... import _core
from ..pouring_task import PAPER_HOME_POSTURE
from .starts import pose_errors
from .twist import TwistFn

CONTROLLER = {"home": PAPER_HOME_POSTURE, "nullspace_gain": 0.5}   # as liesvf demo / demo.closed_loop


class _LatchedField(_core.PythonTaskSpaceField):
    """Returns the twist the lockstep loop computed for this start's pose at this step."""

    value = np.zeros(6)

    def twist(self, pose, target):
        return self.value


def lockstep_simulate(robot, twist_fn: TwistFn, target: np.ndarray, starts: Sequence[dict], rate: float,
                      seconds: float, diag_rows: int = 0, **params) -> List[dict]:
    """``control.simulate`` for many starts at once, with a batched Python field (the same C++ controller).

    Each start has its own VelocityController; per row, events due (``pushes``, ``target_changes`` of the start
    dicts, at the first row with t >= time - dt/2), one batched field evaluation at the true poses, update,
    record, then the kinematic step q <- clamp(q + dt qdot) (as liesvf's Sim without lag or noise). Returns one
    dict per start with simulate's arrays (t, q, pose, command, position_error, rotation_error, fault) plus
    ``final_target`` and, for the last ``diag_rows`` rows, the controller's diagnostics (``diag``).
    """
    from ...lie import SO3

    dt = 1.0 / float(rate)
    rows = int(round(seconds * rate)) + 1
    B, n = len(starts), robot.dof
    lo, hi = robot.joint_limits.lower, robot.joint_limits.upper
    fields = [_LatchedField(target) for _ in range(B)]
    ctrls = [_core.VelocityController(robot, f, None, period=dt, **params) for f in fields]
    q = np.clip(np.stack([s["q0"] for s in starts]).astype(float), lo, hi)
    H = np.repeat(np.asarray(target, float)[None], B, 0)
    pending = [sorted([(float(t), "push", np.asarray(dq, float)) for t, dq in s.get("pushes", [])] +
                      [(float(t), "target", np.asarray(h, float)) for t, h in s.get("target_changes", [])],
                      key=lambda e: e[0]) for s in starts]
    Q = np.empty((rows, B, n))
    C = np.empty((rows, B, n))
    P = np.empty((rows, B, 6))
    ep, er = np.empty((rows, B)), np.empty((rows, B))
    faults = np.empty((rows, B), dtype=object)
    diag = {k: np.empty((diag_rows, B) + s) for k, s in (("sigma_min", ()), ("locked", ()), ("twist", (6,)),
                                                          ("limit_scale", ()))}
    for k in range(rows):
        t = k * dt
        for i in range(B):
            while pending[i] and t >= pending[i][0][0] - 0.5 * dt:
                _, kind, val = pending[i].pop(0)
                if kind == "push":
                    q[i] = np.clip(q[i] + val, lo, hi)
                else:
                    ctrls[i].set_target(val, t)
                    H[i] = val
        X = robot.fk(q)
        V = twist_fn(X, H)
        for i in range(B):
            fields[i].value = V[i]
            C[k, i] = ctrls[i].update(q[i], t)
            faults[k, i] = ctrls[i].fault.name
        j = k - (rows - diag_rows)
        if j >= 0:
            for i in range(B):
                c = ctrls[i]
                diag["sigma_min"][j, i] = c.min_singular_value
                diag["locked"][j, i] = c.locked_joints
                diag["twist"][j, i] = c.task_twist
                diag["limit_scale"][j, i] = c.limit_scale
        Q[k] = q
        P[k, :, :3], P[k, :, 3:] = X[:, :3, 3], SO3.log(X[:, :3, :3])
        ep[k], er[k] = pose_errors(X, H)
        if k + 1 < rows:
            q = np.clip(q + C[k] * dt, lo, hi)
    t = np.arange(rows) * dt
    out = []
    for i in range(B):
        out.append({"t": t, "q": Q[:, i].copy(), "pose": P[:, i].copy(), "command": C[:, i], "position_error": ep[:, i],
                    "rotation_error": er[:, i], "fault": faults[:, i].astype(str), "final_target": H[i].copy(),
                    "diag": {key: v[:, i] for key, v in diag.items()}})
    return out


def task_space_rollout(twist_fn: TwistFn, X0: np.ndarray, target: np.ndarray, starts: Sequence[dict], rate: float,
                       seconds: float):
    """The field alone, without the arm: integrate every start's tool pose ``X0 [B, 4, 4]`` along the field
    (p += p_dot dt, R <- Exp(omega dt) R), with the starts' target changes (pushes are joint-space: ignored).
    Returns the final position and rotation errors ``[B]`` w.r.t. each start's last target."""
    from ...lie import SO3

    dt = 1.0 / float(rate)
    X = np.array(X0, dtype=float)
    H = np.repeat(np.asarray(target, float)[None], len(X), 0)
    changes = [sorted((float(t), np.asarray(h, float)) for t, h in s.get("target_changes", [])) for s in starts]
    for k in range(int(round(seconds * rate))):
        t = k * dt
        for i, c in enumerate(changes):
            while c and t >= c[0][0] - 0.5 * dt:
                H[i] = c.pop(0)[1]
        V = twist_fn(X, H)
        X[:, :3, 3] += V[:, :3] * dt
        X[:, :3, :3] = SO3.exp(V[:, 3:] * dt) @ X[:, :3, :3]
    return pose_errors(X, H)
