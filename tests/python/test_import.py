"""Importing demonstrations from CSV files and ROS 1 / ROS 2 bags (liesvf.data): every format against a known
analytic motion, the shared preprocessing, every bad input named, and `liesvf train --data` end to end.

The tests write their own CSVs and bags (rosbags' writers); nothing is downloaded."""
import os
from pathlib import Path

import numpy as np
import pytest

import liesvf
from liesvf import cli, data, lie
from liesvf.data import CsvLayout, DataError, Preprocessing

rosbags = pytest.importorskip("rosbags")
from rosbags.rosbag1 import Writer as Writer1  # noqa: E402
from rosbags.rosbag2 import Writer as Writer2  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
URDF = str(ROOT / "urdf" / "kuka_lwr4.urdf")
TS = get_typestore(Stores.ROS2_HUMBLE)
AXIS = np.array([0.4, -0.3, 0.8])          # rotation vector travelled (rad)
TRAVEL = np.array([0.3, -0.1, 0.2])        # position travelled (m)
START = np.array([0.5, 0.0, 0.4])


def progress(t, duration=2.0):
    """Minimum-jerk 0 -> 1 over [0, duration], and its derivative."""
    u = np.clip(t / duration, 0, 1)
    return 10 * u**3 - 15 * u**4 + 6 * u**5, (30 * u**2 - 60 * u**3 + 30 * u**4) / duration * (t <= duration)


def motion(t):
    """Analytic SE(3) motion: poses [T, 4, 4] and velocities [T, 6] ([p_dot; omega_world])."""
    s, ds = progress(t)
    x = np.tile(np.eye(4), (len(t), 1, 1))
    x[:, :3, :3] = lie.SO3.exp(s[:, None] * AXIS)
    x[:, :3, 3] = START + s[:, None] * TRAVEL
    return x, np.concatenate([ds[:, None] * TRAVEL, ds[:, None] * AXIS], axis=1)


def quaternions(r):
    """[T, 3, 3] -> [T, 4] wxyz (independent of the reader: scipy)."""
    from scipy.spatial.transform import Rotation

    xyzw = Rotation.from_matrix(r).as_quat()
    return xyzw[:, [3, 0, 1, 2]]


def times(still=0.5, moving=2.0, dt=0.01):
    """Standstill, motion, standstill: the stamps."""
    return np.arange(0, still + moving + still + 1e-9, dt) - still


def write_csv(path, header, rows):
    with open(path, "w") as f:
        f.write(",".join(header) + "\n")
        for r in rows:
            f.write(",".join(f"{v:.12g}" if isinstance(v, float) else str(v) for v in r) + "\n")


def se3_csv(path, t=None, order="wxyz", flip_every=0, header=None):
    t = times() if t is None else t
    x, _ = motion(t)
    q = quaternions(x[:, :3, :3])
    if flip_every:
        q[::flip_every] *= -1
    q = q if order == "wxyz" else q[:, [1, 2, 3, 0]]
    names = header or (["time", "x", "y", "z"] + (["qw", "qx", "qy", "qz"] if order == "wxyz" else ["qx", "qy", "qz", "qw"]))
    write_csv(path, names, [[float(a) for a in (t[k], *x[k, :3, 3], *q[k])] for k in range(len(t))])
    return t, x


def check_against_motion(demos, atol_pose=1e-6, rtol_vel=0.01, t_first=-0.5):
    """Every kept pose lies on the analytic motion at its time on the resampling grid ``t_first + k dt`` (its
    offset found by matching the first pose); velocities match the motion's derivative at the step's midpoint
    (within the filter's bias); the standstill at both ends is gone."""
    assert demos.group == "SE3"
    dt = demos.dt
    peak = np.abs(motion(np.linspace(0, 2, 2001))[1]).max()
    grid = t_first + dt * np.arange(int(4 / dt))
    first = motion(grid)[0]
    for k, traj in enumerate(demos.trajectories):
        n0 = int(np.argmin(np.abs(first - traj[0]).reshape(len(grid), -1).max(axis=1)))
        t = grid[n0] + dt * np.arange(len(traj))
        np.testing.assert_allclose(traj, motion(t)[0], atol=atol_pose)
        _, v_mid = motion(t[:-1] + dt / 2)
        np.testing.assert_allclose(demos.velocities[demos.trajectory_index == k], v_mid, atol=rtol_vel * peak)
        assert -0.05 < t[0] < 0.2 and 1.8 < t[-1] < 2.05       # standstill trimmed at both ends


