"""The guarantees of StableVectorField with the Euler flow, each tested on every group (docs/conventions.md,
issue 3); the spline flow's are in test_spline.py."""
import math

import numpy as np
import pytest
import torch

from liesvf import lie
from liesvf.measure import distance_to_target, integrate_step, random_poses
from liesvf.groups import GAMMA_MAX, GROUPS, LIPSCHITZ_ALPHA
from liesvf.field.model import StableVectorField

torch.set_default_dtype(torch.float64)


def random_target(group, rng):
    if group == "S2":
        v = rng.normal(size=3)
        return v / np.linalg.norm(v)
    return random_poses(group, 1, None if group in ("SO2", "SO3") else np.eye(3 if group == "SE2" else 4),
                        (0.3,) * (2 if group == "SE2" else 3), seed=int(rng.integers(1 << 30)))[0]


def perturbed_model(group, seed, scale=30.0, hidden=16, layers=2, steps=6, gamma_logit=8.0, **latent):
    """A model whose raw parameters are far from any trained state: the guarantees must still hold."""
    rng = np.random.default_rng(seed)
    bounds = (0.4, 0.3, 0.5)[: (2 if group == "SE2" else 3)] if group in ("SE2", "SE3") else None
    m = StableVectorField(group, target=random_target(group, rng), bounds=bounds, hidden=hidden, layers=layers,
                          steps=steps, flow="euler", **latent).double()
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for p in m.parameters():
            p.copy_(torch.randn(p.shape, generator=g) * scale)
        m.gamma_logit.fill_(gamma_logit)
        m.log_kappa.fill_(0.3)
        if "latent_speed" in latent:
            m.log_latent_speed.fill_(-0.5)
    return m.eval()


def latent_variant(group, name):
    """The latent dynamics under test: the paper's (-kappa y), per-axis rates, rates + speed limit."""
    d = {"SO2": 1, "SO3": 3, "SE2": 3, "SE3": 6, "S2": 2}[group]
    rates = list(np.linspace(3.0, 1.0, d)) if d > 1 else [1.0]
    return {"paper": {}, "rates": {"latent_rates": rates},
            "rates+speed": {"latent_rates": rates, "latent_speed": 0.5}}[name]


def random_u(model, n, rng, inside=True):
    """Normalised coordinates: uniform in the box x ball (or a bit beyond it if not ``inside``)."""
    d, npos = model.dim, model.npos
    reach = 1.0 if inside else 1.3
    up = rng.uniform(-reach, reach, size=(n, npos))
    ur = rng.normal(size=(n, d - npos))
    ur *= (rng.uniform(0, 1, size=(n, 1)) ** (1 / max(1, d - npos)) * reach / np.linalg.norm(ur, axis=1, keepdims=True))
    return torch.tensor(np.concatenate([up, ur], axis=1))


def in_domain(model, u):
    up, ur = u[:, : model.npos], u[:, model.npos:]
    ok = (ur * ur).sum(-1) < 1
    if model.npos:
        ok &= (up.abs() < 1).all(-1)
    return ok


@pytest.mark.parametrize("group", GROUPS)
def test_lipschitz_constant_of_alpha_holds(group, rng):
    """sup (alpha + |u| |grad alpha|) <= L_alpha, the constant the certificate relies on."""
    m = StableVectorField(group, flow="euler").double()
    u = random_u(m, 20000, rng)
    a, g = m.alpha(u)
    bound = a + u.norm(dim=-1) * g.norm(dim=-1)
    assert float(bound.max()) <= LIPSCHITZ_ALPHA[group] + 1e-12
    # alpha's gradient against finite differences
    eps = 1e-6
    for i in range(m.dim):
        e = torch.zeros(m.dim)
        e[i] = eps
        fd = (m.alpha(u[:200] + e)[0] - m.alpha(u[:200] - e)[0]) / (2 * eps)
        assert torch.allclose(fd, g[:200, i], atol=1e-6)


