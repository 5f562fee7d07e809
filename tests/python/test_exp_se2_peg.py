"""liesvf experiment se2-peg: the scene against independent references (Pinocchio FK, shapely geometry), the
planner and the shipped demonstration cache, the SE(2) task-space adapter from Python, the joint-space baseline,
and the --quick run end to end.
"""
import json
import math
import os

import numpy as np
import pinocchio as pin
import pytest
import torch

import liesvf
from liesvf.control import simulate
from liesvf.experiments import se2_peg
from liesvf.experiments.se2_peg import diagnostics, evaluation, models, planning, scene, tuning
from liesvf.field.model import StableVectorField


def test_joint_points_match_pinocchio(repo_dir, rng):
    model = pin.buildModelFromUrdf(os.path.join(repo_dir, "urdf", "planar5_robot.urdf"))
    data = model.createData()
    frames = ["base_link", "ball_1", "ball_2", "ball_3", "ball_4", "link_ee"]
    for q in rng.uniform(scene.Q_LOWER, scene.Q_UPPER, size=(20, 5)):
        pin.framesForwardKinematics(model, data, q)
        ref = np.array([data.oMf[model.getFrameId(f)].translation[:2] for f in frames])
        np.testing.assert_allclose(scene.joint_points(q), ref, atol=1e-12)
        R = data.oMf[model.getFrameId("link_ee")].rotation
        assert scene.tool_se2(q)[2] == pytest.approx(math.atan2(R[1, 0], R[0, 0]), abs=1e-12)
    lim = scene.planar_robot().joint_limits
    np.testing.assert_allclose(lim.lower, scene.Q_LOWER)
    np.testing.assert_allclose(lim.upper, scene.Q_UPPER)
    np.testing.assert_allclose(lim.velocity, scene.JOINT_SPEED_LIMIT)


def test_collision_matches_shapely(rng):
    from shapely.geometry import LineString, box

    boxes = [box(*b) for b in scene.BOXES]
    q = rng.uniform(scene.Q_LOWER, scene.Q_UPPER, size=(600, 5))
    ours = scene.in_collision(q)
    clear = scene.clearance(q)
    valid = scene._scalar_validity()
    P = scene.joint_points(q)
    checked = 0
    for i in range(len(q)):
        assert valid(q[i]) == (not ours[i])
        ref_clear = min(LineString([P[i, k], P[i, k + 1]]).distance(b) - scene.RADII[k]
                        for k in range(5) for b in boxes)
        if ref_clear > 0:   # shapely's distance is exact for disjoint shapes (penetration depth it cannot give)
            assert clear[i] == pytest.approx(ref_clear, abs=1e-12)
        else:
            assert clear[i] <= 1e-12
        checked += ref_clear <= 0
    assert 50 < checked < 550   # both cases are exercised
    # a margin only removes configurations
    assert all(not scene._scalar_validity(0.05)(x) for x in q[ours])


def test_import_solves_nothing(repo_dir):
    # The goal and the insertion path are inverse-kinematics solves: computed on first use, not at import.
    import subprocess
    import sys

    code = ("import liesvf.experiments.se2_peg.__main__; "
            "from liesvf.experiments.se2_peg import diagnostics, evaluation, models, planning, report, scene, tuning; "
            "assert scene._solved_goal.cache_info().currsize == 0; "
            "assert planning._insertion.cache_info().currsize == 0; q = scene.GOAL_Q; q[0] = 99.0; "
            "assert scene.GOAL_Q[0] != 99.0 and scene._solved_goal.cache_info().currsize == 1")
    subprocess.run([sys.executable, "-c", code], check=True, env=dict(os.environ))


def test_goal_is_in_the_hole():
    x, y, yaw = scene.tool_se2(scene.GOAL_Q)
    assert (x, y, yaw) == pytest.approx((scene.GOAL_TIP[0], scene.GOAL_TIP[1], 0.0), abs=1e-12)
    assert scene.clearance(scene.GOAL_Q) > planning.PLAN_MARGIN
    assert np.all(np.abs(scene.GOAL_Q) < scene.Q_UPPER - 0.5)
    # the peg is between the pieces: a sideways shift of the tool by 8 cm touches a piece
    shifted = scene.GOAL_Q.copy()
    shifted[0] += 0.08 / np.linalg.norm(scene.GOAL_TIP)
    assert scene.in_collision(shifted)


