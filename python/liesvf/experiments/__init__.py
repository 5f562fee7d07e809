"""The paper's experiments, one package each, all with the same entry point:

``run(out: str, quick: bool = False, shapes: list[str] | None = None, seeds: int = 1, backend: str = "local")
-> dict`` writes ``out/results.json``, Markdown tables and PNG plots, and returns the results.
"""
EXPERIMENTS = {
    "s2-lasa": "liesvf.experiments.s2_lasa",
    "se2-peg": "liesvf.experiments.se2_peg",
    "se3-pour": "liesvf.experiments.se3_pour",
}
