"""The command line: `PYTHONPATH=benchmarks python -m report RESULTS_DIR [--md MD] [--png PNG]`."""
import argparse
import os

from .build import build_report

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def main():
    ap = argparse.ArgumentParser(prog="python -m report")
    ap.add_argument("results", help="the RESULTS dir of benchmarks/run.sh (build/bench/results)")
    ap.add_argument("--md", default=os.path.join(ROOT, "docs", "benchmarks.md"), help="default: docs/benchmarks.md")
    ap.add_argument("--png", default=os.path.join(ROOT, "docs", "benchmarks.png"), help="default: docs/benchmarks.png")
    args = ap.parse_args()
    build_report(args.results, args.md, args.png)
    print(f"wrote {args.md} and {args.png}")


if __name__ == "__main__":
    main()