# ------------------------------------------------------------------------------------------------- CSV
@pytest.mark.parametrize("order", ["wxyz", "xyzw"])
def test_csv_quaternion_named_columns_either_order(tmp_path, order):
    p = tmp_path / f"demo_{order}.csv"
    se3_csv(p, order=order)
    demos = data.load(str(p))
    assert demos.num_trajectories == 1 and demos.dt == pytest.approx(0.01)
    check_against_motion(demos)


def test_csv_quaternion_columns_by_hand_need_the_order(tmp_path):
    p = tmp_path / "a.csv"
    se3_csv(p, order="xyzw", header=["time", "px", "py", "pz", "o1", "o2", "o3", "o4"])
    layout = CsvLayout(position=("px", "py", "pz"), quaternion=("o1", "o2", "o3", "o4"), quaternion_order="xyzw")
    check_against_motion(data.load(str(p), layout=layout))
    with pytest.raises(ValueError, match="order"):
        CsvLayout(quaternion=("o1", "o2", "o3", "o4"))
    # the wrong order is caught by the norm check or gives a different motion, never the same one silently
    wrong = CsvLayout(position=("px", "py", "pz"), quaternion=("o1", "o2", "o3", "o4"), quaternion_order="wxyz")
    d = data.load(str(p), layout=wrong)
    assert np.abs(d.trajectories[0][:, :3, :3] - motion(np.array([0.0]))[0][0, :3, :3]).max() > 0.1


def test_quaternion_sign_does_not_matter(tmp_path):
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    se3_csv(a)
    se3_csv(b, flip_every=3)
    da, db = data.load(str(a)), data.load(str(b))
    np.testing.assert_allclose(db.poses, da.poses, atol=1e-12)
    np.testing.assert_allclose(db.velocities, da.velocities, atol=1e-9)


def test_csv_rotation_matrix_rpy_degrees_and_fixed_dt(tmp_path):
    t = times()
    x, _ = motion(t)
    p = tmp_path / "m.csv"
    names = ["x", "y", "z"] + [f"r{i}{j}" for i in (1, 2, 3) for j in (1, 2, 3)]
    write_csv(p, names, [[float(a) for a in (*x[k, :3, 3], *x[k, :3, :3].ravel())] for k in range(len(t))])
    check_against_motion(data.load(str(p), layout=CsvLayout(dt=0.01)))
    with pytest.raises(DataError, match="no time column"):
        data.load(str(p))

    from scipy.spatial.transform import Rotation

    rpy = Rotation.from_matrix(x[:, :3, :3]).as_euler("xyz", degrees=True)   # extrinsic x-y-z = Rz Ry Rx
    p2 = tmp_path / "rpy.csv"
    write_csv(p2, ["t", "x", "y", "z", "roll", "pitch", "yaw"],
              [[float(a) for a in (t[k], *x[k, :3, 3], *rpy[k])] for k in range(len(t))])
    check_against_motion(data.load(str(p2), layout=CsvLayout(degrees=True)))


def test_csv_id_column_and_folder_give_several_demonstrations(tmp_path):
    t = times()
    x, _ = motion(t)
    q = quaternions(x[:, :3, :3])
    rows = []
    for demo in ("first", "second", "third"):
        rows += [[demo] + [float(a) for a in (t[k], *x[k, :3, 3], *q[k])] for k in range(len(t))]
    p = tmp_path / "many.csv"
    write_csv(p, ["episode", "time", "x", "y", "z", "qw", "qx", "qy", "qz"], rows)
    demos = data.load(str(p))
    assert demos.num_trajectories == 3
    check_against_motion(demos)

    folder = tmp_path / "folder"
    folder.mkdir()
    for k in range(2):
        se3_csv(folder / f"demo{k}.csv")
    (folder / "notes.txt").write_text("not data")
    demos = data.load(str(folder))
    assert demos.num_trajectories == 2
    check_against_motion(demos)


