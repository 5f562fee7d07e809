"""The report (benchmarks/report/) on a small synthetic RESULTS dir: every section is written, and the target verdicts
follow the numbers. No benchmark runs; the fake files carry the names and keys the report reads."""
import json
import os
import sys

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(REPO, "benchmarks"))

from report.build import build_report  # noqa: E402
from report.cells import ok  # noqa: E402
from report.overview import NOTES  # noqa: E402
from report.stats import import_make_fields  # noqa: E402

US = 1e3  # ns per µs
SECTION_HEADERS = (
    "# liesvf benchmarks",
    "## Machine and conditions",
    "## Single-core floating-point peak (measured, double)",
    "## Targets",
    "## Lie maps (C++, header-only, double; default build)",
    "## One pose (C++, 1 thread)",
    "## Controller (KUKA LWR4, 7 DoF, 1 thread)",
    "## Scaling (SE(3), one pose, velocity, CPU p50)",
    "## Batches (`VectorField::evaluate`), per pose",
    "## Python: bindings, our torch model, the reference method",
    "### Against the reference method (paper-size SE(3) model, one pose, CPU p50)",
    "### C++ batch path against torch's batched forward (1 thread each, float64, CPU p50 per batch)",
    "## Where the time goes: profiles",
)


# ------------------------------------------------------------------------------------------------------------
# the synthetic RESULTS dir
def _lat(name, cpu_p50, cpu_p99=None, wall_p50=None, wall_p99=None, reps=3):
    """Google Benchmark iteration runs (one per repetition) of a latency benchmark, times in ns."""
    cpu_p99 = 2 * cpu_p50 if cpu_p99 is None else cpu_p99
    wall_p50 = 1.1 * cpu_p50 if wall_p50 is None else wall_p50
    wall_p99 = 3 * cpu_p50 if wall_p99 is None else wall_p99
    return [{"name": name, "run_name": name, "run_type": "iteration", "repetitions": reps, "repetition_index": i,
             "time_unit": "ns", "cpu_time": cpu_p50, "real_time": wall_p50,
             "cpu_p50_ns": cpu_p50 * (1 + 0.01 * (i - 1)), "cpu_p99_ns": cpu_p99 * (1 + 0.01 * (i - 1)),
             "p50_ns": wall_p50, "p99_ns": wall_p99} for i in range(reps)]


def _aggregate(name):
    return {"name": name + "_median", "run_name": name, "run_type": "aggregate", "aggregate_name": "median",
            "cpu_p50_ns": 1e12, "cpu_p99_ns": 1e12, "p50_ns": 1e12, "p99_ns": 1e12}


def _gbench(path, runs):
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "w") as f:
        json.dump({"context": {"date": "fake"}, "benchmarks": runs}, f)


