"""Demonstrations from ROS 1 bags (``.bag``) and ROS 2 bags (a folder with ``metadata.yaml``, or its ``.db3`` /
``.mcap`` file), read with the ``rosbags`` package: no ROS install needed.

One topic is read; its message type decides how a sample becomes a pose (of the tool in the message's frame):

- ``geometry_msgs/PoseStamped``, ``geometry_msgs/PoseWithCovarianceStamped``: the pose;
- ``geometry_msgs/TransformStamped``: the transform (the child frame in the parent frame);
- ``tf2_msgs/TFMessage`` (``/tf``): the transforms whose ``header.frame_id`` / ``child_frame_id`` are the given
  ``frames = (parent, child)`` pair (a direct edge of the tf tree; chains are not composed);
- ``sensor_msgs/JointState``: joint positions -> tool pose by liesvf's own forward kinematics
  (``liesvf.Robot``, from a URDF with base and tip links); the message's joint names are matched to the chain's,
  so their order and extra joints (e.g. grippers) do not matter.

Time is the message's ``header.stamp``, or the bag's receive time where the stamp is zero, in seconds from the
first message. Quaternions are
Hamilton (ROS's). A bag is one recording; :class:`~liesvf.data.preprocess.Preprocessing` trims it and can split it
at pauses into several demonstrations.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import List, Optional, Sequence, Tuple

import numpy as np

from .csvfile import quaternions_to_matrices
from .preprocess import DataError, Recording

POSE_TYPES = ("geometry_msgs/msg/PoseStamped", "geometry_msgs/msg/PoseWithCovarianceStamped")
TRANSFORM_TYPE = "geometry_msgs/msg/TransformStamped"
TF_TYPE = "tf2_msgs/msg/TFMessage"
JOINT_STATE_TYPE = "sensor_msgs/msg/JointState"
SUPPORTED = POSE_TYPES + (TRANSFORM_TYPE, TF_TYPE, JOINT_STATE_TYPE)


def bag_path(path: str) -> str:
    """The path rosbags opens: a ``.bag`` file, or the folder of a ROS 2 bag (given the folder or a file in it)."""
    if os.path.isfile(path) and path.lower().endswith((".db3", ".mcap")):
        return os.path.dirname(os.path.abspath(path))
    return path


def is_bag(path: str) -> bool:
    if os.path.isdir(path):
        return os.path.exists(os.path.join(path, "metadata.yaml"))
    return path.lower().endswith((".bag", ".db3", ".mcap"))


def _stamp_ns(header) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def _pose_row(position, orientation) -> np.ndarray:
    """``[x, y, z, qw, qx, qy, qz]``."""
    return np.array([position.x, position.y, position.z, orientation.w, orientation.x, orientation.y,
                     orientation.z], dtype=np.float64)


def read_bag(path: str, topic: str, *, frames: Optional[Tuple[str, str]] = None, robot=None) -> Recording:
    """The recording of ``topic`` in the bag at ``path`` (module docstring). ``robot``: a ``liesvf.Robot`` for
    JointState topics. Raises :class:`DataError` naming the bag and the problem."""
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ImportError:  # pragma: no cover - the extra is part of the test environment
        raise ImportError("reading ROS bags needs the 'rosbags' package: pip install 'liesvf[import]'") from None
    if not os.path.exists(path):
        raise FileNotFoundError(f"no such bag: {path}")
    source = f"{path} [{topic}]"
    stamps: List[int] = []          # ns: float seconds since 1970 would lose a quarter microsecond
    rows: List[np.ndarray] = []
    joints: List[np.ndarray] = []
    try:
        with AnyReader([Path(bag_path(path))],
                       default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
            conns = [c for c in reader.connections if c.topic == topic]
            if not conns:
                have = ", ".join(sorted(f"{c.topic} ({c.msgtype})" for c in reader.connections)) or "none"
                raise DataError(f"{path}: no topic {topic!r} (topics: {have})")
            msgtype = conns[0].msgtype
            if msgtype not in SUPPORTED:
                raise DataError(f"{source}: message type {msgtype} is not supported (supported: {', '.join(SUPPORTED)})")
            if msgtype == TF_TYPE and frames is None:
                raise DataError(f"{source}: a tf topic needs the frame pair (parent, child), e.g. --frames world,tool")
            if msgtype == JOINT_STATE_TYPE and robot is None:
                raise DataError(f"{source}: a JointState topic needs a robot (--urdf, --base, --tip) for the tool pose")
            index = None
            for conn, receive_ns, raw in reader.messages(connections=conns):
                msg = reader.deserialize(raw, conn.msgtype)
                if msgtype == TF_TYPE:
                    for tf in msg.transforms:
                        if (tf.header.frame_id.lstrip("/"), tf.child_frame_id.lstrip("/")) == \
                                tuple(f.lstrip("/") for f in frames):
                            stamps.append(_stamp_ns(tf.header) or int(receive_ns))
                            rows.append(_pose_row(tf.transform.translation, tf.transform.rotation))
                    continue
                t = _stamp_ns(msg.header) or int(receive_ns)
                if msgtype == JOINT_STATE_TYPE:
                    if index is None:
                        index = _joint_index(list(msg.name), robot.joint_names, source)
                    if len(msg.position) != len(msg.name):
                        raise DataError(f"{source}: a JointState with {len(msg.name)} names and "
                                        f"{len(msg.position)} positions")
                    joints.append(np.asarray(msg.position, dtype=np.float64)[index])
                elif msgtype == TRANSFORM_TYPE:
                    rows.append(_pose_row(msg.transform.translation, msg.transform.rotation))
                else:
                    pose = msg.pose.pose if msgtype.endswith("WithCovarianceStamped") else msg.pose
                    rows.append(_pose_row(pose.position, pose.orientation))
                stamps.append(t)
    except DataError:
        raise
    except (FileNotFoundError, ImportError):
        raise
    except Exception as e:  # rosbags raises its own reader errors for truncated or foreign files
        raise DataError(f"{path}: cannot read the bag ({type(e).__name__}: {e})") from None

    if msgtype == TF_TYPE and not rows:
        raise DataError(f"{source}: no transform from {frames[0]!r} to {frames[1]!r}")
    # seconds from the first message, exact in ns before the conversion (Recording.time is what a user sees)
    t = (np.asarray(stamps, dtype=np.int64) - (stamps[0] if stamps else 0)) * 1e-9
    if msgtype == JOINT_STATE_TYPE:
        q = np.stack(joints) if joints else np.zeros((0, robot.dof))
        if not np.all(np.isfinite(q)):
            raise DataError(f"{source}: message {int(np.argmax(~np.isfinite(q).all(axis=1)))} has NaN joint positions")
        poses = robot.fk(q) if len(q) else np.zeros((0, 4, 4))
        return Recording(source, "SE3", t, poses)
    data = np.stack(rows) if rows else np.zeros((0, 7))
    if not np.all(np.isfinite(data)):
        raise DataError(f"{source}: message {int(np.argmax(~np.isfinite(data).all(axis=1)))} has a NaN pose")
    if len(data) < 3:
        raise DataError(f"{source}: {len(data)} message(s); a demonstration needs at least 3")
    poses = np.tile(np.eye(4), (len(data), 1, 1))
    poses[:, :3, :3] = quaternions_to_matrices(data[:, 3:], "wxyz", source)
    poses[:, :3, 3] = data[:, :3]
    return Recording(source, "SE3", t, poses)


def _joint_index(names: Sequence[str], chain: Sequence[str], source: str) -> np.ndarray:
    missing = [j for j in chain if j not in names]
    if missing:
        raise DataError(f"{source}: the JointState lacks the chain's joint(s) {', '.join(missing)} "
                        f"(it has {', '.join(names)})")
    return np.array([names.index(j) for j in chain])


def read_bags(paths: Sequence[str], topic: str, *, frames=None, robot=None) -> List[Recording]:
    return [read_bag(p, topic, frames=frames, robot=robot) for p in paths]
