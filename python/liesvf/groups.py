"""Facts about the five supported manifolds, shared by the model, the data tools and the CLI.

See docs/conventions.md for the chart and the velocity convention of each group.
"""
from __future__ import annotations

from ._core import ModelError
from ._core import group_facts as _group_facts

# The table is written once, in C++ (cpp/src/field/groups.cpp), and read from there.
_FACTS = _group_facts()

GROUPS = tuple(_FACTS)

#: Tangent (chart) dimension d.
TANGENT_DIM = {g: f["tangent_dim"] for g, f in _FACTS.items()}
#: Dimension of the public velocity returned by a field.
VELOCITY_DIM = {g: f["velocity_dim"] for g, f in _FACTS.items()}
#: Shape of one pose.
POSE_SHAPE = {g: tuple(f["pose_shape"]) for g, f in _FACTS.items()}
#: Number of position coordinates (the workspace box); 0 for rotation-only manifolds.
POSITION_DIM = {g: f["position_dim"] for g, f in _FACTS.items()}
#: sup over the domain of alpha(u) + |u| |grad alpha(u)| (docs/conventions.md, "The bounded flow").
LIPSCHITZ_ALPHA = {g: f["lipschitz_alpha"] for g, f in _FACTS.items()}
#: dt * Lip(h) <= gamma < GAMMA_MAX for any parameters.
GAMMA_MAX = 0.9


def check_group(group: str) -> str:
    """Return ``group`` normalised to upper case, or raise ``liesvf.ModelError`` (a ValueError), as C++ does."""
    if not isinstance(group, str) or group.upper() not in GROUPS:
        raise ModelError(f"unknown group {group!r}; expected one of {', '.join(GROUPS)}")
    return group.upper()
