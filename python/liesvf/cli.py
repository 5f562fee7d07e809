"""The ``liesvf`` command line: train, check, run, plot, demo, experiment.

Bad arguments or inputs end with a one-line ``liesvf: error: ...`` and exit status 2, never a traceback.
"""
from __future__ import annotations

import argparse
import os
import sys
from typing import List, Optional

import numpy as np


def _floats(text: str) -> np.ndarray:
    try:
        values = np.array([float(v) for v in text.replace(",", " ").split()])
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected numbers separated by commas, got {text!r}") from None
    if not np.all(np.isfinite(values)):
        raise argparse.ArgumentTypeError(f"non-finite value in {text!r}")
    return values


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {v}")
    return v


def _positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (v > 0 and np.isfinite(v)):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return v


def _nonnegative_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (v >= 0 and np.isfinite(v)):
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text!r}")
    return v


def _names(*counts: int):
    """argparse type: comma-separated names, as many as one of ``counts``."""
    def parse(text: str):
        names = [n.strip() for n in text.split(",") if n.strip()]
        if len(names) not in counts:
            raise argparse.ArgumentTypeError(f"expected {' or '.join(map(str, counts))} comma-separated names, "
                                             f"got {text!r}")
        return tuple(names)
    return parse


def load_training_data(args):
    """The demonstrations ``liesvf train`` reads (``--data`` and the import flags)."""
    from .data import CsvLayout, Preprocessing, load
    from .data.rosbag import is_bag
    from .extras import require

    if not args.data.lower().endswith(".npz"):
        require("import", f"reading {args.data}", *(("rosbags", "scipy") if is_bag(args.data) or args.topic
                                                     else ("scipy",)))
    robot = None
    if args.urdf or args.base or args.tip:
        if not (args.urdf and args.base and args.tip):
            raise ValueError("--urdf needs --base and --tip (and they need --urdf)")
        from . import Robot
        robot = Robot.from_urdf(args.urdf, args.base, args.tip)
    layout = CsvLayout(time=args.time_column, dt=args.sample_dt, time_scale=args.time_scale, id=args.id_column,
                       position=args.position, quaternion=args.quaternion, quaternion_order=args.quaternion_order,
                       matrix=args.matrix, rpy=args.rpy, heading=args.heading, degrees=args.degrees)
    prep = Preprocessing(dt=args.resample_dt, window=args.filter_window, trim=args.trim,
                         split_pause=args.split_pauses, position_scale=args.position_scale)
    return load(args.data, group=args.group, topic=args.topic, frames=args.frames, robot=robot, layout=layout,
                prep=prep)


