"""Demonstrations from CSV files: one header row of column names, one sample per row.

Which columns mean what is a :class:`CsvLayout`; every field left ``None`` is found by its usual name in the
header (case-insensitive):

- time (s): ``t``, ``time``, ``timestamp``, ``stamp`` (times ``time_scale``, e.g. 1e-9 for nanoseconds), or no
  time column and a fixed ``dt``;
- demonstration id: ``id``, ``demo``, ``demo_id``, ``episode``, ``trajectory`` (rows of one id are one
  demonstration, in file order); without one the file is one demonstration (or several, split at pauses);
- position: ``x, y, z`` (SE(3)), or ``x, y`` with a heading (SE(2));
- orientation, one of: a quaternion ``qw, qx, qy, qz`` (named columns say the order; columns given by hand need
  ``quaternion_order``, ``"wxyz"`` or ``"xyzw"``), a rotation matrix ``r11 .. r33`` or ``r00 .. r22``
  (row-major), roll-pitch-yaw ``roll, pitch, yaw`` (``R = Rz(yaw) Ry(pitch) Rx(roll)``, fixed axes), or a planar
  heading ``yaw`` / ``theta`` (SE(2), SO(2)); angles in radians unless ``degrees``.

The group follows: 3-D position + orientation SE(3), orientation alone SO(3), 2-D position + heading SE(2), heading
alone SO(2). Quaternions must have unit norm to ``QUATERNION_TOLERANCE`` (then normalised): a larger error means a
wrong column or order, so it is an error, not silently fixed. Rotation matrices are checked like every pose of
``liesvf.lie``.
"""
from __future__ import annotations

import csv
import os
from dataclasses import dataclass
from typing import Dict, List, Optional, Sequence

import numpy as np

from .. import lie
from .demonstrations import rpy_to_matrix
from .preprocess import DataError, Recording

QUATERNION_TOLERANCE = 1e-2

TIME_NAMES = ("t", "time", "timestamp", "stamp")
ID_NAMES = ("id", "demo", "demo_id", "episode", "trajectory")
QUATERNION_NAMES = ("qw", "qx", "qy", "qz")
MATRIX_NAMES = (tuple(f"r{i}{j}" for i in (1, 2, 3) for j in (1, 2, 3)),
                tuple(f"r{i}{j}" for i in (0, 1, 2) for j in (0, 1, 2)))
RPY_NAMES = ("roll", "pitch", "yaw")
HEADING_NAMES = ("yaw", "theta")


@dataclass(frozen=True)
class CsvLayout:
    """Column names (see the module docstring); ``None`` = found by the usual names."""

    time: Optional[str] = None
    dt: Optional[float] = None
    time_scale: float = 1.0
    id: Optional[str] = None
    position: Optional[Sequence[str]] = None
    quaternion: Optional[Sequence[str]] = None
    quaternion_order: Optional[str] = None
    matrix: Optional[Sequence[str]] = None
    rpy: Optional[Sequence[str]] = None
    heading: Optional[str] = None
    degrees: bool = False

    def __post_init__(self):
        if self.quaternion_order not in (None, "wxyz", "xyzw"):
            raise ValueError(f"quaternion_order must be 'wxyz' or 'xyzw', got {self.quaternion_order!r}")
        if self.quaternion is not None and len(self.quaternion) != 4:
            raise ValueError(f"quaternion needs 4 column names, got {list(self.quaternion)}")
        if self.quaternion is not None and self.quaternion_order is None:
            raise ValueError("say the order of the quaternion columns: quaternion_order='wxyz' or 'xyzw'")
        if self.matrix is not None and len(self.matrix) != 9:
            raise ValueError(f"matrix needs 9 column names (row-major), got {list(self.matrix)}")
        if self.rpy is not None and len(self.rpy) != 3:
            raise ValueError(f"rpy needs 3 column names (roll, pitch, yaw), got {list(self.rpy)}")
        if self.position is not None and len(self.position) not in (2, 3):
            raise ValueError(f"position needs 2 or 3 column names, got {list(self.position)}")
        given = [n for n in ("quaternion", "matrix", "rpy", "heading") if getattr(self, n) is not None]
        if len(given) > 1:
            raise ValueError(f"give one orientation, not {' and '.join(given)}")
        if self.dt is not None and not (np.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"dt must be positive, got {self.dt}")
        if not (np.isfinite(self.time_scale) and self.time_scale > 0):
            raise ValueError(f"time_scale must be positive, got {self.time_scale}")


