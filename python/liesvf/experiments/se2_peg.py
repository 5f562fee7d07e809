# Over 500 lines: one experiment read top to bottom (scene, planner, demonstrations, models, tuning, evaluation, report).
"""The paper's SE(2) peg-in-a-hole experiment (Fig. 5): a 5-DoF planar arm puts its tool (the peg) into the hole of
a wall; success rate from random collision-free starts vs the amount of training data.

``liesvf experiment se2-peg [--quick] [--seeds N] [--backend local|ray] [--out DIR] [--plan]``
(``python -m liesvf.experiments.se2_peg plan --n N`` plans and caches N demonstrations explicitly; ``... tune``
chooses the hyper-parameters on validation starts; ``... folds`` and ``... winding`` are the folded-arm
diagnostics, :func:`folds` and :func:`winding`)

Scene (urdf/planar5_robot.urdf, urdf/planar_wall_with_hole.urdf, all in the base frame's x-y plane):
- The arm: 5 revolute joints about z, links 0.54, 0.48, 0.48, 0.48 m and the tool 0.28 m (joint 5 -> link_ee);
  limits +-170 deg (joint 1), +-120 deg (the others). For collisions every link is a capsule around the segment
  between its joints: radius 0.04 m for links 1-4 (their 0.03 m cylinders and the 0.04 m joint balls), 0.03 m for
  the tool (the peg, up to the tool point). Self-collision is not checked (the links of the paper's planar arm
  are not modelled as colliding with each other).
- The wall: axis-aligned boxes, the back wall x in [1.6, 2.0], y in [-2, 2] and two pieces x in [1.315, 1.585],
  y in [0.1, 2] and [-2, -0.1]: the hole is the 0.2 m wide slot between the pieces.
- Collision test (:func:`in_collision`): exact capsule / box test, the distance from a segment to a box (0 when
  they intersect, slab clipping) <= the radius, vectorised in numpy over configurations x links x boxes.
- The goal: the fixed configuration :data:`GOAL_Q` that puts the tool along +x with its tip at
  :data:`GOAL_TIP` = (1.54, 0) m, 22.5 cm deep in the slot (yaw 0). The tool pose's SE(2) is (x, y, yaw) of
  link_ee, yaw = the sum of the joint angles.

Demonstrations (:func:`plan_demonstrations`): RRT-Connect (OMPL, ``ompl`` on PyPI) in joint space from random
configurations (uniform inside the joint limits shrunk by START_SHRINK) to APPROACH_Q, the tool 0.54 m in front
of the hole on its axis, keeping APPROACH_MARGIN (15 cm) from the wall, simplified by OMPL (shortcutting +
smoothing); then the straight insertion (the tool along +x into the hole, IK, :func:`insertion_path`, PLAN_MARGIN
= 2 cm from the wall). Without the approach point, RRT-Connect's shortcut paths slid the tool along the pieces'
front faces, 2 cm away. The whole path is densely re-interpolated, smoothed by a Gaussian filter (kept only when
it keeps the margins), then time-parametrised along its joint-space arc length ``s`` by
``s_dot = min(V_MAX, K_S (S - s))`` (a cruise that slows down exponentially into the goal), sampled every DEMO_DT s. The tool's SE(2) trajectory is
the FK of the samples; its velocities are the finite differences (liesvf.data). Planning is slow: the
demonstrations are cached (:func:`load_demonstrations`; a small cache ships in liesvf/resources for the quick
run); a missing cache is planned only when asked (``plan=True``, logged), never silently.

Models, each trained on the first ``p %`` of the demonstrations (p in PERCENTAGES):
- ``ours``: StableVectorField("SE2", flow=OURS_FLOW) with the latent dynamics LATENT["ours"] (a slow latent x
  axis, the hole's axis, so that every trajectory ends moving along the hole's axis; a learned latent speed
  limit), exported to C++ and driven by the C++ VelocityController through the SE2FieldAdapter
  (``VectorField.task_field()``; docs/conventions.md) inside ``control.simulate``. With the paper's isotropic
  ``y_dot = -kappa y`` the bounded flow could not bend the field enough (0 % success: the peg hit the pieces
  beside the hole; docs/results.md).
- ``mlp``: a plain MLP from the chart coordinates of SE(2) to the chart velocity (no stability guarantee),
  through the same controller (lockstep with a batched torch field, as se3_pour).
- ``joint``: a stable field in joint space R^5 driven directly (q_dot = f(q), no controller): latent-linear
  ``y_dot = -kappa y`` with an invertible additive-coupling map ``y = D Phi(D^-1 (q - q_goal))``, pulled back
  exactly, ``q_dot = -kappa D J_Phi^-1 Phi`` (globally asymptotically stable at GOAL_Q in R^5).
- ``inn``: our architecture (its latent dynamics LATENT["inn"]) with the bounded flow replaced by an unbounded NICE
  coupling flow (``liesvf.baselines.VanillaINNField``), through the controller like ``mlp``.
- ``prior`` (ablation, no demonstrations): ours with the flow the identity (gamma ~ 0) and kappa = v = 1, i.e. the
  latent dynamics alone (LATENT["prior"]), a hand-made field: what the demonstrations add to it.
Hyper-parameters: each model's latent dynamics are chosen by :func:`tune` (``python -m liesvf.experiments.se2_peg
tune``) from LATENT_CANDIDATES on VALIDATION_STARTS validation starts of their own seed (VALIDATION_SEED), with the
100 shipped demonstrations; the evaluation starts are used for nothing but the results.
Evaluation: ``n_starts`` random collision-free start configurations (drawn as the demonstrations' starts, more
than APPROACH_MARGIN from the wall, another seed, the same for every model); the arm
is simulated kinematically for ``seconds`` at ``rate`` Hz (SETTINGS); success = at the end the tool tip is within
SUCCESS_POSITION of GOAL_TIP and its yaw within SUCCESS_YAW of 0 ("reached"), and no configuration of the run was in collision
(evaluated at every control step, with the true geometry, no margin). A start whose arm is wound more than half
a turn from GOAL_Q (:func:`wrapped`: 10 of the 100 evaluation starts) is out of reach of every field of the SE(2)
chart, whatever its flow or data: such a field never turns the tool through the cut at yaw = +-pi, so the arm ends
a whole turn off (:func:`winding`, docs/results.md).

Writes ``out/results.json``, ``out/results.md`` and PNG plots (success vs data, tool paths).
"""
from __future__ import annotations

import functools
import logging
import math
import os
import time
import zlib
from typing import Dict, List, Optional, Sequence

import numpy as np
import torch
from torch import nn

log = logging.getLogger(__name__)

# ----------------------------------------------------------------------------------------------------------------
# the scene
LINKS = np.array([0.54, 0.48, 0.48, 0.48, 0.28])           # m, joint i -> joint i+1 (the last: joint 5 -> tool)
RADII = np.array([0.04, 0.04, 0.04, 0.04, 0.03])           # m, capsule radius per link
Q_LOWER = np.array([-2.9670597283903604] + [-2.0943951023931953] * 4)
Q_UPPER = -Q_LOWER
JOINT_SPEED_LIMIT = 2.35619449019   # rad/s, every joint's URDF limit (the rollouts that bypass the controller)
#: Axis-aligned boxes [x_lo, y_lo, x_hi, y_hi] (m): the back wall and the two pieces around the hole.
BOXES = np.array([[1.6, -2.0, 2.0, 2.0],
                  [1.315, -2.0, 1.585, -0.1],
                  [1.315, 0.1, 1.585, 2.0]])
