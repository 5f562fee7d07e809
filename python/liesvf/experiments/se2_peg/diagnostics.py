"""The SE(2) peg diagnostics (they choose nothing): the folded arms (:func:`folds`), the winding (:func:`winding`)."""
from __future__ import annotations

import math
import os
import time
from typing import List, Optional

import numpy as np
import torch
from torch import nn

from .evaluation import CONTROLLER, SETTINGS, evaluate_runs, evaluation_starts
from .models import ours_field, prior_field
from .planning import load_demonstrations, plan_one, se2_demonstrations
from .scene import (GOAL_TIP, JOINT_SPEED_LIMIT, Q_LOWER, Q_UPPER, _goal_q, goal_pose, joint_points, planar_robot,
                    se2_matrix, tool_se2)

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
    from ...control import simulate
    from ...field import VectorField
    from ...train import fit
    from ..common import write_json, write_text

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
    from ... import LogLinearField
    from ...control import simulate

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
    from ..common import write_json, write_text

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
