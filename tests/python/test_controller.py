"""liesvf.VelocityController / LogLinearField / control.simulate from Python.

Independent references: Pinocchio for FK and the [v; w] Jacobian (LOCAL_WORLD_ALIGNED at the tip frame), numpy's
pinv / lstsq for the inverse, pin.log3 for the rotation error.
"""
import os
import threading

import numpy as np
import pinocchio as pin
import pytest

import liesvf
from liesvf import control

KUKA_GOAL = np.array([0.3, 0.6, -0.2, -1.2, 0.4, 0.7, 0.1])
PLANAR_GOAL = np.array([0.4, 0.5, -0.6, 0.7, 0.3])
ARMS = {
    "kuka": ("kuka_lwr4.urdf", "world", "R_endeffector_link", KUKA_GOAL),
    "planar5": ("planar5_robot.urdf", "world", "link_ee", PLANAR_GOAL),
}


class Arm:
    def __init__(self, repo_dir, name):
        fname, base, tip, goal = ARMS[name]
        path = os.path.join(repo_dir, "urdf", fname)
        self.robot = liesvf.Robot.from_urdf(path, base, tip)
        self.model = pin.buildModelFromUrdf(path)
        self.data = self.model.createData()
        self.fid = self.model.getFrameId(tip)
        self.goal = goal
        assert list(self.model.names)[1:] == list(self.robot.joint_names)

    def fk(self, q):
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.fid].homogeneous.copy()

    def jac(self, q):
        pin.framesForwardKinematics(self.model, self.data, q)
        return pin.computeFrameJacobian(self.model, self.data, q, self.fid, pin.LOCAL_WORLD_ALIGNED)


@pytest.fixture(scope="module")
def kuka(repo_dir):
    return Arm(repo_dir, "kuka")


@pytest.fixture(scope="module")
def planar(repo_dir):
    return Arm(repo_dir, "planar5")


def reference_twist(X, H, kp, kr):
    R, RH = X[:3, :3], H[:3, :3]
    return np.concatenate([-kp * (X[:3, 3] - H[:3, 3]), -kr * RH @ pin.log3(RH.T @ R)])


def errors(X, H):
    return np.linalg.norm(X[:3, 3] - H[:3, 3]), np.linalg.norm(pin.log3(H[:3, :3].T @ X[:3, :3]))


def test_field_matches_formula(kuka, rng):
    H = kuka.fk(KUKA_GOAL)
    f = liesvf.LogLinearField(1.3, 0.7, H)
    assert np.allclose(f.default_target, H) and np.allclose(f.target, H)
    for _ in range(20):
        X = kuka.fk(KUKA_GOAL + rng.uniform(-1, 1, 7))
        assert np.allclose(f.twist(X), reference_twist(X, H, 1.3, 0.7), atol=1e-12)
    with pytest.raises(ValueError):
        liesvf.LogLinearField(-1.0, 1.0)
    with pytest.raises(ValueError):
        liesvf.LogLinearField(1.0, 1.0, np.zeros((4, 4)))
    with pytest.raises(ValueError):
        liesvf.LogLinearField(1.0, 1.0, np.eye(3))


def test_command_is_pinocchio_pseudo_inverse(kuka, rng):
    checked = 0
    for _ in range(30):
        q = KUKA_GOAL + rng.uniform(-0.5, 0.5, 7)
        H = kuka.fk(q + rng.uniform(-0.2, 0.2, 7))
        J = kuka.jac(q)
        if np.linalg.svd(J, compute_uv=False).min() < 0.06:  # outside the damped band only
            continue
        field = liesvf.LogLinearField(1.0, 1.0, H)
        c = liesvf.VelocityController(kuka.robot, field, velocity_limits=np.full(7, np.inf))
        cmd = c.update(q, t=0.0)
        xi = reference_twist(kuka.fk(q), H, 1.0, 1.0)
        assert np.allclose(J @ cmd, xi, atol=1e-9)
        assert np.allclose(cmd, np.linalg.pinv(J) @ xi, atol=1e-9)  # minimum norm
        assert np.allclose(c.pose, kuka.fk(q), atol=1e-12)
        assert c.fault == liesvf.Fault.none and c.damping == 0.0
        checked += 1
    assert checked > 15


