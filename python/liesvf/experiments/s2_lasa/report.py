"""A results document's summaries (mean +- std per model, per shape) and its Markdown tables."""
from __future__ import annotations

from typing import Any, Dict, Sequence

from .. import common
from .models import MODEL_LABELS

METRICS = ("mse", "area", "unstable_pct", "stuck_antipode_pct", "median_reach_seconds", "train_seconds",
           "final_train_mse", "kappa")


def summaries(runs: Sequence[Dict[str, Any]], shapes: Sequence[str]):
    """(per model over all shapes and seeds, per shape and model over seeds) of :data:`METRICS`."""
    return (common.summarize(runs, METRICS, by="model"),
            {s: common.summarize([r for r in runs if r["shape"] == s], METRICS, by="model") for s in shapes})


def most_accurate(doc: Dict[str, Any], metric: str = "mse") -> Dict[str, int]:
    """How many shapes each model is the most accurate on, by its mean ``metric`` over seeds (ties to the first)."""
    wins = {m: 0 for m in doc["models"]}
    for shape in doc["shapes"]:
        ps = doc["per_shape"][shape]
        best = min((m for m in doc["models"] if m in ps), key=lambda m: ps[m][metric]["mean"])
        wins[best] += 1
    return wins


def tables(doc: Dict[str, Any]) -> str:
    """The Markdown tables of a results document: mean +- std over shapes and seeds, then per shape."""
    models = doc["models"]
    s = doc["summary"]
    head = ["model", "MSE (rad²)", "area (rad²)", "unstable %", "stuck at antipode %", "κ", "params",
            "train s"]
    params = {m: next((r["parameters"] for r in doc["runs"] if r["model"] == m), "") for m in models}
    rows = [[MODEL_LABELS.get(m, m), common.format_mean_std(s[m]["mse"]), common.format_mean_std(s[m]["area"]),
             common.format_mean_std(s[m]["unstable_pct"], "{:.2f}"),
             common.format_mean_std(s[m]["stuck_antipode_pct"], "{:.2f}"), common.format_mean_std(s[m]["kappa"]),
             params[m], common.format_mean_std(s[m]["train_seconds"], "{:.1f}")] for m in models if m in s]
    text = (f"S2 LASA: {len(doc['shapes'])} shape(s) x {doc['seeds']} seed(s), mean ± std over shapes and seeds "
            f"({'quick' if doc['quick'] else 'full'} settings, {doc['settings']['iterations']} iterations).\n\n")
    text += common.markdown_table(head, rows)
    text += "\nPer shape (mean over seeds): MSE / area / unstable %\n\n"
    rows = []
    for shape in doc["shapes"]:
        ps = doc["per_shape"][shape]
        rows.append([shape] + [f"{ps[m]['mse']['mean']:.3g} / {ps[m]['area']['mean']:.3g} / "
                               f"{ps[m]['unstable_pct']['mean']:.1f}" for m in models if m in ps])
    text += common.markdown_table(["shape"] + [m for m in models], rows)
    for metric in ("mse", "area"):
        wins = most_accurate(doc, metric)
        counts = ", ".join(f"{m} {n}" for m, n in wins.items())
        text += f"\nMost accurate in {metric} (mean over seeds) on: {counts} of {len(doc['shapes'])} shapes\n"
    return text
