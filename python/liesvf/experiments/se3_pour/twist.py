"""The models as batched numpy twist functions ``(poses, targets) -> [p_dot; omega]`` and as C++ task-space fields."""
from __future__ import annotations

from typing import Callable

import numpy as np
import torch

from ... import _core

TwistFn = Callable[[np.ndarray, np.ndarray], np.ndarray]


def torch_twist_fn(velocity: Callable[[torch.Tensor, torch.Tensor], torch.Tensor]) -> TwistFn:
    """numpy ``(poses [B, 4, 4], targets [B, 4, 4]) -> [B, 6]`` from a torch ``velocity(X, H)``."""

    def fn(X, H):
        with torch.no_grad():
            return velocity(torch.as_tensor(X, dtype=torch.float64),
                            torch.as_tensor(H, dtype=torch.float64)).numpy()

    return fn


def chart_model_velocity(model) -> Callable[[torch.Tensor, torch.Tensor], torch.Tensor]:
    """``velocity(X, H)`` of a StableVectorField (or subclass: the INN) toward per-sample targets H."""
    from ...field.chart import chart_differential, chart_log

    model = model.double().eval()

    def velocity(X, H):
        z = chart_log("SE3", X, H)
        return (chart_differential("SE3", z, H) @ model.chart_velocity(z).unsqueeze(-1)).squeeze(-1)

    return velocity


def vector_field_twist_fn(field) -> TwistFn:
    """The same interface for an exported liesvf.VectorField (C++, batched per distinct target)."""

    def fn(X, H):
        out = np.empty((len(X), 6))
        keys = [h.tobytes() for h in H]
        for key in dict.fromkeys(keys):
            idx = [i for i, k in enumerate(keys) if k == key]
            out[idx] = field.evaluate(X[idx], target=H[idx[0]])
        return out

    return fn


class PyTwistField(_core.PythonTaskSpaceField):
    """A batched numpy twist function as a TaskSpaceField, one pose per call (slow; for diagnostics)."""

    def __init__(self, fn: TwistFn, target: np.ndarray):
        super().__init__(target)
        self._fn = fn

    def twist(self, pose, target):
        return self._fn(pose[None], target[None])[0]