GOAL_TIP = np.array([1.54, 0.0])
GOAL_YAW = 0.0
#: Found by :func:`solve_goal` (from a seed picked for joints well inside their limits); tested.

PLAN_MARGIN = 0.02        # m: the insertion keeps every capsule this far from the wall (evaluation: 0)
APPROACH_MARGIN = 0.15    # m: the planned part (start -> APPROACH_Q) keeps this far from the wall
APPROACH_TIP = np.array([1.0, 0.0])   # m: the tool is in front of the hole, along its axis, before the insertion
SUCCESS_POSITION = 0.02   # m
SUCCESS_YAW = 0.1         # rad
DEMO_DT = 0.02            # s between demonstration samples
V_MAX, K_S = 1.0, 2.0     # rad/s, 1/s: the demonstrations' joint-space speed profile
BOUNDS = (4.0, 2.5)       # m: the SE(2) fields' workspace box half-widths (target frame)
#: The SE(2) fields' latent dynamics (StableVectorField's latent_rates / latent_speed, docs/conventions.md), per
#: model that has them, each chosen by :func:`tune` on the validation starts (never the evaluation starts) from
#: LATENT_CANDIDATES: slow latent x (the hole's axis) makes every trajectory end moving along the hole's axis; a
#: learned speed limit matches the demonstrations' constant cruise. The choice and its table: docs/results.md.
LATENT = {"ours": {"latent_rates": (1.0, 30.0, 30.0), "latent_speed": 1.0},
          "inn": {"latent_rates": (1.0, 10.0, 10.0), "latent_speed": 1.0},
          "prior": {"latent_rates": (1.0, 10.0, 10.0), "latent_speed": 1.0}}
#: Ours' flow family, chosen by :func:`tune` with its latent dynamics (docs/results.md): on this task the Euler
#: flow validated better than the library's default spline flow (84 % vs 75 % mean validation success).
OURS_FLOW = "euler"
#: What :func:`tune` chooses from: the rate of y and the angle relative to x (1: the paper's isotropic rates),
#: with or without the learned speed limit.
LATENT_CANDIDATES = [{"latent_rates": (1.0, r, r), **({"latent_speed": 1.0} if v else {})}
                     for r in (1.0, 3.0, 10.0, 30.0) for v in (False, True)]
#: The tuning protocol: the 100 shipped demonstrations, these fractions, VALIDATION_STARTS starts of their own seed.
TUNE_PERCENTAGES = (10, 100)
VALIDATION_STARTS = 50
START_SEED, DEMO_SEED = 2022, 7
VALIDATION_SEED = 2023   # validation starts (tune), disjoint from the evaluation starts (START_SEED)
#: Starts (demonstrations and evaluation) are drawn inside the joint limits shrunk by this fraction of each range
#: on both sides (joint 1 within +-85 deg, the others within +-60 deg): from the full ranges a task-space
#: controller often folds the arm into its joint limits (or would have to turn joint 1 the long way round), an
#: arm failure that no task-space field can fix.
START_SHRINK = 0.25

MODELS = ("ours", "mlp", "joint", "inn", "prior")
PERCENTAGES = (1, 5, 10, 25, 50, 100)
SETTINGS = {
    # train_steps: 1500 steps fit the 100 shipped demonstrations no better than 400 (velocity MSE 0.177 vs 0.18)
    "full": {"n_demos": 1000, "percentages": PERCENTAGES, "n_starts": 100, "train_steps": 400, "seconds": 12.0,
             "rate": 50.0},
    "quick": {"n_demos": 100, "percentages": (10, 100), "n_starts": 30, "train_steps": 300, "seconds": 10.0,
              "rate": 50.0},
}


def joint_points(q: np.ndarray) -> np.ndarray:
    """The joint positions and the tool point ``(*, 6, 2)`` (base, joints 2..5, tool) of configurations
    ``(*, 5)``."""
    q = np.asarray(q, float)
    phi = np.cumsum(q, -1)
    steps = LINKS[:, None] * np.stack([np.cos(phi), np.sin(phi)], -1)   # (*, 5, 2)
    zero = np.zeros(q.shape[:-1] + (1, 2))
    return np.concatenate([zero, np.cumsum(steps, -2)], -2)


def tool_se2(q: np.ndarray) -> np.ndarray:
    """(x, y, yaw) ``(*, 3)`` of the tool point; yaw = the sum of the joint angles, wrapped to (-pi, pi]."""
    q = np.asarray(q, float)
    p = joint_points(q)[..., -1, :]
    yaw = np.angle(np.exp(1j * q.sum(-1)))
    return np.concatenate([p, yaw[..., None]], -1)


def se2_matrix(xyy: np.ndarray) -> np.ndarray:
    """3x3 homogeneous ``(*, 3, 3)`` of (x, y, yaw) ``(*, 3)``."""
    xyy = np.asarray(xyy, float)
    c, s = np.cos(xyy[..., 2]), np.sin(xyy[..., 2])
    out = np.zeros(xyy.shape[:-1] + (3, 3))
    out[..., 0, 0], out[..., 0, 1], out[..., 0, 2] = c, -s, xyy[..., 0]
    out[..., 1, 0], out[..., 1, 1], out[..., 1, 2] = s, c, xyy[..., 1]
    out[..., 2, 2] = 1.0
    return out


def _segment_box_distance(a: np.ndarray, b: np.ndarray, box: np.ndarray) -> np.ndarray:
    """Exact distance between segments ``a -> b`` ``(*, 2)`` and axis-aligned boxes ``(*, 4)`` (broadcast)."""
    lo, hi = box[..., :2], box[..., 2:]
    d = b - a
    # slab clipping: the segment meets the box iff the parameter intervals of the two slabs overlap inside [0, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (lo - a) / d, (hi - a) / d
    tmin, tmax = np.minimum(t1, t2), np.maximum(t1, t2)
    par = d == 0.0                                          # parallel to a slab: inside it or never
    inside = (a >= lo) & (a <= hi)
    tmin = np.where(par, np.where(inside, -np.inf, np.inf), tmin)
    tmax = np.where(par, np.where(inside, np.inf, -np.inf), tmax)
    enter = np.maximum(np.maximum(tmin[..., 0], tmin[..., 1]), 0.0)
    leave = np.minimum(np.minimum(tmax[..., 0], tmax[..., 1]), 1.0)
    hit = enter <= leave

    def point_box(p):
        return np.linalg.norm(np.maximum(np.maximum(lo - p, p - hi), 0.0), axis=-1)

    def point_segment(p):
        dd = np.sum(d * d, -1)
        t = np.clip(np.sum((p - a) * d, -1) / np.where(dd > 0, dd, 1.0), 0.0, 1.0)
        return np.linalg.norm(a + t[..., None] * d - p, axis=-1)

    # two disjoint convex polygons in the plane: the closest pair has a vertex of one of them
    corners = [np.stack([lo[..., 0], lo[..., 1]], -1), np.stack([hi[..., 0], lo[..., 1]], -1),
               np.stack([lo[..., 0], hi[..., 1]], -1), np.stack([hi[..., 0], hi[..., 1]], -1)]
    dist = np.minimum(point_box(a), point_box(b))
    for c in corners:
        dist = np.minimum(dist, point_segment(c))
    return np.where(hit, 0.0, dist)


