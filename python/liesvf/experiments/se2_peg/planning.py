"""The SE(2) peg demonstrations: collision-free starts, RRT-Connect plans + the straight insertion, their cache."""
from __future__ import annotations

import functools
import logging
import math
import os
import time
from typing import Optional, Sequence

import numpy as np

from .scene import GOAL_TIP, Q_LOWER, Q_UPPER, _goal_q, _scalar_validity, clearance, se2_matrix, solve_goal, tool_se2

log = logging.getLogger(__name__)

PLAN_MARGIN = 0.02        # m: the insertion keeps every capsule this far from the wall (evaluation: 0)
APPROACH_MARGIN = 0.15    # m: the planned part (start -> APPROACH_Q) keeps this far from the wall
APPROACH_TIP = np.array([1.0, 0.0])   # m: the tool is in front of the hole, along its axis, before the insertion
DEMO_DT = 0.02            # s between demonstration samples
V_MAX, K_S = 1.0, 2.0     # rad/s, 1/s: the demonstrations' joint-space speed profile
DEMO_SEED = 7             # the demonstrations' starts (and OMPL's seed)
#: Starts (demonstrations and evaluation) are drawn inside the joint limits shrunk by this fraction of each range
#: on both sides (joint 1 within +-85 deg, the others within +-60 deg): from the full ranges a task-space
#: controller often folds the arm into its joint limits (or would have to turn joint 1 the long way round), an
#: arm failure that no task-space field can fix.
START_SHRINK = 0.25


def insertion_path(n: int = 60) -> np.ndarray:
    """``[n, 5]``: the tool moving straight along +x (y = 0, yaw = 0) from APPROACH_TIP into the hole to GOAL_TIP
    (IK continued from GOAL_Q backwards, so the posture changes smoothly; the last row is GOAL_Q)."""
    xs = np.linspace(GOAL_TIP[0], APPROACH_TIP[0], n)
    qs = [_goal_q()]
    for x in xs[1:]:
        qs.append(solve_goal(qs[-1], iterations=50, tip=np.array([x, GOAL_TIP[1]])))
    return np.array(qs[::-1])


@functools.lru_cache(maxsize=None)
def _insertion() -> np.ndarray:
    return insertion_path()


#: The module constants that cost an inverse-kinematics solve, computed on first access (PEP 562), so that
#: importing the experiment (the CLI, the tests' collection) does no work.
_LAZY = {"INSERTION": lambda: _insertion().copy(), "APPROACH_Q": lambda: _insertion()[0].copy()}


def __getattr__(name):
    if name in _LAZY:
        return _LAZY[name]()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def random_free_configurations(n: int, rng: np.random.Generator, margin: float = 0.0,
                               shrink: float = START_SHRINK) -> np.ndarray:
    """``[n, 5]`` uniform inside the joint limits shrunk by ``shrink`` of each range on both sides, rejecting
    those closer than ``margin`` to the wall (0: in collision)."""
    lo, hi = Q_LOWER + shrink * (Q_UPPER - Q_LOWER), Q_UPPER - shrink * (Q_UPPER - Q_LOWER)
    kept, total = [], 0
    while total < n:
        q = rng.uniform(lo, hi, size=(max(64, 2 * n), 5))
        q = q[clearance(q) > margin]
        kept.append(q)
        total += len(q)
    return np.concatenate(kept)[:n]


def _resample(path: np.ndarray, step: float) -> np.ndarray:
    """A polyline ``[T, 5]`` re-interpolated at (about) ``step`` rad of arc length, endpoints kept."""
    seg = np.linalg.norm(np.diff(path, axis=0), axis=-1)
    s = np.r_[0.0, np.cumsum(seg)]
    n = max(2, int(math.ceil(s[-1] / step)) + 1)
    si = np.linspace(0.0, s[-1], n)
    return np.stack([np.interp(si, s, path[:, j]) for j in range(path.shape[1])], -1)


def _smooth(path: np.ndarray, sigma: int = 8) -> np.ndarray:
    """Gaussian smoothing of a dense path with its endpoints fixed (reflected padding of the offsets)."""
    if len(path) < 3:
        return path
    k = np.arange(-3 * sigma, 3 * sigma + 1)
    w = np.exp(-0.5 * (k / sigma) ** 2)
    w /= w.sum()
    line = path[0] + np.linspace(0, 1, len(path))[:, None] * (path[-1] - path[0])
    off = path - line                                     # zero at both ends: odd extension keeps them zero
    pad = len(k) // 2
    ext = np.concatenate([-off[1:pad + 1][::-1], off, -off[-pad - 1:-1][::-1]])
    sm = np.stack([np.convolve(ext[:, j], w, mode="valid") for j in range(path.shape[1])], -1)
    out = line + sm[:len(path)]
    out[0], out[-1] = path[0], path[-1]
    return out


