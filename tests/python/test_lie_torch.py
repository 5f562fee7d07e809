# Over 500 lines: one typed table of the five groups runs every reference check below (a file per group would copy them).
"""liesvf.lie.torch: the Lie-group maps of docs/conventions.md in torch.

References that do not come from the code under test: torch.linalg.matrix_exp of hat (Exp), central finite
differences (Jacobians, chart differential), Pinocchio (exp/log/Jexp/Jlog/action), mpmath-rounded rotations (Log
accuracy), torch.autograd.gradcheck/gradgradcheck (derivatives), and the C++ numpy API (parity).
"""
import math

import numpy as np
import pytest
import torch
from torch.autograd import gradcheck, gradgradcheck

from liesvf.field.chart import chart_differential, chart_exp, chart_log
from liesvf.lie import torch as lt

F64 = torch.float64
PI = math.pi


def t64(x):
    return torch.as_tensor(np.asarray(x, dtype=np.float64))


def unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


# ----------------------------------------------------------------------------------------------------------
# the groups seen uniformly: tangent [*, d] (SO2 wrapped), pose [*, n, n]

GROUPS = {
    "SO2": dict(d=1, n=2, exp=lambda x: lt.so2_exp(x[..., 0]), log=lambda r: lt.so2_log(r)[..., None],
                hat=lambda x: lt.so2_hat(x[..., 0]), vee=lambda m: lt.so2_vee(m)[..., None], ad=lt.so2_adjoint,
                jl=lambda x: lt.so2_left_jacobian(x[..., 0]), jr=lambda x: lt.so2_right_jacobian(x[..., 0]),
                jli=lambda x: lt.so2_left_jacobian_inv(x[..., 0]),
                jri=lambda x: lt.so2_right_jacobian_inv(x[..., 0]), rot=slice(0, 1)),
    "SO3": dict(d=3, n=3, exp=lt.so3_exp, log=lt.so3_log, hat=lt.so3_hat, vee=lt.so3_vee, ad=lt.so3_adjoint,
                jl=lt.so3_left_jacobian, jr=lt.so3_right_jacobian, jli=lt.so3_left_jacobian_inv,
                jri=lt.so3_right_jacobian_inv, rot=slice(0, 3)),
    "SE2": dict(d=3, n=3, exp=lt.se2_exp, log=lt.se2_log, hat=lt.se2_hat, vee=lt.se2_vee, ad=lt.se2_adjoint,
                jl=lt.se2_left_jacobian, jr=lt.se2_right_jacobian, jli=lt.se2_left_jacobian_inv,
                jri=lt.se2_right_jacobian_inv, rot=slice(2, 3)),
    "SE3": dict(d=6, n=4, exp=lt.se3_exp, log=lt.se3_log, hat=lt.se3_hat, vee=lt.se3_vee, ad=lt.se3_adjoint,
                jl=lt.se3_left_jacobian, jr=lt.se3_right_jacobian, jli=lt.se3_left_jacobian_inv,
                jri=lt.se3_right_jacobian_inv, rot=slice(3, 6)),
}

#: rotation angles exercised everywhere: generic, tiny, zero, near pi (both sides of the branch switch)
ANGLES = (1.3, 0.3, 0.99, 1e-9, 0.0, 2.5, PI - 1e-3, PI - 1e-6)  # 0.99: just inside the series branch


def tangents(group, angles=ANGLES, seed=0, dtype=F64, extra=True):
    """[N, d] tangent vectors whose rotation part has the given angles (signed for SO2/SE2); for SE(n) and
    ``extra``, also a pure translation and the zero twist."""
    g = GROUPS[group]
    rng = np.random.default_rng(seed)
    out = []
    for k, a in enumerate(angles):
        x = rng.normal(size=g["d"]) * 0.7
        r = g["rot"]
        nr = r.stop - r.start
        axis = unit(rng.normal(size=nr)) if nr > 1 else np.array([1.0 if k % 2 == 0 else -1.0])
        x[r] = a * axis
        out.append(x)
    if extra and g["d"] > g["rot"].stop - g["rot"].start:
        x = rng.normal(size=g["d"])
        x[g["rot"]] = 0.0
        out.append(x)
        out.append(np.zeros(g["d"]))
    return torch.tensor(np.array(out), dtype=dtype)


