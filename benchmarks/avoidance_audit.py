"""The field-level composition's audit (docs/composition.md, "Measured"): a learned field composed with obstacle
avoidance (liesvf.ModulatedField) from random starts outside the obstacles, against the same starts along the
field alone: paths that enter an obstacle's margin, arrivals, saddles, slowdown, and the cost of the modulation.

  S2:  our field of the S2 LASA experiment (BendedLine, its quick settings) with a forbidden cap across the
       demonstrations (centred on the mean demonstration's middle);
  SE3: the README demo's pouring field (--se3 FILE, or trained here as `liesvf demo` trains it) with the scene
       python/liesvf/resources/scenes/pouring_obstacles.yaml (a sphere and a box across the demonstrations' paths,
       a table plane below them).

Usage: python benchmarks/avoidance_audit.py OUT_DIR [--starts 10000] [--se3 FILE] [--s2 FILE]
Writes OUT_DIR/avoidance.json and prints one line per case.
"""
from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

import liesvf
from liesvf.measure import avoidance_audit, random_poses

SCENE = os.path.join(os.path.dirname(liesvf.__file__), "resources", "scenes", "pouring_obstacles.yaml")
S2_SHAPE, S2_CAP_ANGLE, S2_INFLUENCE = "BendedLine", 0.15, 0.05


def s2_case(out: str, path: str = None):
    import torch

    from liesvf.experiments.s2_lasa.data import TARGET, demonstrations, sphere_demos
    from liesvf.experiments.s2_lasa.models import make_model
    from liesvf.experiments.s2_lasa.settings import QUICK
    from liesvf.train import fit

    trajs, dts, _ = sphere_demos(S2_SHAPE)
    if path is None:
        path = os.path.join(out, f"s2-{S2_SHAPE}.safetensors")
        if not os.path.exists(path):
            torch.set_num_threads(1)
            m = make_model("ours", QUICK, 0)
            fit(m, demonstrations(trajs, dts), steps=QUICK["iterations"], batch_size=QUICK["batch_size"],
                lr=QUICK["spline_lr"], val_trajectories=[], seed=0, progress=False)
            m.export(path)
    field = liesvf.VectorField.load(path)
    mid = np.mean([t[len(t) // 2] for t in trajs], axis=0)
    center = mid / np.linalg.norm(mid)
    radius = 2 * np.sin(S2_CAP_ANGLE / 2)       # the ball centred on the sphere whose cap has that angle
    scene = liesvf.Scene.from_yaml(f"obstacles:\n  - {{type: sphere, center: {center.tolist()}, radius: {radius}}}\n")
    desc = (f"S2 {S2_SHAPE} (ours, quick settings), a cap of {S2_CAP_ANGLE} rad around the demonstrations' "
            f"middle, influence {S2_INFLUENCE}")
    return desc, liesvf.ModulatedField(field, scene, influence=S2_INFLUENCE), np.asarray(TARGET)


def se3_case(out: str, path: str = None):
    if path is None:
        path = os.path.join(out, "pouring.safetensors")
        if not os.path.exists(path):
            from liesvf.demo import run_demo
            run_demo(out=os.path.join(out, "demo"), seconds=1.0, progress=False)
            os.replace(os.path.join(out, "demo", "pouring.safetensors"), path)
    field = liesvf.VectorField.load(path)
    scene = liesvf.Scene.load(SCENE)
    desc = f"SE3 pouring (the README demo's field), {os.path.basename(SCENE)}, tool radius 0.02 m, influence 0.1 m"
    return desc, liesvf.ModulatedField(field, scene, tool_radius=0.02, influence=0.1), None


def modulation_cost(mf, n: int = 20000) -> float:
    """Microseconds per pose that mf(x) costs beyond field(x), one thread, poses near the obstacles."""
    field = mf.field
    x = random_poses(field.group, n, np.asarray(field.target),
                     np.asarray(field.chart_scale)[:3] if field.group == "SE3" else (), seed=5)
    best = {}
    for name, fn in (("field", lambda: field.evaluate(x, threads=1)), ("modulated", lambda: mf.evaluate(x, threads=1))):
        times = []
        for _ in range(5):
            t0 = time.perf_counter()
            fn()
            times.append(time.perf_counter() - t0)
        best[name] = min(times)
    return 1e6 * (best["modulated"] - best["field"]) / n


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out")
    ap.add_argument("--starts", type=int, default=10000)
    ap.add_argument("--se3", help="an exported SE3 field (default: trained as `liesvf demo` trains it)")
    ap.add_argument("--s2", help="an exported S2 field (default: ours on BendedLine, the experiment's quick settings)")
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    rows = []
    for make, path in ((s2_case, args.s2), (se3_case, args.se3)):
        desc, mf, _ = make(args.out, path)
        t0 = time.perf_counter()
        res = avoidance_audit(mf, starts=args.starts, seconds=20.0, dt=0.01, tol=1e-3, seed=0)
        wall = time.perf_counter() - t0
        row = dict(case=desc, target_clearance=mf.target_clearance, audit_seconds=wall,
                   modulation_us_per_pose=modulation_cost(mf), **res.__dict__)
        rows.append(row)
        print(f"{desc}: {res.summary()}; modulation {row['modulation_us_per_pose']:.2f} us/pose; {wall:.0f} s",
              flush=True)
    with open(os.path.join(args.out, "avoidance.json"), "w") as f:
        json.dump(rows, f, indent=1)
    return 0 if all(r["collisions"] == 0 for r in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
