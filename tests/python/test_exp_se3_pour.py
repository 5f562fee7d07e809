"""liesvf experiment se3-pour: its pieces against independent references (data.rpy_to_matrix, finite differences,
Pinocchio, control.simulate), Python fields through the C++ controller (liesvf._core.PythonTaskSpaceField), and the
--quick run end to end.
"""
import gc
import json
import math
import os
import sys

import numpy as np
import pinocchio as pin
import pytest
import torch

import liesvf
from liesvf import _core
from liesvf.control import simulate
from liesvf.data import rpy_to_matrix
from liesvf.experiments.se3_pour import run
from liesvf.experiments.se3_pour.closed_loop import CONTROLLER, lockstep_simulate
from liesvf.experiments.se3_pour.experiment import SETTINGS
from liesvf.experiments.se3_pour.failures import ARM_CLASSES, FAILURE_CLASSES, diagnose
from liesvf.experiments.se3_pour.models import (MODELS, EulerAngleField, euler_coordinates, euler_rate_matrix,
                                                euler_training_data, rpy_from_matrix)
from liesvf.experiments.se3_pour.starts import (FAR_POSITION, FAR_ROTATION, PUSH_TIMES, START_SETS, kuka, moved_target,
                                                start_sets)
from liesvf.experiments.se3_pour.twist import PyTwistField, vector_field_twist_fn
from liesvf.lie import SO3
from liesvf.field.model import StableVectorField
from liesvf.control.robots import KUKA_TIP
from liesvf.experiments.pouring_task import PAPER_INITIAL_CONFIGURATIONS, pouring_task


@pytest.fixture(scope="module")
def task():
    return pouring_task()


@pytest.fixture(scope="module")
def robot():
    return kuka()


@pytest.fixture(scope="module")
def field(task, tmp_path_factory):
    """An exported (untrained, seeded) pouring field: a valid stable field, evaluated in C++."""
    torch.manual_seed(3)
    m = StableVectorField("SE3", target=task.target, bounds=task.bounds, hidden=16)
    with torch.no_grad():
        m.log_kappa.fill_(0.5)
    path = str(tmp_path_factory.mktemp("pour") / "f.safetensors")
    m.export(path)
    return liesvf.VectorField.load(path)


def _starts(task):
    """Two close starts, one pushed, one with a target change (the experiment's events)."""
    H2 = moved_target(task.target)
    return [{"q0": PAPER_INITIAL_CONFIGURATIONS[0], "pushes": [], "target_changes": []},
            {"q0": PAPER_INITIAL_CONFIGURATIONS[3], "pushes": [(0.5, np.linspace(-0.2, 0.2, 7))],
             "target_changes": []},
            {"q0": PAPER_INITIAL_CONFIGURATIONS[5], "pushes": [], "target_changes": [(0.7, H2)]}]


# ---------------------------------------------------------------------------------------------------------------
# the Euler-angle baseline
def test_rpy_round_trip(rng):
    rpy = np.c_[rng.uniform(-math.pi, math.pi, 200), rng.uniform(-1.5, 1.5, 200), rng.uniform(-math.pi, math.pi, 200)]
    back = rpy_from_matrix(torch.as_tensor(rpy_to_matrix(rpy))).numpy()
    assert np.abs(back - rpy).max() < 1e-12


def test_euler_rate_matrix_by_finite_differences(rng):
    h = 1e-6
    for _ in range(50):
        rpy = np.r_[rng.uniform(-3, 3), rng.uniform(-1.5, 1.5), rng.uniform(-3, 3)]
        rate = rng.normal(size=3)
        R = rpy_to_matrix(rpy)
        # R(rpy + h rate) = Exp(h omega) R(rpy): central difference of the world-frame rotation
        omega = (SO3.log(rpy_to_matrix(rpy + h * rate) @ R.T) - SO3.log(rpy_to_matrix(rpy - h * rate) @ R.T)) / (2 * h)
        E = euler_rate_matrix(torch.as_tensor(rpy)).numpy()
        assert np.abs(E @ rate - omega).max() < 1e-7
        assert abs(np.linalg.det(E) - math.cos(rpy[1])) < 1e-12