def angle(group, x):
    return torch.linalg.vector_norm(x[..., GROUPS[group]["rot"]], dim=-1)


# ----------------------------------------------------------------------------------------------------------
# hat / vee / Exp / Log


@pytest.mark.parametrize("group", GROUPS)
def test_hat_vee_inverse(group):
    g = GROUPS[group]
    x = tangents(group)
    torch.testing.assert_close(g["vee"](g["hat"](x)), x, rtol=0, atol=0)


def test_so3_hat_is_cross_product():
    rng = np.random.default_rng(1)
    w, u = t64(rng.normal(size=(5, 3))), t64(rng.normal(size=(5, 3)))
    torch.testing.assert_close((lt.so3_hat(w) @ u[..., None])[..., 0], torch.cross(w, u, dim=-1))


@pytest.mark.parametrize("group", GROUPS)
def test_exp_is_matrix_exponential_of_hat(group):
    g = GROUPS[group]
    x = torch.cat([tangents(group), 3.0 * tangents(group, angles=(2.2, 4.0, 7.0), seed=3)])
    ref = torch.linalg.matrix_exp(g["hat"](x))
    torch.testing.assert_close(g["exp"](x), ref, rtol=0, atol=1e-13)


@pytest.mark.parametrize("group", GROUPS)
def test_log_inverts_exp(group):
    g = GROUPS[group]
    x = tangents(group, angles=ANGLES + (PI - 1e-9, 1e-6, 1e-12))
    torch.testing.assert_close(g["log"](g["exp"](x)), x, rtol=0, atol=1e-12)
    # and Exp(Log(H)) = H on random poses, angle in [0, pi]
    h = g["exp"](tangents(group, angles=(0.1, 1.0, 2.0, 3.1), seed=7))
    torch.testing.assert_close(g["exp"](g["log"](h)), h, rtol=0, atol=1e-13)


def test_log_principal_angle():
    # angles beyond pi wrap into [0, pi] (SO2: (-pi, pi])
    w = t64(unit([1.0, 2.0, -0.5]) * 4.0)
    r = lt.so3_exp(w)
    got = lt.so3_log(r)
    assert float(got.norm()) == pytest.approx(2 * PI - 4.0, abs=1e-12)
    torch.testing.assert_close(lt.so3_exp(got), r, rtol=0, atol=1e-14)
    assert float(lt.so2_log(lt.so2_exp(t64(4.0)))) == pytest.approx(4.0 - 2 * PI, abs=1e-14)


def test_so3_log_accurate_near_zero_and_pi():
    """Log of a rotation rounded from a 50-digit Rodrigues matrix is accurate to 1e-12 (float64)."""
    mp = pytest.importorskip("mpmath")
    mp.mp.dps = 50
    rng = np.random.default_rng(2)
    worst = 0.0
    for a in (0.0, 1e-12, 1e-9, 1e-6, 1e-3, 0.099, 0.1, 0.5, PI / 2 - 1e-9, PI / 2 + 1e-9, 3.0, PI - 1e-3, PI - 1e-6,
              PI - 1e-9, PI - 1e-12):
        for _ in range(4):
            w = unit(rng.normal(size=3)) * a
            wm = [mp.mpf(float(c)) for c in w]
            t = mp.sqrt(sum(c * c for c in wm))
            k = mp.matrix([[0, -wm[2], wm[1]], [wm[2], 0, -wm[0]], [-wm[1], wm[0], 0]])
            r = mp.eye(3) if t == 0 else mp.eye(3) + (mp.sin(t) / t) * k + ((1 - mp.cos(t)) / t ** 2) * (k * k)
            rf = t64([[float(r[i, j]) for j in range(3)] for i in range(3)])
            worst = max(worst, float((lt.so3_log(rf) - t64(w)).abs().max()))
    assert worst < 1e-12


