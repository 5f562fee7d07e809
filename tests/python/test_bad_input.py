"""Bad input at every Python entry point (the reliability issue; docs/reliability.md), filling the gaps left by the
per-module tests: poses that are not poses for every group's field (every entry NaN / inf / perturbed), hostile
URDF files and strings (cycles, missing links, non-finite numbers, duplicate names), controller targets, states
and times that are not valid, and paths that are not files. The contract: ValueError (a liesvf.Error subclass) for
bad values, OSError for unreadable files, a zero command and a fault flag from the controller; never a crash, a
hang, a silent NaN or another exception type.
"""
import json
import math
import os
import struct
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import liesvf
from liesvf import DomainError, FormatError, IoError, ModelError, ShapeError
from liesvf.lie import SE3

GROUPS = ["SO2", "SO3", "SE2", "SE3", "S2"]
KUKA_Q = np.array([0.3, 0.6, -0.2, -1.2, 0.4, 0.7, 0.1])
BAD = [np.nan, np.inf, -np.inf]


def corpus(repo_dir, group):
    return os.path.join(repo_dir, "tests", "fuzz", "corpus", f"field_{group}.safetensors")


def urdf(repo_dir, name):
    return os.path.join(repo_dir, "tests", "data", "urdf", name)


@pytest.fixture(scope="module")
def fields(repo_dir):
    return {g: liesvf.VectorField.load(corpus(repo_dir, g)) for g in GROUPS}


@pytest.fixture(scope="module")
def kuka(repo_dir):
    return liesvf.Robot.from_urdf(os.path.join(repo_dir, "urdf", "kuka_lwr4.urdf"), "world", "R_endeffector_link")


def run_isolated(code, timeout=20, memory_mb=2048):
    """Runs code in a fresh interpreter with a memory cap and a deadline: a hang or runaway allocation fails the
    test instead of the session. Returns (returncode, stdout); returncode None means the deadline passed."""
    prelude = textwrap.dedent(f"""
        import resource
        resource.setrlimit(resource.RLIMIT_AS, ({memory_mb} << 20, {memory_mb} << 20))
        import liesvf
        """)
    # the child imports the liesvf this process imported (not whatever another test left on sys.path)
    path = os.pathsep.join([os.path.dirname(os.path.dirname(liesvf.__file__)), os.environ.get("PYTHONPATH", "")])
    try:
        r = subprocess.run([sys.executable, "-c", prelude + textwrap.dedent(code)], capture_output=True, text=True,
                           timeout=timeout, env=dict(os.environ, PYTHONPATH=path))
    except subprocess.TimeoutExpired:
        return None, ""
    return r.returncode, r.stdout + r.stderr


# ---- fields: poses ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("group", GROUPS)
def test_every_pose_entry_non_finite_or_perturbed_raises(fields, group):
    f = fields[group]
    T = f.target
    assert np.abs(f(T)).max() == 0  # F(0) = 0: the goal is an equilibrium
    for k in range(T.size):
        for bad in BAD:
            x = T.copy()
            x.flat[k] = bad
            for call in (f, f.latent, f.potential, f.flow_jacobian, f.evaluate):
                with pytest.raises(DomainError):
                    call(x)
            with pytest.raises(DomainError):
                f(T, target=x)
            with pytest.raises(DomainError, match="pose 1"):  # the bad pose of a batch is named
                f.evaluate(np.stack([T, x, T]))
        rows = T.shape[0]
        translation = group in ("SE2", "SE3") and k % rows == rows - 1 and k // rows != rows - 1
        if not translation:  # every other entry is constrained (orthonormal, unit, homogeneous row)
            x = T.copy()
            x.flat[k] += 1e-2
            with pytest.raises(DomainError):
                f(x)


