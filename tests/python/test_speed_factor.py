"""The learned speed factor s(y) of the latent dynamics (liesvf.field.speed_factor): bounded by construction, a positive
multiple of the field without it (same latent, same paths, same Lyapunov function), d/dt of the latent
= -s sigma K (y - y*) by finite differences, torch <-> C++ parity <= 1e-12 for every group and both flows, and
typed errors for bad arguments and files."""
import json
import struct

import numpy as np
import pytest
import torch

import liesvf
from liesvf.groups import GROUPS, TANGENT_DIM
from liesvf.field.file_format import FORMAT_VERSION_SPEED
from liesvf.field.model import StableVectorField
from liesvf.field.speed_factor import SpeedFactor
from test_field_parity import random_pose
from test_spline_parity import BOUNDS, close

RANGE = (0.3, 4.0)


def make(group, flow, seed, speed_factor=RANGE, scale=1.5, **kw):
    """A model with random flow and speed-factor parameters (the flow's as in the parity tests)."""
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    extra = dict(flow="spline", spline_bins=8, spline_log_slope=0.8, spline_lipschitz=3.0) if flow == "spline" \
        else dict(flow="euler", steps=4)
    m = StableVectorField(group, target=random_pose(group, rng, 0.3), bounds=BOUNDS.get(group), hidden=16,
                          speed_factor=speed_factor, **extra, **kw).double()
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for p in m.parameters():
            p.copy_(torch.randn(p.shape, generator=g) * scale)
        if m.speed_factor is not None:      # milder than the flow's: s varies without saturating everywhere
            for p in m.speed_factor.parameters():
                p.copy_(torch.randn(p.shape, generator=g) * 0.5)
        m.log_kappa.fill_(0.4)
        if flow == "euler":
            m.gamma_logit.fill_(1.0)
    return m.eval(), rng


def test_bounded_and_starts_at_one():
    s = SpeedFactor(3, RANGE, hidden=8, layers=2).double()
    w = torch.randn(500, 3, dtype=torch.float64) * 3
    assert torch.allclose(s(w), torch.ones(500, 1, dtype=torch.float64), rtol=0, atol=1e-6)   # float32 init
    with torch.no_grad():
        for p in s.parameters():
            p.normal_(0.0, 100.0)                       # saturated: still within the range
    v = s(w)
    assert float(v.min()) >= RANGE[0] * (1 - 1e-15) and float(v.max()) <= RANGE[1] * (1 + 1e-15)
    assert float(v.max() - v.min()) > 1.0


@pytest.mark.parametrize("bad", [(0, 1), (-1, 2), (2, 1), (1, 1), (0.5, float("inf")), (float("nan"), 2), (1,),
                                 "fast", None])
def test_bad_ranges_are_value_errors(bad):
    with pytest.raises(ValueError, match="speed_factor"):
        SpeedFactor(2, bad)
    if bad is not None:
        with pytest.raises(ValueError, match="speed_factor"):
            StableVectorField("S2", speed_factor=bad)


@pytest.mark.parametrize("flow", ["spline", "euler"])
@pytest.mark.parametrize("group", GROUPS)
def test_a_positive_multiple_of_the_field_without_it(group, flow):
    """v_s(x) = s(w(x)) v(x), w = D^-1 latent(x): same latent, s within the range, and s not constant."""
    m, rng = make(group, flow, 11)
    plain = StableVectorField(**{k: v for k, v in m.config().items() if k != "speed_factor"}).double()
    plain.load_state_dict({k: v for k, v in m.state_dict().items() if not k.startswith("speed_factor")})
    plain.eval()
    X = torch.tensor(np.stack([random_pose(group, rng, 1.0) for _ in range(64)]))
    with torch.no_grad():
        v, v0 = m(X), plain(X)
        y = m.latent(X)
        s = m.speed_factor(y / m.chart_scale)
    close(y.numpy(), plain.latent(X).detach().numpy(), "latent")
    torch.testing.assert_close(v, s * v0, rtol=1e-13, atol=1e-15)
    assert float(s.min()) >= RANGE[0] and float(s.max()) <= RANGE[1] and float(s.max() - s.min()) > 0.01