def test_log_at_exactly_pi_follows_the_convention():
    # SO3: R = 2 n n^T - I has a zero antisymmetric part; the largest-magnitude component of n comes out positive
    for n, want in [((0.6, 0.8, 0.0), (0.6, 0.8, 0.0)), ((-0.6, 0.8, 0.0), (-0.6, 0.8, 0.0)),
                    ((0.6, -0.8, 0.0), (-0.6, 0.8, 0.0)), ((0.0, 0.0, -1.0), (0.0, 0.0, 1.0)),
                    ((-0.8, 0.0, 0.6), (0.8, 0.0, -0.6))]:
        n = np.array(n)
        r = t64(2.0 * np.outer(n, n) - np.eye(3))
        torch.testing.assert_close(lt.so3_log(r), PI * t64(want), rtol=0, atol=1e-15)
    torch.testing.assert_close(lt.so3_log(t64(np.diag([1.0, -1.0, -1.0]))), t64([PI, 0, 0]), rtol=0, atol=0)
    # SO2 / SE2: +pi, also when sin is -0
    for s in (0.0, -0.0):
        r = t64([[-1.0, -s], [s, -1.0]])
        assert float(lt.so2_log(r)) == PI
        h = torch.eye(3, dtype=F64)
        h[:2, :2] = r
        h[:2, 2] = t64([0.3, -0.2])
        xi = lt.se2_log(h)
        assert float(xi[2]) == PI
        torch.testing.assert_close(lt.se2_exp(xi), h, rtol=0, atol=1e-15)
    # SE3 at pi: Exp(Log(H)) = H
    h = torch.eye(4, dtype=F64)
    h[:3, :3] = t64(2.0 * np.outer([0.6, 0.8, 0.0], [0.6, 0.8, 0.0]) - np.eye(3))
    h[:3, 3] = t64([0.1, 0.2, 0.3])
    xi = lt.se3_log(h)
    torch.testing.assert_close(xi[3:], PI * t64([0.6, 0.8, 0.0]), rtol=0, atol=1e-15)
    torch.testing.assert_close(lt.se3_exp(xi), h, rtol=0, atol=1e-14)


def test_gradients_finite_at_exactly_pi():
    r = t64(2.0 * np.outer([0.6, 0.8, 0.0], [0.6, 0.8, 0.0]) - np.eye(3)).requires_grad_()
    (g,) = torch.autograd.grad(lt.so3_log(r).sum(), r)
    assert torch.isfinite(g).all()
    x = t64([0.0, 0.0, -1.0]).requires_grad_()
    (g,) = torch.autograd.grad(lt.s2_log_at(x, t64([0.0, 0.0, 1.0])).sum(), x)
    assert torch.isfinite(g).all()


# ----------------------------------------------------------------------------------------------------------
# Jacobians and adjoint


def _inv(h):
    return torch.linalg.inv(h)


@pytest.mark.parametrize("group", GROUPS)
def test_jacobians_by_finite_differences(group):
    """Exp(xi + d) ~= Exp(J_l d) Exp(xi) ~= Exp(xi) Exp(J_r d): columns by central differences."""
    g = GROUPS[group]
    x = tangents(group)
    h = 1e-6
    eye = torch.eye(g["d"], dtype=F64)
    e0 = g["exp"](x)
    cols_l, cols_r = [], []
    for k in range(g["d"]):
        ep, em = g["exp"](x + h * eye[k]), g["exp"](x - h * eye[k])
        cols_l.append((g["log"](ep @ _inv(e0)) - g["log"](em @ _inv(e0))) / (2 * h))
        cols_r.append((g["log"](_inv(e0) @ ep) - g["log"](_inv(e0) @ em)) / (2 * h))
    torch.testing.assert_close(g["jl"](x).expand(-1, g["d"], g["d"]), torch.stack(cols_l, -1), rtol=0, atol=1e-8)
    torch.testing.assert_close(g["jr"](x).expand(-1, g["d"], g["d"]), torch.stack(cols_r, -1), rtol=0, atol=1e-8)


