"""Hypothesis property tests (the reliability issue; docs/reliability.md).

The Lie API (liesvf.lie): exp/log round trips for every group, J_l = Ad(Exp(xi)) J_r, J_r(xi) = J_l(-xi), the
closed-form inverses, hat/vee, inverse/compose/act, Ad as conjugation, S2 exp/log at random base points; and bad
input anywhere (NaN / inf at any position, wrong trailing shapes, non-orthonormal rotations, bad homogeneous rows)
raises ValueError (liesvf.ShapeError / liesvf.DomainError), never anything else.

The loader (liesvf.VectorField.from_bytes / load): random byte-level and JSON-level mutations of a valid file
exported by liesvf.field.model.StableVectorField either load a field that is still valid (zero at its own target, where
F(0) = 0; elsewhere a finite velocity or a DomainError, never a silent inf/NaN) or raise ValueError
(liesvf.FormatError / ModelError); any header-length field but the true one is a FormatError. Conventions: docs/conventions.md.
"""
import json
import struct

import numpy as np
import pytest

import liesvf
from liesvf import DomainError, FormatError, ModelError, ShapeError
from liesvf.lie import S2, SE2, SE3, SO2, SO3

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, assume, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from hypothesis.extra.numpy import arrays  # noqa: E402

PI = np.pi
FAST = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
GROUPS = {"SO2": SO2, "SO3": SO3, "SE2": SE2, "SE3": SE3}
DIM = {"SO2": 1, "SO3": 3, "SE2": 3, "SE3": 6}
ROT = {"SO2": slice(0, 1), "SO3": slice(0, 3), "SE2": slice(2, 3), "SE3": slice(3, 6)}  # rotation coordinates
POSE = {"SO2": (2, 2), "SO3": (3, 3), "SE2": (3, 3), "SE3": (4, 4)}


def _floats(lo, hi):
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


@st.composite
def tangents(draw, name, max_angle=PI - 1e-6):
    """A tangent vector of the group with rotation angle < max_angle (inside the chart of Log)."""
    xi = draw(arrays(np.float64, DIM[name], elements=_floats(-3.0, 3.0)))
    r = xi[ROT[name]]
    t = np.linalg.norm(r)
    if t > max_angle:
        xi[ROT[name]] = r / t * draw(_floats(0.0, max_angle))
    return xi[0] if name == "SO2" else xi


def _vec(name, xi):
    return np.atleast_1d(xi) if name == "SO2" else xi


def _ad(G, X):
    return np.atleast_2d(G.adjoint(X))


def _close(a, b, tol):
    a, b = np.asarray(a, float), np.asarray(b, float)
    assert a.shape == b.shape
    assert np.all(np.isfinite(a)), a
    err = np.abs(a - b).max() / max(1.0, np.abs(b).max())
    assert err <= tol, (err, a, b)


# ----------------------------------------------------------------------------------------------------------------
# Lie groups


@pytest.mark.parametrize("name", list(GROUPS))
@FAST
@given(data=st.data())
def test_exp_log_round_trips(name, data):
    G = GROUPS[name]
    xi = data.draw(tangents(name, max_angle=PI - 1e-4))
    X = G.exp(xi)
    assert G.is_valid(X)
    _close(_vec(name, G.log(X)), _vec(name, xi), 1e-9)
    # exp(log(X)) = X for any element, including rotation angles at or near pi
    Y = G.exp(data.draw(tangents(name, max_angle=PI)))
    _close(G.exp(G.log(Y)), Y, 1e-12)
    # hat / vee
    _close(_vec(name, G.vee(G.hat(xi))), _vec(name, xi), 0)


