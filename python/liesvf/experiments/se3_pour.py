# Over 500 lines: one experiment read top to bottom (models, start sets, lockstep simulation, imitation, report).
"""The paper's SE(3) pouring experiment (Fig. 6): a learned field drives the C++ velocity controller of a simulated
KUKA LWR 4 arm to the pouring pose, from initial configurations close to, far from and at random w.r.t. the target.

``liesvf experiment se3-pour [--quick] [--seeds N] [--backend local|ray] [--out DIR]``

Models (all trained on the 63 pouring demonstrations, target = their mean end pose, same workspace box):
- ``ours``: StableVectorField("SE3", speed_factor=SPEED_FACTOR) (the spline flow on the chart of SO(3) x R^3 and a
  learned speed factor s(y) in SPEED_FACTOR: the same paths as without it, learned timing; chosen on the held-out
  validation split, docs/results.md), exported and evaluated in C++ through ``VectorField.task_field()`` inside
  ``control.simulate``.
- ``euler``: the same bounded-flow architecture on R^6 in position + roll-pitch-yaw coordinates
  ``e = [R_H^T (p - p_H); wrap(rpy(R) - rpy(R_H))]`` (rpy: R = Rz(yaw) Ry(pitch) Rx(roll), each angle difference
  wrapped to (-pi, pi]), trained on the demonstrations' rates ``e_dot``; its output is mapped to the controller's
  ``[p_dot; omega_world]`` by ``p_dot = R_H e_dot_p``, ``omega = E(rpy) rpy_dot`` (:func:`euler_rate_matrix`). It
  is globally stable in R^6, not on SE(3): the coordinates jump where an angle wraps and E is singular at
  pitch = +-pi/2 (gimbal lock).
- ``inn``: our architecture with the bounded flow replaced by a vanilla INN (``liesvf.baselines.VanillaINNField``,
  NICE coupling layers, unbounded), trained by ``liesvf.train.fit`` like ours.
- ``ours_euler``: ours with the earlier bounded flow (``flow="euler"``: Lipschitz-capped Euler steps).
- ``ours_no_speed`` (only when asked, ``models=``): ours without the speed factor (the default before it, s = 1).
- ``mlp``: an unconstrained MLP pose -> twist (position + the 9 rotation entries, standardised; tanh 64-64), no
  stability at all: the accuracy ceiling of any field of the pose (benchmarks/training_ceiling.py), trained on
  the same split, loss and optimiser as ours.

Imitation (every model): the held-out demonstrations (``train.default_validation_trajectories``) rolled out in
task space from their first poses at the demonstrations' own dt (``liesvf.reproduction``): nearest-point path
error and equal-time position / rotation errors; for ours also the straight-line prior (chart error decaying as
``exp(-kappa t)`` with ours' kappa).

The torch-only baselines run the *same* C++ VelocityController, stepped in lockstep for all starts at once so the
torch model is evaluated once per control step for the whole batch (:func:`lockstep_simulate`; it reproduces
``control.simulate`` exactly, tested). Start sets (fixed, the same for every model and seed):
- ``close``: the paper's 10 initial configurations (``pouring.PAPER_INITIAL_CONFIGURATIONS``);
- ``far``: 10 configurations drawn uniformly inside the joint limits shrunk by 10 % of each range, kept if the tool
  is more than 0.3 m AND more than 1 rad from the target;
- ``random``: configurations drawn uniformly inside the full joint limits (200; 40 with --quick), unfiltered;
- ``push``: the close starts with two random joint pushes (t = 3 s, 6 s; N(0, 0.2 rad) per joint);
- ``target_change``: the close starts with the target moved at t = 4 s (0.1 m, 0.1 m, -0.05 m; 0.4 rad about z).
Success: final pose within 1 cm and 0.05 rad of the (last) target (``demo.SUCCESS_*``). Every failure is
classified (:func:`classify`): joint limit, singularity, field equilibrium, field discontinuity (chattering),
arm local minimum, still moving, fault.

Writes ``out/results.json``, ``out/results.md`` and PNG plots (tool paths, error curves, success rates).
"""
from __future__ import annotations

import math
import os
import time
from typing import Callable, Dict, List, Optional, Sequence

import numpy as np
import torch
from torch import nn

from .. import _core
from ..demo import SUCCESS_POSITION, SUCCESS_ROTATION
from ..pouring import (KUKA_BASE, KUKA_TIP, PAPER_HOME_POSTURE, PAPER_INITIAL_CONFIGURATIONS, pouring_task,
                       repo_urdf)

MODELS = ("ours", "ours_euler", "euler", "inn", "mlp")
EXTRA_MODELS = ("ours_no_speed",)
SPEED_FACTOR = (1.0 / 3.0, 3.0)             # ours' range of the learned speed factor s(y)
START_SETS = ("close", "far", "random", "push", "target_change")
#: Failure classes, in the order they are tested (see :func:`classify`).
FAILURE_CLASSES = ("fault", "joint_limit", "singularity", "field_equilibrium", "field_discontinuity",
                   "arm_local_minimum", "still_moving")