@pytest.mark.parametrize("group", GROUPS)
def test_bounded_flow_stays_in_domain_and_is_identity_outside(group, rng):
    m = perturbed_model(group, 1)
    u = random_u(m, 4000, rng)
    fu, _ = m.flow(u, with_jacobian=False)
    assert bool(in_domain(m, fu).all())
    # near the boundary too
    u_edge = u / (1 + 1e-9) if m.npos == 0 else u
    fu_edge, _ = m.flow(u_edge, with_jacobian=False)
    assert bool(in_domain(m, fu_edge).all())
    out = random_u(m, 4000, rng, inside=False)
    out = out[~in_domain(m, out)]
    fo, jo = m.flow(out)
    assert torch.equal(fo, out)
    assert torch.allclose(jo, torch.eye(m.dim).expand_as(jo))


@pytest.mark.parametrize("group", GROUPS)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_every_euler_step_is_certified_invertible(group, seed, rng):
    m = perturbed_model(group, seed, scale=100.0)
    u = random_u(m, 2000, rng)
    weights = m._weights()
    offset = m._mlp(torch.zeros(1, m.dim), weights)[0]
    s = m.psi_scale()
    gamma = m.gamma.item()
    assert gamma < GAMMA_MAX
    _, grad_h = m._h_and_grad(u, weights, offset, s)
    sv = torch.linalg.svdvals(torch.eye(m.dim) + m.dt * grad_h)
    assert float(sv.min()) >= 1 - gamma - 1e-12
    assert float(sv.max()) <= 1 + gamma + 1e-12
    # spectral norms really are 1 after normalisation
    for w, _ in weights:
        assert abs(float(torch.linalg.matrix_norm(w, 2)) - 1.0) < 1e-12
    # the fixed-point inverse recovers u
    fu, _ = m.flow(u, with_jacobian=False)
    back = m.inverse_flow(fu)
    assert float((back - u).abs().max()) < 1e-10


def assert_flow_jacobian_matches_central_differences(m, u, eps=1e-6):
    """J_F from ``m.flow`` against central differences of F, column by column (used for every flow)."""
    _, jac = m.flow(u)
    for i in range(m.dim):
        e = torch.zeros(m.dim)
        e[i] = eps
        fd = (m.flow(u + e, False)[0] - m.flow(u - e, False)[0]) / (2 * eps)
        assert torch.allclose(fd, jac[:, :, i], atol=1e-7, rtol=1e-6)


@pytest.mark.parametrize("group", GROUPS)
def test_flow_jacobian_matches_finite_differences(group, rng):
    m = perturbed_model(group, 3, scale=3.0)
    assert_flow_jacobian_matches_central_differences(m, random_u(m, 50, rng) * 0.9)


@pytest.mark.parametrize("group", GROUPS)
def test_target_is_exactly_an_equilibrium(group):
    m = perturbed_model(group, 4)
    x = m.target[None]
    assert float(m.latent(x).abs().max()) <= 1e-12
    assert float(m(x).abs().max()) <= 1e-12
    assert float(m.potential(x)) <= 1e-24


def exact_step(group, x, v, t):
    """Move x along the constant velocity v (public convention) for time t, exactly (Exp), t may be negative."""
    return integrate_step(group, x, v, t)


@pytest.mark.parametrize("variant", ["paper", "rates", "rates+speed"])
@pytest.mark.parametrize("group", GROUPS)
def test_pullback_is_exact_latent_moves_along_minus_y(group, variant, rng):
    """d/dt latent(x(t)) along the field's own velocity, by central differences on the group, is -sigma(y) K y
    (the paper's -kappa y with the default latent dynamics)."""
    latent = latent_variant(group, variant)
    m = perturbed_model(group, 5, scale=2.0, gamma_logit=1.0, **latent)
    assert not np.allclose(m._target.numpy(), np.eye(*m._target.shape) if m._target.ndim == 2 else [0, 0, 1])
    u = random_u(m, 64, rng) * 0.8
    x = model_chart_exp(m, u * m.chart_scale)
    v = m(x).detach().numpy()
    y = m.latent(x).detach()
    h = 1e-5
    xp = exact_step(group, x.numpy(), v, h)
    xm = exact_step(group, x.numpy(), v, -h)
    dy = (m.latent(torch.tensor(xp)) - m.latent(torch.tensor(xm))).detach() / (2 * h)
    r = np.asarray(latent.get("latent_rates", [1.0] * y.shape[-1]))
    ky = float(m.kappa) * torch.as_tensor(r / r.min()) * y
    sigma = 1.0 if "latent_speed" not in latent else 1.0 / torch.sqrt(1.0 + (ky * ky).sum(-1, keepdim=True)
                                                                      / float(m.latent_speed) ** 2)
    expected = -sigma * ky
    if "latent_speed" in latent:
        assert float(sigma.min()) < 0.5   # the speed limit is active somewhere
    rel = (dy - expected).norm(dim=-1) / expected.norm(dim=-1)
    assert float(rel.max()) < 1e-6


