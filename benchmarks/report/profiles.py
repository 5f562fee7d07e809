"""The profiles section: where the time goes (perf's top symbols) and the load-time costs."""
from .load import read_profile, tanh_share
from .results import py_rows
from .stats import spec_flops


PROFILES = (("default_se3_paper", "paper model, one pose"),
            ("default_se3_default", "default model, one pose"),
            ("default_batch", "default model, `evaluate()` batch 4096, 2 threads"),
            ("default_update", "`VelocityController::update`, default model"))


def section_profiles(r):
    """Where the time goes: the perf profiles, and the load-time costs."""
    L = ["## Where the time goes: profiles",
         "",
         "`perf record -e cpu-clock` (software clock), events on only during the timed loop; top symbols (self "
         "time, >= 1 %). The GEMM tiles (`gemm_avx512_c<C>`, C columns), the vectorised tanh (`tanh_bias_avx512`) "
         "and the dispatcher live in cpp/src/field/simd_kernels.cpp; `FieldKernels::mlp/h/flow` in "
         "cpp/src/field/euler_flow.cpp.",
         ""]
    for tag, title in PROFILES:
        lines = read_profile(r.path(f"profile_{tag}.txt"))
        if lines:
            L += [f"**{title}**", "", "```"] + lines[:10] + ["```", ""]
    dflt = r.get("Velocity/se3_default")
    fl = spec_flops("se3_default")
    L += [f"Reading: the paper model's time is the 7-column GEMM over W_1 (bandwidth-bound, see Targets). The "
          f"default model ({fl / 1e6:.2f} MFLOP per evaluation, "
          f"{fl / dflt['cpu_p50_ns']:.0f} GFLOP/s at p50) is bound by overheads of small "
          f"sizes: 32-row GEMMs (two 16-row panels, K = 32) whose loop and store overhead is comparable to their "
          f"FMAs, the tanh (640 per evaluation, vectorised: {tanh_share(r.dir, 'default_se3_default')} of the "
          f"profile vs 42 % for libm's scalar tanh before), and the per-step bookkeeping in `h`/`flow` (6x6 "
          f"products, the domain factor alpha). `evaluate()` runs one pose at a time per thread, so a batch costs at "
          f"least the single-pose time per pose (the batch profile is the one-pose profile).",
          ""]
    if r.py:
        lo = {x["field"]: x for x in py_rows(r.py, kind="load")}
        if "se3_paper" in lo:
            L += [f"Loading (`VectorField.load`, the certificate's sigma_max by BDCSVD and the weight packing): paper "
                  f"model {lo['se3_paper']['cpu_p50_ns'] / 1e6:.0f} ms CPU, default model "
                  f"{lo['se3_default']['cpu_p50_ns'] / 1e6:.1f} ms.",
                  ""]
    svd = r.text("svd_load.txt")
    if svd:
        L += ["The certificate's sigma_max three ways, on an orthogonal 512 x 512 matrix scaled by 1/(1 + 1e-10) "
              "(exact: 0.9999999999), benchmarks/experiments/svd_load.cpp, once each (the loader uses BDCSVD):",
              "", "```"] + svd.splitlines() + ["```", ""]
    return L