def test_euler_field_drives_its_own_coordinates(task, rng):
    """Moving the pose along the field's twist changes e = euler_coordinates at the rate the R^6 field gives."""
    torch.manual_seed(0)
    m = EulerAngleField(task.target, task.bounds, hidden=16)
    m.core.double().eval()
    H = torch.as_tensor(task.target)
    h = 1e-6
    with torch.no_grad():
        assert torch.abs(m.velocity(H[None], H)).max() < 1e-12          # the target is an equilibrium
        for _ in range(20):
            xi = np.r_[rng.normal(scale=0.1, size=3), rng.normal(scale=0.5, size=3)]
            X = task.target @ liesvf.SE3.exp(xi)
            v = m.velocity(torch.as_tensor(X)[None], H)[0].numpy()
            Xp, Xm = liesvf.field.move("SE3", X, v, h), liesvf.field.move("SE3", X, v, -h)
            e = lambda Y: euler_coordinates(torch.as_tensor(Y)[None], H)[0].numpy()
            e_dot = m.core.chart_velocity(euler_coordinates(torch.as_tensor(X)[None], H))[0].numpy()
            assert np.abs((e(Xp) - e(Xm)) / (2 * h) - e_dot).max() < 1e-6 * max(1.0, np.abs(e_dot).max())


def test_euler_training_data_matches_the_demo_velocities(task):
    """The rates in Euler coordinates, mapped through E and R_H, are the demos' [p_dot; omega] (to O(dt))."""
    e, rate, index = euler_training_data(task.demos, task.target)
    assert e.shape == rate.shape == (len(task.demos), 6)
    RH = torch.as_tensor(task.target[:3, :3])
    p_dot = (RH @ rate[:, :3].unsqueeze(-1)).squeeze(-1).numpy()
    assert np.abs(p_dot - task.demos.velocities[:, :3]).max() < 1e-9
    rpy = rpy_from_matrix(torch.as_tensor(task.demos.poses[:, :3, :3]))
    omega = (euler_rate_matrix(rpy) @ rate[:, 3:].unsqueeze(-1)).squeeze(-1).numpy()
    ok = np.cos(rpy[:, 1].numpy()) > 0.2          # away from gimbal lock the finite differences agree
    err = np.linalg.norm(omega - task.demos.velocities[:, 3:], axis=1)[ok]
    assert np.median(err) < 0.02 * np.median(np.linalg.norm(task.demos.velocities[ok, 3:], axis=1)) + 1e-6


# ---------------------------------------------------------------------------------------------------------------
# Python-implemented fields in the C++ controller
def test_python_field_through_simulate_matches_the_cpp_field(robot, task, field):
    """The trampoline (GIL taken inside the GIL-free C++ loop) evaluates the same field: identical runs."""
    py_field = PyTwistField(vector_field_twist_fn(field), task.target)
    for s in _starts(task):
        a = simulate(robot, field.task_field(), s["q0"], rate=200.0, seconds=1.5, pushes=s["pushes"],
                     target_changes=s["target_changes"], **CONTROLLER)
        b = simulate(robot, py_field, s["q0"], rate=200.0, seconds=1.5, pushes=s["pushes"],
                     target_changes=s["target_changes"], **CONTROLLER)
        assert np.all(b["fault"] == "none")
        assert np.abs(a["q"] - b["q"]).max() < 1e-12
        assert np.abs(a["command"] - b["command"]).max() < 1e-12


def test_lockstep_simulate_reproduces_simulate(robot, task, field):
    starts = _starts(task)
    batch = lockstep_simulate(robot, vector_field_twist_fn(field), task.target, starts, 200.0, 1.5,
                              diag_rows=5, **CONTROLLER)
    for s, b in zip(starts, batch):
        a = simulate(robot, field.task_field(), s["q0"], rate=200.0, seconds=1.5, pushes=s["pushes"],
                     target_changes=s["target_changes"], **CONTROLLER)
        assert np.abs(a["t"] - b["t"]).max() < 1e-12
        assert np.abs(a["q"] - b["q"]).max() < 1e-12
        assert np.abs(a["command"] - b["command"]).max() < 1e-12
        assert np.abs(a["pose"] - b["pose"]).max() < 1e-9
        assert np.abs(a["position_error"] - b["position_error"]).max() < 1e-12
        assert np.abs(a["rotation_error"] - b["rotation_error"]).max() < 1e-9
        assert list(a["fault"]) == list(b["fault"])
        assert np.abs(a["target"][-1] - b["final_target"]).max() == 0.0
        # the diagnostics recorded in the loop are the controller's at those rows
        d = diagnose(robot, field.task_field(), {**a, "final_target": a["target"][-1]}, 5, **CONTROLLER)
        for key in d:
            assert np.abs(d[key] - b["diag"][key]).max() < 1e-12, key


