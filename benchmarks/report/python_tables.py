"""The Python section: the bindings, our torch model, the reference method and the C++ / torch crossover."""
from .cells import fmt_t
from .results import py_one, py_rows
from .stats import NAN, med


def section_python(r):
    """Python: the bindings, our torch model, the reference method, and the C++ / torch crossover."""
    py = r.py
    if not py:
        return []
    L = ["## Python: bindings, our torch model, the reference method", ""]
    for x in py_rows(py, kind="check_torch_vs_cpp"):
        L.append(f"- Same weights in torch (float64) and C++ ({x['field']}): max |difference| of the velocities "
                 f"over 64 poses = {x['max_abs_diff']:.1e}.")
    L += ["",
          "| what | model | dtype | batch | threads | CPU p50 | CPU p99 | wall p50 | per pose (CPU p50) |",
          "|---|---|---|---|---|---|---|---|---|"]
    for kind in ("bindings_single", "bindings_batch", "torch_forward", "torch_train_step", "reference"):
        for x in py_rows(py, kind=kind):
            if x.get("hidden") is not None:
                continue  # the width sweep: in the plot
            b = x.get("batch", 1)
            L.append(f"| {kind} | {x['field']} | {x.get('dtype', 'float64')} | {b} | {x.get('threads', 1)} "
                     f"| {fmt_t(x['cpu_p50_ns'])} | {fmt_t(x['cpu_p99_ns'])} | {fmt_t(x['p50_ns'])} "
                     f"| {fmt_t(x['cpu_p50_ns'] / b)} |")
    L.append("")
    L += _python_reference(r) + _python_crossover(r)
    L += ["The C++ batch path evaluates one pose at a time per thread (each layer one small 7-column GEMM), "
          "so its cost per pose does not fall with the batch, while torch's cost per pose falls with the batch "
          "(its products become GEMMs).",
          ""]
    return L


def _python_reference(r):
    """Against the reference method: one pose, and per pose by batch size."""
    py, paper = r.py, r.paper
    ref = py_one(py, kind="reference", field="se3_paper", dtype="float32", batch=1)
    ref64 = py_one(py, kind="reference", field="se3_paper", dtype="float64", batch=1)
    bind = py_one(py, kind="bindings_single", field="se3_paper")
    tf = py_one(py, kind="torch_forward", field="se3_paper", dtype="float64", batch=1, threads=1)
    L = ["### Against the reference method (paper-size SE(3) model, one pose, CPU p50)", ""]
    if not ref:
        return L
    rows = [("C++ `VectorField::velocity` (default build)", paper["cpu_p50_ns"]),
            ("C++ `VectorField::velocity` (`-march=native`)", r.paper_native["cpu_p50_ns"]),
            ("bindings `field(x)`", bind["cpu_p50_ns"] if bind else NAN),
            ("our torch model, float64", tf["cpu_p50_ns"] if tf else NAN),
            ("reference (autograd over d copies), float64", ref64["cpu_p50_ns"] if ref64 else NAN),
            ("reference (autograd over d copies), float32", ref["cpu_p50_ns"])]
    L += [f"| implementation | time | speed-up over the reference (float32, {fmt_t(ref['cpu_p50_ns'])}) |",
          "|---|---|---|"]
    for label, t in rows:
        if t != t:
            continue  # not measured in this run (e.g. no native build)
        L.append(f"| {label} | {fmt_t(t)} | {ref['cpu_p50_ns'] / t:.2f}x |")
    L += ["",
          f"The reference does {ref['flops_per_pose'] / 1e6:.1f} MFLOP per pose (forward on d = 6 copies + "
          f"the input-gradient backward), the closed form {r.paper_flops / 1e6:.1f} MFLOP; at one pose torch's "
          "per-op overhead (hundreds of small kernels) also weighs.",
          ""]
    refs = {x["batch"]: x for x in py_rows(py, kind="reference", field="se3_paper", dtype="float32")}
    if refs:
        L += ["| batch | reference float32 per pose | C++ batch (1 thread) per pose | ratio |",
              "|---|---|---|---|"]
        for b, x in sorted(refs.items()):
            c = r.cpp.get(f"Batch/se3_paper/{b}/1/real_time")
            cb = med(c, "cpu_p50_ns") / b if c else NAN
            L.append(f"| {b} | {fmt_t(x['cpu_p50_ns'] / b)} | {fmt_t(cb)} | {x['cpu_p50_ns'] / b / cb:.2f}x |")
        L.append("")
    return L


def _python_crossover(r):
    """C++ batch path vs torch's batched forward, per model."""
    py = r.py
    L = ["### C++ batch path against torch's batched forward (1 thread each, float64, CPU p50 per batch)", ""]
    for model in ("se3_default", "se3_paper"):
        cx = {x["batch"]: x for x in py_rows(py, kind="bindings_batch", field=model, threads=1)}
        tt = {x["batch"]: x for x in py_rows(py, kind="torch_forward", field=model, dtype="float64", threads=1)}
        common = sorted(set(cx) & set(tt))
        if not common:
            continue
        L.append(f"**{model}**: " + ", ".join(
            f"B={b}: C++ {fmt_t(cx[b]['cpu_p50_ns'])} vs torch {fmt_t(tt[b]['cpu_p50_ns'])}"
            f" ({'C++' if cx[b]['cpu_p50_ns'] < tt[b]['cpu_p50_ns'] else 'torch'} faster)" for b in common) + ".")
        wins = [b for b in common if cx[b]["cpu_p50_ns"] < tt[b]["cpu_p50_ns"]]
        loses = [b for b in common if cx[b]["cpu_p50_ns"] >= tt[b]["cpu_p50_ns"]]
        if wins and loses and max(wins) < min(loses):
            L.append(f"C++ is faster up to B = {max(wins)}, torch from B = {min(loses)} on.")
        elif wins and not loses:
            L.append(f"C++ is faster at every measured batch size (up to {max(common)}).")
        elif loses and not wins:
            L.append(f"torch is faster at every measured batch size (from {min(common)}).")
        else:
            first = min(loses)
            after = [cx[b]["cpu_p50_ns"] / tt[b]["cpu_p50_ns"] for b in common if b >= first]
            L.append(f"C++ is faster up to B = {max(b for b in wins if b < first)}; from B = {first} on the two are "
                     f"within {min(after):.2f}-{max(after):.2f}x (C++ time / torch time), torch ahead at "
                     + ", ".join(str(b) for b in loses) + ".")
        L.append("")
    return L
