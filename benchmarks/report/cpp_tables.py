"""The C++ tables: Lie maps, one pose, the controller, the scaling sweeps and the batches."""
import statistics

from .cells import fmt_rate, fmt_t
from .results import batch_keys
from .stats import NAN, import_make_fields, latent_flops, med, spec_flops


def section_lie(r):
    lie = [k for k in r.cpp if k.startswith("BM_S") and not k.startswith("BM_Peak")]
    if not lie:
        return []
    L = ["## Lie maps (C++, header-only, double; default build)",
         "",
         "Mean time per call over 256 rotating random arguments (too short for per-call percentiles): median "
         "and worst of the repetitions, CPU time.",
         "",
         "| map | median | worst repetition |",
         "|---|---|---|"]
    for k in lie:
        runs = r.cpp[k]
        unit = {"ns": 1, "us": 1e3, "ms": 1e6}.get(runs[0].get("time_unit", "ns"), 1)
        vals = [x["cpu_time"] * unit for x in runs]
        L.append(f"| {k[3:]} | {fmt_t(statistics.median(vals))} | {fmt_t(max(vals))} |")
    L.append("")
    return L


def section_single_pose(r):
    L = ["## One pose (C++, 1 thread)",
         "",
         "| benchmark | MFLOP | CPU p50 | CPU p99 | wall p50 | wall p99 | GFLOP/s (p50) | native CPU p50 | native CPU p99 |",
         "|---|---|---|---|---|---|---|---|---|"]
    names = ["se3_default", "se3_paper", "so2_default", "so3_default", "se2_default", "s2_default"]
    for kind in ("Velocity", "Latent", "FlowJacobian", "VelocityAndJacobian"):
        for n in names:
            key = f"{kind}/{n}"
            if key not in r.cpp:
                continue
            row, rn = r.get(key), r.get(key, r.native)
            if kind == "Latent":
                fl = latent_flops(n)
            elif kind == "VelocityAndJacobian":
                fl = 2 * spec_flops(n)
            else:
                fl = spec_flops(n)
            gf = fl / row["cpu_p50_ns"] if fl else NAN
            L.append(f"| {key} | {fl / 1e6:.2f} | {fmt_t(row['cpu_p50_ns'])} | {fmt_t(row['cpu_p99_ns'])} "
                     f"| {fmt_t(row['p50_ns'])} | {fmt_t(row['p99_ns'])} | {gf:.1f} | {fmt_t(rn['cpu_p50_ns'])} "
                     f"| {fmt_t(rn['cpu_p99_ns'])} |")
    L += ["",
          "MFLOP: multiply-adds x 2 of the work (values of N, its d-column Jacobian from layer 1 on, J <- G J), "
          "K steps; tanh, the chart and the LU solve are not counted (they are < 1 % of the flops).",
          ""]
    return L


def section_controller(r):
    L = ["## Controller (KUKA LWR4, 7 DoF, 1 thread)",
         "",
         "| benchmark | CPU p50 | CPU p99 | wall p50 | wall p99 | native CPU p50 | native CPU p99 |",
         "|---|---|---|---|---|---|---|"]
    mf = import_make_fields()
    for key in ("Kuka/FkAndJacobian", "Kuka/Update/analytic", "Kuka/FieldTwist/se3_default", "Kuka/Update/se3_default",
                "Kuka/FieldTwist/se3_euler", "Kuka/Update/se3_euler", "Kuka/FieldTwist/se3_paper",
                "Kuka/Update/se3_paper"):
        if key in r.cpp:
            row, rn = r.get(key), r.get(key, r.native)
            L.append(f"| {key} | {fmt_t(row['cpu_p50_ns'])} | {fmt_t(row['cpu_p99_ns'])} | {fmt_t(row['p50_ns'])} "
                     f"| {fmt_t(row['p99_ns'])} | {fmt_t(rn['cpu_p50_ns'])} | {fmt_t(rn['cpu_p99_ns'])} |")
    L += ["",
          "`Update/analytic` is the controller's own cost (FK + Jacobian, DLS, limits) with the closed-form "
          "LogLinearField; `FieldTwist` the learned field alone. Models: `se3_default` = the library's default "
          f"({mf.model_label(mf.DEFAULT)}), `se3_euler` = the same with the Euler flow "
          f"({mf.model_label(mf.EULER)}), `se3_paper` = the paper's ({mf.model_label(mf.PAPER)}).",
          ""]
    return L