def test_csv_planar_heading_gives_se2_and_so2(tmp_path):
    t = np.arange(0, 2.0001, 0.01)
    s, ds = progress(t)
    p = tmp_path / "planar.csv"
    write_csv(p, ["t", "x", "y", "theta"], [[float(t[k]), 0.2 * s[k], -0.1 * s[k], 1.5 * s[k]] for k in range(len(t))])
    d = data.load(str(p))
    assert d.group == "SE2" and d.poses.shape[1:] == (3, 3)
    np.testing.assert_allclose(lie.SO2.log(d.poses[:, :2, :2]), 1.5 * (d.poses[:, 0, 2] / 0.2), atol=1e-9)
    np.testing.assert_allclose(d.velocities[:, 2], 7.5 * d.velocities[:, 0], atol=1e-9)
    q = tmp_path / "heading.csv"
    write_csv(q, ["t", "yaw"], [[float(t[k]), 1.5 * s[k]] for k in range(len(t))])
    assert data.load(str(q)).group == "SO2"


def test_resampling_irregular_stamps(tmp_path):
    rng = np.random.default_rng(0)
    t = np.cumsum(rng.uniform(0.004, 0.012, 400)) - 0.5
    p = tmp_path / "jitter.csv"
    se3_csv(p, t=t)
    demos = data.load(str(p), prep=Preprocessing(dt=0.01))
    assert demos.dt == 0.01
    check_against_motion(demos, atol_pose=1e-4, rtol_vel=0.02, t_first=t[0])


def test_filter_smooths_noise_and_window_zero_keeps_raw_steps(tmp_path):
    t = times()
    x, _ = motion(t)
    rng = np.random.default_rng(1)
    x[:, :3, 3] += rng.normal(0, 2e-4, (len(t), 3))          # 0.2 mm sensor noise
    p = tmp_path / "noisy.csv"
    q = quaternions(x[:, :3, :3])
    write_csv(p, ["t", "x", "y", "z", "qw", "qx", "qy", "qz"],
              [[float(a) for a in (t[k], *x[k, :3, 3], *q[k])] for k in range(len(t))])
    err = {}
    for window in (0.0, 0.1):
        d = data.load(str(p), prep=Preprocessing(window=window, trim=0.0))
        truth = motion(t[:-1] + 0.005)[1]
        err[window] = np.sqrt(np.mean((d.velocities[:, :3] - truth[:, :3]) ** 2))
    assert err[0.1] < 0.3 * err[0.0]
    raw = data.load(str(p), prep=Preprocessing(window=0.0, trim=0.0))
    np.testing.assert_allclose(raw.velocities, data.step_velocity("SE3", raw.poses, raw.trajectories[0][1:], 0.01),
                               atol=1e-9)


def test_split_at_pauses(tmp_path):
    t1 = times()
    t = np.concatenate([t1, t1 + t1[-1] - t1[0] + 0.01])
    x1 = motion(t1)[0]
    shift = x1[-1] @ np.linalg.inv(x1[0])                      # the second motion starts where the first ended
    x = np.concatenate([x1, shift[None] @ x1])
    q = quaternions(x[:, :3, :3])
    p = tmp_path / "two.csv"
    write_csv(p, ["t", "x", "y", "z", "qw", "qx", "qy", "qz"],
              [[float(a) for a in (t[k], *x[k, :3, 3], *q[k])] for k in range(len(t))])
    assert data.load(str(p)).num_trajectories == 1
    demos = data.load(str(p), prep=Preprocessing(split_pause=0.5))
    assert demos.num_trajectories == 2
    ends = [tr[-1] for tr in demos.trajectories]
    np.testing.assert_allclose(ends[0], x1[-1], atol=1e-3)
    np.testing.assert_allclose(ends[1], shift @ x1[-1], atol=1e-3)
    assert all(120 < len(tr) < 220 for tr in demos.trajectories)


