"""The README's main job and ``liesvf run``: a learned SE(3) field driving the C++ controller on a simulated arm."""
from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

#: Success on the pouring task (the paper's criterion): final pose within 1 cm and 0.05 rad of the target.
SUCCESS_POSITION, SUCCESS_ROTATION = 0.01, 0.05
#: The demo field's learned speed factor s(y) in [1/2, 2] (StableVectorField(speed_factor=...)): chosen among
#: none, [1/2, 2] and [1/3, 3] on the held-out validation demonstrations' reproduction (path error 6.1 / 4.4 /
#: 4.5 cm, docs/results.md "SE(3) pouring"); without it the rollouts follow the demos no better than a straight line.
SPEED_FACTOR = (0.5, 2.0)


@dataclass
class ArmRun:
    q0: np.ndarray
    final_position_error: float
    final_rotation_error: float
    joint_limit_violation: float
    faults: int
    trajectory: dict

    @property
    def success(self) -> bool:
        return self.final_position_error < SUCCESS_POSITION and self.final_rotation_error < SUCCESS_ROTATION

    def __str__(self) -> str:
        text = (f"final error {self.final_position_error:.2e} m, {self.final_rotation_error:.2e} rad, "
                f"{'reached' if self.success else 'NOT reached'}; faults {self.faults}")
        if "tracking_error" in self.trajectory:       # physics in the loop
            tr = self.trajectory
            text += (f"; MuJoCo: joint tracking error max {tr['tracking_error'].max():.2e} rad, "
                     f"periods at a joint limit {int(tr['at_limit'].sum())}, "
                     f"with a saturated torque {int(tr['torque_saturated'].sum())}")
        return text


SIMULATORS = ("kinematic", "mujoco")


def closed_loop(robot, field, q0, *, home=None, rate=1000.0, seconds=15.0, sim="kinematic", urdf=None,
                **kw) -> ArmRun:
    """Run the C++ controller from q0 against the kinematic simulator (C++, ``liesvf.control.simulate``) or
    MuJoCo's dynamics of ``urdf`` (``liesvf.control.mujoco.simulate_mujoco``) and summarise the run."""
    params = dict(kw)
    if home is not None:
        params.setdefault("home", np.asarray(home, dtype=float))
        params.setdefault("nullspace_gain", 0.5)
    if sim == "mujoco":
        from .control.mujoco import simulate_mujoco

        if urdf is None:
            raise ValueError("closed_loop: sim='mujoco' needs the robot's urdf")
        traj = simulate_mujoco(robot, field, np.asarray(q0, dtype=float), urdf=urdf, rate=rate, seconds=seconds,
                               **params)
    elif sim == "kinematic":
        from .control import simulate

        traj = simulate(robot, field, np.asarray(q0, dtype=float), rate=rate, seconds=seconds, **params)
    else:
        raise ValueError(f"unknown simulator {sim!r}; expected one of {', '.join(SIMULATORS)}")
    lim = robot.joint_limits
    q = traj["q"]
    violation = float(max(0.0, np.max(lim.lower - q), np.max(q - lim.upper)))
    return ArmRun(np.asarray(q0, float), float(traj["position_error"][-1]), float(traj["rotation_error"][-1]),
                  violation, int(np.sum(traj["fault"] != "none")), traj)


def run_arm(urdf: str, base: str, tip: str, field_path: str, q0, home=None, rate=1000.0, seconds=10.0,
            plot: Optional[str] = "run.png", sim: str = "kinematic") -> ArmRun:
    """``liesvf run``: load a URDF and an exported SE3 field, run the closed loop (``sim``: kinematic or
    mujoco), plot it."""
    from . import Robot, VectorField

    robot = Robot.from_urdf(urdf, base, tip)
    field = VectorField.load(field_path)
    if field.group != "SE3":
        raise ValueError(f"{field_path}: the controller needs an SE3 field, this one is {field.group}")
    q0 = np.asarray(q0, dtype=float)
    if q0.shape != (robot.dof,):
        raise ValueError(f"--q0 needs {robot.dof} values for this arm, got {q0.size}")
    run = closed_loop(robot, field.task_field(), q0, home=home, rate=rate, seconds=seconds, sim=sim, urdf=urdf)
    if plot:
        plot_runs([run], None, field.target, plot)
    return run