def test_time_parametrisation():
    path = np.linspace(np.zeros(5), np.array([2.0, -1.0, 0.5, 0.0, 1.0]), 50)
    tr = planning.time_parametrise(path)
    s = np.linalg.norm(tr - path[0], axis=-1)
    speed = np.diff(s) / planning.DEMO_DT
    assert np.all(np.diff(s) >= 0)
    np.testing.assert_array_equal(tr[-1], path[-1])
    assert speed.max() <= planning.V_MAX * (1 + 1e-9)
    assert speed[5] == pytest.approx(planning.V_MAX)    # cruising
    assert speed[-2] < 0.05                             # slowed down into the goal


def test_shipped_demonstrations_are_collision_free_and_end_in_the_hole():
    data = planning.load_demonstrations(100)
    assert data["path"].endswith(os.path.join("resources", "se2_peg_demos.npz")) and data["cached"] >= 100
    assert os.path.getsize(data["path"]) < 3e6
    for q in data["q"]:
        assert np.all(scene.clearance(q) > planning.PLAN_MARGIN - 1e-6)   # stored as float32
        np.testing.assert_allclose(q[-1], scene.GOAL_Q, atol=1e-6)
        assert np.all(q >= scene.Q_LOWER) and np.all(q <= scene.Q_UPPER)
        step = np.linalg.norm(np.diff(q, axis=0), axis=-1) / data["dt"]
        assert step.max() <= planning.V_MAX * 1.01
    demos = planning.se2_demonstrations(data["q"][:3], data["dt"])
    assert demos.group == "SE2" and demos.num_trajectories == 3
    end = demos.trajectories[0][-1]
    np.testing.assert_allclose(end, scene.goal_pose(), atol=1e-5)


def test_missing_cache_is_never_planned_silently(tmp_path):
    with pytest.raises(FileNotFoundError, match="plan them explicitly"):
        planning.load_demonstrations(5, str(tmp_path / "none.npz"))
    assert not (tmp_path / "none.npz").exists()


def test_planner_finds_a_collision_free_path(rng):
    q0 = planning.random_free_configurations(1, rng, margin=planning.PLAN_MARGIN)[0]
    tr = planning.plan_one(q0)
    assert tr is not None
    np.testing.assert_allclose(tr[0], q0, atol=1e-9)
    np.testing.assert_allclose(tr[-1], scene.GOAL_Q, atol=1e-12)
    assert np.all(scene.clearance(tr) > planning.PLAN_MARGIN)


def test_se2_task_field_is_the_projected_field(tmp_path, rng):
    torch.manual_seed(0)
    m = StableVectorField("SE2", target=scene.goal_pose(), bounds=models.BOUNDS, hidden=8)
    m.export(str(tmp_path / "f.safetensors"))
    f = liesvf.VectorField.load(str(tmp_path / "f.safetensors"))
    tf = f.task_field()
    assert isinstance(tf, liesvf.SE2FieldAdapter)
    H4 = tf.default_target
    np.testing.assert_allclose(liesvf.SE2FieldAdapter.project(H4), scene.goal_pose(), atol=1e-15)
    robot = scene.planar_robot()
    for q in rng.uniform(scene.Q_LOWER, scene.Q_UPPER, size=(10, 5)):
        X = robot.fk(q)
        x3 = scene.se2_matrix(scene.tool_se2(q))
        tw = tf.twist(X)
        v = f(x3)
        np.testing.assert_allclose(tw[[0, 1, 5]], v, rtol=1e-12, atol=1e-12)
        assert np.all(tw[2:5] == 0)
        # the Python baselines' twist function uses the same projection
        np.testing.assert_allclose(evaluation.se2_twist_fn(m.double().eval())(X[None], None)[0], tw, atol=1e-10)
    with pytest.raises(ValueError):
        tf.twist(np.full((4, 4), np.nan))
    # the closed loop through the C++ controller tracks the field (a random stable field reaches its target)
    q0 = scene.GOAL_Q + np.array([0.2, -0.2, 0.2, -0.1, 0.1])
    tr = simulate(robot, tf, q0, rate=100.0, seconds=20.0, home=scene.GOAL_Q, nullspace_gain=0.5)
    assert np.all(tr["fault"] == "none")
    assert tr["position_error"][-1] < 1e-3 and tr["rotation_error"][-1] < 1e-3


