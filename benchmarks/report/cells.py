"""The table cells: times, rates and target verdicts as text."""


def fmt_t(ns):
    if ns != ns:  # nan
        return "—"
    if ns >= 1e6:
        return f"{ns / 1e6:.2f} ms"
    if ns >= 1e3:
        return f"{ns / 1e3:.1f} µs"
    return f"{ns:.0f} ns"


def fmt_rate(r):
    if r != r:
        return "—"
    if r >= 1e6:
        return f"{r / 1e6:.2f} M/s"
    if r >= 1e3:
        return f"{r / 1e3:.1f} k/s"
    return f"{r:.0f} /s"


def ok(v, limit, below=True):
    """The verdict cell of a target: met when v <= limit (below) or v >= limit; nan = not measured."""
    if v != v:
        return "not measured"
    return "**met**" if (v <= limit if below else v >= limit) else "**not met**"
