"""Robot models that come with liesvf or its extras: ``(urdf path, base link, tip link)`` by name.

- ``"kuka"``: the paper's KUKA LWR 4 (``urdf/kuka_lwr4.urdf``, shipped; its meshes are not, see liesvf.control.mujoco);
- ``"panda"``: the Franka Emika Panda of ``example-robot-data`` (``pip install 'liesvf[robots]'``; works offline),
  tool frame ``panda_hand_tcp``.

``python -m liesvf.control.robots panda`` prints the URDF path (for ``liesvf run --urdf``);
``Robot.from_urdf(*model("panda"))`` builds the arm.
"""
from __future__ import annotations

import importlib.metadata
import os
import sys
from typing import Tuple

#: Base and tip links of the arm in urdf/kuka_lwr4.urdf; the demos are expressed in its world frame.
KUKA_BASE, KUKA_TIP = "world", "R_endeffector_link"
NAMES = ("kuka", "panda")
PANDA_URDF = "cmeel.prefix/share/example-robot-data/robots/panda_description/urdf/panda.urdf"


def repo_urdf(name: str) -> str:
    """Path of a URDF shipped with liesvf (installed copy first, then the source tree)."""
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    for candidate in (os.path.join(here, "resources", "urdf", name),
                      os.path.join(os.path.dirname(os.path.dirname(here)), "urdf", name)):
        if os.path.exists(candidate):
            return candidate
    raise FileNotFoundError(f"URDF {name} not found next to liesvf")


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


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: python -m liesvf.control.robots NAME   (prints the URDF path)")
    print(model(sys.argv[1])[0])