def clearance(q: np.ndarray) -> np.ndarray:
    """The smallest (capsule surface to box) distance over links and boxes ``(*)`` (negative: penetration)."""
    p = joint_points(q)
    a, b = p[..., :-1, None, :], p[..., 1:, None, :]        # (*, 5, 1, 2)
    dist = _segment_box_distance(a, b, BOXES) - RADII[:, None]
    return dist.min((-1, -2))


def in_collision(q: np.ndarray) -> np.ndarray:
    """Whether configurations ``(*, 5)`` collide with the wall (bool ``(*)``)."""
    return clearance(q) <= 0.0


def _scalar_validity(margin: float = 0.0):
    """A fast single-configuration test for the planner: within the joint limits and every capsule more than
    ``margin`` from the wall (pure Python; with margin 0 the same test as ``not in_collision``, tested to agree)."""
    boxes = [tuple(float(v) for v in b) for b in BOXES]
    links, radii = [float(v) for v in LINKS], [float(v) + float(margin) for v in RADII]
    lo_lim, hi_lim = [float(v) for v in Q_LOWER], [float(v) for v in Q_UPPER]
    cos, sin, hypot = math.cos, math.sin, math.hypot

    def seg_box(ax, ay, bx, by, x0, y0, x1, y1):
        dx, dy = bx - ax, by - ay
        enter, leave = 0.0, 1.0
        for a_, d_, l_, h_ in ((ax, dx, x0, x1), (ay, dy, y0, y1)):
            if d_ == 0.0:
                if a_ < l_ or a_ > h_:
                    enter, leave = 1.0, 0.0
            else:
                t1, t2 = (l_ - a_) / d_, (h_ - a_) / d_
                if t1 > t2:
                    t1, t2 = t2, t1
                enter, leave = max(enter, t1), min(leave, t2)
        if enter <= leave:
            return 0.0
        best = math.inf
        for px, py in ((ax, ay), (bx, by)):
            best = min(best, hypot(max(x0 - px, px - x1, 0.0), max(y0 - py, py - y1, 0.0)))
        dd = dx * dx + dy * dy
        for cx, cy in ((x0, y0), (x1, y0), (x0, y1), (x1, y1)):
            t = ((cx - ax) * dx + (cy - ay) * dy) / dd if dd > 0 else 0.0
            t = 0.0 if t < 0.0 else 1.0 if t > 1.0 else t
            best = min(best, hypot(ax + t * dx - cx, ay + t * dy - cy))
        return best

    def valid(q) -> bool:
        x = y = phi = 0.0
        for i in range(5):
            qi = q[i]
            if qi < lo_lim[i] or qi > hi_lim[i]:
                return False
            phi += qi
            nx, ny = x + links[i] * cos(phi), y + links[i] * sin(phi)
            r = radii[i]
            for b in boxes:
                # cheap reject: the capsule's bounding box misses the box
                if (min(x, nx) - r > b[2] or max(x, nx) + r < b[0] or min(y, ny) - r > b[3]
                        or max(y, ny) + r < b[1]):
                    continue
                if seg_box(x, y, nx, ny, *b) <= r:
                    return False
            x, y = nx, ny
        return True

    return valid


def solve_goal(seed_q=(0.07, -0.9, -0.83, -0.19, 0.16), iterations: int = 200, tip=None) -> np.ndarray:
    """GOAL_Q: Gauss-Newton on the tool's (x, y, yaw) = (tip, GOAL_YAW) (default tip: GOAL_TIP) from ``seed_q``
    (minimum-norm steps, so from a nearby seed the nearby solution)."""
    q = np.array(seed_q, float)
    target = np.r_[GOAL_TIP if tip is None else tip, GOAL_YAW]
    for _ in range(iterations):
        e = tool_se2(q) - target
        e[2] = np.angle(np.exp(1j * e[2]))
        if np.max(np.abs(e)) < 1e-13:
            break
        J = np.empty((3, 5))
        for i in range(5):
            dq = np.zeros(5)
            dq[i] = 1e-7
            d = tool_se2(q + dq) - tool_se2(q - dq)
            d[2] = np.angle(np.exp(1j * d[2]))
            J[:, i] = d / 2e-7
        q = q - J.T @ np.linalg.solve(J @ J.T + 1e-9 * np.eye(3), e)
    return q


@functools.lru_cache(maxsize=None)
def _solved_goal() -> np.ndarray:
    """GOAL_Q, solved once on first use (not at import)."""
    return solve_goal()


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


def _goal_q() -> np.ndarray:
    return _solved_goal().copy()


#: The module constants that cost an inverse-kinematics solve, computed on first access (PEP 562), so that
#: importing the experiment (the CLI, the tests' collection) does no work.
_LAZY = {"GOAL_Q": _goal_q, "INSERTION": lambda: _insertion().copy(), "APPROACH_Q": lambda: _insertion()[0].copy()}


def __getattr__(name):
    if name in _LAZY:
        return _LAZY[name]()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


# ----------------------------------------------------------------------------------------------------------------
# configurations and demonstrations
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


def evaluation_starts(n: int) -> np.ndarray:
    """The ``n`` evaluation starts: drawn as the demonstrations' starts (inside the shrunk limits, more than
    APPROACH_MARGIN from the wall), with their own seed."""
    return random_free_configurations(n, np.random.default_rng(START_SEED), margin=APPROACH_MARGIN)


def validation_starts(n: int) -> np.ndarray:
    """The ``n`` validation starts of :func:`tune`: drawn like the evaluation starts with another seed (so no
    hyper-parameter is chosen on the starts the results are reported on)."""
    return random_free_configurations(n, np.random.default_rng(VALIDATION_SEED), margin=APPROACH_MARGIN)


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
    shipped = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "resources",
                           "se2_peg_demos.npz")
    if os.path.exists(shipped):
        with np.load(shipped) as z:
            if len(z["lengths"]) >= n:
                return shipped
    root = os.environ.get("LIESVF_CACHE", os.path.join(os.path.expanduser("~"), ".cache", "liesvf"))
    return os.path.join(root, f"se2_peg_demos_{n}.npz")


def save_demonstrations(path: str, planned: dict) -> None:
    """The joint trajectories (float32, concatenated) + lengths + dt + GOAL_Q as a compressed npz (atomic)."""
    from ..models import atomic_write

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
    from ..data import Demonstrations

    return Demonstrations.from_trajectories("SE2", [se2_matrix(tool_se2(q)) for q in q_trajs], dt)


# ----------------------------------------------------------------------------------------------------------------
# the baselines
def goal_pose() -> np.ndarray:
    """The target of the SE(2) fields: the tool pose at GOAL_Q, 3x3."""
    return se2_matrix(tool_se2(_goal_q()))


