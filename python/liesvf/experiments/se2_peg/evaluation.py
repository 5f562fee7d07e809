"""The SE(2) peg evaluation: the settings, the evaluation / validation starts, the closed loops, one train + run job."""
from __future__ import annotations

import os
import time
import zlib
from typing import List, Optional, Sequence

import numpy as np
import torch
from torch import nn

from .models import (BOUNDS, LATENT, MODELS, OURS_FLOW, ChartMLP, JointSpaceField, fit_regression, ours_field,
                     prior_field)
from .planning import APPROACH_MARGIN, load_demonstrations, random_free_configurations, se2_demonstrations
from .scene import (GOAL_TIP, GOAL_YAW, JOINT_SPEED_LIMIT, Q_LOWER, Q_UPPER, _goal_q, goal_pose, in_collision,
                    joint_points, planar_robot, se2_matrix, tool_se2)

START_SEED = 2022        # the evaluation starts
VALIDATION_SEED = 2023   # validation starts (tuning.tune), disjoint from the evaluation starts (START_SEED)
SUCCESS_POSITION = 0.02   # m
SUCCESS_YAW = 0.1         # rad
PERCENTAGES = (1, 5, 10, 25, 50, 100)
SETTINGS = {
    # train_steps: 1500 steps fit the 100 shipped demonstrations no better than 400 (velocity MSE 0.177 vs 0.18)
    "full": {"n_demos": 1000, "percentages": PERCENTAGES, "n_starts": 100, "train_steps": 400, "seconds": 12.0,
             "rate": 50.0},
    "quick": {"n_demos": 100, "percentages": (10, 100), "n_starts": 30, "train_steps": 300, "seconds": 10.0,
              "rate": 50.0},
}
CONTROLLER = {"home": None, "nullspace_gain": 0.5}   # home: GOAL_Q (filled in where used)


def evaluation_starts(n: int) -> np.ndarray:
    """The ``n`` evaluation starts: drawn as the demonstrations' starts (inside the shrunk limits, more than
    APPROACH_MARGIN from the wall), with their own seed."""
    return random_free_configurations(n, np.random.default_rng(START_SEED), margin=APPROACH_MARGIN)


def validation_starts(n: int) -> np.ndarray:
    """The ``n`` validation starts of :func:`.tuning.tune`: drawn like the evaluation starts with another seed (so no
    hyper-parameter is chosen on the starts the results are reported on)."""
    return random_free_configurations(n, np.random.default_rng(VALIDATION_SEED), margin=APPROACH_MARGIN)


def project_poses(X: np.ndarray) -> np.ndarray:
    """(x, y, yaw) ``[B, 3]`` of 4x4 poses (the SE2FieldAdapter's projection)."""
    return np.stack([X[:, 0, 3], X[:, 1, 3], np.arctan2(X[:, 1, 0], X[:, 0, 0])], -1)


def se2_twist_fn(model: nn.Module):
    """numpy ``(poses [B, 4, 4], targets) -> [B, 6]`` from a torch SE(2) field (its own target; the target
    argument is ignored: this experiment never moves the target)."""

    def fn(X, H):
        with torch.no_grad():
            v = model(torch.as_tensor(se2_matrix(project_poses(X)), dtype=torch.float64)).numpy()
        out = np.zeros((len(X), 6))
        out[:, 0], out[:, 1], out[:, 5] = v[:, 0], v[:, 1], v[:, 2]
        return out

    return fn


def joint_space_rollout(model: nn.Module, q0: np.ndarray, rate: float, seconds: float) -> np.ndarray:
    """``q [rows, B, 5]``: explicit Euler of q_dot = model(q) at ``rate`` Hz with the URDF speed limits (the whole
    command scaled down when a joint would exceed 2.356 rad/s, as the controller does) and joint limits clamped."""
    dt = 1.0 / rate
    rows = int(round(seconds * rate)) + 1
    vmax = JOINT_SPEED_LIMIT
    q = np.array(q0, float)
    out = np.empty((rows, len(q), 5))
    for k in range(rows):
        out[k] = q
        with torch.no_grad():
            v = model(torch.as_tensor(q)).numpy()
        s = np.minimum(1.0, vmax / np.maximum(np.abs(v).max(-1, keepdims=True), 1e-300))
        q = np.clip(q + dt * s * v, Q_LOWER, Q_UPPER)
    return out


def evaluate_runs(qs: Sequence[np.ndarray]) -> List[dict]:
    """Per run (``q [rows, 5]``): final tool errors, collision (first row), success."""
    recs = []
    for q in qs:
        coll = in_collision(q)
        end = tool_se2(q[-1])
        ep = float(np.linalg.norm(end[:2] - GOAL_TIP))
        ey = float(abs(np.angle(np.exp(1j * (end[2] - GOAL_YAW)))))
        reached = ep < SUCCESS_POSITION and ey < SUCCESS_YAW
        recs.append({"final_position_error": ep, "final_yaw_error": ey, "reached": bool(reached),
                     "collision": bool(coll.any()), "first_collision_row": int(np.argmax(coll)) if coll.any() else -1,
                     "success": bool(reached and not coll.any())})
    return recs


