"""Demonstration data: (pose, velocity) pairs on a group, from arrays, CSV files or ROS bags.

- :class:`Demonstrations` (``demonstrations.py``): the training set, velocities in the public convention of
  docs/conventions.md (SE3: ``[p_dot; omega_world]``); ``load_npz``, ``load_pouring``;
- ``csvfile.py``, ``rosbag.py``: readers that return raw :class:`Recording` s;
- ``preprocess.py``: resampling, velocity filter, standstill trimming and splitting, the same for every source;
- :func:`load`: any supported file or folder -> :class:`Demonstrations`, what ``liesvf train --data`` calls.
"""
from __future__ import annotations

import os
from typing import Optional, Tuple

from .csvfile import CsvLayout, read_csv, read_csv_folder
from .demonstrations import (Demonstrations, default_pouring_path, load_npz, load_pouring, rpy_to_matrix,
                             se3_mean, step_velocity)
from .preprocess import DataError, Preprocessing, Recording, to_demonstrations

__all__ = ["Demonstrations", "DataError", "Recording", "Preprocessing", "CsvLayout", "load", "load_npz",
           "load_pouring", "read_csv", "read_csv_folder", "read_bag", "to_demonstrations", "rpy_to_matrix",
           "se3_mean", "step_velocity", "default_pouring_path"]


def read_bag(*args, **kwargs):
    """:func:`liesvf.data.rosbag.read_bag` (imported on use: it needs the optional ``rosbags`` package)."""
    from .rosbag import read_bag as _read_bag

    return _read_bag(*args, **kwargs)


def load(path: str, *, group: Optional[str] = None, topic: Optional[str] = None,
         frames: Optional[Tuple[str, str]] = None, robot=None, layout: CsvLayout = CsvLayout(),
         prep: Preprocessing = Preprocessing()) -> Demonstrations:
    """Demonstrations from ``path``:

    - ``.npz``: :func:`load_npz` (our array layouts; used as stored, no preprocessing);
    - ``.csv``, or a folder of them: :func:`read_csv` with ``layout``;
    - a ROS 1 ``.bag``, a ROS 2 bag folder (``metadata.yaml``) or its ``.db3`` / ``.mcap``, or a folder of bags
      (one recording per bag): :func:`read_bag` of ``topic`` (``frames`` for tf, ``robot`` for JointState);

    then :func:`to_demonstrations` with ``prep``. ``group``, when given, must match what the file holds.
    Raises :class:`DataError` (a ValueError) naming the file and the problem; FileNotFoundError if it is missing.
    """
    from .rosbag import is_bag

    if not os.path.exists(path):
        raise FileNotFoundError(f"no such data file or folder: {path}")
    low = path.lower()
    if low.endswith(".npz"):
        return load_npz(path, group)
    if is_bag(path) or (os.path.isdir(path) and _bags_in(path)):
        if not topic:
            raise DataError(f"{path}: a bag needs the topic to read (--topic)")
        paths = [path] if is_bag(path) else _bags_in(path)
        recordings = [read_bag(p, topic, frames=frames, robot=robot) for p in paths]
    elif low.endswith(".csv"):
        recordings = read_csv(path, layout)
    elif os.path.isdir(path):
        recordings = read_csv_folder(path, layout)
    else:
        raise DataError(f"{path}: unknown data format (expected .npz, .csv, a folder of .csv, or a ROS bag)")
    if group is not None and recordings[0].group != group.upper():
        raise DataError(f"{path}: holds {recordings[0].group} poses, not {group}")
    return to_demonstrations(recordings, prep)


def _bags_in(folder: str):
    from .rosbag import is_bag

    entries = sorted(os.path.join(folder, e) for e in os.listdir(folder))
    return [e for e in entries if is_bag(e)]