@pytest.mark.parametrize("name", list(GROUPS))
@FAST
@given(data=st.data())
def test_jacobian_identities(name, data):
    G = GROUPS[name]
    xi = data.draw(tangents(name))
    d = DIM[name]
    Jl, Jr = np.atleast_2d(G.left_jacobian(xi)), np.atleast_2d(G.right_jacobian(xi))
    _close(Jl, _ad(G, G.exp(xi)) @ Jr, 1e-12)  # J_l = Ad(Exp(xi)) J_r
    _close(Jr, np.atleast_2d(G.left_jacobian(-xi)), 1e-14)  # J_r(xi) = J_l(-xi)
    # the closed-form inverses (the cot(theta/2) form grows like 1/(pi - theta): margin in the tolerance)
    xi = data.draw(tangents(name, max_angle=PI - 1e-2))
    Jl, Jr = np.atleast_2d(G.left_jacobian(xi)), np.atleast_2d(G.right_jacobian(xi))
    _close(Jl @ np.atleast_2d(G.left_jacobian_inv(xi)), np.eye(d), 1e-10)
    _close(np.atleast_2d(G.right_jacobian_inv(xi)) @ Jr, np.eye(d), 1e-10)


@pytest.mark.parametrize("name", list(GROUPS))
@FAST
@given(data=st.data())
def test_inverse_compose_act_adjoint(name, data):
    G = GROUPS[name]
    A, B, C = (G.exp(data.draw(tangents(name, max_angle=PI))) for _ in range(3))
    n = POSE[name][0]
    _close(G.compose(A, G.inverse(A)), np.eye(n), 1e-12)
    _close(G.inverse(G.compose(A, B)), G.compose(G.inverse(B), G.inverse(A)), 1e-12)
    _close(G.compose(G.compose(A, B), C), G.compose(A, G.compose(B, C)), 1e-12)
    _close(G.compose(A, B), A @ B, 1e-15)
    pdim = 2 if name in ("SO2", "SE2") else 3
    p = data.draw(arrays(np.float64, pdim, elements=_floats(-5.0, 5.0)))
    _close(G.act(G.compose(A, B), p), G.act(A, G.act(B, p)), 1e-12)
    # Ad(X) xi is the conjugation: Exp(Ad(X) xi) = X Exp(xi) X^-1, hat(Ad xi) = X hat(xi) X^-1
    xi = data.draw(tangents(name))
    adxi = _ad(G, A) @ _vec(name, xi)
    adxi = adxi[0] if name == "SO2" else adxi
    _close(G.exp(adxi), A @ G.exp(xi) @ G.inverse(A), 1e-11)
    _close(G.hat(adxi), A @ G.hat(xi) @ G.inverse(A), 1e-12)


@st.composite
def unit3(draw):
    v = draw(arrays(np.float64, 3, elements=_floats(-1.0, 1.0)))
    n = np.linalg.norm(v)
    if n < 1e-3:  # the poles, exactly, are special cases of the basis
        return np.array([0.0, 0.0, draw(st.sampled_from([1.0, -1.0]))])
    return v / n


@settings(max_examples=150, deadline=None)
@given(b=unit3(), v=arrays(np.float64, 2, elements=_floats(-3.0, 3.0)), x=unit3())
def test_s2_exp_log_at_random_bases(b, v, x):
    if np.linalg.norm(v) > PI - 1e-4:
        v = v / np.linalg.norm(v) * (PI - 1e-4)
    y = S2.exp(v, b)
    assert abs(np.linalg.norm(y) - 1) < 1e-14
    _close(S2.log(y, b), v, 1e-9)
    # geodesic distance = |v|
    assert abs(np.arccos(np.clip(y @ b, -1, 1)) - np.linalg.norm(v)) < 1e-7
    E = S2.tangent_basis(b)
    _close(E.T @ E, np.eye(2), 1e-14)
    _close(E.T @ b, np.zeros(2), 1e-14)
    _close(S2.base_rotation(b)[:, 2], b, 1e-15)
    # exp_b(log_b(x)) = x away from the antipode
    assume(x @ b > -1 + 1e-6)
    _close(S2.exp(S2.log(x, b), b), x, 1e-9)