def model_chart_exp(model, z):
    from liesvf.field.chart import chart_exp
    return chart_exp(model.group, z, model.target)


@pytest.mark.parametrize("group", GROUPS)
def test_global_stability_from_random_starts(group, tmp_path):
    """1000 random starts (uniform rotations, uniform in the box) of a perturbed model all reach the target,
    judged on the group; |latent| decreases strictly along every integrated trajectory. Integrated with the
    exported model in C++ (parity with torch is tested in test_field_parity.py)."""
    from liesvf import VectorField

    m = perturbed_model(group, 6, scale=3.0, gamma_logit=2.0)
    path = str(tmp_path / "f.safetensors")
    m.export(path)
    field = VectorField.load(path)
    target = m._target.numpy()
    x = random_poses(group, 1000, target, m.bounds, seed=7)
    x = x[distance_to_target(group, x, target)[1] < math.pi - 1e-3]   # the cut locus has measure zero
    r = field.rollout(x, 0.02, 900, keep_every=50)          # its C++ rollout (tests/python/test_rollout.py)
    latents = [np.linalg.norm(field.latent(p), axis=-1) for p in r["path"]]
    for prev, cur in zip(latents, latents[1:]):
        assert np.all((cur < prev) | (prev < 1e-9))
    pos, rot = distance_to_target(group, r["final"], target)
    assert float(pos.max()) < 1e-3 and float(rot.max()) < 1e-3


def test_paper_size_model_runs():
    m = StableVectorField("SE3", bounds=0.5, hidden=512, layers=2, steps=5, flow="euler").double().eval()
    x = torch.tensor(random_poses("SE3", 8, np.eye(4), (0.5, 0.5, 0.5), seed=1))
    v = m(x)
    assert v.shape == (8, 6) and bool(torch.isfinite(v).all())


def test_bad_arguments_raise():
    with pytest.raises(ValueError):
        StableVectorField("SE4")
    with pytest.raises(ValueError):
        StableVectorField("SE3", bounds=-1.0)
    with pytest.raises(ValueError):
        StableVectorField("SO3", target=np.ones((3, 3)))
    with pytest.raises(ValueError):
        StableVectorField("SO3", bounds=1.0)
    with pytest.raises(ValueError):
        StableVectorField("S2", target=[0, 0, 2.0])
    with pytest.raises(ValueError):
        StableVectorField("SE3", hidden=0)


@pytest.mark.parametrize("group", GROUPS)
def test_velocity_is_finite_outside_the_chart(group):
    """At rotation angle exactly pi (the chart's boundary) and far outside the box, the field is defined and
    finite, and there it is the identity-flow field -kappa z (pulled back through the chart)."""
    m = perturbed_model(group, 8)
    t = m._target.numpy()
    if group == "S2":
        x = -t[None]                                        # the antipode
    else:
        n = 2 if group in ("SO2", "SE2") else 3
        flip = lie.SO2.exp(np.pi) if n == 2 else lie.SO3.exp(np.array([np.pi, 0.0, 0.0]))
        x = np.array(t)[None].copy()
        x[0, :n, :n] = t[:n, :n] @ flip
        if group in ("SE2", "SE3"):
            x[0, :n, n] += 10.0                             # far outside the workspace box
    v = m(torch.tensor(x)).detach()
    assert bool(torch.isfinite(v).all())
    z = m.chart(torch.tensor(x))
    a = model_chart_differential(m, z)
    assert torch.allclose(v, (a @ (-m.kappa.detach() * z).unsqueeze(-1)).squeeze(-1), atol=1e-12)


def model_chart_differential(model, z):
    from liesvf.field.chart import chart_differential
    return chart_differential(model.group, z, model.target)