def _read_table(path: str) -> Dict[str, List[str]]:
    """Columns by name (stripped; lower-case lookups are done by :func:`_find`)."""
    try:
        with open(path, newline="", encoding="utf-8") as f:
            rows = list(csv.reader(f))
    except UnicodeDecodeError:
        raise DataError(f"{path}: not a text CSV file") from None
    except csv.Error as e:
        raise DataError(f"{path}: not a valid CSV file ({e})") from None
    rows = [r for r in rows if any(c.strip() for c in r)]
    if not rows:
        raise DataError(f"{path}: empty file")
    header = [c.strip() for c in rows[0]]
    if len(set(h.lower() for h in header)) != len(header):
        raise DataError(f"{path}: repeated column names in the header {header}")
    for k, r in enumerate(rows[1:], start=2):
        if len(r) != len(header):
            raise DataError(f"{path}: line {k} has {len(r)} fields, the header {len(header)} (truncated file?)")
    return {h: [r[i].strip() for r in rows[1:]] for i, h in enumerate(header)}


def _find(table, names: Sequence[str]) -> Optional[str]:
    lower = {h.lower(): h for h in table}
    for n in names:
        if n.lower() in lower:
            return lower[n.lower()]
    return None


def _column(table, name: str, path: str) -> np.ndarray:
    lower = {h.lower(): h for h in table}
    if name.lower() not in lower:
        raise DataError(f"{path}: no column {name!r} (columns: {', '.join(table)})")
    values = table[lower[name.lower()]]
    out = np.empty(len(values))
    for k, v in enumerate(values):
        try:
            out[k] = float(v)
        except ValueError:
            raise DataError(f"{path}: line {k + 2}, column {name!r}: {v!r} is not a number") from None
    bad = np.flatnonzero(~np.isfinite(out))
    if len(bad):
        raise DataError(f"{path}: line {int(bad[0]) + 2}, column {name!r} is NaN or infinite")
    return out


def _columns(table, names, path) -> np.ndarray:
    return np.stack([_column(table, n, path) for n in names], axis=1)


def quaternions_to_matrices(q: np.ndarray, order: str, source: str) -> np.ndarray:
    """``q [N, 4]`` in ``order`` (``"wxyz"`` or ``"xyzw"``) -> rotation matrices ``[N, 3, 3]`` (unit norm to
    ``QUATERNION_TOLERANCE``, then normalised; ``q`` and ``-q`` give the same matrix)."""
    q = np.asarray(q, dtype=np.float64)
    w, x, y, z = (q.T if order == "wxyz" else q[:, [3, 0, 1, 2]].T)
    norm = np.sqrt(w * w + x * x + y * y + z * z)
    bad = np.flatnonzero(np.abs(norm - 1) > QUATERNION_TOLERANCE)
    if len(bad):
        k = int(bad[0])
        raise DataError(f"{source}: sample {k}: quaternion norm {norm[k]:.6g} is not 1 (wrong columns or order? "
                        f"the order is {order})")
    w, x, y, z = w / norm, x / norm, y / norm, z / norm
    r = np.empty((len(q), 3, 3))
    r[:, 0, 0] = 1 - 2 * (y * y + z * z)
    r[:, 0, 1] = 2 * (x * y - w * z)
    r[:, 0, 2] = 2 * (x * z + w * y)
    r[:, 1, 0] = 2 * (x * y + w * z)
    r[:, 1, 1] = 1 - 2 * (x * x + z * z)
    r[:, 1, 2] = 2 * (y * z - w * x)
    r[:, 2, 0] = 2 * (x * z - w * y)
    r[:, 2, 1] = 2 * (y * z + w * x)
    r[:, 2, 2] = 1 - 2 * (x * x + y * y)
    return r


def check_rotations(r: np.ndarray, source: str) -> None:
    ok = lie.SO3.is_valid(r, 1e-4) if r.shape[-1] == 3 else lie.SO2.is_valid(r, 1e-4)
    bad = np.flatnonzero(~np.atleast_1d(ok))
    if len(bad):
        raise DataError(f"{source}: sample {int(bad[0])}: the rotation matrix is not orthonormal with det 1")