def section_scaling(r):
    mf = import_make_fields()
    L = ["## Scaling (SE(3), one pose, velocity, CPU p50)",
         "",
         "Median of the repetitions and, less sensitive to the load changing between benchmarks, the best "
         "repetition's p50. Identical architectures measured as different benchmarks show this run's noise: "
         f"se3_default {fmt_t(r.get('Velocity/se3_default')['cpu_p50_ns'])} vs se3_w{mf.W0}_l2_k10 "
         f"{fmt_t(r.get(f'Velocity/se3_w{mf.W0}_l2_k10')['cpu_p50_ns'])} (median p50).",
         "",
         "| sweep | model | MFLOP | CPU p50 (median) | best repetition | GFLOP/s (best) | native | GFLOP/s |",
         "|---|---|---|---|---|---|---|---|"]
    sweeps = [("width (L=2, K=10)", [f"se3_w{x}_l2_k10" for x in mf.WIDTHS]),
              (f"depth (H={mf.W0}, K=10)", [f"se3_w{mf.W0}_l{x}_k10" for x in mf.DEPTHS]),
              (f"steps (H={mf.W0}, L=2)", [f"se3_w{mf.W0}_l2_k{x}" for x in mf.STEPS])]
    for label, ns in sweeps:
        for n in ns:
            row, rn = r.get(f"Velocity/{n}"), r.get(f"Velocity/{n}", r.native)
            fl = spec_flops(n)
            best_rep = min((x["cpu_p50_ns"] for x in r.cpp.get(f"Velocity/{n}", []) if "cpu_p50_ns" in x),
                           default=NAN)
            gn = fl / rn["cpu_p50_ns"]
            L.append(f"| {label} | {n} | {fl / 1e6:.2f} | {fmt_t(row['cpu_p50_ns'])} | {fmt_t(best_rep)} "
                     f"| {fl / best_rep:.1f} | {fmt_t(rn['cpu_p50_ns'])} | {'—' if gn != gn else f'{gn:.1f}'} |")
    L.append("")
    return L


def section_batches(r):
    L = ["## Batches (`VectorField::evaluate`), per pose",
         "",
         "| model | batch | threads | wall p50 per batch | poses/s (wall) | poses/s (CPU-bound) | native poses/s (wall) | native poses/s (CPU-bound) |",
         "|---|---|---|---|---|---|---|---|"]
    for model in ("se3_default", "se3_paper"):
        for t in (1, 2):
            for k in batch_keys(r.cpp, model, t):
                n = int(k.split("/")[2])
                runs, runs_n = r.cpp[k], r.native.get(k, [])
                wall, cpu = med(runs, "p50_ns"), med(runs, "cpu_p50_ns")
                wn, cn = med(runs_n, "p50_ns"), med(runs_n, "cpu_p50_ns")
                eff = min(t, max(1, n // 32))  # evaluate() uses at most batch/32 threads
                L.append(f"| {model} | {n} | {t} (used {eff}) | {fmt_t(wall)} | {fmt_rate(n / wall * 1e9)} | "
                         f"{fmt_rate(n * eff / cpu * 1e9)} | {fmt_rate(n / wn * 1e9)} | {fmt_rate(n * eff / cn * 1e9)} |")
    L += ["",
          "Plot: docs/benchmarks.png (top: cost vs width, cost per pose vs batch size; bottom: cost vs depth, cost vs "
          "Euler steps).",
          ""]
    return L
