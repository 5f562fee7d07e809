"""The summary of a run's records per model and start set, its Markdown table and the text of results.md."""
from __future__ import annotations

import os
from typing import List, Sequence

import numpy as np

from ...demo import SUCCESS_POSITION, SUCCESS_ROTATION
from ..common import markdown_table
from .starts import START_SETS


def summarize_records(records: Sequence[dict], models: Sequence[str], seeds: int) -> List[dict]:
    """One row per model x start set: successes / starts per seed and over all seeds, failure classes."""
    rows = []
    for model in models:
        for name in START_SETS:
            rs = [r for r in records if r["model"] == model and r["set"] == name]
            if not rs:
                continue
            per_seed = [float(np.mean([r["success"] for r in rs if r["seed"] == s])) for s in range(seeds)]
            failures = {}
            for r in rs:
                if r["failure"]:
                    failures[r["failure"]] = failures.get(r["failure"], 0) + 1
            rows.append({"model": model, "set": name, "starts": len(rs) // seeds,
                         "successes": int(sum(r["success"] for r in rs)), "runs": len(rs),
                         "success_rate": float(np.mean([r["success"] for r in rs])),
                         "success_rate_std": float(np.std(per_seed)), "success_rate_per_seed": per_seed,
                         "median_final_position_error": float(np.median([r["final_position_error"] for r in rs])),
                         "median_final_rotation_error": float(np.median([r["final_rotation_error"] for r in rs])),
                         "failures": failures,
                         "mean_position_detour": float(np.mean([r["position_detour"] for r in rs])),
                         "mean_rotation_detour": float(np.mean([r["rotation_detour"] for r in rs])),
                         "field_alone_failures": int(sum(not r["field_alone_success"] for r in rs))})
    return rows


def markdown(summary: Sequence[dict], seeds: int) -> str:
    """The success table: a row per model, a column per start set, then failure classes, field-alone failures
    and detours."""
    header = (["model"] + list(START_SETS) + ["failure classes (closed loop)", "field alone fails",
                                              "mean detour close/far (m, rad)"])
    table = []
    for model in dict.fromkeys(r["model"] for r in summary):
        cells, fails, alone, runs = [model], {}, 0, 0
        detour = [r for r in summary if r["model"] == model and r["set"] in ("close", "far")]
        for name in START_SETS:
            r = next((r for r in summary if r["model"] == model and r["set"] == name), None)
            if r is None:
                cells.append("-")
                continue
            cell = f"{r['successes']}/{r['runs']}"
            if seeds > 1:
                cell += f" ({100 * r['success_rate']:.0f} ± {100 * r['success_rate_std']:.0f} %)"
            cells.append(cell)
            for k, v in r["failures"].items():
                fails[k] = fails.get(k, 0) + v
            alone += r["field_alone_failures"]
            runs += r["runs"]
        cells.append(", ".join(f"{k} {v}" for k, v in fails.items()) or "none")
        cells.append(f"{alone}/{runs}")
        cells.append(" / ".join(f"{r['mean_position_detour']:.2f} m, {r['mean_rotation_detour']:.2f} rad"
                                for r in detour))
        table.append(cells)
    return markdown_table(header, table)


def audit_text(info: dict) -> str:
    """The stability audit of a job, as a clause of its line in results.md ("" without an audit)."""
    if "audit_starts" not in info:
        return ""
    return (f"; stability audit: {info['audit_failures']} of {info['audit_starts']} random starts on SE(3) fail "
            f"(worst final error {info['audit_worst_position']:.1e} m, {info['audit_worst_rotation']:.1e} rad)")


def results_text(jobs: Sequence[dict], summary: Sequence[dict], quick: bool, seeds, cfg: dict, wall: float,
                 files: List[str]) -> str:
    """results.md: the success table, one line per job (training, closed loops, audit), wall time and plots."""
    table = markdown(summary, int(seeds))
    info = "\n".join(f"- {j['info']['model']} seed {j['info']['seed']}: trained {j['info']['train_seconds']:.0f} s "
                     f"(held-out MSE ratio {j['info']['val_ratio']:.2f}), {j['info']['starts']} closed loops "
                     f"{j['info']['sim_seconds']:.0f} s" + audit_text(j["info"]) for j in jobs)
    return (f"# SE(3) pouring{' (quick)' if quick else ''}\n\nSuccess (final pose within {SUCCESS_POSITION * 100:g} "
            f"cm and {SUCCESS_ROTATION} rad) per model and start set, {seeds} seed(s), {cfg['seconds']:g} s at "
            f"{cfg['rate']:g} Hz per start:\n\n{table}\n{info}\n\nWall time {wall:.0f} s. Plots: "
            + ", ".join(os.path.basename(f) for f in files) + "\n")
