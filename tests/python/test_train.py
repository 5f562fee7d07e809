"""Training: data from trajectories, the loss falls, resume is exact, checkpoints are atomic and validated."""
import os

import numpy as np
import pytest
import torch

from liesvf import lie
from liesvf.data import Demonstrations, load_pouring, rpy_to_matrix, se3_mean, step_velocity
from liesvf.field.model import StableVectorField
from liesvf.train import fit, load_checkpoint


def so3_trajectories(n=6, length=40, seed=0):
    """Geodesics towards the identity at constant speed: velocity -0.5 * Log(R) (world frame)."""
    rng = np.random.default_rng(seed)
    trajs = []
    for _ in range(n):
        r = lie.SO3.exp(rng.normal(size=3))
        traj = [r]
        for _ in range(length - 1):
            r = lie.SO3.exp(-0.5 * lie.SO3.log(r) * 0.05) @ r
            traj.append(r)
        trajs.append(np.stack(traj))
    return trajs


def test_velocities_from_trajectories_follow_the_public_convention():
    trajs = so3_trajectories()
    demos = Demonstrations.from_trajectories("SO3", trajs, 0.05)
    # R_{t+1} = Exp(w dt) R_t  =>  w = Log(R_{t+1} R_t^T) / dt = -0.5 Log(R_t)
    expected = -0.5 * lie.SO3.log(demos.poses)
    assert np.allclose(demos.velocities, expected, atol=1e-12)
    assert len(demos) == sum(len(t) - 1 for t in trajs)


def test_rpy_convention_matches_z_y_x():
    a, b, c = 0.3, -0.7, 1.1
    rz = lie.SO3.exp(np.array([0, 0, c]))
    ry = lie.SO3.exp(np.array([0, b, 0]))
    rx = lie.SO3.exp(np.array([a, 0, 0]))
    assert np.allclose(rpy_to_matrix(np.array([a, b, c])), rz @ ry @ rx, atol=1e-15)


def test_se3_mean_is_a_fixed_point():
    rng = np.random.default_rng(1)
    center = lie.SE3.exp(rng.normal(size=6))
    poses = center[None] @ lie.SE3.exp(rng.normal(size=(20, 6)) * 0.1)
    m = se3_mean(poses)
    assert np.linalg.norm(lie.SE3.log(lie.SE3.inverse(m)[None] @ poses).mean(0)) < 1e-12


def test_pouring_data_loads():
    demos = load_pouring()
    assert demos.group == "SE3" and demos.num_trajectories == 63
    assert len(demos) == 9270 - 63
    assert np.all(np.isfinite(demos.velocities))


def test_bad_demonstrations_raise():
    with pytest.raises(ValueError):
        Demonstrations("SO3", np.zeros((3, 3, 3)), np.zeros((3, 2)), np.zeros(3))
    with pytest.raises(ValueError):
        Demonstrations("SO3", np.full((1, 3, 3), np.nan), np.zeros((1, 3)), np.zeros(1))
    with pytest.raises(ValueError):
        Demonstrations.from_trajectories("SE3", [np.eye(4)[None]], 0.01)


def small_fit(tmp, **kw):
    torch.manual_seed(0)
    demos = Demonstrations.from_trajectories("SO3", so3_trajectories(), 0.05)
    model = StableVectorField("SO3", hidden=16, layers=2, steps=4, flow="euler")   # (fit, not the flow, under test)
    res = fit(model, demos, steps=150, batch_size=64, lr=2e-2, eval_every=50, checkpoint_dir=tmp, checkpoint_every=10,
              progress=False, **kw)
    return model, res, demos


def test_fit_reduces_the_loss(tmp_path):
    _, res, _ = small_fit(str(tmp_path))
    assert res.val_mse[-1] < 0.1 * res.val_zero_mse
    assert np.mean(res.train_mse[-10:]) < np.mean(res.train_mse[:10])


@pytest.mark.slow
def test_resume_gives_the_same_run(tmp_path):
    full, res_full, _ = small_fit(str(tmp_path / "a"))
    part_dir = str(tmp_path / "b")
    small_fit(part_dir, stop_after=85)
    resumed, res_resumed, _ = small_fit(part_dir, resume=True)
    assert res_resumed.train_mse == res_full.train_mse
    for (k, a), (_, b) in zip(full.state_dict().items(), resumed.state_dict().items()):
        assert torch.equal(a, b), k


