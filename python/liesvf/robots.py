"""Moved to liesvf.control.robots; kept so existing imports work (and ``python -m liesvf.robots NAME``)."""
import sys

from .control.robots import NAMES, PANDA_URDF, model

__all__ = ["NAMES", "PANDA_URDF", "model"]


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: python -m liesvf.robots NAME   (prints the URDF path)")
    print(model(sys.argv[1])[0])
