"""Pictures of fields (matplotlib): ``liesvf plot MODEL [--data DEMOS] [--out FILE]``, the experiments and the demo.

Drawing helpers (used by the experiments and the demo too): :func:`draw_sphere`, :func:`draw_chart_disc`,
:func:`draw_frames`, :func:`draw_headings`. The per-group picture of an exported field is :func:`plot_field`:

Rollouts start from the demonstrations' first poses (at most ``MAX_ROLLOUTS``, evenly spaced), or from random
poses without demonstrations.

- **S2**: the sphere with rollouts from the demonstrations' starts (and from a ring of starts around the
  target), and the chart at the target (``Log_target``, azimuthal equidistant; the circle is the antipode) with
  the field's streamlines and the level sets of its potential;
- **SO2**: the angle over time (demonstrations, rollouts) and the field ``theta_dot(theta)`` with its potential;
- **SE2**: the plane with the demonstrations and rollouts, headings drawn as arrows along them;
- **SO3 / SE3**: 3-D paths (SE3: positions; SO3: the rotation vector ``Log(R_target^T R)``) with orientation
  frames drawn along the rollouts, and the error to the target over time.

Rollouts are :func:`liesvf.field.rollout` (explicit steps of ``dt``: the demonstrations' sample time, else 0.02 s).
"""
from __future__ import annotations

import os
from typing import Optional, Sequence

import numpy as np

AXIS_COLORS = ("tab:red", "tab:green", "tab:blue")


def pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


# ------------------------------------------------------------------------------------------------- helpers
def draw_sphere(ax, wire: str = "0.85") -> None:
    """A unit wireframe sphere on a 3-D axis, equal aspect, no axes."""
    uu, vv = np.mgrid[0:2 * np.pi:40j, 0:np.pi:20j]
    ax.plot_wireframe(np.cos(uu) * np.sin(vv), np.sin(uu) * np.sin(vv), np.cos(vv), color=wire, lw=0.4)
    ax.set_box_aspect((1, 1, 1), zoom=1.35)
    ax.set_axis_off()
    ax.view_init(elev=35, azim=-60)


def draw_chart_disc(ax, grid: np.ndarray, velocity: np.ndarray, potential: Optional[np.ndarray] = None,
                    radius: float = np.pi) -> None:
    """Streamlines of a chart velocity ``[G, G, 2]`` on the square ``grid`` x ``grid`` (coloured by log speed),
    the potential's level sets if given ``[G, G]``, and the chart's boundary circle of ``radius``."""
    speed = np.linalg.norm(velocity, axis=-1)
    ax.streamplot(grid, grid, velocity[..., 0], velocity[..., 1], color=np.log10(speed + 1e-6), cmap="Greys",
                  density=1.2, linewidth=0.6, arrowsize=0.6)
    if potential is not None and np.isfinite(potential).any():
        finite = potential[np.isfinite(potential)]
        levels = np.quantile(finite, np.linspace(0.05, 0.95, 8))
        ax.contour(grid, grid, potential, levels=np.unique(levels), colors="tab:purple", linewidths=0.6, alpha=0.7)
    t = np.linspace(0, 2 * np.pi, 200)
    ax.plot(radius * np.cos(t), radius * np.sin(t), "k-", lw=1)
    ax.plot(0, 0, "k*", ms=10)
    ax.set_aspect("equal")


def draw_frames(ax, positions: np.ndarray, rotations: np.ndarray, every: int, length: float) -> None:
    """Orientation triads (x red, y green, z blue) of ``rotations [N, 3, 3]`` at ``positions [N, 3]``."""
    for k in range(0, len(positions), max(1, every)):
        for a in range(3):
            d = rotations[k][:, a] * length
            ax.plot(*np.stack([positions[k], positions[k] + d]).T, color=AXIS_COLORS[a], lw=0.8)


def draw_headings(ax, positions: np.ndarray, rotations: np.ndarray, every: int, length: float, color) -> None:
    """Planar headings (the rotations' x axes) as arrows along ``positions [N, 2]``."""
    k = np.arange(0, len(positions), max(1, every))
    ax.quiver(positions[k, 0], positions[k, 1], rotations[k, 0, 0], rotations[k, 1, 0], color=color,
              angles="xy", scale_units="xy", scale=1.0 / length, width=0.004)


# ------------------------------------------------------------------------------------------------- rollouts
def rollouts(field, starts: np.ndarray, dt: float, seconds: float) -> np.ndarray:
    """``[S, T + 1, *pose_shape]``: the field integrated from each start (``liesvf.field.rollout``)."""
    from .field import rollout

    steps = int(np.ceil(seconds / dt))
    return np.swapaxes(rollout(field, np.asarray(starts, dtype=np.float64), dt, steps), 0, 1)  # all starts at once


def _horizon(field, demos) -> float:
    if demos is not None and demos.trajectories and demos.dt:
        return 1.5 * max(len(t) for t in demos.trajectories) * demos.dt
    from .measure import default_audit_seconds

    return min(60.0, default_audit_seconds(field.kappa, 1e-2))