def test_position_scale(tmp_path):
    t = times()
    x, _ = motion(t)
    q = quaternions(x[:, :3, :3])
    p = tmp_path / "mm.csv"
    write_csv(p, ["t", "x", "y", "z", "qw", "qx", "qy", "qz"],
              [[float(a) for a in (t[k], *(1000 * x[k, :3, 3]), *q[k])] for k in range(len(t))])
    check_against_motion(data.load(str(p), prep=Preprocessing(position_scale=1e-3)))


# ------------------------------------------------------------------------------------------------- bags
def _header(t, frame="world"):
    return TS.types["std_msgs/msg/Header"](
        stamp=TS.types["builtin_interfaces/msg/Time"](sec=int(np.floor(t)), nanosec=int(round((t % 1) * 1e9)) % 10**9),
        frame_id=frame)


def _pose_fields(x):
    q = quaternions(x[None, :3, :3])[0]
    Point, Quat = TS.types["geometry_msgs/msg/Point"], TS.types["geometry_msgs/msg/Quaternion"]
    return Point(x=float(x[0, 3]), y=float(x[1, 3]), z=float(x[2, 3])), Quat(w=q[0], x=q[1], y=q[2], z=q[3])


def write_bag(path, version, topic, msgtype, messages):
    """messages: [(stamp seconds, message)]; version 1 (ROS 1 .bag) or 2 (ROS 2 folder)."""
    serialize = TS.serialize_ros1 if version == 1 else TS.serialize_cdr
    writer = Writer1(Path(path)) if version == 1 else Writer2(Path(path), version=8)
    with writer as w:
        conn = w.add_connection(topic, msgtype, typestore=TS)
        for t, m in messages:
            w.write(conn, int((t + 1000) * 1e9), bytes(serialize(m, msgtype)))
    return str(path)


def pose_messages(t, kind="pose"):
    x, _ = motion(t)
    out = []
    for k in range(len(t)):
        pos, q = _pose_fields(x[k])
        stamp = t[k] + 100.0
        if kind == "pose":
            Pose = TS.types["geometry_msgs/msg/Pose"]
            out.append((stamp, TS.types["geometry_msgs/msg/PoseStamped"](header=_header(stamp), pose=Pose(position=pos, orientation=q))))
        else:
            V = TS.types["geometry_msgs/msg/Vector3"]
            tr = TS.types["geometry_msgs/msg/Transform"](translation=V(x=pos.x, y=pos.y, z=pos.z), rotation=q)
            ts = TS.types["geometry_msgs/msg/TransformStamped"](header=_header(stamp), child_frame_id="tool", transform=tr)
            if kind == "transform":
                out.append((stamp, ts))
            else:   # tf: the wanted edge among others
                other = TS.types["geometry_msgs/msg/TransformStamped"](header=_header(stamp, "world"), child_frame_id="camera",
                                                                      transform=TS.types["geometry_msgs/msg/Transform"](
                                                                          translation=V(x=9.0, y=9.0, z=9.0), rotation=q))
                out.append((stamp, TS.types["tf2_msgs/msg/TFMessage"](transforms=[other, ts])))
    return out


KINDS = {"pose": "geometry_msgs/msg/PoseStamped", "transform": "geometry_msgs/msg/TransformStamped",
         "tf": "tf2_msgs/msg/TFMessage"}


@pytest.mark.parametrize("version", [1, 2])
@pytest.mark.parametrize("kind", list(KINDS))
def test_bag_pose_topics(tmp_path, version, kind):
    name = "demo.bag" if version == 1 else "demo"
    topic = "/tf" if kind == "tf" else "/tool_pose"
    path = write_bag(tmp_path / name, version, topic, KINDS[kind], pose_messages(times(), kind))
    frames = ("world", "tool") if kind == "tf" else None
    demos = data.load(path, topic=topic, frames=frames)
    check_against_motion(demos)


def test_ros2_bag_opened_by_its_db3_file(tmp_path):
    path = write_bag(tmp_path / "demo", 2, "/tool_pose", KINDS["pose"], pose_messages(times()))
    db3 = [f for f in os.listdir(path) if f.endswith(".db3")][0]
    check_against_motion(data.load(os.path.join(path, db3), topic="/tool_pose"))


