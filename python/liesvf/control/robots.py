"""Robot models that come with liesvf or its extras: ``(urdf path, base link, tip link)`` by name.

- ``"kuka"``: the paper's KUKA LWR 4 (``urdf/kuka_lwr4.urdf``, shipped; its meshes are not, see liesvf.control.mujoco);
- ``"panda"``: the Franka Emika Panda of ``example-robot-data`` (``pip install 'liesvf[robots]'``; works offline),
  tool frame ``panda_hand_tcp``.

``python -m liesvf.robots panda`` prints the URDF path (for ``liesvf run --urdf``);
``Robot.from_urdf(*model("panda"))`` builds the arm.
"""
from __future__ import annotations

import importlib.metadata
from typing import Tuple

from ..pouring import KUKA_BASE, KUKA_TIP, repo_urdf

NAMES = ("kuka", "panda")
PANDA_URDF = "cmeel.prefix/share/example-robot-data/robots/panda_description/urdf/panda.urdf"


def model(name: str) -> Tuple[str, str, str]:
    """``(urdf, base, tip)`` of a known robot; ValueError for an unknown name, MissingDependency for a missing extra."""
    if name == "kuka":
        return repo_urdf("kuka_lwr4.urdf"), KUKA_BASE, KUKA_TIP
    if name == "panda":
        from ..extras import require

        require("robots", "the Panda model")
        path = importlib.metadata.distribution("example-robot-data").locate_file(PANDA_URDF)
        return str(path), "panda_link0", "panda_hand_tcp"
    raise ValueError(f"unknown robot {name!r}; known: {', '.join(NAMES)}")
