"""Regenerate the seed corpus of fuzz_safetensors: small valid field files from the torch exporter (per group an
Euler file and a spline file, two files with a speed factor, each under the fuzzer's -max_len of 4096 bytes) plus the reader fixture. Run from the
repo root: PYTHONPATH=python .venv/bin/python tests/fuzz/make_corpus.py
"""
import os
import shutil
import warnings

import torch

from liesvf.groups import TANGENT_DIM
from liesvf.field.model import StableVectorField

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "corpus")
warnings.simplefilter("ignore")
torch.manual_seed(0)
os.makedirs(OUT, exist_ok=True)
for group in ("SO2", "SO3", "SE2", "SE3", "S2"):
    model = StableVectorField(group, hidden=3, layers=1, steps=2, flow="euler").double()
    model.export(os.path.join(OUT, f"field_{group}.safetensors"))
# Spline files (format_version 2): a coupling layer per coordinate (at most 4: SE3's file stays under 4096 bytes),
# 3 bins, random parameters (a flow that moves).
torch.manual_seed(1)
for group in ("SO2", "SO3", "SE2", "SE3", "S2"):
    model = StableVectorField(group, hidden=3, layers=1, flow="spline", spline_layers=min(TANGENT_DIM[group], 4),
                              spline_bins=3).double()
    with torch.no_grad():
        for p in model.spline.parameters():
            p.normal_()
    model.export(os.path.join(OUT, f"field_spline_{group}.safetensors"))
# Speed-factor files (format_version 3): an S2 spline field and an SO3 Euler field with a 2-unit speed MLP.
torch.manual_seed(2)
for group, flow in (("S2", "spline"), ("SO3", "euler")):
    model = StableVectorField(group, hidden=2, layers=1, steps=2, flow=flow, spline_layers=2, spline_bins=3,
                              speed_factor=(0.5, 2.0)).double()
    with torch.no_grad():
        for p in model.speed_factor.parameters():
            p.normal_()
    model.export(os.path.join(OUT, f"field_speed_{group}_{flow}.safetensors"))
shutil.copy(os.path.join(HERE, "..", "data", "fields", "tiny.safetensors"), os.path.join(OUT, "tiny.safetensors"))