class ChartMLP(nn.Module):
    """A plain MLP velocity field in the SE(2) chart of the target (no stability guarantee): ``z_dot = N(D^-1 z)``,
    mapped to ``[x_dot, y_dot, theta_dot]`` by the chart differential (docs/conventions.md)."""

    def __init__(self, target: np.ndarray, bounds=BOUNDS, hidden: int = 64, layers: int = 2):
        super().__init__()
        self.register_buffer("_target", torch.as_tensor(target, dtype=torch.float64))
        self.register_buffer("scale", torch.tensor(list(bounds) + [math.pi], dtype=torch.float64))
        sizes = [3] + [hidden] * layers + [3]
        mods = []
        for a, b in zip(sizes[:-1], sizes[1:]):
            mods += [nn.Linear(a, b), nn.Tanh()]
        self.net = nn.Sequential(*mods[:-1]).double()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        from ..lie import torch as lt

        z = lt.chart_log("SE2", x, self._target)
        a = lt.chart_differential("SE2", z, self._target)
        return (a @ (self.net(z / self.scale) * self.scale).unsqueeze(-1)).squeeze(-1)


class JointSpaceField(nn.Module):
    """A stable field on R^5 at GOAL_Q (driven in joint space: ``q_dot = f(q)``): ``u = D^-1 (q - q_goal)``,
    latent ``y = D Phi(u)`` with ``y_dot = -kappa y``, ``Phi(u) = G(u) - G(0)`` a NICE coupling flow (additive
    coupling layers + a learned diagonal scale, liesvf.baselines' layers), pulled back exactly:
    ``q_dot = -kappa D J_Phi(u)^-1 Phi(u)``. Globally asymptotically stable at q_goal in R^5 (joint limits and
    collisions are not part of it). D: the half-ranges of the joint limits."""

    def __init__(self, goal_q: np.ndarray = None, hidden: int = 32, layers: int = 2, blocks: int = 4):
        super().__init__()
        from ..baselines import _Coupling, _MLPConditioner

        self.register_buffer("goal", torch.as_tensor(_goal_q() if goal_q is None else goal_q, dtype=torch.float64))
        self.register_buffer("scale", torch.as_tensor((Q_UPPER - Q_LOWER) / 2, dtype=torch.float64))
        d = 5
        layers_ = []
        for k in range(blocks):
            cond = [i for i in range(d) if i % 2 == k % 2]
            layers_.append(_Coupling(d, cond, _MLPConditioner(len(cond), d - len(cond), hidden, layers), False, 1.0))
        self.couplings = nn.ModuleList(layers_)
        self.log_scale = nn.Parameter(torch.zeros(d))
        self.log_kappa = nn.Parameter(torch.tensor(0.0))
        self.double()

    def _g(self, u, with_jacobian):
        jac = torch.eye(5, dtype=u.dtype).expand(*u.shape[:-1], 5, 5) if with_jacobian else None
        for layer in self.couplings:
            u, jac = layer(u, jac)
        e = torch.exp(self.log_scale)
        return u * e, (e[:, None] * jac if with_jacobian else None)

    def forward(self, q: torch.Tensor) -> torch.Tensor:
        u = (q - self.goal) / self.scale
        g0, _ = self._g(torch.zeros(1, 5, dtype=u.dtype), False)
        g, jac = self._g(u, True)
        f = g - g0[0]
        return -torch.exp(self.log_kappa) * self.scale * torch.linalg.solve(jac, f.unsqueeze(-1)).squeeze(-1)


def fit_regression(model: nn.Module, x: np.ndarray, v: np.ndarray, steps: int, seed: int, batch_size: int = 256,
                   lr: float = 5e-3) -> dict:
    """MSE regression of ``model(x)`` on ``v`` with liesvf.train.fit's optimiser and schedule (AdamW, warm-up,
    cosine), all samples used for training."""
    from ..train import regress

    torch.manual_seed(seed)
    xt, vt = torch.as_tensor(x, dtype=torch.float64), torch.as_tensor(v, dtype=torch.float64)
    model.train()
    seconds = regress(model, model.parameters(), xt, vt, steps, seed, batch_size, lr)
    model.eval()
    with torch.no_grad():
        mse = float(((model(xt) - vt) ** 2).mean())
    return {"seconds": seconds, "train_ratio": mse / float((vt ** 2).mean())}


# ----------------------------------------------------------------------------------------------------------------
# closed loops
CONTROLLER = {"home": None, "nullspace_gain": 0.5}   # home: GOAL_Q (filled in where used)


def planar_robot():
    from .. import Robot
    from ..pouring import repo_urdf

    return Robot.from_urdf(repo_urdf("planar5_robot.urdf"), "world", "link_ee")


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
    return max(1, int(round(n_demos * percent / 100.0)))


def ours_field(target: np.ndarray, flow: Optional[str] = None, latent: Optional[dict] = None):
    """Our SE(2) field as the experiment configures it (untrained): the flow family ``flow`` (default OURS_FLOW;
    2 x 32 networks), the box BOUNDS, the latent dynamics ``latent`` (default LATENT["ours"])."""
    from ..models import StableVectorField

    flow = OURS_FLOW if flow is None else flow
    latent = LATENT["ours"] if latent is None else latent
    return StableVectorField("SE2", target=target, bounds=BOUNDS, hidden=32, flow=flow, **latent)


def prior_field(target: np.ndarray, latent: Optional[dict] = None):
    """The ``prior`` ablation: ours without the demonstrations. gamma ~ 1e-17 makes the flow the identity, so the
    field is the latent dynamics ``latent`` (default LATENT["prior"]) alone, kappa = v = 1: a hand-made field."""
    m = ours_field(target, flow="euler", latent=LATENT["prior"] if latent is None else latent)
    with torch.no_grad():
        m.gamma_logit.fill_(-40.0)
    return m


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
        from ..train import fit

        demos = se2_demonstrations(q_trajs, data["dt"])
        if model == "ours":
            spec = dict(latent)
            m = ours_field(target, flow=spec.pop("flow", OURS_FLOW), latent=spec)
        else:
            from ..baselines import VanillaINNField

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
        from ..control import simulate
        from ..field import VectorField

        tag = "" if split == "evaluation" else f"_{split}_{zlib.crc32(repr(latent).encode()):08x}"
        path = os.path.join(out, "models", f"{model}_p{percent:g}_seed{seed}{tag}.safetensors")
        os.makedirs(os.path.dirname(path), exist_ok=True)
        m.export(path)
        field = VectorField.load(path)
        qs = [simulate(robot, field.task_field(), q0, rate=rate, seconds=seconds, **params)["q"] for q0 in starts]
    elif model in ("mlp", "inn"):
        from .se3_pour import lockstep_simulate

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


# ----------------------------------------------------------------------------------------------------------------
# summaries, table, plots
def summarize_records(records: Sequence[dict], models: Sequence[str], percentages: Sequence[float],
                      seeds: int) -> List[dict]:
    """One row per model x data percentage: success / reached / collision rates (over starts and seeds) and the
    std of the success rate over seeds."""
    rows = []
    for model in models:
        for p in percentages:
            rs = [r for r in records if r["model"] == model and r["percent"] == p]
            if not rs:
                continue
            per_seed = [float(np.mean([r["success"] for r in rs if r["seed"] == s])) for s in range(seeds)]
            rows.append({"model": model, "percent": p, "runs": len(rs),
                         "successes": int(sum(r["success"] for r in rs)),
                         "success_rate": float(np.mean([r["success"] for r in rs])),
                         "success_rate_std": float(np.std(per_seed)), "success_rate_per_seed": per_seed,
                         "reached_rate": float(np.mean([r["reached"] for r in rs])),
                         "collision_rate": float(np.mean([r["collision"] for r in rs])),
                         "median_final_position_error": float(np.median([r["final_position_error"] for r in rs]))})
    return rows


