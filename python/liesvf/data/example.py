"""Write the shipped pouring demonstrations as recordings a user would bring: ROS bags or a CSV file.

``python -m liesvf.data.example OUT [--demos 7] [--pause 0.5] [--ros2]``

``OUT`` ending in ``.csv``: one CSV file (``demo, t, x, y, z, qx, qy, qz, qw``); anything else: a folder with
one bag per demonstration (``demo_0.bag``, ... ROS 1; with ``--ros2`` ROS 2 bag folders ``demo_0``, ...), each on
``/tool_pose`` (``geometry_msgs/PoseStamped``, frame ``world``, 100 Hz), standing still for ``pause`` seconds
before and after the motion as a recording does (the preprocessing trims it; docs/tutorial.md).
"""
from __future__ import annotations

import argparse
import os
import shutil
from pathlib import Path

import numpy as np

from .demonstrations import load_pouring

TOPIC = "/tool_pose"
FRAME = "world"


def _wxyz(rotations: np.ndarray) -> np.ndarray:
    """Rotation matrices [N, 3, 3] -> unit quaternions [N, 4] (w, x, y, z), w >= 0 (Shepperd's method)."""
    from scipy.spatial.transform import Rotation

    xyzw = Rotation.from_matrix(rotations).as_quat()
    q = xyzw[:, [3, 0, 1, 2]]
    return q * np.where(q[:, :1] < 0, -1.0, 1.0)


def recordings(demos: int = 7, pause: float = 1.0):
    """[(stamps [N], poses [N, 4, 4])]: ``demos`` pouring demonstrations evenly picked from the 63, each
    standing still ``pause`` s before and after."""
    data = load_pouring()
    trajs = data.trajectories
    pick = np.unique(np.linspace(0, len(trajs) - 1, demos).round().astype(int))
    hold = int(round(pause / data.dt))
    out = []
    for i in pick:
        x = np.concatenate([np.repeat(trajs[i][:1], hold, axis=0), trajs[i], np.repeat(trajs[i][-1:], hold, axis=0)])
        out.append((data.dt * np.arange(len(x)), x))
    return out


def _write_bag(path: str, t: np.ndarray, x: np.ndarray, ros2: bool) -> None:
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    msgtype = "geometry_msgs/msg/PoseStamped"
    if ros2:
        from rosbags.rosbag2 import Writer

        writer, serialize = Writer(Path(path), version=8), ts.serialize_cdr
    else:
        from rosbags.rosbag1 import Writer

        writer, serialize = Writer(Path(path)), ts.serialize_ros1
    q = _wxyz(x[:, :3, :3])
    start_ns = 1_700_000_000 * 1_000_000_000       # stamps as a real recording has them
    with writer as w:
        conn = w.add_connection(TOPIC, msgtype, typestore=ts)
        for k in range(len(t)):
            ns = start_ns + int(round(t[k] * 1e9))
            header = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](
                sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000), frame_id=FRAME)
            pose = T["geometry_msgs/msg/Pose"](
                position=T["geometry_msgs/msg/Point"](x=float(x[k, 0, 3]), y=float(x[k, 1, 3]), z=float(x[k, 2, 3])),
                orientation=T["geometry_msgs/msg/Quaternion"](w=float(q[k, 0]), x=float(q[k, 1]), y=float(q[k, 2]),
                                                             z=float(q[k, 3])))
            w.write(conn, ns, bytes(serialize(T[msgtype](header=header, pose=pose), msgtype)))


def write(out: str, demos: int = 7, pause: float = 0.5, ros2: bool = False) -> str:
    """Write the example recordings to ``out`` (module docstring): complete, or nothing (written beside, then
    renamed into place)."""
    recs = recordings(demos, pause)
    if os.path.exists(out):
        raise FileExistsError(f"{out} exists; the example does not overwrite")
    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    tmp = out.rstrip("/") + ".tmp"
    if out.lower().endswith(".csv"):
        with open(tmp, "w") as f:
            f.write("demo,t,x,y,z,qx,qy,qz,qw\n")
            for k, (t, x) in enumerate(recs):
                q = _wxyz(x[:, :3, :3])
                for i in range(len(t)):
                    f.write(f"{k},{t[i]:.4f},{x[i, 0, 3]:.9f},{x[i, 1, 3]:.9f},{x[i, 2, 3]:.9f},"
                            f"{q[i, 1]:.9f},{q[i, 2]:.9f},{q[i, 3]:.9f},{q[i, 0]:.9f}\n")
    else:
        shutil.rmtree(tmp, ignore_errors=True)
        os.makedirs(tmp)
        try:
            for k, (t, x) in enumerate(recs):
                _write_bag(os.path.join(tmp, f"demo_{k}" if ros2 else f"demo_{k}.bag"), t, x, ros2)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
    os.replace(tmp, out)
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m liesvf.data.example", description=__doc__.split("\n")[0])
    p.add_argument("out", help="a .csv file, or a folder for one bag per demonstration")
    p.add_argument("--demos", type=int, default=7)
    p.add_argument("--pause", type=float, default=0.5, help="seconds standing still before and after each motion")
    p.add_argument("--ros2", action="store_true", help="ROS 2 bags (default: ROS 1 .bag files)")
    args = p.parse_args(argv)
    try:
        print(f"wrote {write(args.out, args.demos, args.pause, args.ros2)}")
    except FileExistsError as e:
        p.error(str(e))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