def time_parametrise(path: np.ndarray, dt: float = DEMO_DT, v_max: float = V_MAX, k: float = K_S,
                     stop: float = 2e-3) -> np.ndarray:
    """Samples every ``dt`` s of a joint path ``[T, 5]`` moving at ``s_dot = min(v_max, k (S - s))`` along its
    arc length, until ``S - s < stop`` rad; the last sample is the path's end."""
    seg = np.linalg.norm(np.diff(path, axis=0), axis=-1)
    s_knots = np.r_[0.0, np.cumsum(seg)]
    S = s_knots[-1]
    s, out = 0.0, [0.0]
    while S - s >= stop:
        # exact integration of s_dot = min(v_max, k (S - s)) over one dt
        if k * (S - s) > v_max:
            s_lin = s + v_max * dt
            if k * (S - s_lin) >= v_max:
                s = s_lin
            else:   # crosses into the exponential phase inside this step
                tau = (S - s - v_max / k) / v_max
                s = S - (v_max / k) * math.exp(-k * (dt - tau))
        else:
            s = S - (S - s) * math.exp(-k * dt)
        out.append(s)
    out[-1] = S
    si = np.array(out)
    return np.stack([np.interp(si, s_knots, path[:, j]) for j in range(path.shape[1])], -1)


def plan_one(q0: np.ndarray, timeout: float = 5.0) -> Optional[np.ndarray]:
    """A collision-free joint path ``[T, 5]`` from ``q0`` to GOAL_Q (RRT-Connect, OMPL), smoothed and
    time-parametrised, or None when no path was found in ``timeout`` s."""
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.setLogLevel(ou.LogLevel.LOG_WARN)
    space = ob.RealVectorStateSpace(5)
    b = ob.RealVectorBounds(5)
    for i in range(5):
        b.setLow(i, float(Q_LOWER[i]))
        b.setHigh(i, float(Q_UPPER[i]))
    space.setBounds(b)
    ss = og.SimpleSetup(space)
    valid = _scalar_validity(APPROACH_MARGIN)
    ss.setStateValidityChecker(lambda s: valid([s[i] for i in range(5)]))
    si = ss.getSpaceInformation()
    si.setStateValidityCheckingResolution(0.002)   # of the space's extent (~10 rad): 0.02 rad per check
    start, goal = space.allocState(), space.allocState()
    for i in range(5):
        start[i], goal[i] = float(q0[i]), float(_insertion()[0][i])
    ss.setStartAndGoalStates(start, goal)
    ss.setPlanner(og.RRTConnect(si))
    if not ss.solve(timeout) or not ss.haveExactSolutionPath():
        return None
    ss.simplifySolution(1.0)
    p = ss.getSolutionPath()
    path = np.array([[p.getState(k)[i] for i in range(5)] for k in range(p.getStateCount())])
    # the planned approach, then the straight insertion: smoothed together (the insertion stays straight where
    # the smoothing would bring the tool closer than PLAN_MARGIN to the wall)
    dense = _resample(np.concatenate([path, _insertion()[1:]]), 0.005)
    if np.any(clearance(dense) <= PLAN_MARGIN):     # OMPL checks motions at 0.02 rad: check the dense path
        return None
    smooth = _smooth(dense)
    if np.all(clearance(smooth) > PLAN_MARGIN) and np.all(smooth >= Q_LOWER) and np.all(smooth <= Q_UPPER):
        dense = smooth
    traj = time_parametrise(dense)
    if np.any(clearance(traj) <= PLAN_MARGIN):
        return None
    return traj


