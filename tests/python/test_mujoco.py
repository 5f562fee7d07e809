"""MuJoCo in the loop (liesvf.control.mujoco): what liesvf.Robot reads from a URDF against MuJoCo's own forward
kinematics and Jacobian of the same model (the paper's KUKA arm and the Franka Panda of example-robot-data), and
the C++ controller closing the loop on MuJoCo's dynamics with gravity on."""
import os
from pathlib import Path

import numpy as np
import pytest

import liesvf
from liesvf import cli

mujoco = pytest.importorskip("mujoco")
from liesvf.control.mujoco import MujocoArm, PhysicsParams, mujoco_urdf, simulate_mujoco  # noqa: E402
from liesvf.experiments.pouring_task import PAPER_HOME_POSTURE, PAPER_INITIAL_CONFIGURATIONS  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
KUKA = str(ROOT / "urdf" / "kuka_lwr4.urdf")


def robot_model(name):
    from liesvf.extras import MissingDependency
    from liesvf.control.robots import model

    try:
        return model(name)
    except MissingDependency:
        pytest.skip("example-robot-data is not installed")


ROBOTS = {"kuka": lambda: robot_model("kuka"), "panda": lambda: robot_model("panda")}


@pytest.mark.parametrize("name", list(ROBOTS))
def test_forward_kinematics_and_jacobian_match_mujoco(name):
    urdf, base, tip = ROBOTS[name]()
    robot = liesvf.Robot.from_urdf(urdf, base, tip)
    arm = MujocoArm(urdf, base, tip, robot.joint_names)
    lim = robot.joint_limits
    rng = np.random.default_rng(0)
    for q in rng.uniform(lim.lower, lim.upper, size=(25, robot.dof)):
        np.testing.assert_allclose(arm.fk(q), robot.fk(q), atol=1e-12)
        np.testing.assert_allclose(arm.jacobian(q), robot.jacobian(q), atol=1e-12)
    # and the joint limits liesvf reads are MuJoCo's ranges of the same joints
    rng_mj = np.array([arm.model.joint(j).range for j in robot.joint_names])
    np.testing.assert_allclose(rng_mj[:, 0], lim.lower, atol=1e-9)
    np.testing.assert_allclose(rng_mj[:, 1], lim.upper, atol=1e-9)
    assert arm.model.jnt_limited[[arm.model.joint(j).id for j in robot.joint_names]].all()


def test_meshes_are_replaced_by_simple_shapes(tmp_path):
    text = mujoco_urdf(KUKA)
    assert "<mesh" not in text and "cylinder" in text
    model = mujoco.MjModel.from_xml_string(text)
    assert model.nmesh == 0 and model.ngeom >= 7
    assert "R_endeffector_link" in [model.body(i).name for i in range(model.nbody)]   # fixed links kept


