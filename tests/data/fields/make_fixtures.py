"""Regenerate the small safetensors fixtures of the C++ reader tests with the reference `safetensors` package
(an independent writer). Run from the repo root: .venv/bin/python tests/data/fields/make_fixtures.py
"""
import os

import numpy as np
from safetensors.numpy import save_file

HERE = os.path.dirname(os.path.abspath(__file__))

# Values are exactly representable, so the test can state them from this definition.
tensors = {
    "a": (np.arange(6, dtype=np.float64).reshape(2, 3) / 4.0),
    "b": np.array([1.5, -2.25, 0.1], dtype=np.float32),
    "scalar": np.array(7.0, dtype=np.float64),
    "empty": np.zeros((0, 3), dtype=np.float64),
}
save_file(tensors, os.path.join(HERE, "tiny.safetensors"), metadata={"format": "test", "answer": "42"})

# A field written by the real exporter (liesvf.field.model), for the C++ loader test. Needs torch + PYTHONPATH=python.
import sys  # noqa: E402
import warnings  # noqa: E402

sys.path.insert(0, os.path.join(HERE, "..", "..", "..", "python"))
import torch  # noqa: E402

from liesvf.field.model import StableVectorField  # noqa: E402

warnings.simplefilter("ignore")
torch.manual_seed(3)
H = np.eye(4)
H[:3, :3] = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
H[:3, 3] = [0.4, -0.2, 0.3]
model = StableVectorField("SE3", target=H, bounds=[0.5, 0.6, 0.7], hidden=8, layers=2, steps=5, flow="euler").double()
with torch.no_grad():
    for layer in model.psi:
        layer.weight.normal_()
        layer.bias.normal_(0.0, 0.8)
    model.gamma_logit.fill_(1.5)
    model.log_kappa.fill_(0.2)
model.export(os.path.join(HERE, "exported_se3.safetensors"))