def test_damped_near_singularity_is_bounded(kuka):
    # q = 0 is the stretched arm: singular. The command stays finite and bounded.
    q = np.zeros(7)
    H = kuka.fk(KUKA_GOAL)
    c = liesvf.VelocityController(kuka.robot, liesvf.LogLinearField(1.0, 1.0, H), damping=0.1,
                                  singular_threshold=0.1, velocity_limits=np.full(7, np.inf))
    cmd = c.update(q, t=0.0)
    xi = reference_twist(kuka.fk(q), H, 1.0, 1.0)
    assert np.all(np.isfinite(cmd))
    assert c.min_singular_value < 1e-6 and c.damping == pytest.approx(0.1)
    assert np.linalg.norm(cmd) <= np.linalg.norm(xi) / 0.1  # gain <= max(1/(2 lambda), 1/eps) = 10
    # Less task error than doing nothing (damping does not reverse the motion).
    assert (kuka.jac(q) @ cmd) @ xi > 0


def test_limits_respected(kuka):
    lim = kuka.robot.joint_limits
    q = KUKA_GOAL.copy()
    q[3] = lim.lower[3] + 0.01  # at the margin
    H = kuka.fk(q - np.array([0, 0, 0, 0.3, 0, 0, 0]) + np.array([0, 0.2, 0, 0, 0, 0, 0]))
    c = liesvf.VelocityController(kuka.robot, liesvf.LogLinearField(5.0, 5.0, H), position_margin=0.01,
                                  velocity_scale=0.5, period=0.01)
    cmd = c.update(q, t=0.0)
    assert cmd[3] == 0.0 and c.locked_joints >= 1
    assert np.all(np.abs(cmd) <= 0.5 * lim.velocity * (1 + 1e-12))
    assert np.allclose(c.velocity_limits, 0.5 * lim.velocity)