#: The classes that the arm (not the field) explains.
ARM_CLASSES = ("joint_limit", "singularity", "arm_local_minimum")

FAR_POSITION, FAR_ROTATION = 0.3, 1.0       # m, rad: "far" starts are beyond both
PUSH_TIMES, PUSH_STD = (3.0, 6.0), 0.2      # s, rad
TARGET_CHANGE_TIME = 4.0                    # s
TARGET_SHIFT, TARGET_TURN = np.array([0.10, 0.10, -0.05]), 0.4   # m (world), rad about world z
START_SEED = 2022                           # the start sets do not depend on the experiment's seeds
FIELD_HIDDEN = 64                           # ours and euler: psi's width (fixed here: docs/results.md used 64)

SETTINGS = {
    # rate: the controller period is 1 / rate, for every model; seconds: simulated time per start.
    # rollout_rate: explicit Euler steps per second of the task-space rollout of the field alone.
    # audit_starts: the stability audit of the exported field (liesvf check: random starts on the whole group,
    # 20 s of explicit Euler at 20 Hz).
    "full": {"train_steps": 1500, "n_random": 200, "seconds": 20.0, "rate": 200.0, "rollout_rate": 50.0,
             "audit_starts": 10000},
    "quick": {"train_steps": 250, "n_random": 40, "seconds": 12.0, "rate": 200.0, "rollout_rate": 50.0,
              "audit_starts": 300},
}
CONTROLLER = {"home": PAPER_HOME_POSTURE, "nullspace_gain": 0.5}   # as liesvf demo / demo.closed_loop


# ----------------------------------------------------------------------------------------------------------------
# start configurations and events
def kuka():
    from .. import Robot

    return Robot.from_urdf(repo_urdf("kuka_lwr4.urdf"), KUKA_BASE, KUKA_TIP)


def pose_errors(X: np.ndarray, H: np.ndarray):
    """|p - p_H| [m] and the angle of R_H^T R [rad] for poses ``(*, 4, 4)`` (H broadcasts)."""
    from ..lie import SO3

    dp = np.linalg.norm(X[..., :3, 3] - H[..., :3, 3], axis=-1)
    rel = np.swapaxes(H[..., :3, :3], -1, -2) @ X[..., :3, :3]
    return dp, np.linalg.norm(SO3.log(rel), axis=-1)


def random_configurations(robot, n: int, rng: np.random.Generator, shrink: float = 0.0) -> np.ndarray:
    """``[n, dof]`` uniform inside the joint limits, each range shrunk by ``shrink`` of its width on both sides."""
    lo, hi = robot.joint_limits.lower, robot.joint_limits.upper
    w = hi - lo
    return rng.uniform(lo + shrink * w, hi - shrink * w, size=(n, robot.dof))