def markdown(summary: Sequence[dict], percentages: Sequence[float], n_demos: int, seeds: int) -> str:
    from .common import markdown_table

    header = ["model"] + [f"{p:g} % ({n_train(n_demos, p)})" for p in percentages]
    table = []
    for model in dict.fromkeys(r["model"] for r in summary):
        cells = [model]
        for p in percentages:
            r = next((r for r in summary if r["model"] == model and r["percent"] == p), None)
            if r is None:
                cells.append("-")
                continue
            cell = f"**{100 * r['success_rate']:.0f} %**"
            if seeds > 1:
                cell += f" ± {100 * r['success_rate_std']:.0f}"
            cell += f" (reach {100 * r['reached_rate']:.0f} %, coll. {100 * r['collision_rate']:.0f} %)"
            cells.append(cell)
        table.append(cells)
    return markdown_table(header, table)


def plot(results: dict, out: str) -> List[str]:
    from ..plots import pyplot

    plt = pyplot()
    from matplotlib.patches import Rectangle

    files = []
    os.makedirs(out, exist_ok=True)
    summary = results["summary"]
    models = list(dict.fromkeys(r["model"] for r in summary))
    fig, ax = plt.subplots(figsize=(6, 3.6))
    for model in models:
        rs = [r for r in summary if r["model"] == model]
        ax.errorbar([r["percent"] for r in rs], [r["success_rate"] for r in rs],
                    yerr=[r["success_rate_std"] for r in rs], marker="o", capsize=3, label=model)
    ax.set_xscale("log")
    ax.set_xlabel(f"training data [% of {results['settings']['n_demos']} demonstrations]")
    ax.set_ylabel("success rate")
    ax.set_ylim(-0.03, 1.03)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    files.append(os.path.join(out, "success_vs_data.png"))
    fig.savefig(files[-1], dpi=100)
    plt.close(fig)

    # tool paths (seed 0, all data) over the scene, one panel per model, with the arm at the goal
    top = max(r["percent"] for r in summary)
    jobs = [j for j in results["jobs_full"] if j["info"]["seed"] == 0 and j["info"]["percent"] == top]
    fig, axes = plt.subplots(1, len(jobs), figsize=(3.4 * len(jobs), 3.6), squeeze=False)
    demos = results.get("demo_paths", [])
    for ax, job in zip(axes[0], jobs):
        for b in BOXES:
            ax.add_patch(Rectangle((b[0], b[1]), b[2] - b[0], b[3] - b[1], color="tab:red", alpha=0.35, lw=0))
        for d in demos:
            ax.plot(*np.asarray(d).T, color="0.75", lw=0.5)
        recs = {r["index"]: r for r in results["records"] if r["model"] == job["info"]["model"]
                and r["seed"] == 0 and r["percent"] == top}
        for p in job["paths"]:
            ok = recs[p["index"]]["success"]
            ax.plot(*np.asarray(p["xy"]).T, color="tab:green" if ok else "tab:purple", lw=0.9)
            ax.plot(*np.asarray(p["xy"])[0], "o", color="k", ms=2)
        arm = joint_points(_goal_q())
        ax.plot(arm[:, 0], arm[:, 1], "-o", color="k", lw=1.5, ms=2)
        ax.set_xlim(-2.4, 2.1)
        ax.set_ylim(-2.4, 2.4)
        ax.set_aspect("equal")
        ax.set_title(f"{job['info']['model']} ({top:g} % data)", fontsize=9)
    fig.suptitle("tool paths (green: success, purple: failure), grey: demonstrations", fontsize=8)
    fig.tight_layout()
    files.append(os.path.join(out, "paths.png"))
    fig.savefig(files[-1], dpi=90)
    plt.close(fig)
    return files


# ----------------------------------------------------------------------------------------------------------------
def run(out: str, quick: bool = False, shapes: Optional[List[str]] = None, seeds: int = 1,
        backend: str = "local", models: Sequence[str] = MODELS, settings: Optional[dict] = None,
        plan: bool = False) -> dict:
    """The experiment entry point (liesvf.experiments): train + evaluate every model x data percentage x seed.

    ``plan``: plan the demonstrations when their cache is missing (else a missing cache is an error).
    """
    from .common import check_run_arguments, environment, write_json, write_text
    from .executor import run_jobs

    check_run_arguments("se2-peg", shapes, seeds, models, MODELS)
    cfg = dict(SETTINGS["quick" if quick else "full"], **(settings or {}))
    cfg["percentages"] = [float(p) for p in cfg["percentages"]]
    os.makedirs(out, exist_ok=True)
    t0 = time.perf_counter()
    data = load_demonstrations(cfg["n_demos"], cfg.get("cache"), plan=plan)   # fail (or plan) before any job
    cfg["cache"] = data["path"]
    keys = ("n_demos", "n_starts", "train_steps", "seconds", "rate", "cache")
    jobs = [dict(model=m, seed=s, percent=p, out=out, **{k: cfg[k] for k in keys})
            for s in range(int(seeds)) for p in cfg["percentages"] for m in models]
    done = run_jobs(run_job, jobs, backend=backend)
    wall = time.perf_counter() - t0
    records = [r for j in done for r in j["records"]]
    summary = summarize_records(records, models, cfg["percentages"], int(seeds))
    demo_paths = [tool_se2(q[::10])[:, :2].tolist() for q in data["q"][:60]]
    results = {"experiment": "se2-peg", "quick": bool(quick), "seeds": int(seeds), "settings": cfg,
               "goal_q": _goal_q().tolist(), "goal_tip": GOAL_TIP.tolist(), "success_position": SUCCESS_POSITION,
               "success_yaw": SUCCESS_YAW, "plan_margin": PLAN_MARGIN,
               "controller": {"home": _goal_q().tolist(), "nullspace_gain": CONTROLLER["nullspace_gain"]},
               "demonstrations": {"path": data["path"], "cached": data["cached"],
                                  "planned_seconds": data["planned_seconds"]},
               "wall_seconds": wall, "environment": environment(), "summary": summary, "records": records,
               "jobs_full": done, "demo_paths": demo_paths}
    wound = results["wrapped_starts"] = wrapped_starts(cfg["n_starts"])
    files = plot(results, out)
    table = markdown(summary, cfg["percentages"], cfg["n_demos"], int(seeds))
    info = "\n".join(f"- {j['info']['model']} {j['info']['percent']:g} % seed {j['info']['seed']}: trained "
                     f"{j['info']['train_seconds']:.0f} s on {j['info']['demos']} demos, {j['info']['starts']} runs "
                     f"{j['info']['sim_seconds']:.0f} s" for j in done)
    text = (f"# SE(2) peg-in-a-hole{' (quick)' if quick else ''}\n\nSuccess rate (tool tip within "
            f"{SUCCESS_POSITION * 100:g} cm and {SUCCESS_YAW} rad of the goal in the hole after {cfg['seconds']:g} s "
            f"at {cfg['rate']:g} Hz, and no collision on the way) from {cfg['n_starts']} random collision-free "
            f"starts, vs training data (% of {cfg['n_demos']} planned demonstrations; number of demonstrations in "
            f"brackets), {seeds} seed(s); reach = ended in the hole, coll. = touched the wall:\n\n{table}\n"
            f"{len(wound)} of the {cfg['n_starts']} starts have the arm wound more than half a turn from the goal "
            f"posture (se2_peg.wrapped): no field of the SE(2) chart (ours, prior) reaches them.\n\n{info}\n\n"
            f"Wall time {wall:.0f} s. Plots: " + ", ".join(os.path.basename(f) for f in files) + "\n")
    results["jobs"] = [{"info": j["info"]} for j in done]
    del results["jobs_full"], results["demo_paths"]
    write_json(os.path.join(out, "results.json"), results)
    write_text(os.path.join(out, "results.md"), text)
    print(text)
    return results


