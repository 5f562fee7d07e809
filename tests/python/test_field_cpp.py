"""liesvf.VectorField (C++) from Python: files written here with the reference `safetensors` package (no torch),
the flow against a numpy re-implementation of docs/conventions.md, the API shapes, stability along rollouts, the
TaskSpaceField conversion and every kind of bad input -> the right exception."""
import os

import numpy as np
import pytest
from safetensors.numpy import save_file

import liesvf
from liesvf.field import move, rollout

GROUPS = ["SO2", "SO3", "SE2", "SE3", "S2"]
D = {"SO2": 1, "SO3": 3, "SE2": 3, "SE3": 6, "S2": 2}
M = {"SO2": 1, "SO3": 3, "SE2": 3, "SE3": 6, "S2": 3}
NPOS = {"SO2": 0, "SO3": 0, "SE2": 2, "SE3": 3, "S2": 0}
SHAPE = {"SO2": (2, 2), "SO3": (3, 3), "SE2": (3, 3), "SE3": (4, 4), "S2": (3,)}
L_ALPHA = {"SO2": 2.0, "SO3": 2.0, "SE2": 4.0, "SE3": 6.0, "S2": 2.0}
BOUNDS = [0.5, 0.7, 0.9]


def rot3(rng):
    q = rng.normal(size=4)
    w, x, y, z = q / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def rot2(t):
    return np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])


def random_pose(group, rng, spread=1.0):
    if group == "SO2":
        return rot2(rng.uniform(-3, 3))
    if group == "SO3":
        return rot3(rng)
    if group == "SE2":
        H = np.eye(3)
        H[:2, :2] = rot2(rng.uniform(-3, 3))
        H[:2, 2] = rng.uniform(-spread, spread, 2) * BOUNDS[:2]
        return H
    if group == "SE3":
        H = np.eye(4)
        H[:3, :3] = rot3(rng)
        H[:3, 3] = rng.uniform(-spread, spread, 3) * BOUNDS
        return H
    x = rng.normal(size=3)
    return x / np.linalg.norm(x)


def make_tensors(group, seed=0, hidden=(8, 8), steps=4, gamma=0.8, kappa=1.3, target=None):
    rng = np.random.default_rng(seed)
    d = D[group]
    sizes = [d, *hidden, d]
    t = {}
    for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:])):
        w = rng.normal(size=(b, a))
        t[f"psi.{i}.weight"] = w / np.linalg.svd(w, compute_uv=False)[0]
        t[f"psi.{i}.bias"] = 0.7 * rng.normal(size=b)
    t["target"] = random_pose(group, rng, 0.5) if target is None else np.asarray(target, float)
    t["chart_scale"] = np.array(BOUNDS[: NPOS[group]] + [np.pi] * (d - NPOS[group]))
    dt = 1.0 / steps
    t["psi_scale"] = np.array([gamma / (dt * L_ALPHA[group])])
    t["kappa"] = np.array([kappa])
    meta = {"format": "liesvf-field", "format_version": "1", "group": group, "steps": str(steps), "dt": repr(dt),
            "activation": "tanh", "hidden": ",".join(map(str, hidden)),
            "bounds": ",".join(repr(b) for b in BOUNDS[: NPOS[group]]), "gamma": repr(gamma),
            "lipschitz_alpha": repr(L_ALPHA[group]), "liesvf_version": "test"}
    return t, meta


def write(path, tensors, meta):
    save_file({k: np.ascontiguousarray(v, dtype=np.float64) for k, v in tensors.items()}, str(path), metadata=meta)
    return str(path)


@pytest.fixture(scope="module")
def fields(tmp_path_factory):
    d = tmp_path_factory.mktemp("fields")
    out = {}
    for g in GROUPS:
        t, m = make_tensors(g, seed=GROUPS.index(g))
        out[g] = (liesvf.VectorField.load(write(d / f"{g}.safetensors", t, m)), t)
    return out


def numpy_flow(group, t, u, steps):
    """F(u) from the tensors, following docs/conventions.md literally (independent of the C++ code)."""
    L = len([k for k in t if k.endswith(".weight")])
    W = [t[f"psi.{i}.weight"] for i in range(L)]
    b = [t[f"psi.{i}.bias"] for i in range(L)]

    def N(v):
        a = v
        for i in range(L - 1):
            a = np.tanh(W[i] @ a + b[i])
        return W[-1] @ a + b[-1]

    n0, s, dt, npos = N(np.zeros(D[group])), t["psi_scale"][0], 1.0 / steps, NPOS[group]
    u = np.array(u, float)
    for _ in range(steps):
        alpha = max(0.0, 1 - u[npos:] @ u[npos:]) * np.prod(np.maximum(0.0, 1 - u[:npos] ** 2))
        u = u + dt * alpha * s * (N(u) - n0)
    return u


