"""The coupling-flow baselines (liesvf.baselines): closed-form Jacobians against finite differences and autograd,
exact inverses, F(0) = 0, the pullback identity, unboundedness (the point of the comparison), training, files."""
import numpy as np
import pytest
import torch

from liesvf import baselines
from liesvf.baselines import AffineCouplingField, CouplingFlowField, RFFCouplingField, VanillaINNField
from liesvf.data import Demonstrations
from liesvf.field.model import StableVectorField
from liesvf.train import fit

CLASSES = [AffineCouplingField, RFFCouplingField, VanillaINNField]
GROUPS = ["S2", "SO3", "SE2", "SE3"]
torch.set_default_dtype(torch.float64)


def perturbed(cls, group, seed=0, scale=None):
    """A baseline with every parameter moved off its identity initialisation (Jacobian entries up to ~1e2)."""
    # the RFF heads see 64 features of frequency ~1/0.3 each: a smaller step keeps J_F in a range where central
    # differences are accurate
    scale = scale if scale is not None else (0.1 if cls is RFFCouplingField else 0.3)
    torch.manual_seed(seed)
    bounds = (0.5, 0.4, 0.3)[: 2 if group == "SE2" else 3] if group in ("SE2", "SE3") else None
    m = cls(group, bounds=bounds).double()
    g = torch.Generator().manual_seed(seed + 1)
    with torch.no_grad():
        for p in m.parameters():
            p.add_(torch.randn(p.shape, generator=g) * scale)
    return m.eval()


def points(d, n=16, seed=0, reach=1.5):
    g = torch.Generator().manual_seed(seed)
    return (torch.rand(n, d, generator=g) * 2 - 1) * reach


@pytest.mark.parametrize("cls", CLASSES)
@pytest.mark.parametrize("group", GROUPS)
def test_jacobian_matches_central_differences(cls, group):
    m = perturbed(cls, group)
    u = points(m.dim)
    _, jac = m.flow(u)
    eps = 1e-6
    fd = torch.empty_like(jac)
    for j in range(m.dim):
        e = torch.zeros(m.dim)
        e[j] = eps
        fd[:, :, j] = (m.flow(u + e, False)[0] - m.flow(u - e, False)[0]) / (2 * eps)
    scale = 1.0 + jac.abs().amax(dim=(1, 2), keepdim=True)
    assert ((jac - fd).abs() / scale).max() < 1e-7


@pytest.mark.parametrize("cls", CLASSES)
def test_jacobian_matches_autograd(cls):
    m = perturbed(cls, "SE3", seed=3)
    u = points(m.dim, n=8, seed=3)
    _, jac = m.flow(u)
    ref = torch.stack([torch.autograd.functional.jacobian(lambda v: m.flow(v[None], False)[0][0], ui) for ui in u])
    assert (jac - ref).abs().max() < 1e-10 * (1 + ref.abs().max())


@pytest.mark.parametrize("cls", CLASSES)
@pytest.mark.parametrize("group", GROUPS)
def test_inverse_is_exact_both_ways(cls, group):
    m = perturbed(cls, group, seed=5)
    u = points(m.dim, n=64, seed=5, reach=3.0)
    y, _ = m.flow(u, False)
    assert (m.inverse_flow(y) - u).abs().max() < 1e-10
    y2 = points(m.dim, n=64, seed=6, reach=3.0)
    assert (m.flow(m.inverse_flow(y2), False)[0] - y2).abs().max() < 1e-10


@pytest.mark.parametrize("cls", CLASSES)
@pytest.mark.parametrize("group", GROUPS)
def test_target_is_an_equilibrium(cls, group):
    m = perturbed(cls, group, seed=7)
    f0, jac0 = m.flow(torch.zeros(1, m.dim))
    assert torch.equal(f0, torch.zeros(1, m.dim))
    assert torch.linalg.det(jac0).item() > 0
    assert m.chart_velocity(torch.zeros(1, m.dim)).abs().max() == 0
    x = m.target[None]
    assert m(x).abs().max() < 1e-12