def _orientation(table, layout: CsvLayout, path: str):
    """(kind, rotation matrices [N, n, n]) with kind 3 (3-D rotation) or 2 (heading)."""
    scale = np.pi / 180 if layout.degrees else 1.0
    if layout.quaternion is not None:
        return 3, quaternions_to_matrices(_columns(table, layout.quaternion, path), layout.quaternion_order, path)
    if layout.matrix is not None:
        r = _columns(table, layout.matrix, path).reshape(-1, 3, 3)
        check_rotations(r, path)
        return 3, r
    if layout.rpy is not None:
        return 3, rpy_to_matrix(scale * _columns(table, layout.rpy, path))
    if layout.heading is not None:
        return 2, lie.SO2.exp(scale * _column(table, layout.heading, path))
    if all(_find(table, [n]) for n in QUATERNION_NAMES):
        return 3, quaternions_to_matrices(_columns(table, QUATERNION_NAMES, path), "wxyz", path)
    for names in MATRIX_NAMES:
        if all(_find(table, [n]) for n in names):
            r = _columns(table, names, path).reshape(-1, 3, 3)
            check_rotations(r, path)
            return 3, r
    if all(_find(table, [n]) for n in RPY_NAMES):
        return 3, rpy_to_matrix(scale * _columns(table, RPY_NAMES, path))
    heading = _find(table, HEADING_NAMES)
    if heading is not None:
        return 2, lie.SO2.exp(scale * _column(table, heading, path))
    raise DataError(f"{path}: no orientation columns found (qw,qx,qy,qz / r11..r33 / roll,pitch,yaw / yaw; "
                    f"columns: {', '.join(table)}); name them in the layout")


def read_csv(path: str, layout: CsvLayout = CsvLayout()) -> List[Recording]:
    """The recordings of one CSV file (one per demonstration id, or one). Raises :class:`DataError`."""
    table = _read_table(path)
    n_rows = len(next(iter(table.values())))
    if n_rows == 0:
        raise DataError(f"{path}: a header and no samples")
    kind, rot = _orientation(table, layout, path)
    pos_names = layout.position
    if pos_names is None:
        candidates = ("x", "y", "z") if kind == 3 else ("x", "y")
        if all(_find(table, [n]) for n in candidates):
            pos_names = candidates
    pos = _columns(table, pos_names, path) if pos_names is not None else None
    if pos is not None and pos.shape[1] != kind:
        raise DataError(f"{path}: {pos.shape[1]}-D positions with a {kind}-D orientation")
    group = {(3, True): "SE3", (3, False): "SO3", (2, True): "SE2", (2, False): "SO2"}[(kind, pos is not None)]
    if pos is None:
        poses = rot
    else:
        poses = np.tile(np.eye(kind + 1), (n_rows, 1, 1))
        poses[:, :kind, :kind] = rot
        poses[:, :kind, kind] = pos

    time_name = layout.time or _find(table, TIME_NAMES)
    if time_name is not None and layout.dt is None:
        t = layout.time_scale * _column(table, time_name, path)
    elif layout.dt is not None:
        t = layout.dt * np.arange(n_rows)
    else:
        raise DataError(f"{path}: no time column (t / time / timestamp / stamp): name it, or give a fixed dt")

    id_name = layout.id or _find(table, ID_NAMES)
    if id_name is None:
        return [Recording(path, group, t, poses)]
    if layout.id is not None and _find(table, [layout.id]) is None:
        raise DataError(f"{path}: no column {layout.id!r} (columns: {', '.join(table)})")
    ids = table[_find(table, [id_name])]
    order = list(dict.fromkeys(ids))
    ids = np.asarray(ids)
    return [Recording(f"{path} ({id_name} {i})", group, t[ids == i], poses[ids == i]) for i in order]


def read_csv_folder(folder: str, layout: CsvLayout = CsvLayout()) -> List[Recording]:
    """Every ``*.csv`` in ``folder`` (sorted by name), each read by :func:`read_csv`."""
    files = sorted(f for f in os.listdir(folder) if f.lower().endswith(".csv"))
    if not files:
        raise DataError(f"{folder}: no .csv files")
    out: List[Recording] = []
    for f in files:
        out.extend(read_csv(os.path.join(folder, f), layout))
    return out