def tune(out: str, models: Sequence[str] = ("ours", "inn", "prior"), candidates: Sequence[dict] = None,
         percentages: Sequence[float] = TUNE_PERCENTAGES, n_starts: int = VALIDATION_STARTS,
         train_steps: int = SETTINGS["full"]["train_steps"], seconds: float = SETTINGS["full"]["seconds"],
         backend: str = "local", workers: Optional[int] = None, flows: Sequence[str] = ("spline", "euler")) -> dict:
    """Choose each model's latent dynamics (and ours' flow family, from ``flows``) on the **validation** starts
    (:func:`validation_starts`): every candidate of ``candidates`` (default LATENT_CANDIDATES; for ours x ``flows``)
    x ``percentages`` of the 100 shipped demonstrations; the choice maximises the mean success over the percentages
    (ties: the earlier candidate). Writes ``out/tuning.json`` and ``out/tuning.md``; returns
    ``{"choice": {model: candidate}, "table": ...}``. (The prior has no data: one job per candidate.)"""
    from .common import write_json, write_text
    from .executor import run_jobs

    candidates = list(LATENT_CANDIDATES if candidates is None else candidates)
    per_model = {m: ([dict(c, flow=f) for f in flows for c in candidates] if m == "ours" else candidates)
                 for m in models}
    os.makedirs(out, exist_ok=True)
    data = load_demonstrations(100)
    base = dict(seed=0, n_demos=100, n_starts=int(n_starts), train_steps=int(train_steps), seconds=float(seconds),
                rate=SETTINGS["full"]["rate"], out=out, cache=data["path"], split="validation")
    jobs = [dict(base, model=m, percent=float(p), latent=c) for m in models for c in per_model[m]
            for p in (percentages if m != "prior" else percentages[-1:])]
    t0 = time.perf_counter()
    done = run_jobs(run_job, jobs, backend=backend, workers=workers)
    success: Dict[str, List[List[float]]] = {m: [[] for _ in per_model[m]] for m in models}
    for job, res in zip(jobs, done):
        ok = float(np.mean([r["success"] for r in res["records"]]))
        success[job["model"]][per_model[job["model"]].index(job["latent"])].append(ok)
    choice, rows = {}, []
    for m in models:
        means = [float(np.mean(v)) for v in success[m]]
        best = max(range(len(means)), key=lambda i: (round(means[i], 9), -i))   # ties: the earlier one
        choice[m] = per_model[m][best]
        for i, c in enumerate(per_model[m]):
            rows.append({"model": m, "latent": {k: list(v) if isinstance(v, tuple) else v for k, v in c.items()},
                         "index": i, "success": success[m][i], "mean": means[i], "chosen": i == best})
    wall = time.perf_counter() - t0

    def label(c):
        r = c.get("latent_rates", (1.0, 1.0, 1.0))
        return (f"rates (1, {r[1]:g}, {r[2]:g})" + (", speed limit" if "latent_speed" in c else "")
                + (f", {c['flow']} flow" if "flow" in c else ""))

    lines = [f"# SE(2) peg: latent dynamics chosen on {n_starts} validation starts (seed {VALIDATION_SEED})\n",
             "| model | latent dynamics | " + " | ".join(f"{p:g} %" for p in percentages) + " | mean |",
             "|---|---|" + "---|" * (len(percentages) + 1)]
    for r in rows:   # the prior has no data: its one value stands for every column
        vals = r["success"] if len(r["success"]) == len(percentages) else r["success"] * len(percentages)
        cells = [f"{100 * v:.0f} %" for v in vals]
        mark = "**" if r["chosen"] else ""
        lines.append(f"| {r['model']} | {mark}{label(per_model[r['model']][r['index']])}{mark} | " + " | ".join(cells)
                     + f" | {100 * r['mean']:.1f} % |")
    lines.append(f"\n{len(jobs)} jobs, {wall:.0f} s wall; {train_steps} training steps, {seconds:g} s per start.")
    text = "\n".join(lines) + "\n"
    result = {"choice": {m: {k: list(v) if isinstance(v, tuple) else v for k, v in c.items()}
                         for m, c in choice.items()},
              "table": rows, "n_starts": int(n_starts), "validation_seed": VALIDATION_SEED,
              "percentages": list(percentages), "train_steps": int(train_steps), "wall_seconds": wall}
    write_json(os.path.join(out, "tuning.json"), result)
    write_text(os.path.join(out, "tuning.md"), text)
    print(text)
    return result


# ----------------------------------------------------------------------------------------------------------------
# the folds: why the prior's and ours' reach stops near 90 %
#: Controller variants of :func:`folds`: the experiment's CONTROLLER, then with the null-space joint-limit
#: repulsion (ControllerParams.limit_avoidance_gain / _zone) at a few strengths.
FOLD_VARIANTS = [{}] + [{"limit_avoidance_gain": g, "limit_avoidance_zone": z} for g in (1.0, 5.0) for z in (0.1, 0.3)]
FOLD_TOLERANCE = 0.02   # rad: a joint this close to a limit at the end counts as "at its limit"


def planar_jacobian(q: np.ndarray) -> np.ndarray:
    """``(3, 5)``: d(x, y, yaw) / dq of the tool point (column k: the tool point's offset from joint k turned by
    90 degrees, and 1 for the yaw)."""
    pts = joint_points(q)
    d = pts[-1] - pts[:5]
    return np.stack([-d[:, 1], d[:, 0], np.ones(5)])


def box_ls_rollout(model: nn.Module, q0: np.ndarray, rate: float, seconds: float, eps: float = 1e-3) -> np.ndarray:
    """``q [rows, 5]`` under a reference controller that cannot lock a joint: each period the joint velocity
    minimises ``|J q_dot - v|^2 + eps |q_dot - z|^2`` (v: the SE(2) field's twist at the tool, z: the experiment's
    null-space pull to GOAL_Q) subject to the speed limits and to no joint crossing its limit within the period,
    a bound-constrained least-squares problem (scipy's lsq_linear). Slow (~5 s per start); a diagnostic only."""
    from scipy.optimize import lsq_linear

    h, vmax, home = 1.0 / rate, JOINT_SPEED_LIMIT, _goal_q()
    q = np.array(q0, float)
    out = [q.copy()]
    for _ in range(int(round(seconds * rate))):
        with torch.no_grad():
            v = model(torch.as_tensor(se2_matrix(tool_se2(q))[None], dtype=torch.float64)).numpy()[0]
        lo = np.minimum(0.0, np.maximum(-vmax, (Q_LOWER - q) / h))
        hi = np.maximum(0.0, np.minimum(vmax, (Q_UPPER - q) / h))
        a = np.vstack([planar_jacobian(q), math.sqrt(eps) * np.eye(5)])
        b = np.concatenate([v, math.sqrt(eps) * CONTROLLER["nullspace_gain"] * (home - q)])
        q = np.clip(q + h * lsq_linear(a, b, bounds=(lo, hi)).x, Q_LOWER, Q_UPPER)
        out.append(q.copy())
    return np.asarray(out)


