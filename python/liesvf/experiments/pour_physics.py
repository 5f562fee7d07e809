"""The SE(3) pouring field on the KUKA arm with MuJoCo's physics in the loop, beside the kinematic simulator.

``python -m liesvf.experiments.pour_physics [--field M.safetensors] [--quick] [--out DIR]``

The same exported field, controller (``VelocityController``, DLS + null space + limits, the paper's home
posture) and start sets as ``liesvf experiment se3-pour`` (:func:`se3_pour.starts.start_sets`: close, far, random,
target_change), each run twice: in the kinematic simulator (the commanded joint velocities integrated exactly,
``liesvf.control.simulate``) and in MuJoCo (``liesvf.control.mujoco``: the arm's URDF masses, gravity on, a joint-space
PD with gravity/Coriolis compensation tracking the integrated command). One more scenario, ``moving_target``: the
close starts with a target that moves during the motion, ``set_target`` every control period, translating by
``MOVE_SHIFT`` and turning ``MOVE_TURN`` rad about world z at a constant rate from ``MOVE_START`` to ``MOVE_END`` s;
measured: the lag (the position error to the moving target while it moves) and the final error.

Without ``--field`` the ours field is trained first with se3-pour's settings (``se3_pour.models.train_ours``).
"""
from __future__ import annotations

import argparse
import os
import time
from typing import List, Optional

import numpy as np

from ..demo import SUCCESS_POSITION
from .se3_pour.closed_loop import CONTROLLER
from .se3_pour.experiment import SETTINGS
from .se3_pour.models import train_ours
from .se3_pour.starts import kuka, start_sets

MOVE_START, MOVE_END = 2.0, 6.0
MOVE_SHIFT = np.array([0.0, 0.1, 0.05])    # m, world frame
MOVE_TURN = 0.3                            # rad about world z
SETS = ("close", "far", "random", "target_change", "moving_target")
SIMULATORS = ("kinematic", "mujoco")


def moving_target(target: np.ndarray, rate: float) -> list:
    """``[(t, H)]``: the target at every control period from MOVE_START to MOVE_END (module docstring)."""
    from ..lie import SO3

    out = []
    for t in np.arange(MOVE_START, MOVE_END + 1e-9, 1.0 / rate):
        u = (t - MOVE_START) / (MOVE_END - MOVE_START)
        H = target.copy()
        H[:3, :3] = SO3.exp(np.array([0.0, 0.0, u * MOVE_TURN])) @ target[:3, :3]
        H[:3, 3] += u * MOVE_SHIFT
        out.append((float(t), H))
    return out


def starts(robot, target, n_random: int, rate: float) -> List[dict]:
    out = [s for s in start_sets(robot, target, n_random) if s["set"] in SETS]
    moves = moving_target(target, rate)
    out += [dict(s, set="moving_target", target_changes=moves) for s in out if s["set"] == "close"]
    return out


def run_start(robot, field, start: dict, sim: str, rate: float, seconds: float, urdf: str) -> dict:
    from ..demo import closed_loop

    run = closed_loop(robot, field, start["q0"], rate=rate, seconds=seconds, sim=sim, urdf=urdf,
                      target_changes=start["target_changes"], **CONTROLLER)
    tr = run.trajectory
    rec = {"set": start["set"], "index": start["index"], "sim": sim, "success": bool(run.success),
           "final_position_error": run.final_position_error, "final_rotation_error": run.final_rotation_error,
           "faults": run.faults, "joint_limit_violation": run.joint_limit_violation}
    lim = robot.joint_limits
    at_limit = np.any((tr["q"] <= lim.lower + 1e-3) | (tr["q"] >= lim.upper - 1e-3), axis=1)
    rec["periods_at_limit"] = int(at_limit.sum())
    if sim == "mujoco":
        rec.update(tracking_error_max=float(tr["tracking_error"].max()),
                   periods_saturated=int(tr["torque_saturated"].sum()), periods_in_contact=int(tr["contact"].sum()))
    if start["set"] == "moving_target":
        moving = (tr["t"] >= MOVE_START) & (tr["t"] <= MOVE_END)
        rec.update(lag_position_mean=float(tr["position_error"][moving].mean()),
                   lag_position_max=float(tr["position_error"][moving].max()),
                   lag_rotation_mean=float(tr["rotation_error"][moving].mean()))
    rec["path"] = tr["pose"][::10, :3].tolist() if start["index"] < 3 else None
    rec["errors"] = np.stack([tr["t"], tr["position_error"], tr["rotation_error"]])[:, ::10].tolist() \
        if start["index"] < 3 else None
    return rec