def add_import_arguments(parser) -> None:
    """The flags of liesvf.data.load: how CSV files and ROS bags are read and preprocessed."""
    imp = parser.add_argument_group("import (CSV and ROS bags; see liesvf.data)")
    imp.add_argument("--topic", help="bag topic: PoseStamped, TransformStamped, tf (with --frames) or JointState "
                                     "(with --urdf/--base/--tip)")
    imp.add_argument("--frames", type=_names(2), metavar="PARENT,CHILD", help="tf frame pair on a tf topic")
    imp.add_argument("--urdf", help="robot for JointState topics: tool pose by forward kinematics")
    imp.add_argument("--base", help="base link of --urdf")
    imp.add_argument("--tip", help="tool link of --urdf")
    imp.add_argument("--time-column", help="CSV time column (default: t, time, timestamp or stamp)")
    imp.add_argument("--time-scale", type=_positive_float, default=1.0,
                     help="CSV time unit in seconds (1e-9 for nanoseconds)")
    imp.add_argument("--sample-dt", type=_positive_float, help="CSV without a time column: the fixed sample period (s)")
    imp.add_argument("--id-column", help="CSV demonstration id column (default: id, demo, demo_id, episode, trajectory)")
    imp.add_argument("--position", type=_names(2, 3), metavar="X,Y[,Z]", help="CSV position columns (default: x,y,z)")
    imp.add_argument("--quaternion", type=_names(4), metavar="A,B,C,D", help="CSV quaternion columns (with --quaternion-order)")
    imp.add_argument("--quaternion-order", choices=("wxyz", "xyzw"), help="order of the --quaternion columns")
    imp.add_argument("--matrix", type=_names(9), metavar="R11,...,R33", help="CSV rotation-matrix columns, row-major")
    imp.add_argument("--rpy", type=_names(3), metavar="ROLL,PITCH,YAW", help="CSV roll-pitch-yaw columns (R = Rz Ry Rx)")
    imp.add_argument("--heading", help="CSV planar heading column (SE2 / SO2)")
    imp.add_argument("--degrees", action="store_true", help="CSV angles are in degrees")
    imp.add_argument("--position-scale", type=_positive_float, default=1.0, help="multiply positions (0.001: mm -> m)")
    imp.add_argument("--resample-dt", type=_positive_float, help="resampling step (s; default: the median sample step)")
    imp.add_argument("--filter-window", type=float, default=0.1,
                     help="Savitzky-Golay window for the velocities (s; 0: raw finite differences)")
    imp.add_argument("--trim", type=float, default=0.02,
                     help="standstill threshold, a fraction of the peak speed, trimmed at both ends")
    imp.add_argument("--split-pauses", type=_positive_float, metavar="SECONDS",
                     help="split a recording into demonstrations at standstills this long")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="liesvf", description="Stable vector fields on Lie groups.")
    sub = p.add_subparsers(dest="command", required=True)

    t = sub.add_parser("train", help="train a stable field from demonstrations and export it")
    t.add_argument("--group", help="SO2, SO3, SE2, SE3 or S2 (read from the file if it says)")
    t.add_argument("--data", required=True,
                   help="demonstrations: .npz (poses+velocities, poses+lengths+dt, or the pouring layout), .csv or a "
                        "folder of them, a ROS 1 .bag, a ROS 2 bag folder, or a folder of bags (docs/tutorial.md)")
    add_import_arguments(t)
    t.add_argument("--out", required=True, help="output .safetensors")
    t.add_argument("--target", type=_floats, help="target pose, row-major (default: mean end pose / last pose)")
    t.add_argument("--bounds", type=_floats, help="SE2/SE3 workspace half-widths in metres (default: from data)")
    t.add_argument("--flow", choices=("spline", "euler"), default="spline",
                   help="the bounded flow: Euler steps of a capped residual field, or spline coupling layers "
                        "(docs/conventions.md)")
    t.add_argument("--steps", type=_positive_int, default=10, help="Euler steps of the flow (--flow euler)")
    t.add_argument("--spline-layers", type=_positive_int, help="coupling layers (--flow spline; default max(10, 2d))")
    t.add_argument("--spline-bins", type=_positive_int, default=16, help="bins per spline (--flow spline)")
    t.add_argument("--spline-log-slope", type=_positive_float, default=1.0,
                   help="E: every spline slope is in [exp(-2E), exp(2E)] (--flow spline)")
    t.add_argument("--spline-lipschitz", type=_positive_float, default=5.0,
                   help="Lipschitz bound of each conditioner (--flow spline)")
    t.add_argument("--hidden", type=_positive_int, default=32)
    t.add_argument("--layers", type=_positive_int, default=2)
    t.add_argument("--latent-rates", type=_floats,
                   help="relative latent rate per tangent axis, e.g. 1,10,10 for SE2: the field ends moving along "
                        "the slowest axis of the target frame (default: all equal, the paper's y_dot = -kappa y)")
    t.add_argument("--latent-speed", type=_positive_float,
                   help="initial latent speed limit v (learned): y_dot = -sigma(y) K y (default: none)")
    t.add_argument("--speed-factor", type=_floats, metavar="S_MIN,S_MAX",
                   help="a learned speed factor s(y) in [S_MIN, S_MAX]: y_dot = -s(y) sigma(y) K y, the same paths "
                        "with learned timing (default: none; docs/results.md measures when it helps)")
    t.add_argument("--iterations", type=_positive_int, default=3000, help="optimiser steps")
    t.add_argument("--batch-size", type=_positive_int, default=256)
    t.add_argument("--lr", type=_positive_float, default=5e-3)
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--checkpoint-dir", help="checkpoints (default: next to --out)")
    t.add_argument("--resume", action="store_true", help="continue from the checkpoint")
    t.add_argument("--no-progress", action="store_true")

    c = sub.add_parser("check", help="stability audit: integrate the field from random starts")
    c.add_argument("model")
    c.add_argument("--starts", type=_positive_int, default=10000)
    c.add_argument("--seconds", type=_positive_float, default=None,
                   help="simulated time per start (default: max(20, 3 ln(pi / tol) / kappa), so that a slow but "
                        "stable field is not counted as a failure)")
    c.add_argument("--dt", type=_positive_float, default=0.01)
    c.add_argument("--tol", type=_positive_float, default=1e-3)
    c.add_argument("--seed", type=int, default=0)
    c.add_argument("--scene", help="a scene YAML (liesvf.Scene): also audit the field composed with avoiding it "
                                   "(liesvf.ModulatedField: collisions, arrivals, saddles, slowdown)")
    c.add_argument("--tool-radius", type=_nonnegative_float, default=0.0,
                   help="with --scene: the tool point's radius (m), kept free besides the scene's margin")
    c.add_argument("--influence", type=_positive_float, default=0.1,
                   help="with --scene: clearance (m) beyond which the learned field is unchanged")

    r = sub.add_parser("run", help="the C++ controller in simulation on a URDF arm")
    r.add_argument("--urdf", required=True)
    r.add_argument("--base", required=True)
    r.add_argument("--tip", required=True)
    r.add_argument("--field", required=True, help="an exported SE3 .safetensors")
    r.add_argument("--q0", required=True, type=_floats, help="initial joint positions, comma-separated")
    r.add_argument("--home", type=_floats, help="null-space home posture")
    r.add_argument("--rate", type=_positive_float, default=1000.0)
    r.add_argument("--seconds", type=_positive_float, default=10.0)
    r.add_argument("--plot", default="run.png", help="where to save the plot")
    r.add_argument("--sim", choices=("kinematic", "mujoco"), default="kinematic",
                   help="kinematic (C++, joint velocities integrated) or mujoco (physics, gravity on; liesvf[sim])")

    e = sub.add_parser("experiment", help="run one of the paper's experiments (tables + plots in --out)")
    e.add_argument("name", help="s2-lasa, se2-peg or se3-pour")
    e.add_argument("--quick", action="store_true", help="a few minutes on 2 cores (as run in CI)")
    e.add_argument("--shapes", help="comma-separated LASA shape names (s2-lasa)")
    e.add_argument("--seeds", type=_positive_int, default=1)
    e.add_argument("--backend", default="local", help="local (process pool) or ray")
    e.add_argument("--out", help="output folder (default: out/<name>)")
    e.add_argument("--plan", action="store_true",
                   help="se2-peg: plan the demonstrations (OMPL, minutes) when their cache is missing")

    pl = sub.add_parser("plot", help="picture of an exported field, with demonstrations (liesvf.plots)")
    pl.add_argument("model", help="an exported .safetensors field")
    pl.add_argument("--data", help="demonstrations to overlay (any format of liesvf train --data)")
    pl.add_argument("--group", help="the group of --data when the file does not say")
    pl.add_argument("--out", help="the picture (default: next to MODEL, .png)")
    pl.add_argument("--dt", type=_positive_float, help="rollout step (s; default: the demos' sample time or 0.02)")
    pl.add_argument("--seconds", type=_positive_float, help="rollout length (s)")
    add_import_arguments(pl)

    d = sub.add_parser("demo", help="train the pouring field, export it, run the C++ controller on the KUKA arm")
    d.add_argument("--out", default="out/demo")
    d.add_argument("--iterations", type=_positive_int, default=1500)
    d.add_argument("--seconds", type=_positive_float, default=15.0, help="simulated time per start")
    d.add_argument("--seed", type=int, default=0)
    d.add_argument("--no-progress", action="store_true")
    return p


