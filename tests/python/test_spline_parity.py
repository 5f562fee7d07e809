"""Spline-flow fields: the torch model and its exported file evaluated in C++ agree to 1e-12 (float64) for every
group: velocities, latents, potentials, flow Jacobians, the exact inverse, the certificate; with latent options
and a moved goal; stable from random starts when integrated in C++."""
import math

import numpy as np
import pytest
import torch

import liesvf
from liesvf.measure import distance_to_target, random_poses
from liesvf.groups import GROUPS, TANGENT_DIM
from liesvf.field.model import StableVectorField
from test_field_parity import random_pose

RTOL = 1e-12
BOUNDS = {"SE2": [0.6, 1.1], "SE3": [0.4, 0.5, 0.7]}


def make_spline(group, seed, scale=1.5, **kw):
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    m = StableVectorField(group, target=random_pose(group, rng, 0.3), bounds=BOUNDS.get(group), hidden=16,
                          flow="spline", spline_bins=8, spline_log_slope=0.8, spline_lipschitz=3.0, **kw).double()
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for p in m.spline.parameters():
            p.copy_(torch.randn(p.shape, generator=g) * scale)
        m.log_kappa.fill_(0.4)
    return m.eval(), rng


def close(a, b, what, rtol=RTOL):
    scale = max(1.0, float(np.abs(b).max()))
    err = float(np.abs(np.asarray(a) - np.asarray(b)).max()) / scale
    assert err <= rtol, f"{what}: max relative error {err:.3e}"


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    d = tmp_path_factory.mktemp("spline-parity")
    out = {}
    for i, g in enumerate(GROUPS):
        model, rng = make_spline(g, 200 + i)
        model.export(d / f"{g}.safetensors")
        out[g] = (model, liesvf.VectorField.load(d / f"{g}.safetensors"), rng)
    return out


@pytest.mark.parametrize("group", GROUPS)
def test_parity(exported, group):
    model, field, rng = exported[group]
    spread = 1.4 * max(BOUNDS.get(group, [1.0]))
    X = np.stack([random_pose(group, rng, spread) for _ in range(64)])
    X[0] = field.target
    Xt = torch.tensor(X)
    with torch.no_grad():
        v_t = model(Xt).numpy()
        y_t = model.latent(Xt).numpy()
        p_t = model.potential(Xt).numpy()
        _, j_t = model.flow(model.chart(Xt) / model.chart_scale)
    close(field.evaluate(X), v_t, "velocity")
    close(field.latent(X), y_t, "latent")
    close(field.potential(X), p_t, "potential")
    close(field.flow_jacobian(X), j_t.numpy(), "flow_jacobian")
    assert float(np.abs(v_t).max()) > 0.1
    assert field.flow_type == "spline" and field.flow_layers == model.spline.layers
    assert field.spline_bins == model.spline.bins
    cert = model.spline.certificate()
    for k, v in field.conditioning.items():
        assert v == pytest.approx(cert[k], rel=1e-12), k
    assert float(np.abs(field.latent(field.target)).max()) <= 1e-12


@pytest.mark.parametrize("group", GROUPS)
def test_exact_inverse_in_cpp(exported, group):
    model, field, rng = exported[group]
    d = TANGENT_DIM[group]
    u = rng.uniform(-0.7, 0.7, size=(32, d)) / math.sqrt(d)
    with torch.no_grad():
        f = model.flow(torch.tensor(u), False)[0].numpy()
    for ui, fi in zip(u, f):
        np.testing.assert_allclose(field.flow(ui), fi, rtol=0, atol=1e-12)
        np.testing.assert_allclose(field.inverse_flow(fi), ui, rtol=0, atol=1e-12)


@pytest.mark.parametrize("group", GROUPS)
def test_parity_with_latent_options_and_a_moved_goal(group, tmp_path):
    d = TANGENT_DIM[group]
    npos = {"SE2": 2, "SE3": 3}.get(group, 0)
    rates = [1.0 + 0.5 * i for i in range(npos)] + [2.0] * (d - npos)   # equal on a ball's axes
    model, rng = make_spline(group, 7, latent_rates=rates, latent_speed=0.4)
    model.export(tmp_path / "m.safetensors")
    field = liesvf.VectorField.load(tmp_path / "m.safetensors")
    X = np.stack([random_pose(group, rng, 1.0) for _ in range(32)])
    with torch.no_grad():
        close(field.evaluate(X), model(torch.tensor(X)).numpy(), "velocity with latent options")
    goal = random_pose(group, rng, 0.3)
    moved = StableVectorField(group, target=goal, **{k: v for k, v in model.config().items()
                                                     if k not in ("group", "target")}).double()
    moved.load_state_dict(model.state_dict())
    moved.eval()
    with torch.no_grad():
        close(field.evaluate(X, target=goal), moved(torch.tensor(X)).numpy(), "velocity toward a moved goal")


@pytest.mark.parametrize("group", GROUPS)
def test_stable_from_random_starts_in_cpp(exported, group):
    """1000 random starts on the whole group reach the target; the potential decreases along every path."""
    model, field, _ = exported[group]
    target = np.asarray(field.target)
    x = random_poses(group, 1000, target, BOUNDS.get(group, ()), seed=11)
    x = x[distance_to_target(group, x, target)[1] < math.pi - 1e-3]
    r = field.rollout(x, 0.02, 1000, keep_every=50)        # its C++ rollout (tests/python/test_rollout.py)
    potentials = [field.potential(p) for p in r["path"]]
    for prev, cur in zip(potentials, potentials[1:]):
        assert np.all((cur < prev) | (prev < 1e-20))
    pos, rot = distance_to_target(group, r["final"], target)
    assert float(pos.max()) < 1e-3 and float(rot.max()) < 1e-3