@pytest.mark.slow
def test_joint_space_field_is_stable_at_the_goal(rng):
    torch.manual_seed(1)
    m = models.JointSpaceField().eval()
    with torch.no_grad():
        assert torch.all(m(torch.as_tensor(scene.GOAL_Q)[None]).abs() < 1e-12)
    q0 = rng.uniform(scene.Q_LOWER * 0.8, scene.Q_UPPER * 0.8, size=(8, 5))
    Q = evaluation.joint_space_rollout(m, q0, 20.0, 30.0)
    assert np.abs(Q[-1] - scene.GOAL_Q).max() < 1e-3


def test_run_rejects_bad_arguments(tmp_path):
    with pytest.raises(ValueError, match="shapes"):
        se2_peg.run(str(tmp_path), quick=True, shapes=["Angle"])
    with pytest.raises(ValueError, match="unknown model"):
        se2_peg.run(str(tmp_path), quick=True, models=["nope"])
    with pytest.raises(ValueError, match="seeds"):
        se2_peg.run(str(tmp_path), quick=True, seeds=0)


@pytest.mark.slow
@pytest.mark.experiment
def test_quick_run(tmp_path):
    """``liesvf experiment se2-peg --quick``: what the measurements support (see docs/results.md)."""
    out = str(tmp_path / "peg")
    res = se2_peg.run(out, quick=True)
    with open(os.path.join(out, "results.json")) as f:
        saved = json.load(f)
    assert saved["summary"] == res["summary"]
    for name in ("results.md", "success_vs_data.png", "paths.png"):
        assert os.path.getsize(os.path.join(out, name)) > 0
    cfg = evaluation.SETTINGS["quick"]
    assert len(res["records"]) == len(models.MODELS) * len(cfg["percentages"]) * cfg["n_starts"]
    row = {(r["model"], r["percent"]): r for r in res["summary"]}
    top = float(max(cfg["percentages"]))
    ours, mlp, joint = row[("ours", top)], row[("mlp", top)], row[("joint", top)]
    # What the measurements support (docs/results.md): with the latent x axis (the hole's) slower than the others,
    # ours puts the peg into the hole without touching the wall from most starts (the rest: mostly wrapped arms,
    # which fold into their joint limits); the plain MLP reaches (almost) never, the joint-space field hits the wall on the way.
    assert ours["success_rate"] >= QUICK_OURS_MIN_SUCCESS
    assert ours["collision_rate"] <= 0.25
    assert ours["success_rate"] >= max(mlp["success_rate"], joint["success_rate"]) + 0.4
    for r in res["records"]:
        assert r["success"] == (r["reached"] and not r["collision"])
        assert math.isfinite(r["final_position_error"])
    # no field of the SE(2) chart reaches a start whose arm is wound more than half a turn from the goal posture
    wound = diagnostics.wrapped(evaluation.evaluation_starts(cfg["n_starts"]))
    assert saved["wrapped_starts"] == np.flatnonzero(wound).tolist()
    assert saved["wrapped_starts"] and "wound more than half a turn" in open(os.path.join(out, "results.md")).read()
    assert not any(r["reached"] for r in res["records"]
                   if r["model"] in ("ours", "prior") and r["index"] in saved["wrapped_starts"])
    # The stability audit (liesvf check) of every exported field: no random start on SE(2) (uniform yaw, positions
    # uniform in the field's workspace box) fails to reach the goal, whatever the fraction of data it was fit to.
    from liesvf.measure import audit

    for percent in cfg["percentages"]:
        path = os.path.join(out, "models", f"ours_p{percent:g}_seed0.safetensors")
        # at the experiment's own step (the controller's 1 / rate, no sub-steps)
        a = audit(liesvf.VectorField.load(path), starts=300, seconds=20.0, dt=1.0 / cfg["rate"], seed=1)
        assert a.failures == 0 and a.worst_position_error < 1e-3, (percent, a.summary())


QUICK_OURS_MIN_SUCCESS = 0.6   # measured 0.77 (23 of 30 starts)


TINY = {"train_steps": 10, "n_starts": 3, "seconds": 1.0, "percentages": (100,)}


