"""docs/benchmarks.png: cost vs width / depth / steps and cost per pose vs batch size."""
from .results import batch_keys, py_rows
from .stats import import_make_fields, med
from .targets import TARGETS


def _measured_lines(ax):
    """The labelled curves of ax with at least one positive value (not the reference lines)."""
    return [ln for ln in ax.get_lines() if not ln.get_label().startswith("_")
            and any(v == v and v > 0 for v in ln.get_ydata())]


def _log_scales(ax):
    """Log-log axes (x base 2), or, when nothing was measured for them, a note (log scales need data > 0)."""
    if _measured_lines(ax):
        ax.set_xscale("log", base=2)
        ax.set_yscale("log")
    else:
        ax.text(0.5, 0.5, "not measured", transform=ax.transAxes, ha="center", va="center", color="gray")


def _legend(ax, **kw):
    if _measured_lines(ax):
        ax.legend(**kw)


def make_plot(cpp, native, py, png_path, patched_native=None):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    make_fields = import_make_fields()

    fig, axes = plt.subplots(2, 2, figsize=(15.5, 10.0))
    (a1, a2), (a3, a4) = axes
    # depth and steps sweeps at the default width: median and best repetition of the per-call CPU p50
    for ax, xs, key, xlabel in ((a3, make_fields.DEPTHS, lambda x: f"se3_w{make_fields.W0}_l{x}_k10",
                                 f"hidden layers L (SE(3), H = {make_fields.W0}, K = 10)"),
                                (a4, make_fields.STEPS, lambda x: f"se3_w{make_fields.W0}_l2_k{x}",
                                 f"Euler steps K (SE(3), H = {make_fields.W0}, L = 2)")):
        runs = [cpp.get(f"Velocity/{key(x)}", []) for x in xs]
        ax.plot(xs, [med(r, "cpu_p50_ns") / 1e3 for r in runs], "o-", label="C++ velocity, median of repetitions")
        ax.plot(xs, [min((q["cpu_p50_ns"] for q in r if "cpu_p50_ns" in q), default=float("nan")) / 1e3 for r in runs],
                "s:", label="C++ velocity, best repetition")
        ax.set_xlabel(xlabel)
        ax.set_ylabel("one pose, CPU p50 [µs]")
        ax.set_title("cost vs " + ("depth" if ax is a3 else "steps") + " (1 thread, default build)")
        ax.grid(True, which="both", alpha=0.3)
        _legend(ax, fontsize=8)
    _log_scales(a4)
    ws = make_fields.WIDTHS
    srcs = [(cpp, "C++ velocity (default build)", "o-"), (native, "C++ velocity (-march=native)", "s-")]
    if patched_native:
        srcs.append((patched_native, "C++ velocity (native + proposed patch)", "D-"))
    for src, label, style in srcs:
        ys = [med(src.get(f"Velocity/se3_w{x}_l2_k10", []), "cpu_p50_ns") / 1e3 for x in ws]
        if any(y == y for y in ys):
            a1.plot(ws, ys, style, label=label)
    if py:
        tf = {r["hidden"]: r["cpu_p50_ns"] / 1e3 for r in py_rows(py, kind="torch_forward") if r.get("hidden")}
        rf = {r["hidden"]: r["cpu_p50_ns"] / 1e3 for r in py_rows(py, kind="reference") if r.get("hidden")}
        if tf:
            a1.plot(sorted(tf), [tf[k] for k in sorted(tf)], "^--", label="our torch forward, B=1, float64")
        if rf:
            a1.plot(sorted(rf), [rf[k] for k in sorted(rf)], "v--", label="reference (autograd, d copies), float32")
    _log_scales(a1)
    a1.set_xlabel("hidden width H (SE(3), 2 hidden layers, K = 10)")
    a1.set_ylabel("one pose, CPU p50 [µs]")
    a1.set_title("cost vs model width (1 thread)")
    a1.grid(True, which="both", alpha=0.3)
    _legend(a1, fontsize=8)

    def batch_curve(src, model, t):
        keys = batch_keys(src, model, t)
        bs = [int(k.split("/")[2]) for k in keys]
        # CPU time per pose, divided by the threads evaluate() used: the wall time each pose would cost with
        # a core per thread (the measured wall time mostly shows the load)
        ys = [med(src[k], "cpu_p50_ns") / b / min(t, max(1, b // 32)) / 1e3 for k, b in zip(keys, bs)]
        return bs, ys

    for model, color in (("se3_default", "C0"), ("se3_paper", "C3")):
        for src, t, style, what in ((cpp, 1, "o-", "default build"), (cpp, 2, "s:", "default build"),
                                    (native, 2, "D-.", "native"), (patched_native or {}, 2, "x-", "native + patch")):
            bs, ys = batch_curve(src, model, t)
            if bs:
                a2.plot(bs, ys, style, color=color, label=f"C++ evaluate {model}, {t} thread(s), {what}")
        if py:
            tt = sorted((r for r in py_rows(py, kind="torch_forward", field=model, dtype="float64", threads=1)),
                        key=lambda r: r["batch"])
            if tt:
                a2.plot([r["batch"] for r in tt], [r["cpu_p50_ns"] / r["batch"] / 1e3 for r in tt], "^--",
                        color=color, alpha=0.6, label=f"torch forward {model}, float64, 1 thread")
    if py:
        rf = sorted(py_rows(py, kind="reference", field="se3_paper", dtype="float32"), key=lambda r: r["batch"])
        if rf:
            a2.plot([r["batch"] for r in rf], [r["cpu_p50_ns"] / r["batch"] / 1e3 for r in rf], "v--", color="k",
                    label="reference se3_paper, float32, 1 thread")
    a2.axhline(1e9 / TARGETS["batch_poses_per_s"] / 1e3, color="gray", lw=0.8, ls="--")
    a2.text(1, 1e9 / TARGETS["batch_poses_per_s"] / 1e3 * 1.1, "200k poses/s", fontsize=7, color="gray")
    _log_scales(a2)
    a2.set_xlabel("batch size")
    a2.set_ylabel("per pose: CPU p50 / threads used [µs]")
    a2.set_title("cost per pose vs batch size")
    a2.grid(True, which="both", alpha=0.3)
    _legend(a2, fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    fig.savefig(png_path, dpi=110)
    plt.close(fig)