def far_configurations(robot, target: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` configurations whose tool is > FAR_POSITION m and > FAR_ROTATION rad from the target (rejection)."""
    kept = []
    while sum(len(k) for k in kept) < n:
        q = random_configurations(robot, 64, rng, shrink=0.1)
        dp, dr = pose_errors(robot.fk(q), target)
        kept.append(q[(dp > FAR_POSITION) & (dr > FAR_ROTATION)])
    return np.concatenate(kept)[:n]


def moved_target(target: np.ndarray) -> np.ndarray:
    """The target of the ``target_change`` scenario: shifted in the world frame and turned about world z."""
    from ..lie import SO3

    H = target.copy()
    H[:3, :3] = SO3.exp(np.array([0.0, 0.0, TARGET_TURN])) @ target[:3, :3]
    H[:3, 3] += TARGET_SHIFT
    return H


def start_sets(robot, target: np.ndarray, n_random: int) -> List[dict]:
    """One dict per start: ``set``, ``index``, ``q0``, ``pushes`` [(t, dq)], ``target_changes`` [(t, H)]."""
    rng = np.random.default_rng(START_SEED)
    far = far_configurations(robot, target, 10, rng)
    rand = random_configurations(robot, n_random, rng)
    pushes = rng.normal(0.0, PUSH_STD, size=(len(PAPER_INITIAL_CONFIGURATIONS), len(PUSH_TIMES), robot.dof))
    H2 = moved_target(target)
    starts = []
    for name, qs in (("close", PAPER_INITIAL_CONFIGURATIONS), ("far", far), ("random", rand),
                     ("push", PAPER_INITIAL_CONFIGURATIONS), ("target_change", PAPER_INITIAL_CONFIGURATIONS)):
        for i, q0 in enumerate(qs):
            s = {"set": name, "index": i, "q0": np.asarray(q0, float), "pushes": [], "target_changes": []}
            if name == "push":
                s["pushes"] = [(t, pushes[i, j]) for j, t in enumerate(PUSH_TIMES)]
            if name == "target_change":
                s["target_changes"] = [(TARGET_CHANGE_TIME, H2)]
            starts.append(s)
    return starts


# ----------------------------------------------------------------------------------------------------------------
# the Euler-angle baseline
def rpy_from_matrix(R: torch.Tensor) -> torch.Tensor:
    """(roll, pitch, yaw) ``(*, 3)`` with R = Rz(yaw) Ry(pitch) Rx(roll); principal values, pitch in [-pi/2, pi/2]."""
    roll = torch.atan2(R[..., 2, 1], R[..., 2, 2])
    pitch = torch.atan2(-R[..., 2, 0], torch.sqrt(R[..., 0, 0] ** 2 + R[..., 1, 0] ** 2))
    yaw = torch.atan2(R[..., 1, 0], R[..., 0, 0])
    return torch.stack([roll, pitch, yaw], -1)


def euler_rate_matrix(rpy: torch.Tensor) -> torch.Tensor:
    """E ``(*, 3, 3)``: world angular velocity = E (roll_dot, pitch_dot, yaw_dot); det E = cos(pitch)."""
    a, b, c = rpy.unbind(-1)
    cb, sb, cc, sc = torch.cos(b), torch.sin(b), torch.cos(c), torch.sin(c)
    zero, one = torch.zeros_like(a), torch.ones_like(a)
    # columns: Rz(c) Ry(b) e_x (roll axis), Rz(c) e_y (pitch axis), e_z (yaw axis)
    return torch.stack([torch.stack([cc * cb, -sc, zero], -1),
                        torch.stack([sc * cb, cc, zero], -1),
                        torch.stack([-sb, zero, one], -1)], -2)


def wrap_angle(x: torch.Tensor) -> torch.Tensor:
    """To (-pi, pi]."""
    return math.pi - torch.remainder(math.pi - x, 2.0 * math.pi)


def euler_coordinates(X: torch.Tensor, H: torch.Tensor) -> torch.Tensor:
    """e = [R_H^T (p - p_H); wrap(rpy(R) - rpy(R_H))] ``[B, 6]`` of poses ``[B, 4, 4]`` (targets H broadcast)."""
    H = H.to(X.dtype).expand_as(X)
    RH = H[..., :3, :3]
    ep = (RH.transpose(-1, -2) @ (X[..., :3, 3] - H[..., :3, 3]).unsqueeze(-1)).squeeze(-1)
    er = wrap_angle(rpy_from_matrix(X[..., :3, :3]) - rpy_from_matrix(RH))
    return torch.cat([ep, er], -1)


class EulerAngleField(nn.Module):
    """A stable field on R^6 in position + rpy coordinates, mapped to ``[p_dot; omega_world]`` (module docstring).

    The R^6 field is StableVectorField's bounded flow and exact pullback (``chart_velocity``) applied to the Euler
    coordinates instead of our chart: ``e_dot = -kappa D J_F(u)^-1 F(u)``, ``u = D^-1 e``.
    """

    def __init__(self, target, bounds, hidden: int = FIELD_HIDDEN, layers: int = 2, steps: int = 10):
        super().__init__()
        from ..models import StableVectorField

        self.core = StableVectorField("SE3", target=target, bounds=bounds, hidden=hidden, layers=layers, steps=steps,
                                      flow="euler")

    @property
    def target(self) -> torch.Tensor:
        return self.core._target

    def velocity(self, X: torch.Tensor, H: torch.Tensor) -> torch.Tensor:
        """``[p_dot; omega_world]`` ``[B, 6]`` at poses ``[B, 4, 4]`` toward targets H."""
        H = H.to(X.dtype).expand_as(X)
        e_dot = self.core.chart_velocity(euler_coordinates(X, H))
        p_dot = (H[..., :3, :3] @ e_dot[..., :3].unsqueeze(-1)).squeeze(-1)
        omega = (euler_rate_matrix(rpy_from_matrix(X[..., :3, :3])) @ e_dot[..., 3:].unsqueeze(-1)).squeeze(-1)
        return torch.cat([p_dot, omega], -1)


def euler_training_data(demos, target: np.ndarray):
    """Euler coordinates e ``[N, 6]`` of the demos and their rates (the step t -> t+1, as Demonstrations)."""
    es, rates, index = [], [], []
    H = torch.as_tensor(target, dtype=torch.float64)
    for i, traj in enumerate(demos.trajectories):
        e = euler_coordinates(torch.as_tensor(traj, dtype=torch.float64), H)
        d = e[1:] - e[:-1]
        d[:, 3:] = wrap_angle(d[:, 3:])          # an angle that wraps moves by its short step, not by 2 pi
        es.append(e[:-1])
        rates.append(d / demos.dt)
        index.append(torch.full((len(d),), i))
    return torch.cat(es), torch.cat(rates), torch.cat(index)


def fit_euler(model: EulerAngleField, demos, steps: int, seed: int, batch_size: int = 256, lr: float = 5e-3) -> dict:
    """Behavioural cloning in Euler coordinates (MSE on e_dot), with liesvf.train.fit's optimiser and schedule."""
    from ..train import default_validation_trajectories, regress

    e, rate, index = euler_training_data(demos, model.target.numpy())
    val_ids = torch.tensor(default_validation_trajectories(demos.num_trajectories))
    val = torch.isin(index, val_ids)
    core = model.core
    torch.manual_seed(seed)
    et, rt = e[~val].to(core.dtype), rate[~val].to(core.dtype)
    core.train()
    seconds = regress(core.chart_velocity, core.parameters(), et, rt, steps, seed, batch_size, lr)
    core.eval()
    with torch.no_grad():
        ev, rv = e[val].to(core.dtype), rate[val].to(core.dtype)
        val_mse = float(((core.chart_velocity(ev) - rv) ** 2).mean())
        zero = float((rv ** 2).mean())
    return {"seconds": seconds, "val_ratio": val_mse / zero,
            "rate_p99": float(rate[:, 3:].abs().max(-1).values.quantile(0.99))}


class PoseMLP(nn.Module):
    """Unconstrained twist ``[p_dot; omega]`` of the pose: standardised (position, 9 rotation entries) -> 64 tanh
    -> 64 tanh -> 6. Not stable; the accuracy reference."""

    def __init__(self, poses: np.ndarray, width: int = 64):
        super().__init__()
        f = self.features(torch.as_tensor(poses, dtype=torch.float64))
        self.register_buffer("mean", f.mean(0))
        self.register_buffer("std", f.std(0) + 1e-9)
        self.net = nn.Sequential(nn.Linear(12, width), nn.Tanh(), nn.Linear(width, width), nn.Tanh(),
                                 nn.Linear(width, 6))

    @staticmethod
    def features(X: torch.Tensor) -> torch.Tensor:
        return torch.cat([X[..., :3, 3], X[..., :3, :3].reshape(*X.shape[:-2], 9)], -1)

    def velocity(self, X: torch.Tensor, H: torch.Tensor = None) -> torch.Tensor:
        return self.net((self.features(X.to(self.mean.dtype)) - self.mean) / self.std)


def fit_mlp(model: PoseMLP, demos, steps: int, seed: int, batch_size: int = 256, lr: float = 5e-3) -> dict:
    """Behavioural cloning of the pose MLP: liesvf.train.fit's split, loss, optimiser and schedule."""
    from ..train import default_validation_trajectories, regress

    val_ids = default_validation_trajectories(demos.num_trajectories)
    val = np.isin(demos.trajectory_index, val_ids)
    X = torch.as_tensor(demos.poses, dtype=torch.float64)
    V = torch.as_tensor(demos.velocities, dtype=torch.float64)
    torch.manual_seed(seed)
    model.double()
    seconds = regress(model.velocity, model.parameters(), X[~val], V[~val], steps, seed, batch_size, lr)
    model.eval()
    with torch.no_grad():
        val_mse = float(((model.velocity(X[val]) - V[val]) ** 2).mean())
    return {"seconds": seconds, "val_ratio": val_mse / float((V[val] ** 2).mean())}


def held_out_reproduction(fn, task, kappa: Optional[float] = None) -> dict:
    """The held-out demonstrations rolled out from their first poses (task space, the demos' dt): the model's
    errors and, with ``kappa``, the straight-line prior's (``liesvf.reproduction``)."""
    from ..reproduction import reproduce_demonstrations
    from ..train import default_validation_trajectories

    trajs = [task.demos.trajectories[i] for i in default_validation_trajectories(task.demos.num_trajectories)]
    def velocity(X):
        return fn(X, np.broadcast_to(task.target, X.shape).copy())

    errs, _ = reproduce_demonstrations("SE3", {"model": velocity}, trajs, task.demos.dt,
                                       prior_kappa=kappa, target=task.target)
    return {name: vars(e) for name, e in errs.items()}


# ----------------------------------------------------------------------------------------------------------------
# fields for the controller
TwistFn = Callable[[np.ndarray, np.ndarray], np.ndarray]


def torch_twist_fn(velocity: Callable[[torch.Tensor, torch.Tensor], torch.Tensor]) -> TwistFn:
    """numpy ``(poses [B, 4, 4], targets [B, 4, 4]) -> [B, 6]`` from a torch ``velocity(X, H)``."""

    def fn(X, H):
        with torch.no_grad():
            return velocity(torch.as_tensor(X, dtype=torch.float64),
                            torch.as_tensor(H, dtype=torch.float64)).numpy()

    return fn


def chart_model_velocity(model) -> Callable[[torch.Tensor, torch.Tensor], torch.Tensor]:
    """``velocity(X, H)`` of a StableVectorField (or subclass: the INN) toward per-sample targets H."""
    from ..lie import torch as lt

    model = model.double().eval()

    def velocity(X, H):
        z = lt.chart_log("SE3", X, H)
        return (lt.chart_differential("SE3", z, H) @ model.chart_velocity(z).unsqueeze(-1)).squeeze(-1)

    return velocity


def vector_field_twist_fn(field) -> TwistFn:
    """The same interface for an exported liesvf.VectorField (C++, batched per distinct target)."""

    def fn(X, H):
        out = np.empty((len(X), 6))
        keys = [h.tobytes() for h in H]
        for key in dict.fromkeys(keys):
            idx = [i for i, k in enumerate(keys) if k == key]
            out[idx] = field.evaluate(X[idx], target=H[idx[0]])
        return out

    return fn


class PyTwistField(_core.PythonTaskSpaceField):
    """A batched numpy twist function as a TaskSpaceField, one pose per call (slow; for diagnostics)."""

    def __init__(self, fn: TwistFn, target: np.ndarray):
        super().__init__(target)
        self._fn = fn

    def twist(self, pose, target):
        return self._fn(pose[None], target[None])[0]


class _LatchedField(_core.PythonTaskSpaceField):
    """Returns the twist the lockstep loop computed for this start's pose at this step."""

    value = np.zeros(6)

    def twist(self, pose, target):
        return self.value


# ----------------------------------------------------------------------------------------------------------------
# the closed loop
def lockstep_simulate(robot, twist_fn: TwistFn, target: np.ndarray, starts: Sequence[dict], rate: float,
                      seconds: float, diag_rows: int = 0, **params) -> List[dict]:
    """``control.simulate`` for many starts at once, with a batched Python field (the same C++ controller).

    Each start has its own VelocityController; per row, events due (``pushes``, ``target_changes`` of the start
    dicts, at the first row with t >= time - dt/2), one batched field evaluation at the true poses, update,
    record, then the kinematic step q <- clamp(q + dt qdot) (as liesvf's Sim without lag or noise). Returns one
    dict per start with simulate's arrays (t, q, pose, command, position_error, rotation_error, fault) plus
    ``final_target`` and, for the last ``diag_rows`` rows, the controller's diagnostics (``diag``).
    """
    from ..lie import SO3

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
    from ..lie import SO3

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
    its position limit (within one period's travel of it, with the command pushing outward) at the end; singularity: the Jacobian's
    smallest singular value stays below the damping threshold; field_equilibrium: the field itself has (almost)
    stopped away from the target (its rate |twist| / error < 0.01 /s, both for position and rotation);
    field_discontinuity: the twist keeps reversing (cos < 0 between consecutive rows in > 20 % of the window);
    arm_local_minimum: the field asks for motion but the arm's tool velocity J qdot is < 5 % of it; still_moving:
    none of these (the arm follows the field but has not arrived in time).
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
    cos = np.sum(tw[1:] * tw[:-1], -1) / np.maximum(np.linalg.norm(tw[1:], axis=-1) * np.linalg.norm(tw[:-1], axis=-1), 1e-300)
    if np.mean(cos < 0) > 0.2:
        return "field_discontinuity"
    q, cmd = traj["q"][-1], traj["command"][-1]
    achieved = robot.jacobian(q) @ cmd
    if np.linalg.norm(achieved) < 0.05 * np.linalg.norm(tw[-1]):
        return "arm_local_minimum"
    return "still_moving"


# ----------------------------------------------------------------------------------------------------------------
# one job: train one model with one seed, run every start
def _detour(err: np.ndarray, t: np.ndarray, start: dict) -> float:
    events = [e[0] for e in start["pushes"]] + [e[0] for e in start["target_changes"]]
    end = np.searchsorted(t, min(events)) if events else len(t)
    return float(max(0.0, np.max(err[:max(end, 1)]) - err[0]))


def _downsample(traj: dict, every: int) -> dict:
    return {"t": traj["t"][::every], "pose": traj["pose"][::every],
            "position_error": traj["position_error"][::every], "rotation_error": traj["rotation_error"][::every]}


OURS = ("ours", "ours_euler", "ours_no_speed")


def train_ours(model: str, seed: int, train_steps: int, path: str, task=None):
    """Train one of ``OURS`` on the pouring demos with ``seed`` and export it to ``path``; the TrainResult."""
    from ..models import StableVectorField
    from ..train import fit

    task = task or pouring_task()
    torch.manual_seed(seed)
    m = StableVectorField("SE3", target=task.target, bounds=task.bounds, hidden=FIELD_HIDDEN,
                          flow="euler" if model == "ours_euler" else "spline",
                          speed_factor=SPEED_FACTOR if model == "ours" else None)
    res = fit(m, task.demos, steps=train_steps, seed=seed, progress=False)
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    m.export(path)
    return res


def run_job(model: str, seed: int, train_steps: int, n_random: int, seconds: float, rate: float, out: str,
            rollout_rate: float = 50.0, plot_every: int = 10, audit_starts: int = 0) -> dict:
    """Train ``model`` with ``seed``, run all start sets, return per-start records (+ paths for the plots)."""
    from ..field import VectorField

    torch.manual_seed(seed)
    task = pouring_task()
    robot = kuka()
    starts = start_sets(robot, task.target, n_random)
    diag_rows = max(2, int(round(0.25 * rate)))
    info = {"model": model, "seed": seed}
    if model in OURS:
        path = os.path.join(out, "models", f"{model}_seed{seed}.safetensors")
        res = train_ours(model, seed, train_steps, path, task)
        info.update(train_seconds=res.seconds, val_ratio=res.final_val_ratio)
        field = VectorField.load(path)
        if audit_starts:
            from ..audit import audit

            a = audit(field, starts=audit_starts, seconds=20.0, dt=1.0 / rate, seed=seed)
            info.update(audit_starts=a.starts, audit_failures=a.failures, audit_worst_position=a.worst_position_error,
                        audit_worst_rotation=a.worst_rotation_error, audit_dt=a.dt, audit_max_speed=a.max_speed,
                        conditioning=field.conditioning)
        fn = vector_field_twist_fn(field)
        info.update(reproduction=held_out_reproduction(fn, task, kappa=field.kappa))
        from ..control import simulate

        t0 = time.perf_counter()
        trajs = []
        for s in starts:
            tr = simulate(robot, field.task_field(), s["q0"], rate=rate, seconds=seconds, pushes=s["pushes"],
                          target_changes=s["target_changes"], **CONTROLLER)
            tr["final_target"] = tr["target"][-1]
            del tr["target"], tr["cycle_time"]
            trajs.append(tr)
        for tr in trajs:
            if not (tr["position_error"][-1] < SUCCESS_POSITION and tr["rotation_error"][-1] < SUCCESS_ROTATION):
                tr["diag"] = diagnose(robot, field.task_field(), tr, diag_rows, **CONTROLLER)
        sim_seconds = time.perf_counter() - t0
    else:
        if model == "euler":
            m = EulerAngleField(task.target, task.bounds)
            r = fit_euler(m, task.demos, steps=train_steps, seed=seed)
            info.update(train_seconds=r["seconds"], val_ratio=r["val_ratio"])
            fn = torch_twist_fn(lambda X, H: m.velocity(X, H))
            m.core.double().eval()
        elif model == "inn":
            from ..baselines import VanillaINNField
            from ..train import fit

            m = VanillaINNField("SE3", target=task.target, bounds=task.bounds)
            res = fit(m, task.demos, steps=train_steps, seed=seed, progress=False)
            info.update(train_seconds=res.seconds, val_ratio=res.final_val_ratio)
            fn = torch_twist_fn(chart_model_velocity(m))
        elif model == "mlp":
            m = PoseMLP(task.demos.poses)
            r = fit_mlp(m, task.demos, steps=train_steps, seed=seed)
            info.update(train_seconds=r["seconds"], val_ratio=r["val_ratio"])
            fn = torch_twist_fn(lambda X, H: m.velocity(X, H))
        else:
            raise ValueError(f"unknown model {model!r}; expected one of {', '.join(MODELS)}")
        info.update(reproduction=held_out_reproduction(fn, task))
        t0 = time.perf_counter()
        trajs = lockstep_simulate(robot, fn, task.target, starts, rate, seconds, diag_rows=diag_rows, **CONTROLLER)
        sim_seconds = time.perf_counter() - t0
    t0 = time.perf_counter()
    alone_p, alone_r = task_space_rollout(fn, robot.fk(np.stack([s["q0"] for s in starts])), task.target, starts,
                                          rollout_rate, seconds)
    info.update(rollout_seconds=time.perf_counter() - t0)
    records, paths = [], []
    for s, tr, ap, ar in zip(starts, trajs, alone_p, alone_r):
        cls = classify(robot, tr, tr["diag"]) if "diag" in tr else None
        ok = bool(tr["position_error"][-1] < SUCCESS_POSITION and tr["rotation_error"][-1] < SUCCESS_ROTATION)
        records.append({"model": model, "seed": seed, "set": s["set"], "index": s["index"], "success": ok,
                        "final_position_error": float(tr["position_error"][-1]),
                        "final_rotation_error": float(tr["rotation_error"][-1]),
                        "failure": cls, "faults": int(np.sum(tr["fault"] != "none")),
                        # detour: how far the error grows above its start value on the way (before any event)
                        "position_detour": _detour(tr["position_error"], tr["t"], s),
                        "rotation_detour": _detour(tr["rotation_error"], tr["t"], s),
                        # the field alone (task-space rollout from the start's tool pose) reaches the target
                        "field_alone_success": bool(ap < SUCCESS_POSITION and ar < SUCCESS_ROTATION)})
        if s["index"] < 10:
            paths.append({"set": s["set"], "index": s["index"], **_downsample(tr, plot_every)})
    info.update(sim_seconds=sim_seconds, starts=len(starts))
    return {"info": info, "records": records, "paths": paths}


def _audit_text(info: dict) -> str:
    if "audit_starts" not in info:
        return ""
    return (f"; stability audit: {info['audit_failures']} of {info['audit_starts']} random starts on SE(3) fail "
            f"(worst final error {info['audit_worst_position']:.1e} m, {info['audit_worst_rotation']:.1e} rad)")


# ----------------------------------------------------------------------------------------------------------------
# summaries, table, plots
def summarize_records(records: Sequence[dict], models: Sequence[str], seeds: int) -> List[dict]:
    """One row per model x start set: successes / starts per seed and over all seeds, failure classes."""
    rows = []
    for model in models:
        for name in START_SETS:
            rs = [r for r in records if r["model"] == model and r["set"] == name]
            if not rs:
                continue
            per_seed = [float(np.mean([r["success"] for r in rs if r["seed"] == s])) for s in range(seeds)]
            failures = {}
            for r in rs:
                if r["failure"]:
                    failures[r["failure"]] = failures.get(r["failure"], 0) + 1
            rows.append({"model": model, "set": name, "starts": len(rs) // seeds,
                         "successes": int(sum(r["success"] for r in rs)), "runs": len(rs),
                         "success_rate": float(np.mean([r["success"] for r in rs])),
                         "success_rate_std": float(np.std(per_seed)), "success_rate_per_seed": per_seed,
                         "median_final_position_error": float(np.median([r["final_position_error"] for r in rs])),
                         "median_final_rotation_error": float(np.median([r["final_rotation_error"] for r in rs])),
                         "failures": failures,
                         "mean_position_detour": float(np.mean([r["position_detour"] for r in rs])),
                         "mean_rotation_detour": float(np.mean([r["rotation_detour"] for r in rs])),
                         "field_alone_failures": int(sum(not r["field_alone_success"] for r in rs))})
    return rows


def markdown(summary: Sequence[dict], seeds: int) -> str:
    from .common import markdown_table

    header = (["model"] + list(START_SETS) + ["failure classes (closed loop)", "field alone fails",
                                              "mean detour close/far (m, rad)"])
    table = []
    for model in dict.fromkeys(r["model"] for r in summary):
        cells, fails, alone, runs = [model], {}, 0, 0
        detour = [r for r in summary if r["model"] == model and r["set"] in ("close", "far")]
        for name in START_SETS:
            r = next((r for r in summary if r["model"] == model and r["set"] == name), None)
            if r is None:
                cells.append("-")
                continue
            cell = f"{r['successes']}/{r['runs']}"
            if seeds > 1:
                cell += f" ({100 * r['success_rate']:.0f} ± {100 * r['success_rate_std']:.0f} %)"
            cells.append(cell)
            for k, v in r["failures"].items():
                fails[k] = fails.get(k, 0) + v
            alone += r["field_alone_failures"]
            runs += r["runs"]
        cells.append(", ".join(f"{k} {v}" for k, v in fails.items()) or "none")
        cells.append(f"{alone}/{runs}")
        cells.append(" / ".join(f"{r['mean_position_detour']:.2f} m, {r['mean_rotation_detour']:.2f} rad"
                                for r in detour))
        table.append(cells)
    return markdown_table(header, table)


def plot(results: dict, out: str) -> List[str]:
    from ..plots import pyplot

    plt = pyplot()

    task = pouring_task()
    paths = [p for j in results["jobs"] if j["info"]["seed"] == 0 for p in
             ({**q, "model": j["info"]["model"]} for q in j["paths"])]
    models = list(dict.fromkeys(p["model"] for p in paths))
    files = []
    os.makedirs(out, exist_ok=True)

    # tool paths: one panel per model, close / far / random starts (seed 0), demonstrations in grey
    colors = {"close": "tab:blue", "far": "tab:orange", "random": "tab:green", "push": "tab:purple",
              "target_change": "tab:brown"}
    fig = plt.figure(figsize=(5 * len(models), 5))
    for k, model in enumerate(models):
        ax = fig.add_subplot(1, len(models), k + 1, projection="3d")
        for i, traj in enumerate(task.demos.trajectories):
            ax.plot(*traj[:, :3, 3].T, color="0.8", lw=0.5)
        for name in ("close", "far", "random"):
            for i, p in enumerate(x for x in paths if x["model"] == model and x["set"] == name):
                ax.plot(*np.asarray(p["pose"])[:, :3].T, color=colors[name], lw=0.9, label=name if i == 0 else None)
        ax.scatter(*task.target[:3, 3], marker="*", s=150, color="k")
        ax.set_title(f"{model}: tool paths")
        ax.legend(fontsize=7)
    fig.tight_layout()
    files.append(os.path.join(out, "paths.png"))
    fig.savefig(files[-1], dpi=100)
    plt.close(fig)

    # error curves: models x start sets
    fig, axes = plt.subplots(len(models), len(START_SETS), figsize=(3.2 * len(START_SETS), 2.6 * len(models)),
                             squeeze=False, sharex=True, sharey=True)
    for a, model in enumerate(models):
        for b, name in enumerate(START_SETS):
            ax = axes[a, b]
            for p in (x for x in paths if x["model"] == model and x["set"] == name):
                ax.semilogy(p["t"], np.maximum(p["position_error"], 1e-6), color="tab:blue", lw=0.6)
                ax.semilogy(p["t"], np.maximum(p["rotation_error"], 1e-6), color="tab:red", lw=0.6)
            ax.axhline(SUCCESS_POSITION, color="tab:blue", ls=":", lw=0.8)
            ax.axhline(SUCCESS_ROTATION, color="tab:red", ls=":", lw=0.8)
            ax.set_title(f"{model} / {name}", fontsize=8)
            if b == 0:
                ax.set_ylabel("error: m (blue), rad (red)", fontsize=7)
            if a == len(models) - 1:
                ax.set_xlabel("t [s]")
    fig.tight_layout()
    files.append(os.path.join(out, "errors.png"))
    fig.savefig(files[-1], dpi=100)
    plt.close(fig)

    # success rates
    fig, ax = plt.subplots(figsize=(8, 3.5))
    width = 0.8 / max(1, len(models))
    for k, model in enumerate(models):
        rows = [next((r for r in results["summary"] if r["model"] == model and r["set"] == s), None) for s in START_SETS]
        ax.bar(np.arange(len(START_SETS)) + k * width, [r["success_rate"] if r else 0 for r in rows], width,
               yerr=[r["success_rate_std"] if r else 0 for r in rows], label=model)
    ax.set_xticks(np.arange(len(START_SETS)) + 0.4 - width / 2, START_SETS)
    ax.set_ylabel("success rate")
    ax.set_ylim(0, 1.05)
    ax.legend(fontsize=8)
    fig.tight_layout()
    files.append(os.path.join(out, "success.png"))
    fig.savefig(files[-1], dpi=100)
    plt.close(fig)
    return files


# ----------------------------------------------------------------------------------------------------------------
def run(out: str, quick: bool = False, shapes: Optional[List[str]] = None, seeds: int = 1,
        backend: str = "local", models: Sequence[str] = MODELS, settings: Optional[dict] = None) -> dict:
    """The experiment entry point (liesvf.experiments): train + evaluate every model x seed, write the outputs."""
    from .common import check_run_arguments, environment, write_json, write_text
    from .executor import run_jobs

    check_run_arguments("se3-pour", shapes, seeds, models, MODELS + EXTRA_MODELS)
    cfg = dict(SETTINGS["quick" if quick else "full"], **(settings or {}))
    os.makedirs(out, exist_ok=True)
    t0 = time.perf_counter()
    jobs = [dict(model=m, seed=s, out=out, **cfg) for s in range(int(seeds)) for m in models]
    done = run_jobs(run_job, jobs, backend=backend)
    wall = time.perf_counter() - t0
    records = [r for j in done for r in j["records"]]
    summary = summarize_records(records, models, int(seeds))
    results = {"experiment": "se3-pour", "quick": bool(quick), "seeds": int(seeds), "settings": cfg,
               "controller": {"home": PAPER_HOME_POSTURE.tolist(), "nullspace_gain": CONTROLLER["nullspace_gain"]},
               "success_position": SUCCESS_POSITION, "success_rotation": SUCCESS_ROTATION,
               "wall_seconds": wall, "environment": environment(), "jobs": done, "summary": summary,
               "records": records}
    files = plot(results, out)
    table = markdown(summary, int(seeds))
    info = "\n".join(f"- {j['info']['model']} seed {j['info']['seed']}: trained {j['info']['train_seconds']:.0f} s "
                     f"(held-out MSE ratio {j['info']['val_ratio']:.2f}), {j['info']['starts']} closed loops "
                     f"{j['info']['sim_seconds']:.0f} s" + _audit_text(j["info"]) for j in done)
    text = (f"# SE(3) pouring{' (quick)' if quick else ''}\n\nSuccess (final pose within {SUCCESS_POSITION * 100:g} "
            f"cm and {SUCCESS_ROTATION} rad) per model and start set, {seeds} seed(s), {cfg['seconds']:g} s at "
            f"{cfg['rate']:g} Hz per start:\n\n{table}\n{info}\n\nWall time {wall:.0f} s. Plots: "
            + ", ".join(os.path.basename(f) for f in files) + "\n")
    results["jobs"] = [{"info": j["info"]} for j in done]   # paths only go into the plots
    write_json(os.path.join(out, "results.json"), results)
    write_text(os.path.join(out, "results.md"), text)
    print(text)
    return results