def test_every_model_runs_through_the_pipeline(tmp_path):
    """Every model of ``liesvf experiment se2-peg`` (trained, exported, closed loops, collision checks, files) at a
    tiny budget: valid records and outputs for each (the results themselves: test_quick_run, under --long)."""
    out = str(tmp_path / "peg-tiny")
    res = se2_peg.run(out, quick=True, settings=TINY)
    with open(os.path.join(out, "results.json")) as f:
        saved = json.load(f)
    assert saved["summary"] == res["summary"] and saved["settings"]["train_steps"] == TINY["train_steps"]
    for name in ("results.md", "success_vs_data.png", "paths.png"):
        assert os.path.getsize(os.path.join(out, name)) > 0
    assert len(res["records"]) == len(models.MODELS) * TINY["n_starts"]
    assert {r["model"] for r in res["records"]} == set(models.MODELS)
    for r in res["records"]:
        assert r["success"] == (r["reached"] and not r["collision"])
        assert math.isfinite(r["final_position_error"])
    assert os.path.exists(os.path.join(out, "models", "ours_p100_seed0.safetensors"))
    assert saved["wrapped_starts"] == np.flatnonzero(diagnostics.wrapped(evaluation.evaluation_starts(3))).tolist()


def test_validation_starts_are_disjoint_from_the_evaluation_starts_and_tune_picks_the_best(tmp_path):
    """The hyper-parameter protocol: tune() runs only on the validation starts (their own seed, none of them an
    evaluation start) and picks, per model, the candidate with the highest mean validation success."""
    val, ev = evaluation.validation_starts(50), evaluation.evaluation_starts(100)
    assert np.abs(val[:, None] - ev[None]).max(-1).min() > 1e-3
    assert np.all(scene.clearance(val) > planning.APPROACH_MARGIN)
    candidates = [tuning.LATENT_CANDIDATES[0], tuning.LATENT_CANDIDATES[-1]]
    res = tuning.tune(str(tmp_path), models=("ours", "prior"), candidates=candidates, percentages=(10,), n_starts=4,
                      train_steps=20, seconds=2.0, workers=1, flows=("spline", "euler"))
    saved = json.loads((tmp_path / "tuning.json").read_text())
    assert saved["choice"] == res["choice"] and saved["validation_seed"] == evaluation.VALIDATION_SEED
    for model in ("ours", "prior"):
        rows = [r for r in res["table"] if r["model"] == model]
        assert len(rows) == (4 if model == "ours" else 2) and sum(r["chosen"] for r in rows) == 1
        best = max(rows, key=lambda r: (round(r["mean"], 9), -r["index"]))
        assert best["chosen"]
        assert res["choice"][model] == best["latent"]
    assert "validation starts" in (tmp_path / "tuning.md").read_text()
    with pytest.raises(ValueError, match="split"):
        evaluation.run_job("prior", 0, 10, 100, 2, 1, 1.0, 50.0, str(tmp_path), split="test")


def test_planar_jacobian_matches_central_differences(rng):
    for q in rng.uniform(scene.Q_LOWER, scene.Q_UPPER, size=(10, 5)):
        h, num = 1e-6, np.zeros((3, 5))
        for k in range(5):
            dq = np.zeros(5)
            dq[k] = h
            d = scene.tool_se2(q + dq) - scene.tool_se2(q - dq)
            d[2] = np.angle(np.exp(1j * d[2]))
            num[:, k] = d / (2 * h)
        np.testing.assert_allclose(diagnostics.planar_jacobian(q), num, atol=1e-8)


def test_box_ls_reference_respects_the_limits_and_tracks_the_prior():
    """The diagnostic's bound-constrained solve: never past a joint limit, and from a start the C++ controller
    finishes, it also ends in the hole."""
    prior = models.prior_field(scene.goal_pose())
    q0 = evaluation.evaluation_starts(1)[0]
    q = diagnostics.box_ls_rollout(prior.double().eval(), q0, rate=50.0, seconds=12.0)
    assert np.all(q >= scene.Q_LOWER - 1e-12) and np.all(q <= scene.Q_UPPER + 1e-12)
    assert evaluation.evaluate_runs([q])[0]["reached"]