def test_folder_of_bags(tmp_path):
    for k in range(3):
        write_bag(tmp_path / f"d{k}.bag", 1, "/tool_pose", KINDS["pose"], pose_messages(times()))
    demos = data.load(str(tmp_path), topic="/tool_pose")
    assert demos.num_trajectories == 3
    check_against_motion(demos)


@pytest.mark.parametrize("version", [1, 2])
def test_bag_joint_states_through_our_forward_kinematics(tmp_path, version):
    robot = liesvf.Robot.from_urdf(URDF, "world", "R_endeffector_link")
    t = times()
    s, _ = progress(t)
    q0 = np.array([0.1, 0.5, -0.2, -1.2, 0.3, 0.6, 0.0])[: robot.dof]
    q1 = q0 + np.array([0.4, -0.3, 0.5, 0.4, -0.2, 0.3, 0.5])[: robot.dof]
    q = q0 + s[:, None] * (q1 - q0)
    names = list(robot.joint_names)
    shuffled = names[::-1] + ["gripper_finger"]               # other order, plus a joint not in the chain
    JointState = TS.types["sensor_msgs/msg/JointState"]
    msgs = []
    for k in range(len(t)):
        pos = np.array([q[k, names.index(n)] if n in names else 0.02 for n in shuffled])
        msgs.append((t[k] + 50, JointState(header=_header(t[k] + 50), name=shuffled, position=pos,
                                           velocity=np.zeros(0), effort=np.zeros(0))))
    path = write_bag(tmp_path / ("js.bag" if version == 1 else "js"), version, "/joint_states",
                     "sensor_msgs/msg/JointState", msgs)
    rec = data.read_bag(path, "/joint_states", robot=robot)
    np.testing.assert_allclose(rec.poses, robot.fk(q), atol=1e-12)
    np.testing.assert_allclose(rec.time, t - t[0], atol=1e-9)           # seconds from the first message
    demos = data.load(path, topic="/joint_states", robot=robot)
    assert demos.num_trajectories == 1 and 150 < len(demos) < 220
    with pytest.raises(DataError, match="needs a robot"):
        data.load(path, topic="/joint_states")
    missing = JointState(header=_header(1.0), name=names[:-1], position=q[0, :-1], velocity=np.zeros(0), effort=np.zeros(0))
    path2 = write_bag(tmp_path / ("short.bag" if version == 1 else "short"), version, "/joint_states",
                      "sensor_msgs/msg/JointState", [(1.0 + 0.01 * k, missing) for k in range(5)])
    with pytest.raises(DataError, match=f"lacks the chain's joint.*{names[-1]}"):
        data.load(path2, topic="/joint_states", robot=robot)