def plan_demonstrations(n: int, seed: int = DEMO_SEED, progress: bool = True) -> dict:
    """``n`` planned demonstrations (``plan_one`` from random collision-free starts); a start for which planning
    fails is replaced by the next random one (the number of failures is recorded)."""
    from ompl import util as ou

    # OMPL's seed can only be set before its first random number in this process: plans are reproducible when
    # planning is the first OMPL use of the process (as in `python -m liesvf.experiments.se2_peg plan`)
    ou.setLogLevel(ou.LogLevel.LOG_ERROR)
    ou.RNG.setSeed(int(seed) + 1)
    rng = np.random.default_rng(seed)
    trajs, starts, failures = [], [], 0
    t0 = time.perf_counter()
    while len(trajs) < n:
        q0 = random_free_configurations(1, rng, margin=APPROACH_MARGIN)[0]
        tr = plan_one(q0)
        if tr is None:
            failures += 1
            continue
        trajs.append(tr)
        starts.append(q0)
        if progress and (len(trajs) % 50 == 0 or len(trajs) == n):
            log.warning("se2-peg: planned %d/%d demonstrations (%.0f s)", len(trajs), n, time.perf_counter() - t0)
    return {"q": trajs, "starts": np.array(starts), "failures": failures, "seconds": time.perf_counter() - t0,
            "seed": seed}


def default_cache(n: int) -> str:
    """Where the cache of ``n`` demonstrations lives: the shipped one (resources) when it has them, else
    ``$LIESVF_CACHE`` (default ~/.cache/liesvf)."""
    package = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))   # liesvf/
    shipped = os.path.join(package, "resources", "se2_peg_demos.npz")
    if os.path.exists(shipped):
        with np.load(shipped) as z:
            if len(z["lengths"]) >= n:
                return shipped
    root = os.environ.get("LIESVF_CACHE", os.path.join(os.path.expanduser("~"), ".cache", "liesvf"))
    return os.path.join(root, f"se2_peg_demos_{n}.npz")


def save_demonstrations(path: str, planned: dict) -> None:
    """The joint trajectories (float32, concatenated) + lengths + dt + GOAL_Q as a compressed npz (atomic)."""
    from ...field.file_format import atomic_write

    q = np.concatenate(planned["q"]).astype(np.float32)
    lengths = np.array([len(t) for t in planned["q"]])

    def write(tmp):
        with open(tmp, "wb") as f:
            np.savez_compressed(f, q=q, lengths=lengths, dt=np.float64(DEMO_DT), goal_q=_goal_q(),
                                plan_margin=np.float64(PLAN_MARGIN), start_shrink=np.float64(START_SHRINK),
                                approach_q=_insertion()[0], approach_margin=np.float64(APPROACH_MARGIN),
                                starts=planned["starts"], failures=np.int64(planned["failures"]),
                                seconds=np.float64(planned["seconds"]), seed=np.int64(planned["seed"]))

    atomic_write(path, write)
    os.chmod(path, 0o644)   # mkstemp made it 0600


def load_demonstrations(n: int, path: Optional[str] = None, plan: bool = False) -> dict:
    """The first ``n`` cached demonstrations: ``{"q": [T_i, 5] list, "dt", "path", "planned_seconds"}``.

    A missing (or too small) cache is an error unless ``plan``: then the demonstrations are planned (logged,
    it takes minutes) and written to ``path``.
    """
    path = path or default_cache(n)
    if not os.path.exists(path) or len(np.load(path)["lengths"]) < n:
        if not plan:
            raise FileNotFoundError(
                f"se2-peg: no cache of {n} demonstrations at {path}; plan them explicitly with "
                f"`python -m liesvf.experiments.se2_peg plan --n {n} --cache {path}` (or run(..., plan=True))")
        log.warning("se2-peg: PLANNING %d demonstrations with OMPL RRT-Connect (no cache at %s)", n, path)
        save_demonstrations(path, plan_demonstrations(n))
    with np.load(path) as z:
        if not (np.allclose(z["goal_q"], _goal_q(), atol=1e-9) and "approach_q" in z.files
                and np.allclose(z["approach_q"], _insertion()[0], atol=1e-9)
                and float(z["approach_margin"]) == APPROACH_MARGIN
                and float(z["plan_margin"]) == PLAN_MARGIN and float(z["start_shrink"]) == START_SHRINK):
            raise ValueError(f"{path} was planned for another goal, margin or start region: plan again")
        ends = np.cumsum(z["lengths"])
        q = [z["q"][e - l:e].astype(np.float64) for e, l in zip(ends[:n], z["lengths"][:n])]
        return {"q": q, "dt": float(z["dt"]), "path": path, "planned_seconds": float(z["seconds"]),
                "cached": int(len(z["lengths"]))}


def se2_demonstrations(q_trajs: Sequence[np.ndarray], dt: float):
    """liesvf.data.Demonstrations on SE2: the tool's 3x3 poses and their finite-difference velocities."""
    from ...data import Demonstrations

    return Demonstrations.from_trajectories("SE2", [se2_matrix(tool_se2(q)) for q in q_trajs], dt)