# ---- bad inputs -------------------------------------------------------------------------------------------------


def _raises_value_error(fn, *args, exc=ValueError):
    with pytest.raises(exc) as e:
        fn(*args)
    assert str(e.value)
    return e.value


_POSE_FNS = ("log", "adjoint", "inverse")
_TANGENT_FNS = ("exp", "hat", "left_jacobian", "right_jacobian", "left_jacobian_inv", "right_jacobian_inv")


@pytest.mark.parametrize("name", list(GROUPS))
@FAST
@given(data=st.data())
def test_non_finite_anywhere_raises_domain_error(name, data):
    G = GROUPS[name]
    bad = data.draw(st.sampled_from([np.nan, np.inf, -np.inf]))
    batch = data.draw(st.integers(0, 3))
    xs = np.stack([_vec(name, data.draw(tangents(name))) for _ in range(batch + 1)])
    k = data.draw(st.integers(0, xs.size - 1))
    xs.flat[k] = bad
    xs = xs[..., 0] if name == "SO2" else xs
    for fn in _TANGENT_FNS:
        e = _raises_value_error(getattr(G, fn), xs, exc=DomainError)
        if batch:  # the bad element of a batch is named
            assert f"[{k // DIM[name]}]" in str(e), str(e)
    Xs = np.stack([G.exp(data.draw(tangents(name))) for _ in range(batch + 1)])
    Xs.flat[data.draw(st.integers(0, Xs.size - 1))] = bad
    for fn in _POSE_FNS:
        _raises_value_error(getattr(G, fn), Xs, exc=DomainError)
    _raises_value_error(G.compose, Xs, np.eye(POSE[name][0]), exc=DomainError)
    pdim = 2 if name in ("SO2", "SE2") else 3
    _raises_value_error(G.act, Xs, np.zeros(pdim), exc=DomainError)
    assert not np.any(G.is_valid(Xs[np.isnan(Xs).any(axis=(-1, -2)) | np.isinf(Xs).any(axis=(-1, -2))]))


@pytest.mark.parametrize("name", list(GROUPS))
@FAST
@given(data=st.data())
def test_non_orthonormal_rotations_and_bad_rows_raise_domain_error(name, data):
    G = GROUPS[name]
    X = G.exp(data.draw(tangents(name, max_angle=PI)))
    n = POSE[name][0]
    r = 2 if name in ("SO2", "SE2") else 3  # the rotation block
    E = data.draw(arrays(np.float64, (r, r), elements=_floats(-1.0, 1.0)))
    eps = data.draw(st.sampled_from([1e-4, 1e-3, 1e-1]))
    Y = X.copy()
    Y[:r, :r] += eps * E
    R = Y[:r, :r]
    err = max(np.abs(R.T @ R - np.eye(r)).max(), abs(np.linalg.det(R) - 1))
    if err > 1e-5:  # well above the 1e-6 tolerance, whatever norm it uses
        for fn in _POSE_FNS:
            _raises_value_error(getattr(G, fn), Y, exc=DomainError)
        assert not G.is_valid(Y)
    # scaled or reflected rotations are never valid
    s = data.draw(st.sampled_from([0.0, 0.5, 1.0 + 1e-4, 2.0, -1.0]))
    Z = X.copy()
    Z[:r, :r] *= s
    if name in ("SO2", "SE2") and s == -1.0:  # -R is a rotation in 2-D (by pi)
        Z[:r, 0] *= -1  # a reflection instead
    _raises_value_error(G.log, Z, exc=DomainError)
    if n > r:  # homogeneous bottom row
        W = X.copy()
        W[n - 1, data.draw(st.integers(0, n - 1))] += data.draw(st.sampled_from([1e-3, -0.5, 1.0]))
        for fn in _POSE_FNS:
            _raises_value_error(getattr(G, fn), W, exc=DomainError)