def plot_runs(runs: Sequence[ArmRun], demos, target, path: str, held_out=None) -> None:
    """End-effector paths (with the demonstrations if given) and the errors over time; with ``held_out`` =
    (demonstrations, {name: rollouts}) a third panel overlays held-out demonstrations and the rollouts from
    their first poses."""
    from .plots import pyplot

    plt = pyplot()
    panels = 3 if held_out else 2
    fig = plt.figure(figsize=(6 * panels, 5))
    ax = fig.add_subplot(1, panels, 1, projection="3d")
    if demos is not None:
        for i, traj in enumerate(demos.trajectories):
            ax.plot(*traj[:, :3, 3].T, color="0.75", lw=0.6, label="demonstrations" if i == 0 else None)
    from .lie import SO3
    from .plots import draw_frames

    for i, run in enumerate(runs):
        p = run.trajectory["pose"][:, :3]
        ax.plot(*p.T, lw=1.5, label=f"start {i}" if len(runs) <= 10 else None)
        ax.scatter(*p[0], s=12)
        if i < 3:   # the tool's orientation along the first runs (x red, y green, z blue)
            draw_frames(ax, p, SO3.exp(run.trajectory["pose"][:, 3:]), max(1, len(p) // 6), 0.04)
    ax.scatter(*np.asarray(target)[:3, 3], marker="*", s=200, color="k", label="target")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title("tool position (C++ controller, simulated arm)")
    ax.legend(fontsize=7, loc="upper left")
    ax2 = fig.add_subplot(1, panels, 2)
    for run in runs:
        t = run.trajectory["t"]
        ax2.semilogy(t, np.maximum(run.trajectory["position_error"], 1e-9), color="tab:blue", lw=0.8)
        ax2.semilogy(t, np.maximum(run.trajectory["rotation_error"], 1e-9), color="tab:red", lw=0.8)
    ax2.axhline(SUCCESS_POSITION, color="tab:blue", ls=":", lw=1)
    ax2.axhline(SUCCESS_ROTATION, color="tab:red", ls=":", lw=1)
    ax2.set_xlabel("t [s]")
    ax2.set_title("error to target: position [m] (blue), rotation [rad] (red)")
    if held_out:
        trajs, rollouts = held_out
        ax3 = fig.add_subplot(1, panels, 3, projection="3d")
        styles = {"ours": dict(color="tab:blue", lw=1.4), "prior": dict(color="tab:orange", lw=1.0, ls=":")}
        for i, traj in enumerate(trajs):
            ax3.plot(*traj[:, :3, 3].T, color="k", lw=1.0, ls="--", label="held-out demonstration" if i == 0 else None)
            ax3.scatter(*traj[0, :3, 3], s=10, color="k")
            for name, paths in rollouts.items():
                label = {"ours": "learned field", "prior": "straight-line prior"}.get(name, name)
                ax3.plot(*paths[i][:, :3, 3].T, label=label if i == 0 else None, **styles.get(name, {}))
        ax3.set_title("imitation: rollouts from the held-out demos' starts")
        ax3.set_xlabel("x [m]")
        ax3.set_ylabel("y [m]")
        ax3.set_zlabel("z [m]")
        ax3.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run_demo(out: str = "out/demo", iterations: int = 1500, seconds: float = 15.0, seed: int = 0,
             progress: bool = True) -> int:
    """Train the pouring field -> export -> C++ controller from the paper's 10 starts -> print + plot."""
    import torch

    from . import Robot, VectorField
    from .field.model import StableVectorField
    from .control.robots import KUKA_BASE, KUKA_TIP, repo_urdf
    from .experiments.pouring_task import PAPER_HOME_POSTURE, PAPER_INITIAL_CONFIGURATIONS, pouring_task
    from .measure import reproduce_demonstrations
    from .train import default_validation_trajectories, fit

    os.makedirs(out, exist_ok=True)
    torch.manual_seed(seed)
    task = pouring_task()
    print(f"[1/5] pouring data: {task.demos.num_trajectories} demonstrations, {len(task.demos)} samples; "
          f"target = their mean end pose; workspace box half-widths {np.round(task.bounds, 3).tolist()} m")
    model = StableVectorField("SE3", target=task.target, bounds=task.bounds, speed_factor=SPEED_FACTOR)
    res = fit(model, task.demos, steps=iterations, seed=seed, checkpoint_dir=os.path.join(out, "checkpoints"),
              progress=progress)
    print(f"[2/5] trained in {res.seconds:.1f} s: held-out velocity MSE {res.val_mse[-1]:.4f} "
          f"= {res.final_val_ratio:.2f} x the MSE of standing still")
    path = os.path.join(out, "pouring.safetensors")
    model.export(path)
    field = VectorField.load(path)
    print(f"[3/5] exported {path}; C++ VectorField loaded ({field.group}, {field.flow_type} flow, certificate "
          f"verified)")
    held = default_validation_trajectories(task.demos.num_trajectories)
    trajs = [task.demos.trajectories[i] for i in held]
    errs, rollouts = reproduce_demonstrations("SE3", {"ours": field}, trajs, task.demos.dt,
                                              prior_kappa=field.kappa, target=task.target)
    print(f"[4/5] the {len(trajs)} held-out demonstrations rolled out from their first poses (task space, "
          f"dt = {task.demos.dt:g} s): learned field {errs['ours']}; straight-line prior {errs['prior']} "
          f"(path = mean distance to the nearest rollout point, m)")

    robot = Robot.from_urdf(repo_urdf("kuka_lwr4.urdf"), KUKA_BASE, KUKA_TIP)
    t0 = time.perf_counter()
    runs = [closed_loop(robot, field.task_field(), q0, home=PAPER_HOME_POSTURE, seconds=seconds)
            for q0 in PAPER_INITIAL_CONFIGURATIONS]
    wall = time.perf_counter() - t0
    print(f"[5/5] C++ controller at 1 kHz on the simulated KUKA LWR 4, {seconds:g} s from each of the paper's 10 "
          f"initial configurations ({wall:.1f} s wall):")
    for i, run in enumerate(runs):
        print(f"  start {i}: {run}")
    ok = sum(r.success for r in runs)
    print(f"result: {ok}/{len(runs)} starts reached the target (within {SUCCESS_POSITION * 100:g} cm and "
          f"{SUCCESS_ROTATION} rad)")
    plot = os.path.join(out, "demo.png")
    plot_runs(runs, task.demos, task.target, plot, held_out=(trajs, rollouts))
    summary = {"success": ok, "starts": len(runs), "train_seconds": res.seconds, "val_mse": res.val_mse[-1],
               "val_ratio": res.final_val_ratio, "flow": field.flow_type,
               "held_out_reproduction": {k: vars(v) for k, v in errs.items()},
               "final_position_error": [r.final_position_error for r in runs],
               "final_rotation_error": [r.final_rotation_error for r in runs]}
    with open(os.path.join(out, "summary.json"), "w") as f:
        json.dump(summary, f, indent=2)
    print(f"plot: {plot}; summary: {os.path.join(out, 'summary.json')}")
    return 0