@pytest.mark.parametrize("group", GROUPS)
def test_latent_moves_along_minus_s_k_displacement(group):
    """d/dt (y - y*) = -s sigma K (y - y*) along the field (central differences of the latent along x_dot)."""
    from test_models import exact_step

    m, rng = make(group, "spline", 12, latent_speed=0.6)
    X = torch.tensor(np.stack([random_pose(group, rng, 0.8) for _ in range(32)]))
    with torch.no_grad():
        v = m(X).numpy()
        y = m.latent(X)
        h = 1e-6
        dy = (m.latent(torch.tensor(exact_step(group, X.numpy(), v, h)))
              - m.latent(torch.tensor(exact_step(group, X.numpy(), v, -h)))) / (2 * h)
        expected = m.latent_velocity_normalised(y / m.chart_scale) * m.chart_scale
    rel = (dy - expected).norm(dim=-1) / expected.norm(dim=-1).clamp_min(1e-12)
    assert float(rel.max()) < 1e-5
    assert float((y * expected).sum(-1).max()) < 0     # V = 1/2 |y - y*|^2 strictly decreasing


@pytest.mark.parametrize("flow", ["spline", "euler"])
@pytest.mark.parametrize("group", GROUPS)
def test_parity_with_cpp(group, flow, tmp_path):
    d = TANGENT_DIM[group]
    npos = {"SE2": 2, "SE3": 3}.get(group, 0)
    rates = [1.0 + 0.5 * i for i in range(npos)] + [2.0] * (d - npos)
    m, rng = make(group, flow, 13, latent_rates=rates, latent_speed=0.5)
    m.export(tmp_path / "m.safetensors")
    field = liesvf.VectorField.load(tmp_path / "m.safetensors")
    assert field.metadata["format_version"] == str(FORMAT_VERSION_SPEED)
    assert field.speed_range == RANGE
    X = np.stack([random_pose(group, rng, 1.2) for _ in range(48)])
    X[0] = field.target
    with torch.no_grad():
        v_t = m(torch.tensor(X)).numpy()
    close(field.evaluate(X), v_t, "velocity with a speed factor")
    assert np.abs(field.evaluate(X[:1])).max() < 1e-12
    # the config round-trips through the file
    assert json.loads(field.metadata["config"])["speed_factor"] == list(RANGE)


def test_files_without_it_are_unchanged(tmp_path):
    """No speed factor: format_version 2 (spline) / 1 (Euler), speed_range None, config without the key."""
    for flow, version in (("spline", "2"), ("euler", "1")):
        m = StableVectorField("SO3", flow=flow).double()
        m.export(tmp_path / f"{flow}.safetensors")
        field = liesvf.VectorField.load(tmp_path / f"{flow}.safetensors")
        assert field.metadata["format_version"] == version
        assert field.speed_range is None
        assert "speed_factor" not in m.config()


def _rewrite(path, edit):
    """The file with its header (JSON) edited by ``edit(header)``; tensor bytes unchanged."""
    raw = open(path, "rb").read()
    n = struct.unpack("<Q", raw[:8])[0]
    header = json.loads(raw[8:8 + n])
    edit(header)
    text = json.dumps(header).encode()
    return struct.pack("<Q", len(text)) + text + raw[8 + n:]


def test_bad_files_are_model_errors(tmp_path):
    m, _ = make("SE3", "spline", 14)
    m.export(tmp_path / "m.safetensors")
    good = tmp_path / "m.safetensors"
    liesvf.VectorField.load(good)

    def version2(h):
        h["__metadata__"]["format_version"] = "2"

    # (every other bad speed tensor: tests/cpp/test_spline_flow.cpp SpeedFactorFile)
    with pytest.raises(liesvf.ModelError, match="format_version 3"):
        liesvf.VectorField.from_bytes(_rewrite(good, version2))
    with pytest.raises(ValueError, match="cannot export"):
        with torch.no_grad():
            m.speed_factor.net[0].bias[0] = float("nan")
        m.export(tmp_path / "nan.safetensors")
    assert not (tmp_path / "nan.safetensors").exists()
