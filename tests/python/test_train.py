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
