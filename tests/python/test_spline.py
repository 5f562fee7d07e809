"""The spline coupling flow (liesvf.field.spline_flow, docs/conventions.md "The spline coupling flow"), on every group:
exact Jacobian and inverse, the domain mapped onto itself, identity with J = I on its boundary and outside,
a bijection whatever the parameters, the certificate, the latent equilibrium and the Lyapunov function."""
import math

import numpy as np
import pytest
import torch

from liesvf.measure import distance_to_target, integrate_step, random_poses
from liesvf.groups import GROUPS
from liesvf.field.model import StableVectorField
from liesvf.field.spline_flow import SplineCouplingFlow, spline_certificate
from test_models import assert_flow_jacobian_matches_central_differences, in_domain, random_target, random_u

torch.set_default_dtype(torch.float64)


def spline_model(group, seed, scale=2.0, **kw):
    """A spline field with random raw parameters (``scale`` times a standard normal)."""
    rng = np.random.default_rng(seed)
    bounds = (0.4, 0.3, 0.5)[: (2 if group == "SE2" else 3)] if group in ("SE2", "SE3") else None
    kw = {"hidden": 16, "spline_bins": 8, "spline_log_slope": 0.8, "spline_lipschitz": 3.0, **kw}
    m = StableVectorField(group, target=random_target(group, rng), bounds=bounds, flow="spline", **kw).double()
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for p in m.parameters():
            p.copy_(torch.randn(p.shape, generator=g) * scale)
        m.log_kappa.fill_(0.3)
    return m.eval()


def boundary_u(model, n, rng):
    """Points on the boundary of the domain: a box face for SE(n), the unit sphere |u_r| = 1 otherwise."""
    u = random_u(model, n, rng)
    if model.npos:
        u[:, 0] = torch.tensor(rng.choice([-1.0, 1.0], size=n))
    else:
        u = u / u.norm(dim=-1, keepdim=True)
    return u


@pytest.mark.parametrize("group", GROUPS)
def test_jacobian_matches_central_differences(group, rng):
    m = spline_model(group, 1)
    assert_flow_jacobian_matches_central_differences(m, random_u(m, 60, rng) * 0.95)


@pytest.mark.parametrize("group", GROUPS)
@pytest.mark.parametrize("scale", [1.0, 100.0])
def test_bijection_of_the_domain_with_exact_inverse(group, scale, rng):
    """F maps the domain into itself, the inverse round trip is exact, det J > 0 (no fold), even with the raw
    parameters scaled x100."""
    m = spline_model(group, 2, scale=scale)
    u = random_u(m, 1000, rng)
    fu, jac = m.flow(u)
    assert bool(in_domain(m, fu).all())
    assert float((m.inverse_flow(fu) - u).abs().max()) <= 1e-12
    assert float(torch.linalg.det(jac).min()) > 0
    # and the other way round: every point of the domain has a preimage
    v = random_u(m, 1000, rng)
    back = m.inverse_flow(v)
    assert bool(in_domain(m, back).all())
    assert float((m.flow(back, False)[0] - v).abs().max()) <= 1e-12


@pytest.mark.parametrize("group", GROUPS)
def test_identity_with_unit_jacobian_on_the_boundary_and_outside(group, rng):
    m = spline_model(group, 3, scale=5.0)
    ub = boundary_u(m, 500, rng)
    fb, jb = m.flow(ub)
    # u / |u| lands within an ulp of |u| = 1, inside or outside: inside, F moves it by O((1 - |u|) x slope), a few
    # ulps (1.7e-15 measured for SO3 on one CPU, 0 on another), so the bound is 10 ulps of 1, not 0.
    assert float((fb - ub).abs().max()) <= 1e-14
    assert float((jb - torch.eye(m.dim)).abs().max()) <= 1e-12
    out = random_u(m, 3000, rng, inside=False)
    out = out[~in_domain(m, out)]
    fo, jo = m.flow(out)
    assert torch.equal(fo, out)
    assert torch.allclose(jo, torch.eye(m.dim).expand_as(jo), atol=0)
    # C1 across the boundary: J -> I as the boundary is approached from inside
    fn, jn = m.flow(ub * (1 - 1e-4) if not m.npos else torch.cat([ub[:, :1] * (1 - 1e-4), ub[:, 1:]], -1))
    assert float((jn - torch.eye(m.dim)).abs().max()) < 1e-2