@pytest.mark.parametrize("group", GROUPS)
def test_pose_shapes_and_types(fields, group):
    f = fields[group]
    shape = f.pose_shape
    for bad_shape in [(), (1,), shape[:-1], shape + (1,), (shape[0] + 1,) + shape[1:], (2,) + shape[:-1] + (7,)]:
        if bad_shape == shape:
            continue
        with pytest.raises(ShapeError):
            f(np.zeros(bad_shape))
    with pytest.raises(ValueError):
        f("not a pose")
    with pytest.raises(ValueError):
        f(np.full(shape, None))
    assert f.evaluate(np.zeros((0,) + shape)).shape == (0, f.velocity_dim)
    with pytest.raises(ShapeError):
        f(f.target, target=np.stack([f.target, f.target]))


def test_task_field_refuses_bad_poses(fields):
    tf = fields["SE3"].task_field()
    H = np.eye(4)
    for k in range(16):
        for bad in BAD:
            X = H.copy()
            X.flat[k] = bad
            with pytest.raises(ValueError):
                tf.twist(X)
            with pytest.raises(ValueError):
                tf.twist(H, X)
    with pytest.raises(ValueError):
        tf.twist(np.eye(3))


# ---- fields: files ------------------------------------------------------------------------------------------


def test_paths_that_are_not_regular_files(tmp_path, repo_dir):
    fifo = tmp_path / "field.safetensors"
    os.mkfifo(fifo)
    # In a child: opening a FIFO for reading would block the caller forever.
    code = f"""
        for p in [{str(fifo)!r}, "/dev/zero", "/dev/null", {str(tmp_path)!r}, "", "/nonexistent/x.safetensors"]:
            try:
                liesvf.VectorField.load(p)
                print("LOADED", p)
            except OSError:
                pass
        print("done")
        """
    rc, out = run_isolated(code)
    assert rc == 0 and out.strip() == "done", (rc, out)
    with pytest.raises(IoError):
        liesvf.VectorField.load(tmp_path)
    with pytest.raises(TypeError):
        liesvf.VectorField.load(None)
    empty = tmp_path / "empty.safetensors"
    empty.write_bytes(b"")
    with pytest.raises(FormatError):
        liesvf.VectorField.load(empty)


def test_path_with_embedded_nul_is_refused(repo_dir):
    with pytest.raises((ValueError, OSError)):
        liesvf.VectorField.load(corpus(repo_dir, "SE3") + "\0.bak")


def _with_kappa(repo_dir, kappa):
    data = open(corpus(repo_dir, "SE3"), "rb").read()
    n = struct.unpack("<Q", data[:8])[0]
    begin = json.loads(data[8:8 + n])["kappa"]["data_offsets"][0]
    at = 8 + n + begin
    return data[:at] + struct.pack("<d", kappa) + data[at + 8:]


def test_overflowing_field_reaches_the_controller_as_a_fault(repo_dir, kuka):
    # kappa is bounded at load (<= 1e6): overflow needs a target absurdly far away (z_dot = -kappa z = inf)
    for kappa in (1.0, 1e6):
        H = kuka.fk(KUKA_Q)
        H[0, 3] = H[0, 3] + 2.0 if kappa == 1.0 else 1e303
        f = liesvf.VectorField.from_bytes(_with_kappa(repo_dir, kappa))
        c = liesvf.VelocityController(kuka, f)
        c.set_target(H, t=0.0)
        out = c.update(KUKA_Q, t=0.0)
        assert np.all(np.isfinite(out))
        if kappa == 1.0:
            assert c.fault == liesvf.Fault.none and np.linalg.norm(out) > 0
        else:
            assert c.fault == liesvf.Fault.field_failed and np.all(out == 0)


def test_overflowing_field_never_returns_a_silent_nan(repo_dir):
    try:
        f = liesvf.VectorField.from_bytes(_with_kappa(repo_dir, sys.float_info.max))
    except ModelError:
        return
    H = np.eye(4)
    H[0, 3] = 2.0
    try:
        v = f(H)
    except DomainError:
        return
    assert np.all(np.isfinite(v))