@pytest.mark.parametrize("name", list(GROUPS))
@FAST
@given(data=st.data())
def test_wrong_shapes_raise_shape_error(name, data):
    G = GROUPS[name]
    n = POSE[name][0]
    shape = tuple(data.draw(st.lists(st.integers(1, 6), min_size=1, max_size=3)))
    assume(shape[-2:] != (n, n))
    _raises_value_error(G.log, np.ones(shape), exc=ShapeError)
    tshape = tuple(data.draw(st.lists(st.integers(1, 7), min_size=1, max_size=3)))
    if name != "SO2":  # SO2 tangents are scalars: any shape is a batch of angles
        assume(tshape[-1] != DIM[name])
        _raises_value_error(G.exp, np.zeros(tshape), exc=ShapeError)
        _raises_value_error(G.left_jacobian, np.zeros(tshape), exc=ShapeError)
    b1, b2 = data.draw(st.integers(2, 4)), data.draw(st.integers(2, 4))
    assume(b1 != b2)
    I = np.eye(n)
    _raises_value_error(G.compose, np.tile(I, (b1, 1, 1)), np.tile(I, (b2, 1, 1)), exc=ShapeError)


@settings(max_examples=100, deadline=None)
@given(x=arrays(np.float64, 3, elements=_floats(-2.0, 2.0)), b=unit3(), bad=st.sampled_from([np.nan, np.inf]),
       k=st.integers(0, 2))
def test_s2_bad_points_raise_domain_error(x, b, bad, k):
    if abs(np.linalg.norm(x) - 1) > 1e-5:
        _raises_value_error(S2.log, x, b, exc=DomainError)
        _raises_value_error(S2.tangent_basis, x, exc=DomainError)
        assert not S2.is_valid(x)
    y = b.copy()
    y[k] = bad
    _raises_value_error(S2.log, b, y, exc=DomainError)
    _raises_value_error(S2.exp, np.zeros(2), y, exc=DomainError)
    _raises_value_error(S2.exp, np.array([bad, 0.0]), b, exc=DomainError)
    _raises_value_error(S2.log, np.zeros(2), b, exc=ShapeError)


# ----------------------------------------------------------------------------------------------------------------
# the loader


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    torch = pytest.importorskip("torch")
    from liesvf.field.model import StableVectorField

    torch.manual_seed(0)
    path = tmp_path_factory.mktemp("properties") / "se3.safetensors"
    StableVectorField("SE3", bounds=0.5, hidden=8, steps=3).export(path)
    data = path.read_bytes()
    field = liesvf.VectorField.from_bytes(data)
    assert field.group == "SE3"
    return data, path.parent


def _header(data):
    n = struct.unpack("<Q", data[:8])[0]
    return n, json.loads(data[8:8 + n]), data[8 + n:]


def _check_loads_or_value_error(data, poses):
    """Either a valid field (zero at its own target: F(0) = 0; at other poses a finite velocity or a DomainError,
    never a silent inf/NaN) or a typed ValueError from the loader."""
    try:
        f = liesvf.VectorField.from_bytes(data)
    except (FormatError, ModelError) as e:
        assert isinstance(e, ValueError) and str(e)
        return False
    assert f.group == "SE3"
    assert np.abs(f(f.target)).max() <= 1e-12  # exactly 0 unless the target's R^T R is off I by rounding
    try:
        v = f.evaluate(poses)
    except DomainError as e:  # e.g. a mutated target so far away that the velocity overflows
        assert "not finite" in str(e), str(e)
        return True
    assert np.all(np.isfinite(v))
    return True


_POSES = np.stack([SE3.exp(x) for x in np.random.default_rng(3).normal(scale=0.3, size=(8, 6))])