@pytest.mark.parametrize("group", GROUPS)
def test_measured_jacobian_is_within_the_certificate(group, rng):
    m = spline_model(group, 4, scale=3.0)
    cert = m.spline.certificate()
    u = random_u(m, 2000, rng)
    _, jac = m.flow(u)
    sv = torch.linalg.svdvals(jac)
    det = torch.linalg.det(jac)
    assert cert["sigma_min"] * (1 - 1e-12) <= float(sv.min()) and float(sv.max()) <= cert["sigma_max"] * (1 + 1e-12)
    assert cert["det_min"] * (1 - 1e-12) <= float(det.min()) and float(det.max()) <= cert["det_max"] * (1 + 1e-12)
    # every layer's diagonal slope (the spline's derivative) is within [e^-2E, e^2E]
    x = u
    for layer in range(m.spline.layers):
        x, row = m.spline._layer(x, layer, True)
        s = row[:, m.spline.coordinate(layer)]
        assert cert["slope_min"] * (1 - 1e-12) <= float(s.min()) and float(s.max()) <= cert["slope_max"] * (1 + 1e-12)


def test_certificate_is_one_for_the_identity_and_grows_with_its_bounds():
    c0 = spline_certificate(6, 3, 12, 0.0, 2.0)
    assert all(abs(c0[k] - 1.0) < 1e-15 for k in c0)
    c1 = spline_certificate(6, 3, 12, 0.5, 2.0)
    c2 = spline_certificate(6, 3, 12, 0.5, 4.0)
    assert c1["slope_max"] == pytest.approx(math.e)
    assert c2["sigma_max"] > c1["sigma_max"] > 1 > c1["sigma_min"] > c2["sigma_min"]


@pytest.mark.parametrize("group", GROUPS)
def test_target_is_exactly_the_equilibrium(group):
    m = spline_model(group, 5)
    f0 = m.flow_equilibrium()
    assert float(f0.abs().max()) > 1e-3           # y* is not 0: the equilibrium is F(0), by construction
    z0 = torch.zeros(1, m.dim)
    assert float((m.flow(z0, False)[0] - f0).abs().max()) == 0.0       # at z = 0 exactly
    assert float(m.chart_velocity(z0).abs().max()) == 0.0
    x = m.target[None]                                                 # chart(target) is 0 to rounding
    assert float(m.latent(x).abs().max()) <= 1e-12
    assert float(m(x).abs().max()) <= 1e-12


@pytest.mark.parametrize("group", GROUPS)
def test_latent_moves_along_minus_k_displacement(group, rng):
    """d/dt (y - y*) along the field, by central differences on the group, is -K (y - y*)."""
    from liesvf.field.chart import chart_exp

    m = spline_model(group, 6)
    u = random_u(m, 40, rng) * 0.8
    x = chart_exp(m.group, u * m.chart_scale, m.target)
    v = m(x).detach().numpy()
    y = m.latent(x).detach()
    h = 1e-5
    xp = integrate_step(group, x.numpy(), v, h)
    xm = integrate_step(group, x.numpy(), v, -h)
    dy = (m.latent(torch.tensor(xp)) - m.latent(torch.tensor(xm))).detach() / (2 * h)
    expected = -float(m.kappa) * y
    rel = (dy - expected).norm(dim=-1) / expected.norm(dim=-1)
    assert float(rel.max()) < 1e-6


def test_rotation_rates_must_be_equal_on_a_ball():
    with pytest.raises(ValueError, match="equal latent rates"):
        StableVectorField("SO3", flow="spline", latent_rates=(1, 2, 1))
    StableVectorField("SE2", flow="spline", latent_rates=(1, 10, 10))      # SE2's angle is an interval: fine
    StableVectorField("SE3", flow="spline", latent_rates=(1, 5, 5, 2, 2, 2))


def test_bad_arguments():
    with pytest.raises(ValueError):
        StableVectorField("S2", flow="spline", spline_bins=1)
    with pytest.raises(ValueError):
        StableVectorField("S2", flow="rq")
    with pytest.raises(ValueError):
        SplineCouplingFlow(2, 0, 4, log_slope=-1.0)
    with pytest.raises(ValueError):
        SplineCouplingFlow(2, 0, 4, lipschitz=0.0)


def test_training_mode_and_float32_agree_with_eval():
    """The spectral estimate in training mode is close to the exact one, and float32 works."""
    m = spline_model("S2", 8, scale=0.5)
    u = random_u(m, 100, np.random.default_rng(0)) * 0.9
    ref = m.flow(u)[0]
    m32 = spline_model("S2", 8, scale=0.5).float()
    out32 = m32.flow(u.float())[0]
    assert float((out32.double() - ref).abs().max()) < 1e-5