def write_fake_results(d, update_p99_us=30.0, batch_cpu_ns_per_pose=8e3,
                       peaks=(("SSE2", 20.0), ("AVX2FMA", 55.0), ("AVX512", 100.0))):
    """Every input the report reads. update_p99_us: Kuka/Update/se3_default's CPU p99; batch_cpu_ns_per_pose:
    the CPU time per pose (and per thread) of Batch/se3_default/4096/2 (8 µs -> 250k poses/s CPU-bound)."""
    mf = import_make_fields()
    os.makedirs(d, exist_ok=True)

    fma = []
    for k, g in peaks:
        fma += [{"name": f"BM_Peak_{k}", "run_name": f"BM_Peak_{k}", "run_type": "iteration", "GFLOPS": g - i,
                 "cpu_time": 1.0, "time_unit": "ms"} for i in range(3)]
    _gbench(os.path.join(d, "bench_fma.json"), fma)

    lie = []
    for j, k in enumerate(("BM_SO3_Exp", "BM_SE3_Log", "BM_S2_ExpAt")):
        lie += [{"name": k, "run_name": k, "run_type": "iteration", "cpu_time": 30.0 + 10 * j + i,
                 "time_unit": "ns"} for i in range(3)]
    lie.append({"name": "BM_SO3_Log", "run_name": "BM_SO3_Log", "run_type": "iteration", "error_occurred": True})
    _gbench(os.path.join(d, "bench_lie.json"), lie)

    field = []
    for n, t in (("se3_default", 7 * US), ("se3_paper", 350 * US), ("so3_default", 7.4 * US)):
        for kind, f in (("Velocity", 1.0), ("Latent", 0.5), ("FlowJacobian", 1.2), ("VelocityAndJacobian", 2.0)):
            field += _lat(f"{kind}/{n}", f * t)
    for x in mf.WIDTHS:
        field += _lat(f"Velocity/se3_w{x}_l2_k10", x * x * 5.0 + 3 * US)
    for x in mf.DEPTHS:
        field += _lat(f"Velocity/se3_w{mf.W0}_l{x}_k10", x * 5 * US)
    for x in mf.STEPS:
        field += _lat(f"Velocity/se3_w{mf.W0}_l2_k{x}", x * 1 * US)
    for b in (1, 64, 1024, 4096):
        for t in (1, 2):
            per_pose = batch_cpu_ns_per_pose if t == 2 else 10 * US
            used = min(t, max(1, b // 32))
            field += _lat(f"Batch/se3_default/{b}/{t}/real_time", b * per_pose, wall_p50=b * per_pose / used * 4)
    for b in (1, 4, 16):
        for t in (1, 2):
            field += _lat(f"Batch/se3_paper/{b}/{t}/real_time", b * 400 * US)
    field.append(_aggregate("Velocity/se3_default"))
    _gbench(os.path.join(d, "bench_field.json"), field)

    ctl = []
    for k, t in (("Kuka/FkAndJacobian", 350), ("Kuka/Update/analytic", 3 * US), ("Kuka/FieldTwist/se3_default", 12 * US),
                 ("Kuka/FieldTwist/se3_paper", 360 * US), ("Kuka/Update/se3_paper", 370 * US)):
        ctl += _lat(k, t)
    ctl += _lat("Kuka/Update/se3_default", 15 * US, cpu_p99=update_p99_us * US, wall_p99=2 * update_p99_us * US)
    ctl += _lat("Kuka/Update/se3_euler", 9 * US) + _lat("Kuka/FieldTwist/se3_euler", 7 * US)
    _gbench(os.path.join(d, "bench_controller.json"), ctl)

    # -march=native: a few of the same benchmarks, faster
    _gbench(os.path.join(d, "native", "bench_field.json"),
            _lat("Velocity/se3_paper", 300 * US) + _lat("Velocity/se3_default", 6 * US)
            + _lat("Batch/se3_default/4096/2/real_time", 4096 * 6 * US))
    _gbench(os.path.join(d, "native", "bench_controller.json"), _lat("Kuka/Update/se3_default", 13 * US))

    rows = [{"kind": "check_torch_vs_cpp", "field": "se3_default", "max_abs_diff": 6.7e-16},
            {"kind": "bindings_single", "field": "se3_paper", "cpu_p50_ns": 356 * US, "cpu_p99_ns": 530 * US,
             "p50_ns": 354 * US},
            {"kind": "load", "field": "se3_paper", "cpu_p50_ns": 70e6},
            {"kind": "load", "field": "se3_default", "cpu_p50_ns": 0.6e6}]

    def timing(kind, field, batch, per_pose, **kw):
        return dict(kind=kind, field=field, batch=batch, cpu_p50_ns=batch * per_pose, cpu_p99_ns=1.2 * batch * per_pose,
                    p50_ns=1.1 * batch * per_pose, **kw)

    # default model: C++ ahead up to 64, torch from 1024; paper model: no single crossover (C++ wins at 1, 4, 64)
    for b, cpp_pp, torch_pp in ((1, 8 * US, 2500 * US), (64, 7 * US, 70 * US), (1024, 30 * US, 24 * US),
                                (4096, 40 * US, 20 * US)):
        rows.append(timing("bindings_batch", "se3_default", b, cpp_pp, threads=1))
        rows.append(timing("torch_forward", "se3_default", b, torch_pp, dtype="float64", threads=1))
    for b, cpp_pp, torch_pp in ((1, 330 * US, 3500 * US), (4, 350 * US, 1900 * US), (16, 800 * US, 780 * US),
                                (64, 300 * US, 600 * US), (256, 900 * US, 750 * US)):
        rows.append(timing("bindings_batch", "se3_paper", b, cpp_pp, threads=1))
        rows.append(timing("torch_forward", "se3_paper", b, torch_pp, dtype="float64", threads=1))
    rows.append(timing("torch_train_step", "se3_default", 64, 300 * US, dtype="float32", threads=1))
    for b, pp in ((1, 2400 * US), (4, 880 * US), (16, 430 * US)):
        rows.append(timing("reference", "se3_paper", b, pp, dtype="float32", threads=1, flops_per_pose=32.2e6))
        rows.append(timing("reference", "se3_paper", b, 1.5 * pp, dtype="float64", threads=1, flops_per_pose=32.2e6))
    for h in (16, 64, 512):  # the width sweep: only in the plot
        rows.append(dict(timing("torch_forward", f"se3_w{h}_l2_k10", 1, h * 10.0, dtype="float64", threads=1),
                         hidden=h))
        rows.append(dict(timing("reference", f"se3_w{h}_l2_k10", 1, h * 8.0, dtype="float32", threads=1),
                         hidden=h))
    with open(os.path.join(d, "python.json"), "w") as f:
        json.dump({"torch": "2.0.0+fake", "torch_cpu_capability": "AVX512", "rows": rows}, f)

    env = {"cpu_model": "Fake CPU", "nproc": 2, "flags_note": "ISA: avx2, fma, avx512f", "date": "2000-01-01T00:00",
           "commit": "0000000", "compiler": "c++ 12", "reps": 3,
           "load_samples": [{"load1": 9.0 + 0.5 * i, "busy": 0.9} for i in range(5)]}
    with open(os.path.join(d, "env.json"), "w") as f:
        json.dump(env, f)

    def rate_loop(overruns, fifo):
        return {"seconds": 60, "rate_hz": 1000, "sched_fifo": fifo, "cycles": 60000, "overruns": overruns,
                "missed": 2 * overruns, "p99_period_error_s": 3e-3, "mean_period_error_s": 1e-4,
                "max_period_error_s": 1.2e-2, "update_cpu_p50_s": 18e-6, "update_cpu_p99_s": 28e-6,
                "load1_median": 9.1, "load1_min": 8.8, "load1_max": 9.8,
                "overruns_per_sixth": [overruns // 6] * 6, "overruns_first_second": 1,
                "update_max_wall_minus_cpu_s": 9.6e-4}
    with open(os.path.join(d, "rate_loop_other.json"), "w") as f:
        json.dump(rate_loop(1017, False), f)
    with open(os.path.join(d, "rate_loop_fifo.json"), "w") as f:
        json.dump(rate_loop(0, True), f)
    with open(os.path.join(d, "rate_loop_note.txt"), "w") as f:
        f.write("A note on the RateLoop rows.\n")

    with open(os.path.join(d, "read_bandwidth.txt"), "w") as f:
        for kib, gbs in ((32, 165.0), (256, 90.0), (2048, 55.0), (4096, 29.0), (65536, 26.0)):
            f.write(f"{kib:6d} KiB: {gbs:6.1f} GB/s\n")
    with open(os.path.join(d, "svd_load.txt"), "w") as f:
        f.write("BDCSVD\n  sigma=0.9999999999  0.086 s\n")
    for tag in ("default_se3_paper", "default_se3_default", "default_batch", "default_update"):
        with open(os.path.join(d, f"profile_{tag}.txt"), "w") as f:
            f.write("    90.38%  bench_field  bench_field       [.] liesvf::detail::gemm_avx512_c<7>\n"
                    "    12.03%  bench_field  bench_field       [.] liesvf::detail::tanh_bias_avx512\n"
                    "     1.10%  bench_field  libm.so.6         [.] expm1\n")
    return d


# ------------------------------------------------------------------------------------------------------------
@pytest.fixture
def results(tmp_path):
    return write_fake_results(str(tmp_path / "results"))


def _build(results, tmp_path):
    md, png = tmp_path / "benchmarks.md", tmp_path / "benchmarks.png"
    text = build_report(results, str(md), str(png))
    assert md.read_text() == text + "\n"
    return text, png


def _target_row(text, prefix):
    rows = [line for line in text.splitlines() if line.startswith("| " + prefix)]
    assert len(rows) == 1, (prefix, rows)
    return rows[0]


def _verdict(row):
    return row.rstrip(" |").rsplit("|", 1)[1].strip()


def test_every_section_and_the_plot(results, tmp_path):
    text, png = _build(results, tmp_path)
    lines = text.splitlines()
    for header in SECTION_HEADERS:
        assert header in lines, header
    # in the order of report.build.SECTIONS
    assert [h for h in lines if h in SECTION_HEADERS] == list(SECTION_HEADERS)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not [p for p in os.listdir(tmp_path) if p.startswith(".")]  # no temporary file left
    # the prose the RESULTS dir does not determine is in the hand-written notes, linked in one line
    assert sum(NOTES in line for line in lines) == 1
    assert os.path.exists(os.path.join(REPO, NOTES))
    assert "How the evaluator got here" not in text and "Firecracker" not in text
    # the Euler flow's controller rows sit beside the default's, each model named
    assert any(line.startswith("| Kuka/Update/se3_euler | 9.0 µs") for line in lines)
    assert "`se3_euler` = the same with the Euler flow (Euler flow, 32-32, K=10)" in text
    # numbers from the fake files reach their tables
    assert "| SSE2 mul + add (all a build without `-march` can use) | 20.0 |" in lines
    assert "| SO3_Exp | 31 ns | 32 ns |" in lines
    assert "| Kuka/Update/se3_default | 15.0 µs | 30.0 µs | 16.5 µs | 60.0 µs | 13.0 µs | 26.0 µs |" in lines
    assert "C++ is faster up to B = 64, torch from B = 1024 on." in lines
    assert "A note on the RateLoop rows." in lines
    assert any(line.startswith(" 90.38%  bench_field") for line in lines)


def test_target_verdicts_follow_the_numbers(tmp_path):
    met = write_fake_results(str(tmp_path / "met"), update_p99_us=30.0, batch_cpu_ns_per_pose=8e3)
    text, _ = _build(met, tmp_path)
    # the default model is named from the library's defaults (make_fields reads StableVectorField's signature)
    label = import_make_fields().model_label(import_make_fields().DEFAULT)
    assert label.startswith("spline flow")
    upd = _target_row(text, f"default model ({label}), full `VelocityController::update`")
    assert "CPU p99 30.0 µs" in upd and _verdict(upd) == "**met**"
    paper = _target_row(text, "paper-size SE(3) field")
    assert "CPU p99 700.0 µs" in paper and _verdict(paper) == "**met**"  # <= 1 ms
    peak = _target_row(text, "... >= 50 % of the measured")
    assert "**53 %** of peak" in peak and _verdict(peak) == "**met** (limits: below)"  # 18.6 MFLOP / 350 µs
    assert "(100.0 GFLOP/s, AVX-512)" in peak  # the instruction set of the best measured peak, named
    # the overruns' spread over time is quoted from the run that overran (here SCHED_OTHER; SCHED_FIFO had 0)
    assert "(SCHED_OTHER, per 10 s: 169, 169, 169, 169, 169, 169)" in text
    batch = _target_row(text, "batched default-model SE(3) evaluation")
    assert "CPU-bound 250.0 k/s" in batch  # 2 threads / 8 µs per pose
    assert _verdict(batch) == "**met** CPU-bound; **not met** on the wall clock under load"
    rl = _target_row(text, "1 kHz RateLoop")
    assert "**1017 overruns**" in rl and _verdict(rl) == "**not met**"
    assert _verdict(_target_row(text, "... the same, SCHED_FIFO 80")) == "**met**"  # 0 overruns

    unmet = write_fake_results(str(tmp_path / "unmet"), update_p99_us=80.0, batch_cpu_ns_per_pose=20e3)
    (tmp_path / "out").mkdir()
    text, _ = _build(unmet, tmp_path / "out")
    # the default model is named from the library's defaults (make_fields reads StableVectorField's signature)
    label = import_make_fields().model_label(import_make_fields().DEFAULT)
    assert label.startswith("spline flow")
    upd = _target_row(text, f"default model ({label}), full `VelocityController::update`")
    assert "CPU p99 80.0 µs" in upd and _verdict(upd) == "**not met**"
    batch = _target_row(text, "batched default-model SE(3) evaluation")
    assert "CPU-bound 100.0 k/s" in batch
    assert _verdict(batch) == "**not met** CPU-bound; **not met** on the wall clock under load"


def test_peak_table_names_the_best_measured_isa(tmp_path):
    """On a CPU without AVX-512 (its benchmark skipped) the table says so and the AVX2 row is the peak."""
    d = write_fake_results(str(tmp_path / "avx2"), peaks=(("SSE2", 20.0), ("AVX2FMA", 55.0)))
    text, _ = _build(d, tmp_path)
    assert "| AVX-512 FMA (8 lanes) | not measured (the CPU lacks it) |" in text
    assert "| AVX2 FMA (4 lanes): the machine's peak | 55.0 |" in text
    assert "nan" not in text.split("## Single-core floating-point peak")[1].split("##")[0]
    assert "(55.0 GFLOP/s, AVX2 FMA)" in _target_row(text, "... >= 50 % of the measured")


def test_ok():
    assert ok(30e3, 50e3) == "**met**"
    assert ok(80e3, 50e3) == "**not met**"
    assert ok(250e3, 200e3, below=False) == "**met**"
    assert ok(float("nan"), 1.0) == "not measured"


def test_empty_results_dir(tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    text, _ = _build(str(empty), tmp_path)
    assert "## Targets" in text and "## Python" not in text
    assert _verdict(_target_row(text, "paper-size SE(3) field")) == "not measured"
    assert _verdict(_target_row(text, "1 kHz RateLoop")) == "not measured"
    assert _verdict(_target_row(text, "... >= 50 % of the measured")) == "not measured (limits: below)"