@pytest.mark.parametrize("name", ["kuka", "planar5"])
def test_simulate_converges_from_random_starts(repo_dir, name, rng):
    arm = Arm(repo_dir, name)
    lim = arm.robot.joint_limits
    H = arm.fk(arm.goal)
    field = liesvf.LogLinearField(2.5, 2.5, H)
    converged = 0
    for _ in range(20):
        q0 = arm.goal + rng.uniform(-0.5, 0.5, arm.goal.size)
        tr = control.simulate(arm.robot, field, q0, rate=200.0, seconds=6.0, clamp=False, position_margin=0.01)
        n = 6 * 200 + 1
        assert tr["t"].shape == (n,) and tr["q"].shape == (n, arm.goal.size) and tr["pose"].shape == (n, 6)
        assert tr["command"].shape == (n, arm.goal.size) and tr["target"].shape == (n, 4, 4)
        assert np.all(tr["fault"] == "none")
        assert np.all(tr["q"] >= lim.lower) and np.all(tr["q"] <= lim.upper)
        Xf = arm.fk(tr["q"][-1])
        pe, re = errors(Xf, H)
        assert pe == pytest.approx(tr["position_error"][-1], abs=1e-12)
        assert re == pytest.approx(tr["rotation_error"][-1], abs=1e-9)
        converged += pe <= 1e-3 and re <= 1e-3
        # The recorded pose is FK of the recorded q (xyz + rotation vector), checked on a few rows.
        for k in (0, n // 2):
            X = arm.fk(tr["q"][k])
            assert np.allclose(tr["pose"][k, :3], X[:3, 3], atol=1e-12)
            assert np.allclose(pin.exp3(tr["pose"][k, 3:]), X[:3, :3], atol=1e-9)
    assert converged >= 19


def test_target_changes_and_pushes_in_simulate(kuka, rng):
    H1 = kuka.fk(KUKA_GOAL)
    H2 = kuka.fk(KUKA_GOAL + np.array([-0.4, 0, 0, 0.3, 0, -0.3, 0]))
    field = liesvf.LogLinearField(2.5, 2.5, H1)
    tr = control.simulate(kuka.robot, field, KUKA_GOAL, rate=200.0, seconds=12.0, lag=0.02, noise=1e-7, seed=3,
                          pushes=[(2.0, rng.uniform(-0.3, 0.3, 7))], target_changes=[(6.0, H2)])
    t = tr["t"]
    i_push, i_change = np.searchsorted(t, 2.0 - 1e-9), np.searchsorted(t, 6.0 - 1e-9)
    assert tr["position_error"][i_push] + tr["rotation_error"][i_push] > 0.02  # the push moved the arm
    assert tr["position_error"][i_change - 1] < 1e-3 and tr["rotation_error"][i_change - 1] < 1e-3
    assert np.allclose(tr["target"][i_change - 1], H1) and np.allclose(tr["target"][i_change], H2)
    pe, re = errors(kuka.fk(tr["q"][-1]), H2)
    assert pe < 1e-3 and re < 1e-3


def test_set_target_from_another_thread(kuka):
    H1, H2 = kuka.fk(KUKA_GOAL), kuka.fk(KUKA_GOAL + np.array([0.3, -0.2, 0, 0.2, 0, 0, 0]))
    c = liesvf.VelocityController(kuka.robot, liesvf.LogLinearField(3.0, 3.0, H1), period=0.005)
    q = KUKA_GOAL + 0.2
    changed = threading.Event()
    go = threading.Event()

    def other():
        go.wait()
        c.set_target(H2)  # stamped with the monotonic clock; no timeout configured
        changed.set()

    th = threading.Thread(target=other)
    th.start()
    for k in range(2400):
        if k == 1200:
            go.set()
            changed.wait(10)
        q = q + 0.005 * c.update(q)  # t defaults to monotonic_seconds()
        if k == 1199:
            assert max(errors(kuka.fk(q), H1)) < 1e-3
    th.join()
    assert np.allclose(c.target, H2)
    assert max(errors(kuka.fk(q), H2)) < 1e-3


def test_faults(kuka):
    H = kuka.fk(KUKA_GOAL)
    c = liesvf.VelocityController(kuka.robot, liesvf.LogLinearField(1.0, 1.0, H), target_timeout=0.1)
    q = KUKA_GOAL + 0.1
    assert np.all(c.update(q, t=5.0) == 0) and c.fault == liesvf.Fault.target_stale  # never set
    c.clear_fault()
    c.set_target(H, t=5.0)
    assert np.linalg.norm(c.update(q, t=5.05)) > 0 and c.fault == liesvf.Fault.none
    out = c.update(q, t=5.2)
    assert np.all(out == 0) and c.fault == liesvf.Fault.target_stale
    c.clear_fault()
    c.set_target(H, t=5.2)
    bad = q.copy()
    bad[4] = np.nan
    out = c.update(bad, t=5.21)
    assert np.all(np.isfinite(out)) and np.all(out == 0) and c.fault == liesvf.Fault.state_not_finite
    assert np.all(c.update(q, t=5.22) == 0)  # latched
    c.clear_fault()
    assert np.linalg.norm(c.update(q, t=5.22)) > 0
    c.update(q[:5], t=5.23)
    assert c.fault == liesvf.Fault.state_size
    c.clear_fault()
    with pytest.raises(ValueError):
        c.update(np.zeros((2, 7)), t=5.24)
    with pytest.raises(ValueError):
        c.set_target(np.eye(3))
    with pytest.raises(ValueError):
        c.set_target(2 * np.eye(4))


def test_bad_parameters(kuka):
    f = liesvf.LogLinearField(1.0, 1.0)
    with pytest.raises(TypeError):
        liesvf.VelocityController(kuka.robot, f, no_such_option=1.0)
    for kw in [dict(damping=-1.0), dict(velocity_scale=2.0), dict(period=0.0), dict(home=np.zeros(3)),
               dict(velocity_limits=np.zeros(7)), dict(position_margin=5.0), dict(limit_avoidance_gain=-1.0),
               dict(limit_avoidance_zone=0.0), dict(limit_avoidance_zone=0.7)]:
        with pytest.raises(ValueError):
            liesvf.VelocityController(kuka.robot, f, **kw)
    p = liesvf.ControllerParams(damping=0.2, home=np.zeros(7))
    assert p.damping == 0.2 and np.allclose(p.home, 0) and p.velocity_limits is None
    c = liesvf.VelocityController(kuka.robot, f, p, nullspace_gain=1.0, limit_avoidance_gain=2.0,
                                  limit_avoidance_zone=0.2)
    assert c.params.damping == 0.2 and c.params.nullspace_gain == 1.0 and c.dof == 7
    assert c.params.limit_avoidance_gain == 2.0 and c.params.limit_avoidance_zone == 0.2
    with pytest.raises(ValueError):
        control.simulate(kuka.robot, f, np.zeros(6), rate=100.0, seconds=0.1)
    with pytest.raises(ValueError):
        control.simulate(kuka.robot, f, np.zeros(7), rate=0.0, seconds=0.1)


def test_simulate_in_threads_matches_sequential(kuka):
    # The loop releases the GIL; concurrent runs (each with its own controller) give the sequential results.
    field = liesvf.LogLinearField(2.0, 2.0, kuka.fk(KUKA_GOAL))
    starts = [KUKA_GOAL + d for d in (0.2, -0.2, 0.1, -0.1)]
    seq = [control.simulate(kuka.robot, field, q0, rate=500.0, seconds=2.0)["q"] for q0 in starts]
    par = [None] * len(starts)

    def run(i):
        par[i] = control.simulate(kuka.robot, field, starts[i], rate=500.0, seconds=2.0)["q"]

    threads = [threading.Thread(target=run, args=(i,)) for i in range(len(starts))]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    for a, b in zip(seq, par):
        assert np.array_equal(a, b)