def summarize(records: List[dict]) -> List[dict]:
    rows = []
    for s in SETS:
        for sim in SIMULATORS:
            rs = [r for r in records if r["set"] == s and r["sim"] == sim]
            if not rs:
                continue
            row = {"set": s, "sim": sim, "starts": len(rs), "success": sum(r["success"] for r in rs),
                   "median_final_position_error": float(np.median([r["final_position_error"] for r in rs])),
                   "median_final_rotation_error": float(np.median([r["final_rotation_error"] for r in rs])),
                   "starts_touching_a_limit": sum(r["periods_at_limit"] > 0 for r in rs)}
            if sim == "mujoco":
                row.update(tracking_error_max=max(r["tracking_error_max"] for r in rs),
                           starts_saturating=sum(r["periods_saturated"] > 0 for r in rs),
                           starts_with_self_contact=sum(r["periods_in_contact"] > 0 for r in rs))
            if s == "moving_target":
                row.update(lag_position_mean=float(np.mean([r["lag_position_mean"] for r in rs])),
                           lag_position_max=float(np.max([r["lag_position_max"] for r in rs])),
                           lag_rotation_mean=float(np.mean([r["lag_rotation_mean"] for r in rs])))
            rows.append(row)
    return rows


def markdown(rows: List[dict]) -> str:
    lines = ["| start set | simulator | success | median final error (m, rad) | joint tracking error max (rad) "
             "| starts touching a joint limit | starts with self-contact | moving target: lag mean / max (m), "
             "rotation mean (rad) |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lag = (f"{r['lag_position_mean']:.3f} / {r['lag_position_max']:.3f}, {r['lag_rotation_mean']:.3f}"
               if "lag_position_mean" in r else "")
        lines.append(f"| {r['set']} | {r['sim']} | {r['success']}/{r['starts']} | "
                     f"{r['median_final_position_error']:.1e}, {r['median_final_rotation_error']:.1e} | "
                     f"{r.get('tracking_error_max', float('nan')):.1e} | {r['starts_touching_a_limit']} | "
                     f"{r.get('starts_with_self_contact', '—')} | {lag} |"
                     .replace("| nan |", "| — |"))
    return "\n".join(lines) + "\n"


def plot(records: List[dict], out: str) -> str:
    from ..plots import pyplot

    plt = pyplot()

    fig, axes = plt.subplots(1, 3, figsize=(17, 4.6))
    colors = {"kinematic": "tab:blue", "mujoco": "tab:red"}
    for ax, s, title in ((axes[0], "close", "close starts: position error (m)"),
                         (axes[1], "far", "far starts: position error (m)"),
                         (axes[2], "moving_target", "moving target (2-6 s): position error (m)")):
        for r in records:
            if r["set"] == s and r["errors"] is not None:
                t, e, _ = np.asarray(r["errors"])
                ax.semilogy(t, np.maximum(e, 1e-6), color=colors[r["sim"]], lw=0.9,
                            ls="-" if r["sim"] == "kinematic" else "--",
                            label=r["sim"] if r["index"] == 0 else None)
        ax.axhline(SUCCESS_POSITION, color="k", ls=":", lw=0.8)
        if s == "moving_target":
            ax.axvspan(MOVE_START, MOVE_END, color="0.9")
        ax.set_title(title)
        ax.set_xlabel("t [s]")
        ax.legend(fontsize=8)
    fig.tight_layout()
    path = os.path.join(out, "pour_physics.png")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def run(out: str, field_path: Optional[str] = None, quick: bool = False, seed: int = 0) -> dict:
    from ..extras import require
    from ..field import VectorField
    from .pouring_task import pouring_task
    from ..control.robots import repo_urdf
    from .common import write_json, write_text

    require("sim", "the pouring physics comparison")
    cfg = dict(SETTINGS["quick" if quick else "full"])
    os.makedirs(out, exist_ok=True)
    t0 = time.perf_counter()
    if field_path is None:
        field_path = os.path.join(out, "models", f"ours_seed{seed}.safetensors")
        train_ours("ours", seed, cfg["train_steps"], field_path)
    field = VectorField.load(field_path)
    task = pouring_task()
    robot = kuka()
    urdf = repo_urdf("kuka_lwr4.urdf")
    records = []
    for s in starts(robot, task.target, cfg["n_random"], cfg["rate"]):
        for sim in SIMULATORS:
            records.append(run_start(robot, field.task_field(), s, sim, cfg["rate"], cfg["seconds"], urdf))
    rows = summarize(records)
    wall = time.perf_counter() - t0
    doc = {"experiment": "pour-physics", "quick": quick, "field": field_path, "settings": cfg, "summary": rows,
           "moving_target": {"start": MOVE_START, "end": MOVE_END, "shift": MOVE_SHIFT.tolist(), "turn": MOVE_TURN},
           "wall_seconds": wall, "records": [{k: v for k, v in r.items() if k not in ("path", "errors")}
                                             for r in records]}
    write_json(os.path.join(out, "results.json"), doc)
    figure = plot(records, out)
    table = markdown(rows)
    write_text(os.path.join(out, "results.md"),
               f"# Pouring with MuJoCo in the loop\n\n{table}\nField {field_path}; {cfg['seconds']:g} s at "
               f"{cfg['rate']:g} Hz per start; wall {wall:.0f} s. Plot: {os.path.basename(figure)}\n")
    print(table)
    return doc


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m liesvf.experiments.pour_physics", description=__doc__.split("\n")[0])
    p.add_argument("--field", help="an exported SE3 pouring field (default: train ours first)")
    p.add_argument("--quick", action="store_true")
    p.add_argument("--out", default="out/pour-physics")
    args = p.parse_args(argv)
    run(args.out, args.field, quick=args.quick)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