def test_folds_diagnostic(tmp_path):
    res = diagnostics.folds(str(tmp_path), n_starts=3, train_steps=5, seconds=2.0)
    pairs = {(r["field"], r["controller"]) for r in res["rows"]}
    assert pairs >= {("prior", "DLS + locking"), ("ours", "DLS + locking"),
                     ("ours", "DLS + locking, limit gain 5, zone 0.3")}
    assert len(res["rows"]) == 2 * len(diagnostics.FOLD_VARIANTS)
    for r in res["rows"]:
        assert len(r["unreached"]) == len(r["unreached_joints_at_limit"]) and 0 <= r["success"] <= r["reached"] <= 1
        assert set(res["never_reached"]) <= set(r["unreached"])
    assert json.loads((tmp_path / "folds.json").read_text())["never_reached"] == res["never_reached"]


def test_yaw_winding_is_the_joint_sum_relative_to_the_goal(rng):
    g = scene._goal_q()
    assert diagnostics.yaw_winding(g) == 0.0 and not diagnostics.wrapped(g)
    q = rng.uniform(scene.Q_LOWER, scene.Q_UPPER, size=(50, 5))
    w = diagnostics.yaw_winding(q)
    assert w.shape == (50,)
    # the winding is the tool's yaw relative to the goal, up to whole turns
    rel = np.array([scene.tool_se2(x)[2] for x in q]) - scene.tool_se2(g)[2]
    np.testing.assert_allclose(np.angle(np.exp(1j * (w - rel))), 0.0, atol=1e-12)
    np.testing.assert_array_equal(diagnostics.wrapped(q), np.abs(w) > np.pi)


def test_a_field_of_the_chart_leaves_a_wrapped_arm_one_turn_off(tmp_path):
    """From a wrapped start the prior and a (briefly trained) ours turn the tool by less than pi: the arm ends a
    whole turn from the goal posture, short of the hole; the per-start RRT plan tracked by the same controller
    unwinds it and succeeds."""
    starts = evaluation.evaluation_starts(3)
    assert diagnostics.wrapped(starts[2]) and not diagnostics.wrapped(starts[0])
    prior = models.prior_field(scene.goal_pose())
    torch.manual_seed(0)
    ours = models.ours_field(scene.goal_pose())
    data = planning.load_demonstrations(100)
    from liesvf.train import fit

    fit(ours, planning.se2_demonstrations(data["q"][:10], data["dt"]), steps=20, seed=0, progress=False,
        val_trajectories=[])
    for name, m in (("prior", prior), ("ours", ours)):
        m.export(str(tmp_path / f"{name}.safetensors"))
        field = liesvf.VectorField.load(str(tmp_path / f"{name}.safetensors"))
        q = simulate(scene.planar_robot(), field.task_field(), starts[2], rate=50.0, seconds=12.0,
                     **dict(evaluation.CONTROLLER, home=scene._goal_q()))["q"]
        rel = np.angle(np.exp(1j * diagnostics.yaw_winding(q)))
        assert np.all(np.abs(np.diff(rel)) < 1.0)                  # never crosses the cut at +-pi
        assert abs(abs(diagnostics.yaw_winding(q[-1])) - 2 * np.pi) < 0.5
        assert not evaluation.evaluate_runs([q])[0]["reached"]
    q = diagnostics.track_plan(starts[2])
    assert q is not None and evaluation.evaluate_runs([q])[0]["success"] and abs(diagnostics.yaw_winding(q[-1])) < 0.1


def test_folded_reach_gap_is_a_real_bound():
    assert diagnostics.folded_reach_gap(0, restarts=10) < 1e-3      # the optimiser finds the goal itself at zero turns
    assert diagnostics.folded_reach_gap(1, restarts=30) > 0.6 and diagnostics.folded_reach_gap(-1, restarts=30) > 0.6


def test_winding_diagnostic(tmp_path):
    recs = [{"model": m, "percent": 10.0, "index": i, "reached": i != 2, "success": i == 0} for m in ("ours", "prior")
            for i in range(3)]
    (tmp_path / "results.json").write_text(json.dumps({"records": recs}))
    res = diagnostics.winding(str(tmp_path / "w"), n_starts=3, results=str(tmp_path / "results.json"), restarts=5)
    assert res["wrapped"] == [1, 2] and len(res["tracked_plan"]) == 3 and res["folded_reach_gap_m"] > 0.6
    row = [r for r in res["by_model"] if r["model"] == "ours"][0]
    assert (row["wrapped"], row["wrapped_reached"], row["others_reached"], row["others_success"]) == (2, 1, 1, 1)
    assert json.loads((tmp_path / "w" / "winding.json").read_text())["wrapped"] == [1, 2]