@pytest.mark.parametrize("group", GROUPS)
def test_properties(fields, group):
    f, t = fields[group]
    assert f.group == group
    assert f.dim == D[group] and f.velocity_dim == M[group] and f.pose_shape == SHAPE[group]
    assert f.steps == 4 and f.hidden == [8, 8] and f.dt == 0.25
    np.testing.assert_array_equal(f.target, t["target"])
    np.testing.assert_array_equal(f.chart_scale, t["chart_scale"])
    assert f.kappa == 1.3 and abs(f.gamma - 0.8) < 1e-15
    assert f.metadata["format"] == "liesvf-field"
    assert group in repr(f)


@pytest.mark.parametrize("group", GROUPS)
def test_flow_matches_numpy_reference(fields, group, rng):
    f, t = fields[group]
    for _ in range(10):
        u = f.chart(random_pose(group, rng, 0.9)) / f.chart_scale
        np.testing.assert_allclose(f.flow(u), numpy_flow(group, t, u, 4), rtol=0, atol=1e-13)
        F, J = f.flow(u, jacobian=True)
        h = 1e-6
        fd = np.stack([(f.flow(u + h * e) - f.flow(u - h * e)) / (2 * h) for e in np.eye(f.dim)], axis=1)
        np.testing.assert_allclose(J, fd, atol=1e-7)
        np.testing.assert_allclose(f.inverse_flow(F), u, atol=1e-10)
    np.testing.assert_array_equal(f.flow(np.zeros(f.dim)), np.zeros(f.dim))


@pytest.mark.parametrize("group", GROUPS)
def test_call_evaluate_and_batches(fields, group, rng):
    f, _ = fields[group]
    X = np.stack([random_pose(group, rng, 1.3) for _ in range(24)])
    V = f.evaluate(X)
    assert V.shape == (24, M[group]) and V.dtype == np.float64
    for i in (0, 5, 23):
        v = f(X[i])
        assert v.shape == (M[group],)
        np.testing.assert_array_equal(v, V[i])
        np.testing.assert_array_equal(f.velocity(X[i]), v)
    np.testing.assert_array_equal(f.evaluate(X, threads=3), V)
    Xb = X.reshape(2, 3, 4, *SHAPE[group])
    assert f.evaluate(Xb).shape == (2, 3, 4, M[group])
    np.testing.assert_array_equal(f(Xb).reshape(24, -1), V)
    Y = f.latent(X)
    assert Y.shape == (24, D[group]) and f.latent(X[0]).shape == (D[group],)
    P = f.potential(X)
    assert P.shape == (24,) and isinstance(f.potential(X[0]), float)
    np.testing.assert_allclose(P, 0.5 * (Y ** 2).sum(-1), rtol=1e-15)
    assert f.flow_jacobian(X).shape == (24, D[group], D[group])
    np.testing.assert_array_equal(f.flow_jacobian(X[3]), f.flow_jacobian(X)[3])
    assert f.chart(X).shape == (24, D[group])
    # list input converts
    np.testing.assert_array_equal(f(X[1].tolist()), V[1])


@pytest.mark.parametrize("group", GROUPS)
def test_target_argument(fields, group, rng, tmp_path):
    f, t = fields[group]
    other = random_pose(group, rng, 0.5)
    t2 = dict(t, target=other)
    _, meta = make_tensors(group)
    g2 = liesvf.VectorField.load(write(tmp_path / "other.safetensors", t2, meta))
    X = np.stack([random_pose(group, rng) for _ in range(5)])
    np.testing.assert_allclose(f.evaluate(X, target=other), g2.evaluate(X), rtol=1e-13, atol=1e-14)
    np.testing.assert_allclose(f.latent(X, target=other), g2.latent(X), rtol=1e-13, atol=1e-14)
    np.testing.assert_allclose(f(other, target=other), 0, atol=1e-12)
    with pytest.raises(ValueError):
        f(X[0], target=np.zeros((5, 5)))
    with pytest.raises(ValueError):
        f(X[0], target=np.full(SHAPE[group], np.nan))


@pytest.mark.parametrize("group", GROUPS)
def test_rollout_converges_and_potential_decreases(fields, group, rng):
    f, _ = fields[group]
    x0 = random_pose(group, rng, 0.8)
    if group == "S2":  # keep away from the antipode, where the field vanishes (boundary of the domain)
        x0 = move("S2", f.target, np.cross(f.target, [1.0, 0.3, 0.1]), 1.0)
    dt = 0.02
    xs = rollout(f, x0, dt=dt, steps=400)
    pot = f.potential(xs)
    assert np.all(np.diff(pot) < 0)
    # Per step: potential(t + dt) = exp(-2 kappa dt) potential(t) + O(dt^2).
    np.testing.assert_allclose(pot[1:] / pot[:-1], np.exp(-2 * f.kappa * dt), atol=2e-3)
    assert pot[-1] < 1e-5 * pot[0]
    np.testing.assert_allclose(f.chart(xs[-1]), 0, atol=1e-2)