def test_python_field_failures_fault_the_controller(robot, task, monkeypatch):
    q0 = PAPER_INITIAL_CONFIGURATIONS[0]
    reported = []
    monkeypatch.setattr(sys, "unraisablehook", lambda u: reported.append(u.exc_value))

    class Raises(_core.PythonTaskSpaceField):
        def twist(self, pose, target):
            raise RuntimeError("boom")

    class WrongSize(_core.PythonTaskSpaceField):
        def twist(self, pose, target):
            return np.zeros(5)

    class NotFinite(_core.PythonTaskSpaceField):
        def twist(self, pose, target):
            return np.full(6, np.nan)

    class NoOverride(_core.PythonTaskSpaceField):
        pass

    for cls in (Raises, WrongSize, NotFinite, NoOverride):
        c = liesvf.VelocityController(robot, cls(task.target))
        assert not np.any(c.update(q0, 0.0))
        assert c.fault == liesvf.Fault.field_failed, cls.__name__
    # the Python exception is not lost: it goes to sys.unraisablehook
    assert len(reported) == 1 and isinstance(reported[0], RuntimeError) and str(reported[0]) == "boom"
    with pytest.raises(ValueError):
        _core.PythonTaskSpaceField(np.ones((4, 4)))
    assert np.allclose(_core.PythonTaskSpaceField().default_target, np.eye(4))


def test_python_field_outlives_its_last_python_reference(robot, task):
    """VelocityController keeps the Python object (and so its override) alive."""
    calls = []

    class Field(_core.PythonTaskSpaceField):
        def twist(self, pose, target):
            calls.append(1)
            return np.r_[-(pose[:3, 3] - target[:3, 3]), np.zeros(3)]

    c = liesvf.VelocityController(robot, Field(task.target))
    gc.collect()
    cmd = c.update(PAPER_INITIAL_CONFIGURATIONS[0], 0.0)
    assert c.fault == liesvf.Fault.none and np.linalg.norm(cmd) > 0 and calls
    assert np.allclose(c.target, task.target)


# ---------------------------------------------------------------------------------------------------------------
# start sets
def test_start_sets(robot, task, repo_dir):
    starts = start_sets(robot, task.target, 12)
    by = {name: [s for s in starts if s["set"] == name] for name in START_SETS}
    assert [len(by[n]) for n in START_SETS] == [10, 10, 12, 10, 10]
    lo, hi = robot.joint_limits.lower, robot.joint_limits.upper
    model = pin.buildModelFromUrdf(os.path.join(repo_dir, "urdf", "kuka_lwr4.urdf"))
    data = model.createData()
    fid = model.getFrameId(KUKA_TIP)
    H = task.target
    for s in by["far"]:
        assert np.all(s["q0"] > lo) and np.all(s["q0"] < hi)
        pin.framesForwardKinematics(model, data, s["q0"])
        X = data.oMf[fid].homogeneous
        assert np.linalg.norm(X[:3, 3] - H[:3, 3]) > FAR_POSITION
        assert np.linalg.norm(pin.log3(H[:3, :3].T @ X[:3, :3])) > FAR_ROTATION
    for s in by["random"]:
        assert np.all(s["q0"] >= lo) and np.all(s["q0"] <= hi)
    assert np.array_equal(np.stack([s["q0"] for s in by["close"]]), PAPER_INITIAL_CONFIGURATIONS)
    assert all(len(s["pushes"]) == len(PUSH_TIMES) for s in by["push"])
    assert all(len(s["target_changes"]) == 1 for s in by["target_change"])
    # fixed: the same for every call (model and seed)
    again = start_sets(robot, task.target, 12)
    assert all(np.array_equal(a["q0"], b["q0"]) for a, b in zip(starts, again))


def test_run_rejects_bad_arguments(tmp_path):
    with pytest.raises(ValueError):
        run(str(tmp_path), quick=True, shapes=["Angle"])
    with pytest.raises(ValueError):
        run(str(tmp_path), quick=True, models=["nope"])
    with pytest.raises(ValueError):
        run(str(tmp_path), quick=True, seeds=0)


