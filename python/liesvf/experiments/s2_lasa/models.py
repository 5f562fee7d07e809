"""The compared models (ours, affine and RFF coupling), built in float64 from a seed whatever the default dtype."""
from __future__ import annotations

import contextlib
from typing import Any, Dict, Sequence

import torch

from .data import TARGET

MODELS = ("ours", "affine", "rff")
#: Also runnable (``models=``): our field with the Euler flow, the default before the spline flow.
EXTRA_MODELS = ("euler_flow",)
MODEL_LABELS = {"ours": "ours (spline flow)", "affine": "affine coupling (ImitationFlow-style)",
                "rff": "RFF coupling (Euclideanizing-Flows-style)", "euler_flow": "ours, Euler flow"}

#: StableVectorField's spline-flow arguments a settings dict may carry.
SPLINE_KEYS = ("spline_layers", "spline_bins", "spline_log_slope", "spline_lipschitz")


@contextlib.contextmanager
def init_dtype():
    """Run with torch's default dtype at float32 (its stock value), restoring the caller's afterwards.

    The initial parameters and the RFF frequencies are drawn in the default dtype and then cast to float64, and a
    float32 draw is not a float64 draw from the same seed. Without this a job's numbers would depend on its
    caller: a process that had set ``torch.set_default_dtype(torch.float64)`` (as some test modules do when
    pytest imports them) got other models than the CLI, and a forked local worker inherits that setting while a
    Ray worker does not.
    """
    saved = torch.get_default_dtype()
    torch.set_default_dtype(torch.float32)
    try:
        yield
    finally:
        torch.set_default_dtype(saved)


def make_model(name: str, settings: Dict[str, Any], seed: int, target: Sequence[float] = TARGET):
    """A fresh float64 model; the seed fixes its initial parameters (and the RFF features), drawn in float32
    whatever the caller's default dtype (:func:`init_dtype`) and then cast."""
    with init_dtype():
        return _make_model(name, settings, seed, target)


def _make_model(name, settings, seed, target):
    from ...baselines import AffineCouplingField, RFFCouplingField
    from ...field.model import StableVectorField

    torch.manual_seed(seed)
    s = settings
    if name in ("ours", "euler_flow"):
        flow = s.get("flow", "euler") if name == "ours" else "euler"
        spline = {k: s[k] for k in SPLINE_KEYS if k in s} if flow == "spline" else {}
        sf = float(s.get("speed_factor", 0.0))
        m = StableVectorField("S2", target, hidden=s["hidden"], layers=s["layers"], steps=s["flow_steps"],
                              flow=flow, speed_factor=(1.0 / sf, sf) if sf > 0 else None, **spline)
    elif name == "affine":
        m = AffineCouplingField("S2", target, hidden=s["hidden"], layers=s["layers"], blocks=s["blocks"])
    elif name == "rff":
        m = RFFCouplingField("S2", target, blocks=s["rff_blocks"], features=s["features"],
                             lengthscale=s["lengthscale"])
    else:
        raise ValueError(f"unknown model {name!r}; expected one of {', '.join(MODELS)}")
    return m.double()