#: at most this many rollouts (from evenly spaced demonstrations) keep a picture readable
MAX_ROLLOUTS = 10


def _starts(field, demos, count: int = 8, seed: int = 0) -> np.ndarray:
    if demos is not None and demos.trajectories:
        trajs = demos.trajectories
        pick = np.unique(np.linspace(0, len(trajs) - 1, min(len(trajs), MAX_ROLLOUTS)).round().astype(int))
        return np.stack([trajs[i][0] for i in pick])
    from .measure import field_bounds, random_poses

    return random_poses(field.group, count, np.asarray(field.target), field_bounds(field), seed=seed)


# ------------------------------------------------------------------------------------------------- per group
def _plot_s2(plt, field, demos, paths, title):
    from .lie import S2

    target = np.asarray(field.target, dtype=np.float64)
    fig = plt.figure(figsize=(11, 5))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    draw_sphere(ax)
    ring = S2.exp(np.stack([2.6 * np.cos(a) * np.array([1.0, 0]) + 2.6 * np.sin(a) * np.array([0, 1.0])
                            for a in np.linspace(0, 2 * np.pi, 12, endpoint=False)]), np.broadcast_to(target, (12, 3)))
    ring_paths = rollouts(field, ring, paths["dt"], paths["seconds"])
    for p in ring_paths:
        ax.plot(*p.T, color="tab:green", lw=0.6, alpha=0.7)
    if demos is not None:
        for t in demos.trajectories:
            ax.plot(*t.T, color="k", lw=2, alpha=0.5)
    for p in paths["rollouts"]:
        ax.plot(*p.T, color="tab:blue", lw=1.2)
    ax.scatter(*target, color="k", marker="*", s=60)
    ax.set_title("on the sphere: demos (grey), rollouts from their starts (blue),\nfrom a ring of starts (green)",
                 fontsize=9)

    ax2 = fig.add_subplot(1, 2, 2)
    g = np.linspace(-3.1, 3.1, 41)
    zz = np.stack(np.meshgrid(g, g), axis=-1)
    inside = np.linalg.norm(zz, axis=-1) < np.pi - 1e-3
    x = S2.exp(np.where(inside[..., None], zz, 0.0).reshape(-1, 2), np.broadcast_to(target, (zz.size // 2, 3)))
    v = field.evaluate(x)
    h = 1e-4
    ahead = x + h * v
    ahead /= np.linalg.norm(ahead, axis=1, keepdims=True)
    chart_v = ((S2.log(ahead, np.broadcast_to(target, x.shape)) - S2.log(x, np.broadcast_to(target, x.shape))) / h)
    chart_v = np.where(inside[..., None], chart_v.reshape(zz.shape), np.nan)
    pot = np.where(inside, np.asarray(field.potential(x)).reshape(inside.shape), np.nan)
    draw_chart_disc(ax2, g, np.nan_to_num(chart_v), pot)
    for trajs, style in (((demos.trajectories if demos is not None else []), dict(color="k", lw=2, alpha=0.5)),
                         (paths["rollouts"], dict(color="tab:blue", lw=1.2))):
        for t in trajs:
            c = S2.log(t, np.broadcast_to(target, t.shape))
            ax2.plot(c[:, 0], c[:, 1], **style)
    ax2.set_title("chart at the target: streamlines, potential level sets (purple)", fontsize=9)
    ax2.set_xlabel("Log at target, e1 (rad)")
    ax2.set_ylabel("e2 (rad); circle = antipode")
    fig.suptitle(title)
    return fig


def _plot_so2(plt, field, demos, paths, title):
    from .lie import SO2

    target = np.asarray(field.target)
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(11, 4.5))
    dt = paths["dt"]
    if demos is not None:
        for tr in demos.trajectories:
            ax.plot(np.arange(len(tr)) * dt, SO2.log(tr), color="k", lw=2, alpha=0.5)
    for p in paths["rollouts"]:
        ax.plot(np.arange(len(p)) * dt, SO2.log(p), color="tab:blue", lw=1.2)
    ax.axhline(float(SO2.log(target)), color="k", ls=":")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("angle [rad]")
    ax.set_title("demos (grey) and rollouts from their starts (blue)", fontsize=9)
    th = np.linspace(-np.pi + 1e-3, np.pi - 1e-3, 721)
    x = SO2.exp(th) @ target
    ax2.plot(th, field.evaluate(x)[:, 0], color="tab:blue", label="theta_dot")
    ax2.plot(th, field.potential(x), color="tab:purple", label="potential")
    ax2.axhline(0, color="0.7", lw=0.6)
    ax2.set_xlabel("angle from the target [rad]")
    ax2.legend(fontsize=8)
    fig.suptitle(title)
    return fig


def _plot_se2(plt, field, demos, paths, title):
    fig, ax = plt.subplots(figsize=(7, 6))
    extent = [np.ptp(p[:, :2, 2], axis=0).max() for p in paths["rollouts"]] + [0.1]
    length = 0.05 * max(extent)
    if demos is not None:
        for tr in demos.trajectories:
            ax.plot(tr[:, 0, 2], tr[:, 1, 2], color="k", lw=2, alpha=0.4)
    for p in paths["rollouts"]:
        ax.plot(p[:, 0, 2], p[:, 1, 2], color="tab:blue", lw=1.2)
        draw_headings(ax, p[:, :2, 2], p[:, :2, :2], max(1, len(p) // 12), length, "tab:blue")
    t = np.asarray(field.target)
    draw_headings(ax, t[None, :2, 2], t[None, :2, :2], 1, 2 * length, "k")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("demos (grey), rollouts from their starts (blue, arrows: heading), target (black)", fontsize=9)
    fig.suptitle(title)
    return fig


def _plot_so3_se3(plt, field, demos, paths, title):
    from .lie import SO3

    se3 = field.group == "SE3"
    target = np.asarray(field.target)
    rt = target[:3, :3] if se3 else target

    def points(x):
        return x[:, :3, 3] if se3 else SO3.log(np.swapaxes(rt, -1, -2)[None] @ x)

    def rotations(x):
        return x[:, :3, :3] if se3 else x

    fig = plt.figure(figsize=(12, 5))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    every_path = [points(p) for p in paths["rollouts"]]
    size = max([np.ptp(p, axis=0).max() for p in every_path] + [0.05])
    if demos is not None:
        for tr in demos.trajectories:
            ax.plot(*points(tr).T, color="0.6", lw=1.2)
    for p, pts in zip(paths["rollouts"], every_path):
        ax.plot(*pts.T, color="k", lw=1.0)
        draw_frames(ax, pts, rotations(p), max(1, len(p) // 8), 0.08 * size)
    ax.scatter(*points(target[None])[0], marker="*", s=150, color="k")
    ax.set_xlabel("x [m]" if se3 else "rotation vector x [rad]")
    ax.set_ylabel("y" if se3 else "y")
    ax.set_zlabel("z" if se3 else "z")
    ax.set_title("rollouts from the demos' starts with orientation frames (x red, y green, z blue);\n"
                 "demos grey", fontsize=9)
    ax2 = fig.add_subplot(1, 2, 2)
    dt = paths["dt"]
    for p in paths["rollouts"]:
        t = np.arange(len(p)) * dt
        rot = np.linalg.norm(SO3.log(np.swapaxes(rt, -1, -2)[None] @ rotations(p)), axis=1)
        ax2.semilogy(t, np.maximum(rot, 1e-9), color="tab:red", lw=0.8)
        if se3:
            ax2.semilogy(t, np.maximum(np.linalg.norm(p[:, :3, 3] - target[:3, 3], axis=1), 1e-9), color="tab:blue",
                         lw=0.8)
    ax2.set_xlabel("t [s]")
    ax2.set_title("error to the target: " + ("position [m] (blue), " if se3 else "") + "rotation [rad] (red)",
                  fontsize=9)
    fig.suptitle(title)
    return fig


def plot_field(field, demos=None, out: str = "field.png", *, dt: Optional[float] = None,
               seconds: Optional[float] = None) -> str:
    """The picture of an exported field (a ``liesvf.VectorField`` or its path) for its group (module docstring),
    with ``demos`` (``liesvf.data.Demonstrations`` on the same group) if given. Writes ``out``; returns it."""
    from .field import VectorField

    if isinstance(field, (str, os.PathLike)):
        field = VectorField.load(str(field))
    if demos is not None and demos.group != field.group:
        raise ValueError(f"the demonstrations are on {demos.group}, the field on {field.group}")
    dt = dt or (demos.dt if demos is not None and demos.dt else 0.02)
    seconds = seconds or _horizon(field, demos)
    paths = {"dt": dt, "seconds": seconds, "rollouts": rollouts(field, _starts(field, demos), dt, seconds)}
    plt = pyplot()
    title = (f"{field.group} field ({field.flow_type} flow), kappa {field.kappa:.3g}; rollouts: {dt:g} s steps, "
             f"{seconds:.3g} s")
    draw = {"S2": _plot_s2, "SO2": _plot_so2, "SE2": _plot_se2, "SO3": _plot_so3_se3, "SE3": _plot_so3_se3}
    fig = draw[field.group](plt, field, demos, paths, title)
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    tmp = out + ".tmp.png"
    fig.savefig(tmp, dpi=100)
    plt.close(fig)
    os.replace(tmp, out)            # never a half-written picture
    return out


def overlay_paths(ax, trajectories: Sequence[np.ndarray], **style) -> None:
    """3-D tool paths (``[T, 4, 4]`` each) on ``ax``; the first labelled with ``style['label']``."""
    label = style.pop("label", None)
    for i, tr in enumerate(trajectories):
        ax.plot(*tr[:, :3, 3].T, label=label if i == 0 else None, **style)