def folds(out: str, n_starts: int = 100, train_steps: int = SETTINGS["full"]["train_steps"],
          seconds: float = SETTINGS["full"]["seconds"], box_ls: bool = False) -> dict:
    """Which evaluation starts end folded at the joint limits, for the prior and for ours (trained on the 100
    shipped demonstrations, the experiment's settings), under every FOLD_VARIANTS controller and (``box_ls``)
    :func:`box_ls_rollout`. A diagnostic: it chooses nothing. Writes ``out/folds.json`` and ``out/folds.md``;
    returns ``{"rows": [...], "never_reached": [...]}``: per field x controller the success / reach / collision
    rates and the unreached starts (with how many joints ended within FOLD_TOLERANCE of a limit), and the starts
    that no combination reached."""
    from ..control import simulate
    from ..field import VectorField
    from ..train import fit
    from .common import write_json, write_text

    torch.set_num_threads(1)
    os.makedirs(out, exist_ok=True)
    rate, starts, target, robot = SETTINGS["full"]["rate"], evaluation_starts(n_starts), goal_pose(), planar_robot()
    prior = prior_field(target)
    torch.manual_seed(0)
    ours = ours_field(target)
    data = load_demonstrations(100)
    fit(ours, se2_demonstrations(data["q"], data["dt"]), steps=train_steps, seed=0, progress=False,
        val_trajectories=[])
    rows, t0 = [], time.perf_counter()
    for name, m in (("prior", prior), ("ours", ours)):
        path = os.path.join(out, f"{name}.safetensors")
        m.export(path)
        field = VectorField.load(path)
        runs = []
        for v in FOLD_VARIANTS:
            label = "DLS + locking" + (f", limit gain {v['limit_avoidance_gain']:g}, zone "
                                       f"{v['limit_avoidance_zone']:g}" if v else "")
            runs.append((label, [simulate(robot, field.task_field(), q0, rate=rate, seconds=seconds,
                                          **dict(CONTROLLER, home=_goal_q(), **v))["q"] for q0 in starts]))
        if box_ls:
            mm = m.double().eval()
            runs.append(("box-constrained least squares", [box_ls_rollout(mm, q0, rate, seconds) for q0 in starts]))
        for label, qs in runs:
            recs = evaluate_runs(qs)
            at_limit = [int(np.sum(np.minimum(q[-1] - Q_LOWER, Q_UPPER - q[-1]) < FOLD_TOLERANCE)) for q in qs]
            rows.append({"field": name, "controller": label,
                         "success": float(np.mean([r["success"] for r in recs])),
                         "reached": float(np.mean([r["reached"] for r in recs])),
                         "collision": float(np.mean([r["collision"] for r in recs])),
                         "unreached": [i for i, r in enumerate(recs) if not r["reached"]],
                         "unreached_joints_at_limit": [at_limit[i] for i, r in enumerate(recs) if not r["reached"]]})
    never = sorted(set.intersection(*(set(r["unreached"]) for r in rows)))
    lines = [f"# SE(2) peg: folded arms ({n_starts} evaluation starts, {seconds:g} s at {rate:g} Hz)\n",
             "| field | controller | success | reach | collision | unreached, of which >= 2 joints at a limit |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        folded = sum(k >= 2 for k in r["unreached_joints_at_limit"])
        lines.append(f"| {r['field']} | {r['controller']} | {100 * r['success']:.0f} % | {100 * r['reached']:.0f} % | "
                     f"{100 * r['collision']:.0f} % | {len(r['unreached'])}, {folded} |")
    lines.append(f"\nUnreached by every field and controller: {len(never)} starts {never}. "
                 f"Wall {time.perf_counter() - t0:.0f} s.")
    text = "\n".join(lines) + "\n"
    result = {"rows": rows, "never_reached": never, "n_starts": int(n_starts), "seconds": float(seconds),
              "train_steps": int(train_steps), "box_ls": bool(box_ls)}
    write_json(os.path.join(out, "folds.json"), result)
    write_text(os.path.join(out, "folds.md"), text)
    print(text)
    return result


# ----------------------------------------------------------------------------------------------------------------
# the winding: why no field that stays in the SE(2) chart reaches some starts, whatever its flow or data
def yaw_winding(q: np.ndarray) -> np.ndarray:
    """``[...]`` from ``q [..., 5]``: the sum of the joint angles minus GOAL_Q's, i.e. the tool's yaw relative to
    the goal, unwrapped by the arm (for this planar arm the tool's yaw is the sum of the joint angles)."""
    return np.asarray(q, float).sum(-1) - float(_goal_q().sum())


def wrapped(q: np.ndarray) -> np.ndarray:
    """``[...]`` bool: the arm is wound more than half a turn from the goal posture (``|yaw_winding| > pi``).

    Every field of the SE(2) chart at the goal (ours, any flow; the prior) keeps the tool's relative yaw in
    (-pi, pi) and never crosses the cut at pi (the flow is a diffeomorphism of the chart that fixes its
    boundary). So the tool turns by ``yaw0 - 2 pi k`` with ``|yaw0| < pi``, and the arm's joint sum ends
    ``2 pi k`` (k != 0) away from GOAL_Q's; such an arm cannot put the tool into the hole
    (:func:`folded_reach_gap`)."""
    return np.abs(yaw_winding(q)) > math.pi


def wrapped_starts(n_starts: int) -> List[int]:
    """The indices of the :func:`wrapped` starts among the first ``n_starts`` evaluation starts."""
    return [int(i) for i in np.flatnonzero(wrapped(evaluation_starts(n_starts)))]


def folded_reach_gap(turns: int = 1, restarts: int = 300, seed: int = 0) -> float:
    """The least distance (m) from the tool tip to GOAL_TIP over configurations within the joint limits whose
    joint sum is GOAL_Q's + ``2 pi turns`` (so the tool's yaw is the goal's): SLSQP from ``restarts`` random
    starts (a numerical bound: > 0 means such an arm stops short of the hole)."""
    from scipy.optimize import minimize

    rng = np.random.default_rng(seed)
    total = float(_goal_q().sum()) + 2.0 * math.pi * turns
    best = math.inf
    for _ in range(restarts):
        r = minimize(lambda q: float(np.sum((tool_se2(q)[:2] - GOAL_TIP) ** 2)), rng.uniform(Q_LOWER, Q_UPPER),
                     constraints=[{"type": "eq", "fun": lambda q: q.sum() - total}],
                     bounds=list(zip(Q_LOWER, Q_UPPER)), method="SLSQP")
        if r.success and abs(r.x.sum() - total) < 1e-6:
            best = min(best, math.sqrt(max(r.fun, 0.0)))
    return best


def track_plan(q0: np.ndarray, rate: float = SETTINGS["full"]["rate"], settle: float = 4.0, gain: float = 10.0,
               attempts: int = 5) -> Optional[np.ndarray]:
    """``q [rows, 5]`` of a reference that knows the arm: RRT-Connect plans this start's own path (:func:`plan_one`,
    as a demonstration) and the experiment's controller tracks its tool poses (a LogLinearField, ``gain`` 1/s,
    whose target moves along the plan every period, then ``settle`` s at the goal); None if no plan was found.
    Not a field of the tool pose: it shows what the controller does when the tool's path is right."""
    from .. import LogLinearField
    from ..control import simulate

    path = None
    for _ in range(attempts):
        path = plan_one(q0)
        if path is not None:
            break
    if path is None:
        return None
    robot = planar_robot()
    poses = robot.fk(path)
    field = LogLinearField(gain, gain, poses[0])
    out = simulate(robot, field, q0, rate=rate, seconds=len(path) / rate + settle, target=poses[0],
                   target_changes=[(k / rate, poses[k]) for k in range(len(path))],
                   **dict(CONTROLLER, home=_goal_q()))
    return out["q"]


def winding(out: str, n_starts: int = 100, results: Optional[str] = None, restarts: int = 300) -> dict:
    """The winding diagnostic: which evaluation starts are :func:`wrapped`, the :func:`folded_reach_gap` of
    one turn, the :func:`track_plan` reference from every start, and (``results``: a run's results.json) each
    model's reached / succeeded counts on the wrapped and the other starts. Chooses nothing. Writes
    ``out/winding.json`` and ``out/winding.md``."""
    from .common import write_json, write_text

    torch.set_num_threads(1)
    os.makedirs(out, exist_ok=True)
    t0 = time.perf_counter()
    starts, wound = evaluation_starts(n_starts), wrapped_starts(n_starts)
    gap = folded_reach_gap(1, restarts)
    tracked = []
    for q0 in starts:
        q = track_plan(q0)
        tracked.append(None if q is None else evaluate_runs([q])[0])
    planned = [r for r in tracked if r is not None]
    by_model = []
    if results:
        import json

        with open(results) as fh:
            recs = json.load(fh)["records"]
        for m in dict.fromkeys(r["model"] for r in recs):
            for pc in sorted({r["percent"] for r in recs if r["model"] == m}):
                rs = [r for r in recs if r["model"] == m and r["percent"] == pc and r["index"] < n_starts]
                w = [r for r in rs if r["index"] in wound]
                o = [r for r in rs if r["index"] not in wound]
                by_model.append({"model": m, "percent": pc, "wrapped": len(w), "others": len(o),
                                 "wrapped_reached": sum(r["reached"] for r in w),
                                 "wrapped_success": sum(r["success"] for r in w),
                                 "others_reached": sum(r["reached"] for r in o),
                                 "others_success": sum(r["success"] for r in o)})
    lines = [f"# SE(2) peg: the arm's winding ({n_starts} evaluation starts)\n",
             f"Wrapped starts (|sum q - sum q_goal| > pi): {len(wound)} {wound}.",
             f"Closest the tool tip gets to the goal with the joint sum one turn off: {gap:.3f} m "
             f"(SLSQP, {restarts} restarts).",
             f"Tracking each start's own RRT plan with the experiment's controller: {len(planned)} planned, "
             f"{sum(r['reached'] for r in planned)} reached, {sum(r['success'] for r in planned)} succeeded "
             f"(wrapped: {sum(bool(tracked[i] and tracked[i]['success']) for i in wound)} of {len(wound)} succeeded)."]
    if by_model:
        lines += ["", "| model | data | wrapped: reached, succeeded | others: reached, succeeded |", "|---|---|---|---|"]
        lines += [f"| {r['model']} | {r['percent']:g} % | {r['wrapped_reached']}, {r['wrapped_success']} of "
                  f"{r['wrapped']} | {r['others_reached']}, {r['others_success']} of {r['others']} |" for r in by_model]
    lines.append(f"\nWall {time.perf_counter() - t0:.0f} s.")
    text = "\n".join(lines) + "\n"
    result = {"n_starts": int(n_starts), "wrapped": wound, "winding": [float(v) for v in yaw_winding(starts)],
              "folded_reach_gap_m": float(gap), "restarts": int(restarts), "tracked_plan": tracked,
              "by_model": by_model, "results": results}
    write_json(os.path.join(out, "winding.json"), result)
    write_text(os.path.join(out, "winding.md"), text)
    print(text)
    return result


def main(argv: Optional[List[str]] = None) -> int:
    """``python -m liesvf.experiments.se2_peg plan --n N --cache PATH``: the explicit planning step;
    ``... tune --out DIR``: the validation-start choice of the latent dynamics (:func:`tune`);
    ``... folds --out DIR [--box-ls]``: the folded-arm diagnostic (:func:`folds`);
    ``... winding --out DIR [--results PATH]``: the winding diagnostic (:func:`winding`)."""
    import argparse

    p = argparse.ArgumentParser(prog="python -m liesvf.experiments.se2_peg")
    sub = p.add_subparsers(dest="command", required=True)
    pl = sub.add_parser("plan", help="plan the demonstrations with OMPL RRT-Connect and cache them")
    pl.add_argument("--n", type=int, default=1000)
    pl.add_argument("--cache", help="output .npz (default: see default_cache)")
    pl.add_argument("--seed", type=int, default=DEMO_SEED)
    tu = sub.add_parser("tune", help="choose the latent dynamics on the validation starts")
    tu.add_argument("--out", default="out/se2-peg-tune")
    tu.add_argument("--starts", type=int, default=VALIDATION_STARTS)
    tu.add_argument("--workers", type=int)
    fo = sub.add_parser("folds", help="which evaluation starts end folded at the joint limits, per controller")
    fo.add_argument("--out", default="out/se2-peg-folds")
    fo.add_argument("--starts", type=int, default=100)
    fo.add_argument("--box-ls", action="store_true", help="also the bound-constrained least-squares reference (slow)")
    wi = sub.add_parser("winding", help="the starts no field of the SE(2) chart can reach: the arm's winding")
    wi.add_argument("--out", default="out/se2-peg-winding")
    wi.add_argument("--starts", type=int, default=100)
    wi.add_argument("--results", help="a run's results.json: each model's counts on the wrapped / other starts")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(message)s")
    if args.command == "tune":
        tune(args.out, n_starts=args.starts, workers=args.workers)
        return 0
    if args.command == "folds":
        folds(args.out, n_starts=args.starts, box_ls=args.box_ls)
        return 0
    if args.command == "winding":
        winding(args.out, n_starts=args.starts, results=args.results)
        return 0
    path = args.cache or default_cache(args.n)
    planned = plan_demonstrations(args.n, seed=args.seed)
    save_demonstrations(path, planned)
    print(f"planned {args.n} demonstrations in {planned['seconds']:.0f} s ({planned['failures']} planning "
          f"failures replaced) -> {path} ({os.path.getsize(path) / 1e6:.1f} MB)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
