"""The KUKA arm and the fixed start sets of the pouring runs (close, far, random, push, target change)."""
from __future__ import annotations

from typing import List

import numpy as np

from ...control.robots import KUKA_BASE, KUKA_TIP, repo_urdf
from ..pouring_task import PAPER_INITIAL_CONFIGURATIONS

START_SETS = ("close", "far", "random", "push", "target_change")
FAR_POSITION, FAR_ROTATION = 0.3, 1.0       # m, rad: "far" starts are beyond both
PUSH_TIMES, PUSH_STD = (3.0, 6.0), 0.2      # s, rad
TARGET_CHANGE_TIME = 4.0                    # s
TARGET_SHIFT, TARGET_TURN = np.array([0.10, 0.10, -0.05]), 0.4   # m (world), rad about world z
START_SEED = 2022                           # the start sets do not depend on the experiment's seeds


def kuka():
    from ... import Robot

    return Robot.from_urdf(repo_urdf("kuka_lwr4.urdf"), KUKA_BASE, KUKA_TIP)


def pose_errors(X: np.ndarray, H: np.ndarray):
    """|p - p_H| [m] and the angle of R_H^T R [rad] for poses ``(*, 4, 4)`` (H broadcasts)."""
    from ...lie import SO3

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
    from ...lie import SO3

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