@st.composite
def byte_mutations(draw, data):
    b = bytearray(data)
    for _ in range(draw(st.integers(1, 8))):
        kind = draw(st.sampled_from(["flip", "set", "insert", "delete", "truncate", "duplicate"]))
        if not b:
            break
        i = draw(st.integers(0, len(b) - 1))
        if kind == "flip":
            b[i] ^= 1 << draw(st.integers(0, 7))
        elif kind == "set":
            b[i] = draw(st.integers(0, 255))
        elif kind == "insert":
            b[i:i] = draw(st.binary(min_size=1, max_size=16))
        elif kind == "delete":
            del b[i:i + draw(st.integers(1, 16))]
        elif kind == "truncate":
            del b[i:]
        else:
            j = draw(st.integers(i, min(len(b), i + 64)))
            b[j:j] = b[i:j]
    return bytes(b)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(data=st.data())
def test_byte_mutations_load_or_raise_value_error(exported, data):
    good, _ = exported
    _check_loads_or_value_error(data.draw(byte_mutations(good)), _POSES)


# JSON values a corrupted header might contain.
_json_values = st.recursive(
    st.none() | st.booleans() | st.integers(-2**70, 2**70) | st.floats(allow_nan=False)
    | st.text(max_size=12) | st.sampled_from(["F64", "F32", "I64", "SE3", "1", "2", "nan", "1e999", ""]),
    lambda c: st.lists(c, max_size=4) | st.dictionaries(st.text(max_size=6), c, max_size=3),
    max_leaves=8)


def _paths(obj, prefix=()):
    yield prefix
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _paths(v, prefix + (i,))


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_header_mutations_load_or_raise_value_error(exported, data):
    good, _ = exported
    _, header, buf = _header(good)
    paths = [p for p in _paths(header) if p]
    for _ in range(data.draw(st.integers(1, 3))):
        path = data.draw(st.sampled_from(paths))
        parent = header
        for key in path[:-1]:
            parent = parent[key]
        action = data.draw(st.sampled_from(["replace", "delete", "add"]))
        try:
            if action == "replace":
                parent[path[-1]] = data.draw(_json_values)
            elif action == "delete":
                del parent[path[-1]]
            elif isinstance(parent, dict):
                parent[data.draw(st.text(max_size=8))] = data.draw(_json_values)
            else:
                parent.append(data.draw(_json_values))
        except (KeyError, IndexError, TypeError):
            pass  # the path went away with an earlier edit
        paths = [p for p in _paths(header) if p]
        if not paths:
            break
    text = json.dumps(header).encode()
    if data.draw(st.booleans()):
        text += b" " * data.draw(st.integers(0, 7))  # safetensors pads headers with spaces
    _check_loads_or_value_error(struct.pack("<Q", len(text)) + text + buf, _POSES)


@settings(max_examples=200, deadline=None)
@given(n=st.one_of(st.integers(0, 2**64 - 1), st.integers(0, 4096), st.integers(2**60, 2**64 - 1)))
def test_every_wrong_header_length_is_a_format_error(exported, n):
    good, _ = exported
    true_n = struct.unpack("<Q", good[:8])[0]
    assume(n != true_n)
    with pytest.raises(FormatError):
        liesvf.VectorField.from_bytes(struct.pack("<Q", n) + good[8:])


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_load_from_disk_of_mutated_files(exported, data):
    good, d = exported
    bad = data.draw(byte_mutations(good))
    path = d / "mutated.safetensors"
    path.write_bytes(bad)
    try:
        f = liesvf.VectorField.load(path)
    except (FormatError, ModelError):
        return
    assert np.abs(f(f.target)).max() <= 1e-12


def test_valid_file_loads_and_the_mutation_checks_can_fail(exported):
    """The property tests above are not vacuous: the unmodified file loads, and obvious breakages are caught."""
    good, _ = exported
    assert _check_loads_or_value_error(good, _POSES)
    n, header, buf = _header(good)
    header["__metadata__"]["format_version"] = "4"
    text = json.dumps(header).encode()
    with pytest.raises(ModelError, match="format_version"):
        liesvf.VectorField.from_bytes(struct.pack("<Q", len(text)) + text + buf)
    assert not _check_loads_or_value_error(good[:-1], _POSES)