def cmd_train(args) -> int:
    from .data import se3_mean
    from .field.model import StableVectorField
    from .train import fit

    demos = load_training_data(args)
    print(f"read {len(demos.trajectories) or demos.num_trajectories} {demos.group} demonstration(s), "
          f"{len(demos)} samples" + (f", dt = {demos.dt:g} s" if demos.dt else "") + f" from {args.data}")
    shape = demos.poses.shape[1:]
    if args.target is not None:
        if args.target.size != int(np.prod(shape)):
            raise ValueError(f"--target needs {int(np.prod(shape))} numbers for {demos.group}, got {args.target.size}")
        target = args.target.reshape(shape)
    elif demos.group == "SE3" and demos.trajectories:
        target = se3_mean(np.stack([t[-1] for t in demos.trajectories]))
    elif demos.trajectories:
        target = demos.trajectories[0][-1]
    else:
        raise ValueError("no trajectories in the data: give --target")
    bounds = None
    if demos.group in ("SE2", "SE3"):
        n = 2 if demos.group == "SE2" else 3
        if args.bounds is not None:
            bounds = args.bounds
        else:
            local = (demos.poses[:, :n, n] - target[:n, n]) @ target[:n, :n]
            bounds = np.abs(local).max(axis=0) * 1.5 + 0.05
    spline = {}
    if args.flow == "spline":
        if args.spline_bins < 2:
            raise ValueError("--spline-bins must be >= 2")
        spline = dict(spline_layers=args.spline_layers, spline_bins=args.spline_bins,
                      spline_log_slope=args.spline_log_slope, spline_lipschitz=args.spline_lipschitz)
    model = StableVectorField(demos.group, target=target, bounds=bounds, hidden=args.hidden, layers=args.layers,
                              steps=args.steps, latent_rates=args.latent_rates, latent_speed=args.latent_speed,
                              speed_factor=args.speed_factor, flow=args.flow, **spline)
    ckpt = args.checkpoint_dir or (os.path.splitext(args.out)[0] + ".ckpt")
    res = fit(model, demos, steps=args.iterations, batch_size=args.batch_size, lr=args.lr, seed=args.seed,
              checkpoint_dir=ckpt, resume=args.resume, progress=not args.no_progress)
    model.export(args.out)
    msg = f"trained {demos.group} field in {res.seconds:.1f} s ({res.steps} steps): train MSE {res.train_mse[-1]:.4g}"
    if res.val_mse:
        msg += f", validation MSE {res.val_mse[-1]:.4g} ({res.final_val_ratio:.2f} x zero-velocity MSE)"
    print(msg)
    print(f"exported {args.out}")
    return 0


