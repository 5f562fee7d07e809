"""The exported field file (safetensors): its format name and versions, and the atomic write used for every file.

The layout is in docs/conventions.md; ``StableVectorField.export`` (liesvf.field.model) writes it and
``liesvf.VectorField.load`` (C++) reads it.
"""
from __future__ import annotations

import os
import tempfile
from typing import Union

FORMAT_NAME = "liesvf-field"
FORMAT_VERSION = 1          # Euler files (readable by every liesvf)
FORMAT_VERSION_SPLINE = 2   # spline files (the flow-type entry and its tensors)
FORMAT_VERSION_SPEED = 3    # files with a speed factor (speed_range, speed.*), either flow


def atomic_write(path: Union[str, os.PathLike], write) -> None:
    """Call ``write(tmp_path)`` then rename onto ``path``: readers never see a half-written file."""
    path = os.fspath(path)
    directory = os.path.dirname(os.path.abspath(path))
    os.makedirs(directory, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=os.path.basename(path) + ".tmp-", dir=directory)
    os.close(fd)
    try:
        write(tmp)
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