# ---------------------------------------------------------------------------------------------------------------
# The quick run, in two parts: ours at the quick settings (what the measurements support, docs/results.md), and
# every model through the whole pipeline at a tiny budget (the baselines' quick-run numbers are reported, not
# asserted: their closed loops in Python were 80 % of the quick run's time and tested nothing more than this).
def _check_outputs(out, res, models, n):
    for name in ("results.json", "results.md", "paths.png", "errors.png", "success.png"):
        assert os.path.getsize(os.path.join(out, name)) > 0, name
    with open(os.path.join(out, "results.json")) as f:
        stored = json.load(f)
    assert stored["summary"] == json.loads(json.dumps(res["summary"]))
    summary = {(r["model"], r["set"]): r for r in res["summary"]}
    for model in models:
        for name in START_SETS:
            assert summary[model, name]["runs"] == n[name]
    for r in res["records"]:
        assert (r["failure"] is None) == r["success"], r
        assert r["failure"] is None or r["failure"] in FAILURE_CLASSES
        assert math.isfinite(r["final_position_error"]) and math.isfinite(r["final_rotation_error"])
    # every model's held-out reproduction is measured
    for j in res["jobs"]:
        rep = j["info"]["reproduction"]
        assert all(math.isfinite(v) and v >= 0 for v in rep["model"].values()), j["info"]
    return summary


@pytest.mark.slow
@pytest.mark.experiment
def test_quick_run_of_ours(tmp_path):
    """``liesvf experiment se3-pour --quick --models ours``: what the measurements support (docs/results.md)."""
    out = str(tmp_path / "se3-pour")
    res = run(out, quick=True, models=("ours",))
    n = {"close": 10, "far": 10, "random": SETTINGS["quick"]["n_random"], "push": 10, "target_change": 10}
    summary = _check_outputs(out, res, ("ours",), n)
    table = "\n".join(f"ours {s:14s} {summary['ours', s]['successes']}/{summary['ours', s]['runs']} "
                      f"{summary['ours', s]['failures']}" for s in START_SETS)
    print("\n" + table)
    ours = res["records"]
    # ours reaches the target from all of the paper's starts, also when pushed or when the target moves
    for name in ("close", "push", "target_change"):
        assert summary["ours", name]["successes"] == 10, table
    # the field alone converges from every start (global stability); every closed-loop failure is the arm's
    assert all(r["field_alone_success"] for r in ours), table
    assert all(r["failure"] in (None,) + ARM_CLASSES for r in ours), table
    # the stability audit of the exported field (liesvf check): no random start on SE(3) fails
    (info,) = [j["info"] for j in res["jobs"]]
    assert info["audit_starts"] == SETTINGS["quick"]["audit_starts"]
    assert info["audit_failures"] == 0, info
    assert info["audit_worst_position"] < 1e-3 and info["audit_worst_rotation"] < 1e-3, info
    assert info["audit_dt"] == 1.0 / SETTINGS["quick"]["rate"] and 0 < info["audit_max_speed"] < math.inf
    assert info["conditioning"]["slope_min"] > 0
    # ours' held-out reproduction is also measured against its straight-line prior
    assert set(info["reproduction"]) == {"model", "prior"}


TINY = {"train_steps": 10, "n_random": 2, "seconds": 1.0, "audit_starts": 20}


def test_every_model_runs_through_the_pipeline(tmp_path):
    """All models of ``liesvf experiment se3-pour`` (trained, closed loops from every start set, field alone,
    failure classes, reproduction, audit, files) at a tiny budget: valid records and outputs for each."""
    out = str(tmp_path / "se3-pour-tiny")
    res = run(out, quick=True, settings=TINY)
    assert res["settings"]["seconds"] == TINY["seconds"]
    n = {"close": 10, "far": 10, "random": TINY["n_random"], "push": 10, "target_change": 10}
    _check_outputs(out, res, MODELS, n)
    assert {j["info"]["model"] for j in res["jobs"]} == set(MODELS)
    audited = [j["info"] for j in res["jobs"] if "audit_starts" in j["info"]]
    assert {i["model"] for i in audited} == {"ours", "ours_euler"}
    assert all(i["audit_starts"] == TINY["audit_starts"] for i in audited)