def cmd_check(args) -> int:
    from .measure import audit, default_audit_seconds
    from .field import VectorField

    field = VectorField.load(args.model)
    modulated = None
    if args.scene is not None:   # a bad scene or target fails before the audits run
        from .field import ModulatedField
        from .scene import Scene

        scene = Scene.load(args.scene)
        modulated = ModulatedField(field, scene, tool_radius=args.tool_radius, influence=args.influence)
    extent = float(np.linalg.norm(field.chart_scale))
    # a speed factor slows the latent decay to at most s_min kappa (and the cruise to s_min v)
    s_min = field.speed_range[0] if field.speed_range is not None else 1.0
    seconds = (args.seconds if args.seconds is not None
               else default_audit_seconds(s_min * field.kappa, args.tol, s_min * field.latent_speed, extent))
    res = audit(field, starts=args.starts, seconds=seconds, dt=args.dt, tol=args.tol, seed=args.seed)
    c = field.conditioning
    print(f"{args.model}: {field.group}, {field.flow_type} flow; certified flow Jacobian: slope in "
          f"[{c['slope_min']:.3g}, {c['slope_max']:.3g}], singular values in [{c['sigma_min']:.3g}, "
          f"{c['sigma_max']:.3g}]")
    print(res.summary())
    if modulated is None:
        return 0 if res.failures == 0 else 1
    from .measure import avoidance_audit

    av = avoidance_audit(modulated, starts=args.starts, seconds=seconds, dt=args.dt, tol=args.tol, seed=args.seed)
    print(f"with {args.scene} ({len(modulated.scene)} obstacles, margin {modulated.scene.margin:g} m, tool radius "
          f"{args.tool_radius:g} m, influence {args.influence:g} m; target clearance "
          f"{modulated.target_clearance:.3g} m): {av.summary()}")
    return 0 if res.failures == 0 and av.collisions == 0 else 1