@pytest.mark.parametrize("group", GROUPS)
def test_jacobian_identities(group):
    g = GROUPS[group]
    x = tangents(group)
    eye = torch.eye(g["d"], dtype=F64).expand(x.shape[0], -1, -1)
    jl, jr = g["jl"](x), g["jr"](x)
    torch.testing.assert_close(jl, g["ad"](g["exp"](x)) @ jr, rtol=0, atol=1e-13)
    torch.testing.assert_close(jl @ g["jli"](x), eye, rtol=0, atol=1e-10)
    torch.testing.assert_close(g["jri"](x) @ jr, eye, rtol=0, atol=1e-10)


@pytest.mark.parametrize("group", GROUPS)
def test_adjoint_maps_body_to_spatial_twist(group):
    """hat(Ad(H) xi) = H hat(xi) H^-1."""
    g = GROUPS[group]
    hh = g["exp"](tangents(group, seed=4))
    xi = tangents(group, seed=5)
    lhs = g["hat"]((g["ad"](hh) @ xi[..., None])[..., 0])
    torch.testing.assert_close(lhs, hh @ g["hat"](xi) @ _inv(hh), rtol=0, atol=1e-13)


# ----------------------------------------------------------------------------------------------------------
# Pinocchio as an independent reference (pin.Motion is [linear; angular])


def test_against_pinocchio():
    pin = pytest.importorskip("pinocchio")
    ws = tangents("SO3")
    for w in ws:
        wn = w.numpy()
        r = lt.so3_exp(w)
        np.testing.assert_allclose(r.numpy(), pin.exp3(wn), rtol=0, atol=1e-12)
        np.testing.assert_allclose(lt.so3_log(t64(pin.exp3(wn))).numpy(), pin.log3(pin.exp3(wn)), rtol=0, atol=1e-9)
        np.testing.assert_allclose(lt.so3_right_jacobian(w).numpy(), pin.Jexp3(wn), rtol=0, atol=1e-10)
        np.testing.assert_allclose(lt.so3_right_jacobian_inv(w).numpy(), pin.Jlog3(pin.exp3(wn)), rtol=0,
                                   atol=1e-8)
    for xi in tangents("SE3"):
        m = pin.Motion(xi.numpy())
        hp = pin.exp6(m)
        np.testing.assert_allclose(lt.se3_exp(xi).numpy(), hp.homogeneous, rtol=0, atol=1e-12)
        np.testing.assert_allclose(lt.se3_log(t64(hp.homogeneous)).numpy(), pin.log6(hp).vector, rtol=0, atol=1e-9)
        np.testing.assert_allclose(lt.se3_adjoint(t64(hp.homogeneous)).numpy(), hp.action, rtol=0, atol=1e-12)
        np.testing.assert_allclose(lt.se3_right_jacobian(xi).numpy(), pin.Jexp6(m), rtol=0, atol=1e-10)
        np.testing.assert_allclose(lt.se3_right_jacobian_inv(xi).numpy(), pin.Jlog6(hp), rtol=0, atol=1e-8)


# ----------------------------------------------------------------------------------------------------------
# S2