def test_corrupt_checkpoint_is_detected(tmp_path):
    small_fit(str(tmp_path), stop_after=10)
    path = os.path.join(tmp_path, "checkpoint.pt")
    data = open(path, "rb").read()
    with open(path, "wb") as f:
        f.write(data[: len(data) // 2])
    with pytest.raises(ValueError):
        load_checkpoint(path)
    assert not [f for f in os.listdir(tmp_path) if ".tmp-" in f]


def test_exported_field_equals_the_trained_model(tmp_path):
    """After a training run, the C++ evaluator of the exported file reproduces the torch model."""
    from liesvf import VectorField

    model, _, demos = small_fit(str(tmp_path))
    path = str(tmp_path / "trained.safetensors")
    model.export(path)
    field = VectorField.load(path)
    x = demos.poses[::7]
    reference = model.double()(torch.tensor(x)).detach().numpy()
    got = field.evaluate(x)
    assert np.abs(got - reference).max() <= 1e-9 * max(1.0, np.abs(reference).max())


def _swept(group, target, angles, rng_axis):
    """Poses at rotation ``angles`` about one axis from ``target`` (SE2/SE3 also translating)."""
    if group == "SO2":
        return target[None] @ lie.SO2.exp(angles)
    if group == "SE2":
        return target[None] @ lie.SE2.exp(np.stack([0.1 * angles, np.full_like(angles, 0.2), angles], -1))
    if group == "SO3":
        return target[None] @ lie.SO3.exp(angles[:, None] * rng_axis)
    if group == "SE3":
        return target[None] @ lie.SE3.exp(np.concatenate([np.repeat(0.1 * angles[:, None], 3, 1),
                                                          angles[:, None] * rng_axis], -1))
    u = np.cross(target, rng_axis)
    u /= np.linalg.norm(u)
    return np.cos(angles)[:, None] * target + np.sin(angles)[:, None] * u       # S2: a great circle


@pytest.mark.parametrize("group", ["SO2", "SO3", "SE2", "SE3", "S2"])
def test_cut_crossings_are_the_trajectories_through_a_rotation_of_pi(group):
    rng = np.random.default_rng(3)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    tangent = {"SO2": rng.normal(), "SO3": rng.normal(size=3), "SE2": rng.normal(size=3), "SE3": rng.normal(size=6)}
    if group == "S2":
        target = rng.normal(size=3)
        target /= np.linalg.norm(target)
    else:
        target = getattr(lie, group).exp(np.asarray(tangent[group]))
    through = np.linspace(np.pi - 0.3, np.pi + 0.3, 25)
    inside = np.linspace(0.2, np.pi - 0.05, 25)
    trajs = [_swept(group, target, a, axis) for a in (through, inside, -inside[::-1], through[::-1])]
    # trajectory 1 ends at pi - 0.05 and trajectory 2 starts at -(pi - 0.05): a jump between trajectories, not within
    demos = Demonstrations.from_trajectories(group, trajs, 0.1)
    assert demos.cut_crossings(target) == [0, 3]
    assert Demonstrations.from_trajectories(group, trajs[1:3], 0.1).cut_crossings(target) == []


def test_fit_warns_about_demonstrations_through_the_cut():
    target = lie.SE2.exp(np.array([0.3, -0.2, 0.5]))
    trajs = [_swept("SE2", target, np.linspace(np.pi - 0.3, np.pi + 0.3, 25), None),
             _swept("SE2", target, np.linspace(1.0, 0.1, 25), None)]
    demos = Demonstrations.from_trajectories("SE2", trajs, 0.1)
    model = StableVectorField("SE2", target=target, bounds=2.0, hidden=8, flow="euler")
    with pytest.warns(UserWarning, match=r"1 of 2 demonstrations cross the cut of the chart"):
        fit(model, demos, steps=1, progress=False, val_trajectories=[])
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fit(model, demos.subset([1]), steps=1, progress=False, val_trajectories=[])