def test_bad_urdfs_are_value_errors(tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'/>")
    with pytest.raises(ValueError, match="not an XML file"):
        mujoco_urdf(str(bad))
    other = tmp_path / "other.urdf"
    other.write_text("<mujoco/>")
    with pytest.raises(ValueError, match="not a URDF"):
        mujoco_urdf(str(other))
    robot = liesvf.Robot.from_urdf(KUKA, "world", "R_endeffector_link")
    with pytest.raises(ValueError, match="no body 'nowhere'"):
        MujocoArm(KUKA, "world", "nowhere", robot.joint_names)
    with pytest.raises(ValueError, match="lacks the joint"):
        MujocoArm(KUKA, "world", "R_endeffector_link", ["R_SFE", "elbow"])


@pytest.fixture(scope="module")
def kuka_setup():
    robot = liesvf.Robot.from_urdf(KUKA, "world", "R_endeffector_link")
    target = robot.fk(PAPER_HOME_POSTURE + np.array([0.2, -0.1, 0.1, 0.2, 0.0, 0.1, 0.0]))
    return robot, liesvf.LogLinearField(1.0, 1.0, target), target


def test_closed_loop_on_mujoco_reaches_the_target_with_gravity_on(kuka_setup):
    robot, field, target = kuka_setup
    run = simulate_mujoco(robot, field, PAPER_INITIAL_CONFIGURATIONS[0], urdf=KUKA, rate=500, seconds=10,
                          home=PAPER_HOME_POSTURE, nullspace_gain=0.5)
    assert run["info"]["gravity"] == [0.0, 0.0, -9.81]
    assert run["position_error"][-1] < 1e-3 and run["rotation_error"][-1] < 1e-2
    assert set(run["fault"]) == {"none"}
    assert run["tracking_error"].max() < 0.05                 # the 20 Hz joint loop follows the command
    # the measured tool pose is MuJoCo's, not the controller's model: it agrees with our FK of the measured q
    np.testing.assert_allclose(run["pose"][-1, :3], robot.fk(run["q"][-1])[:3, 3], atol=1e-12)
    # and the arm holds still at the target against gravity
    late = run["t"] > 8.0
    assert np.abs(run["command"][late]).max() < 1e-2


def test_weaker_joint_loop_lags_more(kuka_setup):
    robot, field, _ = kuka_setup
    lag = {}
    for hz in (5.0, 40.0):
        run = simulate_mujoco(robot, field, PAPER_INITIAL_CONFIGURATIONS[1], urdf=KUKA, rate=500, seconds=3,
                              params=PhysicsParams(bandwidth=hz), home=PAPER_HOME_POSTURE, nullspace_gain=0.5)
        lag[hz] = run["tracking_error"].max()
    assert lag[5.0] > 3 * lag[40.0]


def test_moving_target_is_followed(kuka_setup):
    from liesvf.experiments.pour_physics import MOVE_END, MOVE_START, moving_target

    robot, field, target = kuka_setup
    moves = moving_target(target, 200.0)
    run = simulate_mujoco(robot, field, PAPER_INITIAL_CONFIGURATIONS[2], urdf=KUKA, rate=200, seconds=12,
                          target_changes=moves, home=PAPER_HOME_POSTURE, nullspace_gain=0.5)
    np.testing.assert_allclose(run["target"][-1], moves[-1][1])
    assert run["position_error"][-1] < 1e-3
    moving = (run["t"] > MOVE_START + 1.0) & (run["t"] < MOVE_END)
    # a first-order field with gain 1 lags a ramp of speed |shift| / 4 s by about speed / gain
    speed = np.linalg.norm([0.0, 0.1, 0.05]) / (MOVE_END - MOVE_START)
    assert run["position_error"][moving].max() < 3 * speed + 0.05


def test_bad_arguments(kuka_setup):
    robot, field, _ = kuka_setup
    with pytest.raises(ValueError, match="q0 needs 7"):
        simulate_mujoco(robot, field, np.zeros(3), urdf=KUKA)
    with pytest.raises(ValueError, match="positive"):
        simulate_mujoco(robot, field, np.zeros(7), urdf=KUKA, rate=0)


def test_panda_closed_loop():
    urdf, base, tip = ROBOTS["panda"]()
    robot = liesvf.Robot.from_urdf(urdf, base, tip)
    q_goal = np.array([0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8])
    field = liesvf.LogLinearField(1.0, 1.0, robot.fk(q_goal))
    q0 = q_goal + np.array([0.3, 0.2, -0.2, 0.3, 0.2, -0.2, 0.3])
    run = simulate_mujoco(robot, field, q0, urdf=urdf, rate=500, seconds=8, home=q_goal, nullspace_gain=0.5)
    assert run["position_error"][-1] < 1e-3 and run["rotation_error"][-1] < 1e-2
    assert not run["at_limit"].any()


def test_cli_run_with_mujoco(tmp_path, capsys):
    from liesvf.experiments.se3_pour.models import train_ours

    field = tmp_path / "pour.safetensors"
    train_ours("ours", 0, 30, str(field))
    plot = tmp_path / "run.png"
    q0 = ",".join(f"{v:g}" for v in PAPER_INITIAL_CONFIGURATIONS[0])
    rc = cli.main(["run", "--urdf", KUKA, "--base", "world", "--tip", "R_endeffector_link", "--field", str(field),
                   "--q0", q0, "--seconds", "2", "--rate", "200", "--sim", "mujoco", "--plot", str(plot)])
    out = capsys.readouterr().out
    assert rc == 0 and "MuJoCo: joint tracking error" in out and os.path.getsize(plot) > 10_000
