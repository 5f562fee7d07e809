"""The experiment's name and its training and evaluation settings at the quick and the full budget."""
from .data import THETA_MAX

NAME = "s2-lasa"
#: Training and evaluation settings; ``run(..., overrides={...})`` replaces any of them.
#: ``flow``, ``spline_*``: ours (the Euler flow's ``flow_steps`` and ``lr`` are those the earlier results used);
#: the spline settings and ``spline_lr`` were chosen on shapes outside the 22 (GShape, heee, JShape_2, PShape).
#: ``theta_max``: how far from the target the farthest demonstration sample is placed (rad).
#: ``speed_factor``: ours' learned speed factor s(y) in ``[1 / speed_factor, speed_factor]``; 0: none.
QUICK = dict(iterations=400, batch_size=256, lr=2e-2, hidden=32, layers=2, flow_steps=10, blocks=4,
             rff_blocks=6, features=64, lengthscale=0.3, starts=1000, horizon=60.0, audit_dt=0.02, tol=1e-2,
             flow="spline", spline_layers=10, spline_bins=16, spline_log_slope=1.0, spline_lipschitz=5.0,
             spline_lr=5e-3, theta_max=THETA_MAX, speed_factor=0.0)
#: ``spline_lipschitz`` per budget, each chosen on the four tuning shapes at its own budget: 5 at the quick one
#: (beat 2 and 10), 10 at the full one (mean MSE 0.097 vs 0.109 for 5, 0.133 for 20; docs/results.md).
FULL = dict(QUICK, iterations=1500, starts=2000, spline_lipschitz=10.0)
