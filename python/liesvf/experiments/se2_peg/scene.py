"""The SE(2) peg scene: the planar arm's kinematics and robot, the wall's collision geometry, the goal."""
from __future__ import annotations

import functools
import math

import numpy as np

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


def _goal_q() -> np.ndarray:
    return _solved_goal().copy()


def goal_pose() -> np.ndarray:
    """The target of the SE(2) fields: the tool pose at GOAL_Q, 3x3."""
    return se2_matrix(tool_se2(_goal_q()))


def planar_robot():
    """The planar arm as a Robot (urdf/planar5_robot.urdf, world -> link_ee)."""
    from ... import Robot
    from ...control.robots import repo_urdf

    return Robot.from_urdf(repo_urdf("planar5_robot.urdf"), "world", "link_ee")


#: GOAL_Q: found by :func:`solve_goal` (from a seed picked for joints well inside their limits); tested. It costs an
#: inverse-kinematics solve, so it is computed on first access (PEP 562): importing the experiment (the CLI, the
#: tests' collection) does no work.
_LAZY = {"GOAL_Q": _goal_q}


def __getattr__(name):
    if name in _LAZY:
        return _LAZY[name]()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