def test_far_away_pose_never_returns_a_silent_nan(repo_dir):
    f = liesvf.VectorField.load(os.path.join(repo_dir, "tests", "data", "fields", "exported_se3.safetensors"))
    H = np.eye(4)
    H[0, 3] = 1.7e308
    try:
        v = f(H)
    except DomainError:
        return
    assert np.all(np.isfinite(v))


# ---- URDFs --------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name, base, tip, exc", [
    ("bad_cycle_no_root.urdf", "a", "b", FormatError),
    ("bad_missing_link.urdf", "base", "l1", FormatError),
    ("bad_zero_axis.urdf", "base", "tip", ModelError),
])
def test_broken_urdf_files(repo_dir, name, base, tip, exc):
    with pytest.raises(exc):
        liesvf.Robot.from_urdf(urdf(repo_dir, name), base, tip)


LIMIT = '<limit lower="-1" upper="1" velocity="1" effort="1"/>'


def _robot(body, links=("r", "a")):
    return "<robot name='x'>" + "".join(f"<link name='{n}'/>" for n in links) + body + "</robot>"


def _joint(parent="r", child="a", axis="0 0 1", limit=LIMIT, extra="", type_="revolute"):
    return (f"<joint name='j' type='{type_}'><parent link='{parent}'/><child link='{child}'/>"
            f"<axis xyz='{axis}'/>{limit}{extra}</joint>")


@pytest.mark.parametrize("xml, exc", [
    (_robot(_joint(), links=("r", "a", "a")), FormatError),                    # duplicate link
    (_robot(_joint(), links=("r", "s", "a")), FormatError),                    # two roots
    (_robot(_joint(parent="ghost")), FormatError),                             # missing parent link
    (_robot(_joint(child="ghost")), FormatError),                              # missing child link
    (_robot(_joint(limit=LIMIT.replace('"-1"', '"nan"'))), FormatError),       # NaN limit
    (_robot(_joint(limit=LIMIT.replace('"1" velocity', '"inf" velocity'))), FormatError),
    (_robot(_joint(limit=LIMIT.replace('velocity="1"', 'velocity="nan"'))), FormatError),
    (_robot(_joint(axis="nan 0 1")), FormatError),
    (_robot(_joint(axis="0 0")), FormatError),
    (_robot(_joint(axis="0 0 0")), ModelError),
    (_robot(_joint(axis="1e-320 0 0")), ModelError),                           # normalises to garbage
    (_robot(_joint(extra="<origin xyz='0 inf 0'/>")), FormatError),
    (_robot(_joint(type_="floating")), ModelError),
    (_robot(_joint(type_="screw")), FormatError),
    ("\x00\x01 not xml", FormatError),
    ("<robot name='x'><link name='r'/>", FormatError),                           # truncated
])
def test_hostile_urdf_strings(xml, exc):
    with pytest.raises(exc):
        liesvf.Robot.from_urdf_string(xml, "r", "a")


@pytest.mark.parametrize("name, tip", [("bad_cycle.urdf", "l2"), ("bad_self_loop.urdf", "l1")])
def test_cycles_are_refused_not_walked_forever(repo_dir, name, tip):
    code = f"""
        try:
            liesvf.Robot.from_urdf({urdf(repo_dir, name)!r}, "base", {tip!r})
            print("LOADED")
        except ValueError:
            print("refused")
        """
    rc, out = run_isolated(code, timeout=30, memory_mb=1024)  # "forever" vs < 1 s; slack for a loaded CI machine
    assert rc == 0 and out.strip() == "refused", (rc, out[-300:])


def test_axis_whose_norm_overflows(repo_dir):
    try:
        r = liesvf.Robot.from_urdf(urdf(repo_dir, "bad_huge_axis.urdf"), "base", "tip")
    except ModelError:
        return
    R = r.fk(np.array([0.5]))[:3, :3]
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)


# ---- controller ---------------------------------------------------------------------------------------------