def s2_bases():
    return t64([unit([0.3, -0.5, 0.8]), [0.0, 0.0, 1.0], unit([0.2, 0.9, -0.1]), unit([-0.3, 0.1, -0.95]),
                unit([1e-9, 2e-9, -1.0]), [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])


def s2_tangents(n, seed=0, norms=(1.2, 1e-9, 0.0, 2.5, PI - 1e-3, 0.4, 3.0)):
    rng = np.random.default_rng(seed)
    return t64([unit(rng.normal(size=2)) * a for a in norms[:n]])


def test_s2_base_rotation():
    b = s2_bases()
    r = lt.s2_base_rotation(b)
    torch.testing.assert_close(r @ r.transpose(-1, -2), torch.eye(3, dtype=F64).expand_as(r), rtol=0, atol=1e-14)
    torch.testing.assert_close(torch.linalg.det(r), torch.ones(len(b), dtype=F64), rtol=0, atol=1e-14)
    torch.testing.assert_close(r[..., :, 2], b, rtol=0, atol=1e-15)  # R_b e_z = b
    # minimal: R_b fixes the axis e_z x b (when defined)
    axis = torch.cross(torch.tensor([0.0, 0.0, 1.0], dtype=F64).expand_as(b), b, dim=-1)
    torch.testing.assert_close((r @ axis[..., None])[..., 0], axis, rtol=0, atol=1e-14)
    torch.testing.assert_close(r[5], torch.diag(t64([1.0, -1.0, -1.0])), rtol=0, atol=0)  # south pole exactly
    torch.testing.assert_close(lt.s2_tangent_basis(b), r[..., :, :2], rtol=0, atol=0)
    # a slightly non-unit base is normalised
    torch.testing.assert_close(lt.s2_base_rotation(b * (1 + 1e-9)), r, rtol=0, atol=1e-14)


def test_s2_exp_log():
    b = s2_bases()
    v = s2_tangents(len(b))
    x = lt.s2_exp_at(v, b)
    torch.testing.assert_close(x.norm(dim=-1), torch.ones(len(b), dtype=F64), rtol=0, atol=1e-15)
    # geodesic distance = |v|, and the direction is R_b [v; 0]
    cosd = (x * b).sum(-1).clamp(-1, 1)
    torch.testing.assert_close(torch.acos(cosd)[v.norm(dim=-1) > 1e-3], v.norm(dim=-1)[v.norm(dim=-1) > 1e-3])
    torch.testing.assert_close(lt.s2_log_at(x, b), v, rtol=0, atol=1e-12)
    # antipode: |v| = pi; (pi, 0) where R_b^T (-b) is exactly -e_z (poles, e_x); exp_at((pi, 0), b) = -b
    torch.testing.assert_close(lt.s2_log_at(-b, b).norm(dim=-1), torch.full((len(b),), PI, dtype=F64), rtol=0,
                               atol=1e-12)
    exact = b[[1, 5, 6]]
    torch.testing.assert_close(lt.s2_log_at(-exact, exact), t64([PI, 0.0]).expand(3, 2), rtol=0, atol=0)
    torch.testing.assert_close(lt.s2_exp_at(t64([PI, 0.0]), b), -b, rtol=0, atol=1e-15)
    torch.testing.assert_close(lt.s2_log_at(b, b), torch.zeros(len(b), 2, dtype=F64), rtol=0, atol=1e-15)


def test_s2_exp_derivative_by_finite_differences():
    v = s2_tangents(7)
    h = 1e-6
    e = lambda u: lt.s2_exp_at(u, t64([0.0, 0.0, 1.0]))  # noqa: E731  R_b = I at the north pole
    cols = [(e(v + h * t64(d)) - e(v - h * t64(d))) / (2 * h) for d in ([1.0, 0.0], [0.0, 1.0])]
    torch.testing.assert_close(lt.s2_exp_derivative(v), torch.stack(cols, -1), rtol=0, atol=1e-9)


# ----------------------------------------------------------------------------------------------------------
# the chart of a stable field

POSE = {"SO2": (2, 2), "SO3": (3, 3), "SE2": (3, 3), "SE3": (4, 4), "S2": (3,)}
DIM = {"SO2": 1, "SO3": 3, "SE2": 3, "SE3": 6, "S2": 2}
CHART_GROUPS = tuple(POSE)


def chart_target(group):
    if group == "S2":
        return t64(unit([0.2, -0.4, 0.7]))
    return GROUPS[group]["exp"](tangents(group, angles=(2.0,), seed=11)[0])


def chart_points(group):
    """[N, d] chart coordinates inside the domain (rotation angle < pi), tiny and zero included."""
    if group == "S2":
        return s2_tangents(7, seed=12)
    return tangents(group, angles=(1.3, 1e-9, 0.0, 2.5, PI - 1e-3), seed=12)


def velocity_fd(group, x_of_t, h):
    """The public velocity of docs/conventions.md of the curve t -> x_of_t(t) at t = 0, central differences."""
    xp, xm = x_of_t(h), x_of_t(-h)
    if group == "S2":
        return (xp - xm) / (2 * h)
    if group == "SO2":
        return lt.so2_log(xm.transpose(-1, -2) @ xp)[..., None] / (2 * h)
    if group == "SO3":
        return lt.so3_log(xp @ xm.transpose(-1, -2)) / (2 * h)  # world-frame omega
    m = 2 if group == "SE2" else 3
    rp, rm = xp[..., :m, :m], xm[..., :m, :m]
    pdot = (xp[..., :m, m] - xm[..., :m, m]) / (2 * h)
    if group == "SE2":
        rdot = lt.so2_log(rm.transpose(-1, -2) @ rp)[..., None] / (2 * h)
    else:
        rdot = lt.so3_log(rp @ rm.transpose(-1, -2)) / (2 * h)
    return torch.cat([pdot, rdot], dim=-1)


@pytest.mark.parametrize("group", CHART_GROUPS)
def test_chart_differential_by_finite_differences(group):
    target = chart_target(group)
    z = chart_points(group)
    v = t64(np.random.default_rng(13).normal(size=z.shape))
    a = chart_differential(group, z, target)
    assert a.shape == z.shape[:1] + ({"S2": 3}.get(group, DIM[group]), DIM[group])
    fd = velocity_fd(group, lambda t: chart_exp(group, z + t * v, target), 1e-6)
    torch.testing.assert_close((a @ v[..., None])[..., 0], fd, rtol=0, atol=1e-8)


@pytest.mark.parametrize("group", CHART_GROUPS)
def test_chart_round_trip_and_definition(group):
    target = chart_target(group)
    z = chart_points(group)
    x = chart_exp(group, z, target)
    assert x.shape == z.shape[:1] + POSE[group]
    torch.testing.assert_close(chart_log(group, x, target), z, rtol=0, atol=1e-12)
    torch.testing.assert_close(chart_exp(group, chart_log(group, x, target), target), x, rtol=0, atol=1e-13)
    zero = chart_log(group, target, target)
    torch.testing.assert_close(zero, torch.zeros(DIM[group], dtype=F64), rtol=0, atol=1e-15)
    if group in ("SE2", "SE3"):
        # z = [translation; Log(rotation)] of H^-1 x, taken separately (with H^-1 from a generic inverse)
        rel = torch.linalg.inv(target) @ x
        m = POSE[group][0] - 1
        zr = lt.so2_log(rel[..., :m, :m])[..., None] if group == "SE2" else lt.so3_log(rel[..., :m, :m])
        torch.testing.assert_close(chart_log(group, x, target), torch.cat([rel[..., :m, m], zr], -1),
                                   rtol=0, atol=1e-13)
    if group == "S2":
        d = torch.acos((x * target).sum(-1).clamp(-1, 1))
        big = z.norm(dim=-1) > 1e-3
        torch.testing.assert_close(z.norm(dim=-1)[big], d[big], rtol=0, atol=1e-12)


def test_chart_broadcasts_and_casts_the_target():
    target = chart_target("SE3").to(torch.float32)  # a float32 target is cast to the input's dtype
    z = chart_points("SE3")
    x = chart_exp("SE3", z, target)
    assert x.dtype == F64 and x.shape == (len(z), 4, 4)
    assert chart_differential("SE3", z, target).shape == (len(z), 6, 6)
    # batched targets broadcast against the points
    zs = chart_points("SO3")
    tb = chart_target("SO3").expand(len(zs), 3, 3)
    torch.testing.assert_close(chart_log("SO3", chart_exp("SO3", zs, tb), tb), zs, rtol=0, atol=1e-12)
    assert chart_differential("SO2", torch.zeros(4, 1, dtype=F64), torch.eye(2)).shape == (4, 1, 1)


def test_bad_input_raises_value_error():
    with pytest.raises(ValueError):
        lt.so3_exp(torch.zeros(4))
    with pytest.raises(ValueError):
        lt.se3_log(torch.eye(3))
    with pytest.raises(ValueError):
        lt.s2_exp_at(torch.zeros(3), torch.tensor([0.0, 0.0, 1.0]))
    with pytest.raises(ValueError):
        chart_log("SE4", torch.eye(4), torch.eye(4))
    with pytest.raises(ValueError):
        chart_differential("SO3", torch.zeros(2, 6), torch.eye(3))


# ----------------------------------------------------------------------------------------------------------
# derivatives: gradcheck / gradgradcheck in float64 on every map, inputs of norm 0, 1e-9 and near pi


def _maps():
    """(name, function, float64 inputs) for every differentiable map."""
    out = []
    for group, g in GROUPS.items():
        x = tangents(group, angles=(1.3, 1e-9, 0.0, PI - 1e-3), extra=False)  # angle 0 has a translation
        h = g["exp"](x)
        out.append((f"{group}.exp", g["exp"], (x,)))
        out.append((f"{group}.log", g["log"], (h,)))
        out.append((f"{group}.hat", g["hat"], (x,)))
        out.append((f"{group}.vee", g["vee"], (g["hat"](x),)))
        if group != "SO2":  # SO2's adjoint and Jacobians are constants
            out.append((f"{group}.adjoint", g["ad"], (h,)))
            for j in ("jl", "jr", "jli", "jri"):
                out.append((f"{group}.{j}", g[j], (x,)))
        out.append((f"{group}.log_exp", lambda y, g=g: g["log"](g["exp"](y)), (x,)))
    out.append(("SE3.q", lt.se3_q, (tangents("SE3", angles=(1.3, 1e-9, 0.0, PI - 1e-3), extra=False),)))
    b = t64([unit([0.3, -0.5, 0.8]), [0.0, 0.0, 1.0], unit([-0.3, 0.1, -0.95]), unit([0.2, 0.9, -0.3])])
    v = s2_tangents(4, norms=(1.2, 1e-9, 0.0, PI - 1e-3))
    out.append(("S2.base_rotation", lt.s2_base_rotation, (b,)))
    out.append(("S2.exp_at", lt.s2_exp_at, (v, b)))
    out.append(("S2.log_at", lt.s2_log_at, (lt.s2_exp_at(v, b), b)))
    out.append(("S2.tangent_basis", lt.s2_tangent_basis, (b,)))
    out.append(("S2.exp_derivative", lt.s2_exp_derivative, (v,)))
    for group in CHART_GROUPS:
        target = chart_target(group)
        z = chart_points(group)[[0, 1, 2, 4]]  # generic, 1e-9, 0, pi - 1e-3
        out.append((f"chart_exp.{group}", lambda y, gr=group, t=target: chart_exp(gr, y, t), (z,)))
        out.append((f"chart_log.{group}", lambda y, gr=group, t=target: chart_log(gr, y, t),
                    (chart_exp(group, z, target),)))
        if group not in ("SO2", "SE2"):  # constant in z there
            out.append((f"chart_differential.{group}",
                        lambda y, gr=group, t=target: chart_differential(gr, y, t), (z,)))
    return out


MAPS = _maps()


@pytest.mark.parametrize("name,fn,inputs", MAPS, ids=[m[0] for m in MAPS])
def test_gradcheck_and_gradgradcheck(name, fn, inputs):
    args = tuple(a.detach().clone().requires_grad_() for a in inputs)
    assert gradcheck(fn, args, eps=1e-6, atol=1e-6, rtol=1e-5)
    # fast mode (random projections of the Hessian-vector products) keeps the 6x6 maps affordable
    assert gradgradcheck(fn, args, eps=1e-6, atol=1e-5, rtol=1e-4, fast_mode=True)


@pytest.mark.parametrize("name,fn,inputs", MAPS, ids=[m[0] for m in MAPS])
def test_float32_is_finite_and_matches_float64(name, fn, inputs):
    args32 = tuple(a.to(torch.float32).requires_grad_() for a in inputs)
    args64 = tuple(a.to(torch.float32).to(F64).requires_grad_() for a in inputs)  # same inputs, rounded
    out32, out64 = fn(*args32), fn(*args64)
    assert out32.dtype == torch.float32
    assert torch.isfinite(out32).all()
    torch.testing.assert_close(out32.to(F64), out64, rtol=1e-4, atol=2e-5)
    if not out32.requires_grad:
        return
    w = torch.as_tensor(np.random.default_rng(0).normal(size=out32.shape))
    g32 = torch.autograd.grad((out32 * w.to(torch.float32)).sum(), args32, allow_unused=True)
    g64 = torch.autograd.grad((out64 * w).sum(), args64, allow_unused=True)
    for a, b in zip(g32, g64):
        if a is None:
            continue
        assert torch.isfinite(a).all()
        if not name.endswith(".log") and not name.startswith("chart_log") and name != "S2.log_at":
            # logs of rounded matrices are off the manifold by 1e-7: their ambient gradients differ more
            torch.testing.assert_close(a.to(F64), b, rtol=1e-3, atol=1e-3)


# ----------------------------------------------------------------------------------------------------------
# parity with the C++ numpy API (liesvf.lie.SO3.exp, ...) to 1e-12 in float64


@pytest.fixture(scope="module")
def nplie():
    lie = pytest.importorskip("liesvf.lie")
    missing = [c for c in ("SO2", "SO3", "SE2", "SE3", "S2") if not hasattr(lie, c)]
    if missing:
        pytest.skip(f"liesvf.lie lacks {', '.join(missing)} (C++ Lie bindings not built yet)")
    return lie


NP_METHODS = ("exp", "log", "hat", "vee", "adjoint", "left_jacobian", "right_jacobian", "left_jacobian_inv",
              "right_jacobian_inv")


@pytest.mark.parametrize("group", GROUPS)
def test_parity_with_numpy_api(nplie, group):
    cls = getattr(nplie, group)
    x = tangents(group, angles=ANGLES + (PI - 1e-9, 1e-6, 1e-12))
    h = GROUPS[group]["exp"](x)
    xs = x[..., 0] if group == "SO2" else x  # the numpy SO2 tangent is a scalar [...]
    for name in NP_METHODS:
        fn = getattr(lt, f"{group.lower()}_{name}")
        arg = {"log": h, "adjoint": h, "vee": GROUPS[group]["hat"](x)}.get(name, xs)
        got, want = fn(arg), t64(getattr(cls, name)(arg.numpy()))
        assert got.shape == want.shape, name
        assert torch.allclose(got, want, rtol=0, atol=1e-12), (name, float((got - want).abs().max()))
    # Log at exactly pi (the deterministic sign), SO2's +pi also for sin = -0
    if group == "SO3":
        for n in ((0.6, -0.8, 0.0), (-0.8, 0.0, 0.6), (1.0, 0.0, 0.0)):
            r = 2.0 * np.outer(n, n) - np.eye(3)
            torch.testing.assert_close(lt.so3_log(t64(r)), t64(cls.log(r)), rtol=0, atol=1e-15)
    if group == "SO2":
        r = np.array([[-1.0, 0.0], [-0.0, -1.0]])
        assert float(lt.so2_log(t64(r))) == float(cls.log(r)) == PI


def test_parity_with_numpy_api_s2(nplie):
    b = s2_bases()
    v = s2_tangents(len(b))
    x = lt.s2_exp_at(v, b)
    pairs = [(lt.s2_base_rotation(b), nplie.S2.base_rotation(b.numpy())),
             (lt.s2_tangent_basis(b), nplie.S2.tangent_basis(b.numpy())),
             (lt.s2_exp_derivative(v), nplie.S2.exp_derivative(v.numpy())),
             (x, nplie.S2.exp(v.numpy(), b.numpy())),
             (lt.s2_log_at(x, b), nplie.S2.log(x.numpy(), b.numpy())),
             (lt.s2_log_at(-b[[1, 5, 6]], b[[1, 5, 6]]), nplie.S2.log(-b[[1, 5, 6]].numpy(), b[[1, 5, 6]].numpy()))]
    for got, want in pairs:
        torch.testing.assert_close(got, t64(want), rtol=0, atol=1e-12)