@pytest.mark.parametrize("cls", CLASSES)
def test_orientation_preserving_everywhere(cls):
    # a composition of coupling layers has det J = prod exp(s) (or 1 x scale) > 0: no fold anywhere
    m = perturbed(cls, "SE2", seed=9)
    _, jac = m.flow(points(m.dim, n=500, seed=9, reach=5.0))
    assert (torch.linalg.det(jac) > 0).all()


@pytest.mark.parametrize("cls", CLASSES)
def test_pullback_latent_decays_exponentially(cls):
    # d/dt y = -kappa y along the field, with dy from finite differences of F (independent of the closed form)
    m = perturbed(cls, "S2", seed=11)
    with torch.no_grad():
        m.log_kappa.fill_(0.4)
    z = points(2, n=32, seed=11, reach=2.5)
    zdot = m.chart_velocity(z)
    h = 1e-6
    y_plus = m.flow((z + h * zdot) / m.chart_scale, False)[0] * m.chart_scale
    y_minus = m.flow((z - h * zdot) / m.chart_scale, False)[0] * m.chart_scale
    y = m.flow(z / m.chart_scale, False)[0] * m.chart_scale
    ydot = (y_plus - y_minus) / (2 * h)
    assert (ydot + m.kappa * y).abs().max() < 1e-6 * (1 + y.abs().max())


@pytest.mark.parametrize("cls", CLASSES)
def test_flow_is_unbounded_unlike_ours(cls):
    """Outside the chart's domain the bounded flow is the identity; a coupling flow is not."""
    m = perturbed(cls, "S2", seed=13)
    ours = StableVectorField("S2", hidden=8, steps=3).double().eval()
    u = points(2, n=200, seed=13, reach=3.0)
    u = u[(u * u).sum(-1) > 1.05]
    assert len(u) > 50
    assert (ours.flow(u, False)[0] - u).abs().max() == 0
    assert (m.flow(u, False)[0] - u).abs().max() > 1e-2


def small_demos():
    # two arcs on S2 that end at the north pole
    trajs = []
    for a in (0.3, 2.0):
        t = np.linspace(1.2, 0.0, 60)[:, None]
        trajs.append(np.concatenate([np.sin(t) * np.cos(a + t), np.sin(t) * np.sin(a + t), np.cos(t)], axis=1))
    return Demonstrations.from_trajectories("S2", trajs, 0.05)


@pytest.mark.parametrize("cls", CLASSES)
def test_fit_trains_a_baseline(cls):
    torch.manual_seed(0)
    m = cls("S2", hidden=8, blocks=2) if cls is not RFFCouplingField else cls("S2", blocks=2, features=16)
    m = m.double()
    res = fit(m, small_demos(), steps=60, batch_size=64, lr=2e-2, val_trajectories=[], progress=False)
    assert len(res.train_mse) == 60 and np.all(np.isfinite(res.train_mse))
    assert np.mean(res.train_mse[-10:]) < 0.7 * np.mean(res.train_mse[:5])


@pytest.mark.parametrize("cls", CLASSES)
def test_save_and_load_round_trip(cls, tmp_path):
    m = perturbed(cls, "SE2", seed=15)
    path = tmp_path / "b.pt"
    baselines.save(m, path)
    back = baselines.load(path)
    assert type(back) is cls and back.config() == m.config()
    x = torch.tensor(np.tile(np.eye(3), (4, 1, 1)))
    x[:, 0, 2] = torch.linspace(-0.4, 0.4, 4)
    assert torch.equal(back(x), m(x))


def test_bad_inputs_raise_value_errors(tmp_path):
    with pytest.raises(ValueError):
        AffineCouplingField("SO2")          # d = 1: nothing to couple
    with pytest.raises(ValueError):
        CouplingFlowField("S2", coupling="spline")
    with pytest.raises(ValueError):
        CouplingFlowField("S2", conditioner="gp")
    with pytest.raises(ValueError):
        RFFCouplingField("S2", lengthscale=0.0)
    with pytest.raises(ValueError):
        baselines.from_config({"model": "Nope", "group": "S2"})
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a torch file")
    with pytest.raises(ValueError):
        baselines.load(bad)
    with pytest.raises(NotImplementedError):
        AffineCouplingField("S2").export(tmp_path / "x.safetensors")