def test_s2_velocity_is_tangent(fields, rng):
    f, _ = fields["S2"]
    X = np.stack([random_pose("S2", rng) for _ in range(20)])
    np.testing.assert_allclose(np.einsum("bi,bi->b", f.evaluate(X), X), 0, atol=1e-14)


def test_bad_poses(fields):
    for g, (f, _) in fields.items():
        x = f.target.copy()
        with pytest.raises(ValueError):
            f(np.eye(5))
        with pytest.raises(ValueError):
            f(np.zeros((2, 7)))
        with pytest.raises(ValueError):
            f.evaluate(np.zeros((4,) + SHAPE[g][:-1] + (SHAPE[g][-1] + 1,)))
        bad = x.copy()
        bad.flat[0] = np.nan
        with pytest.raises(liesvf.DomainError):
            f(bad)
        bad = x.copy()
        bad.flat[0] += 1e-3
        with pytest.raises(liesvf.DomainError):
            f.latent(bad)
        with pytest.raises(liesvf.DomainError, match="pose 2"):
            f.potential(np.stack([x, x, bad]))
        with pytest.raises(ValueError, match="pose 1"):
            f.evaluate(np.stack([x, bad, x]))
        with pytest.raises(ValueError):
            f("not a pose")
        with pytest.raises(ValueError):
            f.flow(np.zeros(f.dim + 1))
        with pytest.raises(ValueError):
            f.inverse_flow(np.full(f.dim, np.inf))


def test_bad_files(tmp_path):
    t, m = make_tensors("SE3")
    good = write(tmp_path / "good.safetensors", t, m)
    data = open(good, "rb").read()
    liesvf.VectorField.load(good)
    liesvf.VectorField.from_bytes(data)
    import pathlib
    liesvf.VectorField.load(pathlib.Path(good))

    with pytest.raises(OSError):
        liesvf.VectorField.load(tmp_path / "missing.safetensors")
    for n in (0, 7, 8, 100, len(data) - 1):
        with pytest.raises(liesvf.FormatError):
            liesvf.VectorField.from_bytes(data[:n])
    (tmp_path / "text.safetensors").write_text("hello world, not a field")
    with pytest.raises(ValueError):
        liesvf.VectorField.load(tmp_path / "text.safetensors")

    def bad(what, match=None, **changes):
        tt, mm = dict(t), dict(m)
        for k, v in changes.items():
            if k.startswith("meta_"):
                key = k[5:]
                if v is None:
                    mm.pop(key)
                else:
                    mm[key] = v
            else:
                tt[k.replace("__", ".")] = v
        p = write(tmp_path / f"{what}.safetensors", tt, mm)
        with pytest.raises(liesvf.ModelError, match=match):
            liesvf.VectorField.load(p)

    bad("version", match="newer", meta_format_version="4")
    bad("format", meta_format=None)
    bad("steps", meta_steps="5")
    bad("group", meta_group="SO3")
    w = t["psi.1.weight"].copy()
    bad("sigma", match="sigma_max", psi__1__weight=2 * w)
    w[0, 0] = np.nan
    bad("nan", match="NaN", psi__1__weight=w)
    bad("gamma", match="certificate", psi_scale=np.array([0.95 / (0.25 * 6.0)]), meta_gamma=repr(0.95))
    bad("target", target=np.diag([1.0, 1.0, 1.001, 1.0]))
    bad("shape", psi__0__bias=np.zeros(3))


def test_task_field_and_controller(fields, tmp_path, rng, repo_dir):
    f, _ = fields["SE3"]
    tf = f.task_field()
    assert isinstance(tf, liesvf.TaskSpaceField) and isinstance(tf, liesvf.SE3FieldAdapter)
    np.testing.assert_array_equal(tf.default_target, f.target)
    x, goal = random_pose("SE3", rng), random_pose("SE3", rng, 0.5)
    np.testing.assert_array_equal(tf.twist(x, goal), f(x, target=goal))
    np.testing.assert_array_equal(tf.twist(x), f(x))
    np.testing.assert_array_equal(liesvf.make_task_field(f).twist(x), f(x))
    np.testing.assert_array_equal(liesvf.TaskSpaceField(f).twist(x), f(x))
    with pytest.raises(ValueError):
        tf.twist(np.full((4, 4), np.nan))
    with pytest.raises(ValueError):
        fields["SO3"][0].task_field()
    # A VectorField goes wherever the C++ API takes a TaskSpaceField.
    robot = liesvf.Robot.from_urdf(os.path.join(repo_dir, "urdf", "kuka_lwr4.urdf"), "calib_R_base_link",
                                   "R_endeffector_link")
    ctrl = liesvf.VelocityController(robot, f)
    assert ctrl is not None
    with pytest.raises((TypeError, ValueError)):
        liesvf.VelocityController(robot, fields["SO3"][0])
