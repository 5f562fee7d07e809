"""The command line ``python -m liesvf.experiments.se2_peg plan | tune | folds | winding ...``."""
from __future__ import annotations

import logging
import os
from typing import List, Optional

from .diagnostics import folds, winding
from .planning import DEMO_SEED, default_cache, plan_demonstrations, save_demonstrations
from .tuning import VALIDATION_STARTS, tune


def main(argv: Optional[List[str]] = None) -> int:
    """``python -m liesvf.experiments.se2_peg plan --n N --cache PATH``: the explicit planning step;
    ``... tune --out DIR``: the validation-start choice of the latent dynamics (:func:`.tuning.tune`);
    ``... folds --out DIR [--box-ls]``: the folded-arm diagnostic (:func:`.diagnostics.folds`);
    ``... winding --out DIR [--results PATH]``: the winding diagnostic (:func:`.diagnostics.winding`)."""
    import argparse

    p = argparse.ArgumentParser(prog="python -m liesvf.experiments.se2_peg")
    sub = p.add_subparsers(dest="command", required=True)
    pl = sub.add_parser("plan", help="plan the demonstrations with OMPL RRT-Connect and cache them")
    pl.add_argument("--n", type=int, default=1000)
    pl.add_argument("--cache", help="output .npz (default: see default_cache)")
    pl.add_argument("--seed", type=int, default=DEMO_SEED)
    tu = sub.add_parser("tune", help="choose the latent dynamics on the validation starts")
    tu.add_argument("--out", default="out/se2-peg-tune")
    tu.add_argument("--starts", type=int, default=VALIDATION_STARTS)
    tu.add_argument("--workers", type=int)
    fo = sub.add_parser("folds", help="which evaluation starts end folded at the joint limits, per controller")
    fo.add_argument("--out", default="out/se2-peg-folds")
    fo.add_argument("--starts", type=int, default=100)
    fo.add_argument("--box-ls", action="store_true", help="also the bound-constrained least-squares reference (slow)")
    wi = sub.add_parser("winding", help="the starts no field of the SE(2) chart can reach: the arm's winding")
    wi.add_argument("--out", default="out/se2-peg-winding")
    wi.add_argument("--starts", type=int, default=100)
    wi.add_argument("--results", help="a run's results.json: each model's counts on the wrapped / other starts")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(message)s")
    if args.command == "tune":
        tune(args.out, n_starts=args.starts, workers=args.workers)
        return 0
    if args.command == "folds":
        folds(args.out, n_starts=args.starts, box_ls=args.box_ls)
        return 0
    if args.command == "winding":
        winding(args.out, n_starts=args.starts, results=args.results)
        return 0
    path = args.cache or default_cache(args.n)
    planned = plan_demonstrations(args.n, seed=args.seed)
    save_demonstrations(path, planned)
    print(f"planned {args.n} demonstrations in {planned['seconds']:.0f} s ({planned['failures']} planning "
          f"failures replaced) -> {path} ({os.path.getsize(path) / 1e6:.1f} MB)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
