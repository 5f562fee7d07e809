"""One job of the grid: train one model with one seed, then run it from every start (closed loop and field alone)."""
from __future__ import annotations

import os
import time

import numpy as np
import torch

from ...demo import SUCCESS_POSITION, SUCCESS_ROTATION
from ..pouring_task import pouring_task
from .audit import held_out_reproduction, stability_audit
from .closed_loop import CONTROLLER, lockstep_simulate, task_space_rollout
from .failures import classify, diagnose
from .models import MODELS, OURS, EulerAngleField, PoseMLP, fit_euler, fit_mlp, train_ours
from .starts import kuka, start_sets
from .twist import chart_model_velocity, torch_twist_fn, vector_field_twist_fn


def run_job(model: str, seed: int, train_steps: int, n_random: int, seconds: float, rate: float, out: str,
            rollout_rate: float = 50.0, plot_every: int = 10, audit_starts: int = 0) -> dict:
    """Train ``model`` with ``seed``, run all start sets, return per-start records (+ paths for the plots)."""
    from ...field import VectorField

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
            info.update(stability_audit(field, audit_starts, rate, seed))
        fn = vector_field_twist_fn(field)
        info.update(reproduction=held_out_reproduction(field, task, kappa=field.kappa))
        from ...control import simulate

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
            from ...baselines import VanillaINNField
            from ...train import fit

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


def _detour(err: np.ndarray, t: np.ndarray, start: dict) -> float:
    events = [e[0] for e in start["pushes"]] + [e[0] for e in start["target_changes"]]
    end = np.searchsorted(t, min(events)) if events else len(t)
    return float(max(0.0, np.max(err[:max(end, 1)]) - err[0]))


def _downsample(traj: dict, every: int) -> dict:
    return {"t": traj["t"][::every], "pose": traj["pose"][::every],
            "position_error": traj["position_error"][::every], "rotation_error": traj["rotation_error"][::every]}