def test_targets_that_are_not_rigid_are_refused_and_the_old_target_stays(fields, kuka):
    c = liesvf.VelocityController(kuka, fields["SE3"])
    H = kuka.fk(KUKA_Q)
    H[0, 3] += 0.1
    c.set_target(H, t=0.0)
    c.update(KUKA_Q, t=0.0)
    assert c.fault == liesvf.Fault.none
    bad = []
    for k in range(16):
        for v in BAD:
            B = H.copy()
            B.flat[k] = v
            bad.append(B)
        if k % 4 != 3 or k // 4 == 3:  # not a translation entry
            B = H.copy()
            B.flat[k] += 1e-3
            bad.append(B)
    mirror = H.copy()
    mirror[:3, 2] *= -1
    bad += [mirror, 2 * H, np.zeros((4, 4))]
    for B in bad:
        with pytest.raises(DomainError):
            c.set_target(B, t=0.0)
        c.update(KUKA_Q, t=0.0)
        assert c.fault == liesvf.Fault.none
        np.testing.assert_array_equal(c.target, H)
    for B in [np.eye(3), np.eye(4)[None], np.eye(4).ravel(), "H", None]:
        with pytest.raises(ValueError):
            c.set_target(B, t=0.0)
    for t in [math.nan, math.inf, -math.inf]:
        with pytest.raises(DomainError):
            c.set_target(H, t=t)


def test_bad_states_and_times_give_a_fault_and_a_zero_command(fields, kuka):
    c = liesvf.VelocityController(kuka, fields["SE3"])
    H = kuka.fk(KUKA_Q)
    H[1, 3] += 0.1
    c.set_target(H, t=0.0)

    def expect(out, fault):
        assert c.fault == fault
        assert out.shape == (7,) and np.all(out == 0)
        c.clear_fault()
        assert np.linalg.norm(c.update(KUKA_Q, t=0.0)) > 0 and c.fault == liesvf.Fault.none

    for i in range(7):
        for v in BAD:
            q = KUKA_Q.copy()
            q[i] = v
            expect(c.update(q, t=0.0), liesvf.Fault.state_not_finite)
    for n in (0, 6, 8, 17):
        expect(c.update(np.zeros(n), t=0.0), liesvf.Fault.state_size)
    for t in [math.nan, math.inf, -math.inf]:
        expect(c.update(KUKA_Q, t=t), liesvf.Fault.time_invalid)
        expect(c.update(KUKA_Q, t=0.0, state_stamp=t), liesvf.Fault.time_invalid)
    for q in [np.zeros((2, 7)), "q", [["a"] * 7]]:
        with pytest.raises(ValueError):
            c.update(q, t=0.0)


def test_time_of_the_wrong_type(fields, kuka):
    c = liesvf.VelocityController(kuka, fields["SE3"])
    with pytest.raises((TypeError, ValueError)):
        c.update(KUKA_Q, t="now")


def test_training_side_errors_are_typed_as_in_cpp():
    """StableVectorField and the group table raise the C++ error types (all ValueError): an unknown group is a
    ModelError (as group_from_name), a target of the wrong shape a ShapeError, a NaN or non-rigid target a
    DomainError."""
    from liesvf import groups
    from liesvf.field.chart import _group
    from liesvf.field.model import StableVectorField

    for check in (groups.check_group, _group):
        with pytest.raises(ModelError, match="unknown group"):
            check("SE4")
    with pytest.raises(ShapeError, match="shape"):
        StableVectorField("SO3", target=np.eye(4))
    bad = np.eye(4)
    bad[0, 0] = np.nan
    with pytest.raises(DomainError, match="NaN"):
        StableVectorField("SE3", target=bad)
    with pytest.raises(DomainError, match="orthonormal"):
        StableVectorField("SE3", target=np.diag([1.0, 1.0, -1.0, 1.0]))
    with pytest.raises(DomainError, match="unit"):
        StableVectorField("S2", target=[0.0, 0.0, 2.0])
