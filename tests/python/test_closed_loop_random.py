"""The C++ controller from random configurations: >= 100 independent configurations drawn uniformly inside the KUKA
LWR 4's joint limits, driven by LogLinearField (globally stable in task space) toward the pouring target, with the
pouring experiment's controller settings (null-space pull to the paper's home posture).

The field cannot be what fails, so every failure must be explained by the arm: a joint locked at its limit, a
singular Jacobian, or a local minimum of the arm (the field asks for motion, the joints do not move). The classes
come from liesvf.experiments.se3_pour.failures.classify (the controller's own diagnostics); each is re-checked here
against Pinocchio's Jacobian and the joint limits, and the counts are printed and written to a results file.
"""
import json
import os

import numpy as np
import pinocchio as pin
import pytest

import liesvf
from liesvf.control import simulate
from liesvf.experiments.se3_pour.closed_loop import CONTROLLER
from liesvf.experiments.se3_pour.failures import ARM_CLASSES, classify, diagnose
from liesvf.experiments.se3_pour.starts import kuka, random_configurations
from liesvf.control.robots import KUKA_TIP
from liesvf.experiments.pouring_task import pouring_task

N_STARTS = 120
SECONDS, RATE = 20.0, 200.0


@pytest.fixture(scope="module")
def statistic(repo_dir):
    task = pouring_task()
    robot = kuka()
    field = liesvf.LogLinearField(1.0, 1.0, task.target)
    rng = np.random.default_rng(20240601)
    starts = random_configurations(robot, N_STARTS, rng)
    runs = []
    for q0 in starts:
        tr = simulate(robot, field, q0, rate=RATE, seconds=SECONDS, **CONTROLLER)
        tr["final_target"] = tr["target"][-1]
        diag = diagnose(robot, field, tr, int(0.25 * RATE), **CONTROLLER)
        runs.append((q0, tr, diag, classify(robot, tr, diag)))
    model = pin.buildModelFromUrdf(os.path.join(repo_dir, "urdf", "kuka_lwr4.urdf"))
    return task, robot, model, runs


def test_random_starts_every_failure_is_explained_by_the_arm(statistic, tmp_path):
    task, robot, model, runs = statistic
    data = model.createData()
    fid = model.getFrameId(KUKA_TIP)
    lo, hi = robot.joint_limits.lower, robot.joint_limits.upper
    counts = {}
    problems = []
    for k, (q0, tr, diag, cls) in enumerate(runs):
        counts[cls or "success"] = counts.get(cls or "success", 0) + 1
        if cls is None:
            assert tr["position_error"][-1] < 0.01 and tr["rotation_error"][-1] < 0.05
            continue
        q, cmd = tr["q"][-1], tr["command"][-1]
        pin.framesForwardKinematics(model, data, q)
        J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
        X = data.oMf[fid].homogeneous
        # the field's twist, from its formula (not from the controller)
        H = task.target
        twist = np.r_[-(X[:3, 3] - H[:3, 3]), -H[:3, :3] @ pin.log3(H[:3, :3].T @ X[:3, :3])]
        tool_speed = np.linalg.norm(J @ cmd)
        if cls == "joint_limit":
            # the controller locks a joint within one period's travel at its speed limit of the position limit
            reach = robot.joint_limits.velocity / RATE + 1e-9
            at_limit = (q - lo < reach) | (hi - q < reach)
            ok = at_limit.any() and tool_speed < 0.05 * np.linalg.norm(twist)
        elif cls == "singularity":
            ok = np.linalg.svd(J, compute_uv=False)[-1] < 0.05
        elif cls == "arm_local_minimum":
            ok = np.linalg.norm(twist) > 1e-3 and tool_speed < 0.05 * np.linalg.norm(twist)
        else:
            ok = False
        if not ok:
            problems.append((k, cls, float(tr["position_error"][-1]), float(tr["rotation_error"][-1])))
    rate = counts.get("success", 0) / len(runs)
    summary = {"starts": len(runs), "seconds": SECONDS, "rate_hz": RATE, "success_rate": rate, "counts": counts}
    path = tmp_path / "closed_loop_random.json"
    path.write_text(json.dumps(summary, indent=1))
    print(f"\nclosed loop from {len(runs)} random configurations (LogLinearField, {SECONDS:g} s at {RATE:g} Hz): "
          f"success {rate:.1%}; per class {counts}; written to {path}")
    assert len(runs) >= 100
    assert not problems, f"failures not explained by the arm (start, class, final errors): {problems}; {summary}"
    assert all(c in (None,) + ARM_CLASSES for *_, c in runs), summary
    # A regression guard, not a property: the controller reached the target from most random starts
    # (measured: about two thirds, every failure a joint limit).
    assert rate >= 0.5, summary


def test_failure_classes_match_the_controllers_state(statistic):
    """The classifier's evidence: a joint-limit failure has a joint within one period's travel at its speed limit
    of its position limit (where the controller locks it) that the controller locked; a success ends without a
    fault."""
    task, robot, model, runs = statistic
    lo, hi = robot.joint_limits.lower, robot.joint_limits.upper
    reach = robot.joint_limits.velocity / RATE + 1e-9
    for q0, tr, diag, cls in runs:
        if cls == "joint_limit":
            q = tr["q"][-1]
            assert np.any((q - lo < reach) | (hi - q < reach))
            assert diag["locked"][-1] >= 1
        if cls is None:
            assert tr["fault"][-1] == "none"
