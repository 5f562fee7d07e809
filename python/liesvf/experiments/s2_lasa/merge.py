"""Finished runs combined into one grid (e.g. seeds run at different times): one results.json and table.md."""
from __future__ import annotations

import json
import os
from typing import Any, Dict, List, Optional, Sequence, Tuple

from .. import common
from .report import summaries, tables
from .settings import NAME


def merge(out: str, sources: Sequence[Tuple[str, Sequence[str]]],
          shapes: Optional[Sequence[str]] = None) -> Dict[str, Any]:
    """Combine finished runs into one ``out/results.json`` and ``out/table.md``, e.g. seeds run at different times.

    ``sources``: ``(path of a results.json, models to take from it)`` pairs. Each (shape, model, seed) may come from
    one source only (a ValueError otherwise), and every model must have the same shapes and seeds. ``shapes``:
    take only these shapes' runs (a table over a subset, e.g. the shapes whose every job has finished; a shape
    no source has is a ValueError). The document keeps each source's path, models and settings; its ``settings``
    are the first source's."""
    runs: List[Dict[str, Any]] = []
    seen = set()
    used = []
    for path, take in sources:
        with open(path) as f:
            doc = json.load(f)
        missing = [m for m in take if m not in doc["models"]]
        if missing:
            raise ValueError(f"{path} has no runs of {', '.join(missing)} (it has {', '.join(doc['models'])})")
        for r in doc["runs"]:
            if r["model"] not in take or (shapes is not None and r["shape"] not in shapes):
                continue
            key = (r["shape"], r["model"], int(r["seed"]))
            if key in seen:
                raise ValueError(f"{path}: {key} is also in an earlier source")
            seen.add(key)
            runs.append(r)
        used.append({"path": path, "models": list(take), "settings": doc["settings"], "quick": doc["quick"]})
    models = list(dict.fromkeys(r["model"] for r in runs))
    found = list(dict.fromkeys(r["shape"] for r in runs))
    if shapes is not None and set(shapes) - set(found):
        raise ValueError(f"no source has runs of {', '.join(sorted(set(shapes) - set(found)))}")
    shapes = found
    seeds = sorted({int(r["seed"]) for r in runs})
    grid = {(s, m, k) for s in shapes for m in models for k in seeds}
    if grid != seen:
        raise ValueError(f"the sources do not cover shapes x models x seeds: {len(grid - seen)} job(s) missing")
    summary, per_shape = summaries(runs, shapes)
    doc = {"experiment": NAME, "quick": used[0]["quick"], "shapes": shapes, "models": models, "seeds": len(seeds),
           "seed_values": seeds, "settings": used[0]["settings"], "sources": used, "runs": runs,
           "summary": summary, "per_shape": per_shape}
    os.makedirs(out, exist_ok=True)
    common.write_json(os.path.join(out, "results.json"), doc)
    common.write_text(os.path.join(out, "table.md"), tables(doc))
    return doc
