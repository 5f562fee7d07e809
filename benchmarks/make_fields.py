"""Write the weight files the benchmarks evaluate (build/bench/fields/, not committed).

Untrained fields: the cost of an evaluation does not depend on the values of the weights (tanh, GEMV), only on
the layer sizes and the number of steps, and on the pose being inside the domain (outside, h = 0 and the flow
stops early); the benchmarks draw their poses inside. Biases are randomised (a trained field has non-zero
biases) with a fixed seed, so every run writes the same files.

Usage: python benchmarks/make_fields.py [OUT_DIR]   (default build/bench/fields)
"""
from __future__ import annotations

import json
import os
import sys

import torch

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(ROOT, "python"))

from liesvf.field.model import StableVectorField  # noqa: E402

# name -> (group, hidden, layers, steps). "default" = the StableVectorField defaults; "paper" = the paper's SE(3)
# model (6-512-512-6 tanh, 5 Euler steps).
def _library_defaults() -> dict:
    import inspect

    sig = inspect.signature(StableVectorField.__init__).parameters
    return {k: sig[k].default for k in ("hidden", "layers", "steps", "flow")}


DEFAULT = _library_defaults()  # flow="spline", hidden=32, layers=2 at the time of writing
W0 = DEFAULT["hidden"]  # the Euler width, depth and steps sweeps are at the default width
EULER = dict(DEFAULT, flow="euler")  # the earlier default: hidden=32, layers=2, 10 Euler steps
PAPER = dict(hidden=512, layers=2, steps=5, flow="euler")
WIDTHS = [16, 32, 64, 128, 256, 512]
DEPTHS = [1, 2, 3, 4]
STEPS = [1, 2, 5, 10, 20, 40]
BOUNDS = 1.0  # metres: the workspace box half-width (poses are drawn well inside)


def model_label(cfg: dict) -> str:
    """How the report names a model: "spline flow, conditioners 32-32" or "Euler flow, 32-32, K=10"."""
    widths = "-".join([str(cfg["hidden"])] * cfg["layers"])
    if cfg["flow"] == "spline":
        return f"spline flow, conditioners {widths}"
    return f"Euler flow, {widths}, K={cfg['steps']}"


def field_specs() -> dict:
    specs = {
        "se3_default": ("SE3", DEFAULT),
        "se3_euler": ("SE3", EULER),
        "se3_paper": ("SE3", PAPER),
        "so2_default": ("SO2", DEFAULT),
        "so3_default": ("SO3", DEFAULT),
        "se2_default": ("SE2", DEFAULT),
        "s2_default": ("S2", DEFAULT),
    }
    for w in WIDTHS:
        specs[f"se3_w{w}_l2_k10"] = ("SE3", dict(hidden=w, layers=2, steps=10, flow="euler"))
    for l in DEPTHS:
        specs[f"se3_w{W0}_l{l}_k10"] = ("SE3", dict(hidden=W0, layers=l, steps=10, flow="euler"))
    for k in STEPS:
        specs[f"se3_w{W0}_l2_k{k}"] = ("SE3", dict(hidden=W0, layers=2, steps=k, flow="euler"))
    return specs


def make(group: str, cfg: dict, seed: int) -> StableVectorField:
    torch.manual_seed(seed)
    bounds = BOUNDS if group in ("SE2", "SE3") else None
    model = StableVectorField(group, bounds=bounds, **cfg).double()
    with torch.no_grad():
        layers = model.psi if model.flow_type == "euler" else [l for c in model.spline.conditioners for l in c]
        for layer in layers:
            (layer.bias if hasattr(layer, "bias") else layer).normal_(0.0, 0.1)
    return model.eval()


def main(out_dir: str) -> None:
    os.makedirs(out_dir, exist_ok=True)
    index = {}
    for seed, (name, (group, cfg)) in enumerate(sorted(field_specs().items())):
        path = os.path.join(out_dir, name + ".safetensors")
        make(group, cfg, seed).export(path)
        index[name] = dict(group=group, path=path, **cfg)
    with open(os.path.join(out_dir, "index.json"), "w") as f:
        json.dump(index, f, indent=1, sort_keys=True)
    print(f"wrote {len(index)} fields to {out_dir}")


if __name__ == "__main__":
    import warnings

    warnings.filterwarnings("ignore", message="Converting a tensor with requires_grad")
    main(sys.argv[1] if len(sys.argv) > 1 else os.path.join(ROOT, "build", "bench", "fields"))
