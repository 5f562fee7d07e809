"""The scene layer: obstacles in the world frame with exact signed distances (as cpp/include/liesvf/scene in C++),
between the lie and the field layers.

- ``Scene`` (C++): spheres, boxes, capsules, cylinders and planes (half-spaces) with a margin, loaded from YAML
  (``Scene.load(path)``, ``Scene.from_yaml(text)``) or from a URDF's collision geometry (``Scene.from_urdf(path,
  margin)``); ``distance(p)``, ``distance_and_gradient(p)``, batched ``distances(P)`` and
  ``distances_and_gradients(P)`` for ``P`` of shape ``(*, 3)``; ``obstacles()`` lists them as dicts.
"""
from .._core import Scene

__all__ = ["Scene"]
