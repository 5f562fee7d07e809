"""Torch model (liesvf.field.model.StableVectorField, float64) <-> exported file evaluated in C++ (liesvf.VectorField):
the same velocities, latents, potentials, charts and flow Jacobians to 1e-9 relative, for every group, inside and
outside the domain, with the stored goal and with a moved one."""
import numpy as np
import pytest
import torch

import liesvf
from liesvf.groups import TANGENT_DIM
from liesvf.field.model import StableVectorField

GROUPS = ["SO2", "SO3", "SE2", "SE3", "S2"]
RTOL = 1e-12


def rot3(rng):
    q = rng.normal(size=4)
    w, x, y, z = q / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def rot2(t):
    return np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])


def random_pose(group, rng, spread):
    if group == "SO2":
        return rot2(rng.uniform(-np.pi, np.pi))
    if group == "SO3":
        return rot3(rng)
    if group == "SE2":
        H = np.eye(3)
        H[:2, :2] = rot2(rng.uniform(-np.pi, np.pi))
        H[:2, 2] = rng.uniform(-spread, spread, 2)
        return H
    if group == "SE3":
        H = np.eye(4)
        H[:3, :3] = rot3(rng)
        H[:3, 3] = rng.uniform(-spread, spread, 3)
        return H
    x = rng.normal(size=3)
    return x / np.linalg.norm(x)


CONFIGS = {   # Euler-flow fields (the spline flow's parity: test_spline_parity.py)
    "SO2": dict(hidden=16, layers=2, steps=5, flow="euler"),
    "SO3": dict(hidden=24, layers=3, steps=8, flow="euler"),
    "SE2": dict(hidden=16, layers=1, steps=4, bounds=[0.6, 1.1], flow="euler"),
    "SE3": dict(hidden=32, layers=2, steps=10, bounds=[0.4, 0.5, 0.7], flow="euler"),
    "S2": dict(hidden=16, layers=2, steps=6, flow="euler"),
}


def make_model(group, seed):
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    target = random_pose(group, rng, 0.3)
    model = StableVectorField(group, target=target, **CONFIGS[group]).double()
    with torch.no_grad():  # far from the (near-identity) initialisation, so the flow is strongly nonlinear
        for layer in model.psi:
            layer.weight.normal_()
            layer.bias.normal_(0.0, 0.8)
        model.gamma_logit.fill_(2.0)  # gamma ~ 0.79
        model.log_kappa.fill_(0.4)
    model.eval()
    return model, rng


def close(a, b, what):
    scale = max(1.0, float(np.abs(b).max()))
    err = float(np.abs(np.asarray(a) - np.asarray(b)).max()) / scale
    assert err <= RTOL, f"{what}: max relative error {err:.3e}"
    return err


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    d = tmp_path_factory.mktemp("parity")
    out = {}
    for i, g in enumerate(GROUPS):
        model, rng = make_model(g, 100 + i)
        path = d / f"{g}.safetensors"
        model.export(path)
        out[g] = (model, liesvf.VectorField.load(path), rng)
    return out


@pytest.mark.parametrize("group", GROUPS)
def test_parity(exported, group):
    model, field, rng = exported[group]
    spread = 1.4 * max(CONFIGS[group].get("bounds", [1.0]))  # some positions outside the box
    X = np.stack([random_pose(group, rng, spread) for _ in range(64)])
    X[0] = field.target  # the goal itself
    Xt = torch.tensor(X)
    with torch.no_grad():
        v_t = model(Xt).numpy()
        y_t = model.latent(Xt).numpy()
        p_t = model.potential(Xt).numpy()
        z_t = model.chart(Xt).numpy()
        _, j_t = model.flow(model.chart(Xt) / model.chart_scale)
    close(field.evaluate(X), v_t, "velocity")
    close(field.latent(X), y_t, "latent")
    close(field.potential(X), p_t, "potential")
    close(field.chart(X), z_t, "chart")
    close(field.flow_jacobian(X), j_t.numpy(), "flow_jacobian")
    assert float(np.abs(v_t).max()) > 0.1  # a non-trivial field
    # exported metadata and scalars
    assert field.group == group and field.steps == model.steps
    assert field.kappa == pytest.approx(float(model.kappa.detach()), rel=1e-15)
    assert np.isinf(field.latent_speed) and np.all(field.latent_rates == field.kappa)   # the paper's y_dot = -kappa y
    assert field.gamma == pytest.approx(float(model.gamma.detach()), rel=1e-12)
    np.testing.assert_array_equal(field.target, model.target.numpy())


@pytest.mark.parametrize("group", GROUPS)
def test_parity_of_the_latent_dynamics_options(group, tmp_path):
    """Per-axis latent rates ([d] kappa in the file) and the latent speed limit evaluate alike in torch and C++."""
    torch.manual_seed(3)
    rng = np.random.default_rng(3)
    d = TANGENT_DIM[group]
    rates = list(rng.uniform(1.0, 4.0, d))
    model = StableVectorField(group, target=random_pose(group, rng, 0.3), latent_rates=rates, latent_speed=0.4,
                              **CONFIGS[group]).double()
    with torch.no_grad():
        for layer in model.psi:
            layer.weight.normal_()
            layer.bias.normal_(0.0, 0.8)
        model.log_kappa.fill_(0.4)
    model.eval()
    model.export(tmp_path / "m.safetensors")
    field = liesvf.VectorField.load(tmp_path / "m.safetensors")
    X = np.stack([random_pose(group, rng, 1.0) for _ in range(32)])
    with torch.no_grad():
        v_t = model(torch.tensor(X)).numpy()
    close(field.evaluate(X), v_t, "velocity")
    np.testing.assert_allclose(field.latent_rates, model.latent_rates.detach().numpy(), rtol=1e-15)
    assert field.kappa == pytest.approx(float(model.latent_rates.min().detach()), rel=1e-15)
    assert field.latent_speed == pytest.approx(float(model.latent_speed.detach()), rel=1e-15)


@pytest.mark.parametrize("group", GROUPS)
def test_parity_with_a_moved_goal(exported, group):
    model, field, rng = exported[group]
    goal = random_pose(group, rng, 0.3)
    X = np.stack([random_pose(group, rng, 0.8) for _ in range(16)])
    moved = StableVectorField(group, target=goal, **CONFIGS[group]).double()
    moved.load_state_dict(model.state_dict())
    moved.eval()
    with torch.no_grad():
        v_t = moved(torch.tensor(X)).numpy()
    close(field.evaluate(X, target=goal), v_t, "velocity toward a moved goal")


def test_parity_of_a_float32_model(tmp_path):
    """Training runs in float32; the export holds float64 effective weights, and C++ matches the float64 twin."""
    model, rng = make_model("SE3", 7)
    model = model.float()
    path = tmp_path / "f32.safetensors"
    model.export(path)
    field = liesvf.VectorField.load(path)
    twin = StableVectorField("SE3", target=model._target, **CONFIGS["SE3"]).double()
    twin.load_state_dict({k: v.double() for k, v in model.state_dict().items()})
    twin.eval()
    X = np.stack([random_pose("SE3", rng, 0.5) for _ in range(16)])
    with torch.no_grad():
        close(field.evaluate(X), twin(torch.tensor(X)).numpy(), "velocity (float32-trained model)")