# ------------------------------------------------------------------------------------------------- bad input
def _bad_csv(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


@pytest.mark.parametrize("name,text,match", [
    ("empty.csv", "", "empty file"),
    ("header_only.csv", "t,x,y,z,qw,qx,qy,qz\n", "no samples"),
    ("one.csv", "t,x,y,z,qw,qx,qy,qz\n0,0,0,0,1,0,0,0\n", "1 sample"),
    ("nan.csv", "t,x,y,z,qw,qx,qy,qz\n0,0,0,0,1,0,0,0\n0.1,nan,0,0,1,0,0,0\n0.2,0,0,0,1,0,0,0\n", "line 3, column 'x' is NaN"),
    ("text.csv", "t,x,y,z,qw,qx,qy,qz\n0,0,0,0,1,0,0,0\n0.1,abc,0,0,1,0,0,0\n0.2,0,0,0,1,0,0,0\n", "'abc' is not a number"),
    ("truncated.csv", "t,x,y,z,qw,qx,qy,qz\n0,0,0,0,1,0,0,0\n0.1,0,0,0,1,0,0,0\n0.2,0,0", "line 4 has 3 fields"),
    ("norm.csv", "t,x,y,z,qw,qx,qy,qz\n0,0,0,0,1,0,0,0\n0.1,0,0,0,0.9,0,0,0\n0.2,0,0,0,1,0,0,0\n", "sample 1: quaternion norm 0.9"),
    ("back.csv", "t,x,y,z,qw,qx,qy,qz\n0,0,0,0,1,0,0,0\n0.2,0,0,0,1,0,0,0\n0.1,0,0,0,1,0,0,0\n", "time does not increase at sample 2"),
    ("still.csv", "t,x,y,z,qw,qx,qy,qz\n0,0,0,0,1,0,0,0\n0.1,0,0,0,1,0,0,0\n0.2,0,0,0,1,0,0,0\n0.3,0,0,0,1,0,0,0\n", "never moves"),
    ("noorient.csv", "t,x,y,z\n0,0,0,0\n0.1,0,0,0\n0.2,0,0,0\n", "no orientation columns"),
    ("badmatrix.csv", "t," + ",".join(f"r{i}{j}" for i in (1, 2, 3) for j in (1, 2, 3)) + "\n0,1,0,0,0,1,0,0,0,1\n"
     "0.1,2,0,0,0,1,0,0,0,1\n0.2,1,0,0,0,1,0,0,0,1\n", "sample 1: the rotation matrix is not orthonormal"),
    ("dup.csv", "t,x,x,z,qw,qx,qy,qz\n0,0,0,0,1,0,0,0\n", "repeated column names"),
])
def test_bad_csv_files_are_named_errors(tmp_path, name, text, match):
    path = _bad_csv(tmp_path, name, text)
    with pytest.raises(DataError, match=match) as e:
        data.load(path)
    assert name in str(e.value)


def test_missing_named_columns(tmp_path):
    p = tmp_path / "a.csv"
    se3_csv(p)
    with pytest.raises(DataError, match="no column 'stamp_ns'"):
        data.load(str(p), layout=CsvLayout(time="stamp_ns"))
    with pytest.raises(DataError, match="no column 'run'"):
        data.load(str(p), layout=CsvLayout(id="run"))
    with pytest.raises(DataError, match="holds SE3 poses, not SO3"):
        data.load(str(p), group="SO3")


def test_bad_bags_are_named_errors(tmp_path):
    good = write_bag(tmp_path / "good.bag", 1, "/tool_pose", KINDS["pose"], pose_messages(times()))
    with pytest.raises(DataError, match=r"good.bag: no topic '/other' \(topics: /tool_pose"):
        data.load(good, topic="/other")
    with pytest.raises(DataError, match="needs the topic"):
        data.load(good)
    raw = Path(good).read_bytes()
    for cut in (len(raw) // 2, 20):
        bad = tmp_path / f"cut{cut}.bag"
        bad.write_bytes(raw[:cut])
        with pytest.raises(DataError, match=f"cut{cut}.bag: cannot read the bag"):
            data.load(str(bad), topic="/tool_pose")
    tf = write_bag(tmp_path / "tf.bag", 1, "/tf", KINDS["tf"], pose_messages(times(), "tf"))
    with pytest.raises(DataError, match="frame pair"):
        data.load(tf, topic="/tf")
    with pytest.raises(DataError, match="no transform from 'world' to 'gripper'"):
        data.load(tf, topic="/tf", frames=("world", "gripper"))
    msgs = pose_messages(times())
    nan = msgs[:10] + [(msgs[10][0], TS.types["geometry_msgs/msg/PoseStamped"](
        header=msgs[10][1].header, pose=TS.types["geometry_msgs/msg/Pose"](
            position=TS.types["geometry_msgs/msg/Point"](x=float("nan"), y=0.0, z=0.0), orientation=msgs[10][1].pose.orientation)))]
    with pytest.raises(DataError, match="message 10 has a NaN pose"):
        data.load(write_bag(tmp_path / "nan.bag", 1, "/tool_pose", KINDS["pose"], nan), topic="/tool_pose")
    back = msgs[:5] + [msgs[3]] + msgs[6:]          # read in receive order: message 3's stamp twice
    with pytest.raises(DataError, match=r"time does not increase at sample 4 \(0.03 s, then 0.03 s\)"):
        data.load(write_bag(tmp_path / "back.bag", 1, "/tool_pose", KINDS["pose"], back), topic="/tool_pose")
    with pytest.raises(DataError, match="1 message"):
        data.load(write_bag(tmp_path / "one.bag", 1, "/tool_pose", KINDS["pose"], msgs[:1]), topic="/tool_pose")
    with pytest.raises(FileNotFoundError):
        data.load(str(tmp_path / "absent.bag"), topic="/tool_pose")


def test_preprocessing_arguments_are_checked():
    for bad in (dict(dt=0), dict(window=-1), dict(order=9), dict(trim=1.5), dict(split_pause=0),
                dict(position_scale=0)):
        with pytest.raises(ValueError):
            Preprocessing(**bad)


# ------------------------------------------------------------------------------------------------- CLI
def test_cli_trains_from_a_bag_and_writes_nothing_on_a_bad_one(tmp_path, capsys):
    bag = write_bag(tmp_path / "demos.bag", 1, "/tool_pose", KINDS["pose"], pose_messages(times()))
    out = tmp_path / "pour.safetensors"
    rc = cli.main(["train", "--data", bag, "--topic", "/tool_pose", "--out", str(out), "--iterations", "5",
                   "--no-progress"])
    assert rc == 0 and out.exists()
    assert "read 1 SE3 demonstration(s)" in capsys.readouterr().out
    field = liesvf.VectorField.load(str(out))
    assert np.all(np.isfinite(field(motion(np.array([0.5]))[0][0])))

    bad = tmp_path / "bad.bag"
    bad.write_bytes(Path(bag).read_bytes()[:100])
    out2 = tmp_path / "none.safetensors"
    rc = cli.main(["train", "--data", str(bad), "--topic", "/tool_pose", "--out", str(out2), "--iterations", "5"])
    err = capsys.readouterr().err
    assert rc == 2 and "bad.bag: cannot read the bag" in err and not out2.exists()
    assert not (tmp_path / "none.ckpt").exists()


def test_cli_trains_from_csv_with_column_flags(tmp_path):
    p = tmp_path / "demo.csv"
    se3_csv(p, order="xyzw", header=["stamp", "px", "py", "pz", "a", "b", "c", "d"])
    out = tmp_path / "m.safetensors"
    rc = cli.main(["train", "--data", str(p), "--time-column", "stamp", "--position", "px,py,pz",
                   "--quaternion", "a,b,c,d", "--quaternion-order", "xyzw", "--out", str(out), "--iterations", "5",
                   "--no-progress"])
    assert rc == 0 and out.exists()
    rc = cli.main(["train", "--data", str(p), "--position", "px,py,pz", "--quaternion", "a,b,c,d",
                   "--out", str(tmp_path / "x.safetensors"), "--iterations", "5"])
    assert rc == 2 and not (tmp_path / "x.safetensors").exists()


@pytest.mark.parametrize("name,ros2", [("bags", False), ("bags2", True), ("demos.csv", False)])
def test_example_recordings_read_back_as_the_shipped_demonstrations(tmp_path, name, ros2):
    from liesvf.data import example

    path = str(tmp_path / "sub" / name)
    example.write(path, demos=3, pause=0.5, ros2=ros2)
    assert sorted(os.listdir(tmp_path / "sub")) == [name]                # nothing else left behind
    with pytest.raises(FileExistsError):
        example.write(path, demos=3)
    demos = data.load(path, topic=None if name.endswith(".csv") else example.TOPIC)
    assert demos.num_trajectories == 3
    shipped = data.load_pouring()
    pick = np.unique(np.linspace(0, len(shipped.trajectories) - 1, 3).round().astype(int))
    for tr, i in zip(demos.trajectories, pick):
        ref = shipped.trajectories[i]
        # the same motion, less the standstill trimmed at its ends: every kept pose is on the shipped demo
        dist = np.abs(ref[None, :, :3, 3] - tr[:, None, :3, 3]).max(axis=-1).min(axis=1)
        assert dist.max() < 1e-6 and len(tr) > 0.6 * len(ref)