def cmd_run(args) -> int:
    from .demo import run_arm
    from .extras import require

    if args.sim == "mujoco":
        require("sim", "liesvf run --sim mujoco")
    res = run_arm(args.urdf, args.base, args.tip, args.field, args.q0, home=args.home, rate=args.rate,
                  seconds=args.seconds, plot=args.plot, sim=args.sim)
    print(res)
    return 0


def cmd_plot(args) -> int:
    from .field import VectorField
    from .plots import plot_field

    field = VectorField.load(args.model)
    demos = load_training_data(args) if args.data else None
    out = args.out or os.path.splitext(args.model)[0] + ".png"
    print(f"wrote {plot_field(field, demos, out, dt=args.dt, seconds=args.seconds)}")
    return 0


def cmd_demo(args) -> int:
    from .demo import run_demo

    return run_demo(args.out, iterations=args.iterations, seconds=args.seconds, seed=args.seed,
                    progress=not args.no_progress)


def cmd_experiment(args) -> int:
    import importlib

    from .experiments import EXPERIMENTS
    from .extras import EXPERIMENT_EXTRAS, require

    if args.name not in EXPERIMENTS:
        raise ValueError(f"unknown experiment {args.name!r}; expected one of {', '.join(EXPERIMENTS)}")
    require(EXPERIMENT_EXTRAS[args.name], f"liesvf experiment {args.name}")
    if args.backend == "ray":
        require("cluster", "--backend ray")
    try:
        module = importlib.import_module(EXPERIMENTS[args.name])
    except ImportError as exc:
        raise ValueError(f"experiment {args.name} is not available in this build ({exc})") from exc
    shapes = [s.strip() for s in args.shapes.split(",") if s.strip()] if args.shapes else None
    out = args.out or os.path.join("out", args.name)
    extra = {}
    if args.plan:
        if args.name != "se2-peg":
            raise ValueError("--plan is for se2-peg only")
        extra["plan"] = True
    module.run(out, quick=args.quick, shapes=shapes, seeds=args.seeds, backend=args.backend, **extra)
    print(f"results: {os.path.join(out, 'results.json')}")
    return 0


def main(argv: Optional[List[str]] = None) -> int:
    from .extras import MissingDependency

    parser = build_parser()
    args = parser.parse_args(argv)
    handlers = {"train": cmd_train, "check": cmd_check, "run": cmd_run, "demo": cmd_demo, "plot": cmd_plot,
                "experiment": cmd_experiment}
    try:
        return handlers[args.command](args)
    except (ValueError, OSError, KeyError, MissingDependency) as exc:
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        print(f"liesvf: error: {msg}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("liesvf: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