def n_train(n_demos: int, percent: float) -> int:
    """How many demonstrations ``percent`` % of ``n_demos`` is (at least one)."""
    return max(1, int(round(n_demos * percent / 100.0)))


def run_job(model: str, seed: int, percent: float, n_demos: int, n_starts: int, train_steps: int, seconds: float,
            rate: float, out: str, cache: Optional[str] = None, plot_every: int = 5, split: str = "evaluation",
            latent: Optional[dict] = None) -> dict:
    """Train ``model`` on ``percent`` % of the ``n_demos`` cached demonstrations, run every start of ``split``
    ("evaluation" or "validation"); ``latent``: the latent dynamics of ours / inn / prior (default LATENT's)."""
    torch.set_num_threads(1)
    torch.manual_seed(seed)
    data = load_demonstrations(n_demos, cache)
    k = n_train(n_demos, percent)
    q_trajs = data["q"][:k]
    if split not in ("evaluation", "validation"):
        raise ValueError(f"split must be 'evaluation' or 'validation', got {split!r}")
    starts = evaluation_starts(n_starts) if split == "evaluation" else validation_starts(n_starts)
    if latent is None and model in LATENT:
        latent = LATENT[model]
    target = goal_pose()
    info = {"model": model, "seed": seed, "percent": percent, "demos": k, "split": split}
    if latent is not None:
        info["latent"] = {k_: list(v) if isinstance(v, tuple) else v for k_, v in latent.items()}
    t0 = time.perf_counter()
    if model == "prior":
        m = prior_field(target, latent)
        info.update(train_seconds=0.0)
    elif model in ("ours", "inn"):
        from ...train import fit

        demos = se2_demonstrations(q_trajs, data["dt"])
        if model == "ours":
            spec = dict(latent)
            m = ours_field(target, flow=spec.pop("flow", OURS_FLOW), latent=spec)
        else:
            from ...baselines import VanillaINNField

            m = VanillaINNField("SE2", target=target, bounds=BOUNDS, **latent)
        res = fit(m, demos, steps=train_steps, seed=seed, progress=False, val_trajectories=[])
        info.update(train_seconds=res.seconds, train_mse=float(np.mean(res.train_mse[-50:])))
    elif model == "mlp":
        demos = se2_demonstrations(q_trajs, data["dt"])
        m = ChartMLP(target)
        r = fit_regression(m, demos.poses, demos.velocities, train_steps, seed)
        info.update(train_seconds=r["seconds"], train_ratio=r["train_ratio"])
    elif model == "joint":
        qx = np.concatenate([q[:-1] for q in q_trajs])
        qv = np.concatenate([np.diff(q, axis=0) / data["dt"] for q in q_trajs])
        m = JointSpaceField()
        r = fit_regression(m, qx, qv, train_steps, seed)
        info.update(train_seconds=r["seconds"], train_ratio=r["train_ratio"])
    else:
        raise ValueError(f"unknown model {model!r}; expected one of {', '.join(MODELS)}")
    info["train_seconds"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    robot = planar_robot()
    params = dict(CONTROLLER, home=_goal_q())
    if model in ("ours", "prior"):
        from ...control import simulate
        from ...field import VectorField

        tag = "" if split == "evaluation" else f"_{split}_{zlib.crc32(repr(latent).encode()):08x}"
        path = os.path.join(out, "models", f"{model}_p{percent:g}_seed{seed}{tag}.safetensors")
        os.makedirs(os.path.dirname(path), exist_ok=True)
        m.export(path)
        field = VectorField.load(path)
        qs = [simulate(robot, field.task_field(), q0, rate=rate, seconds=seconds, **params)["q"] for q0 in starts]
    elif model in ("mlp", "inn"):
        from ..se3_pour.closed_loop import lockstep_simulate

        m = m.double().eval()
        H4 = np.eye(4)
        H4[:2, :2], H4[:2, 3] = target[:2, :2], target[:2, 2]
        trajs = lockstep_simulate(robot, se2_twist_fn(m), H4, [{"q0": q0} for q0 in starts], rate, seconds,
                                  **params)
        qs = [tr["q"] for tr in trajs]
    else:
        Q = joint_space_rollout(m.eval(), starts, rate, seconds)
        qs = [Q[:, i] for i in range(len(starts))]
    info["sim_seconds"] = time.perf_counter() - t0
    recs = evaluate_runs(qs)
    for i, r in enumerate(recs):
        r.update(model=model, seed=seed, percent=percent, index=i)
    paths = [{"index": i, "xy": joint_points(q[::plot_every])[:, -1].tolist()} for i, q in enumerate(qs[:12])]
    info["starts"] = len(starts)
    return {"info": info, "records": recs, "paths": paths}
