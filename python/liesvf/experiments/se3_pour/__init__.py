"""The paper's SE(3) pouring experiment (Fig. 6): a learned field drives the C++ velocity controller of a simulated
KUKA LWR 4 arm to the pouring pose, from initial configurations close to, far from and at random w.r.t. the target.

``liesvf experiment se3-pour [--quick] [--seeds N] [--backend local|ray] [--out DIR]``

Models (all trained on the 63 pouring demonstrations, target = their mean end pose, same workspace box):
- ``ours``: StableVectorField("SE3", speed_factor=SPEED_FACTOR) (the spline flow on the chart of SO(3) x R^3 and a
  learned speed factor s(y) in SPEED_FACTOR: the same paths as without it, learned timing; chosen on the held-out
  validation split, docs/results.md), exported and evaluated in C++ through ``VectorField.task_field()`` inside
  ``control.simulate``.
- ``euler``: the same bounded-flow architecture on R^6 in position + roll-pitch-yaw coordinates
  ``e = [R_H^T (p - p_H); wrap(rpy(R) - rpy(R_H))]`` (rpy: R = Rz(yaw) Ry(pitch) Rx(roll), each angle difference
  wrapped to (-pi, pi]), trained on the demonstrations' rates ``e_dot``; its output is mapped to the controller's
  ``[p_dot; omega_world]`` by ``p_dot = R_H e_dot_p``, ``omega = E(rpy) rpy_dot`` (:func:`models.euler_rate_matrix`). It
  is globally stable in R^6, not on SE(3): the coordinates jump where an angle wraps and E is singular at
  pitch = +-pi/2 (gimbal lock).
- ``inn``: our architecture with the bounded flow replaced by a vanilla INN (``liesvf.baselines.VanillaINNField``,
  NICE coupling layers, unbounded), trained by ``liesvf.train.fit`` like ours.
- ``ours_euler``: ours with the earlier bounded flow (``flow="euler"``: Lipschitz-capped Euler steps).
- ``ours_no_speed`` (only when asked, ``models=``): ours without the speed factor (the default before it, s = 1).
- ``mlp``: an unconstrained MLP pose -> twist (position + the 9 rotation entries, standardised; tanh 64-64), no
  stability at all: the accuracy ceiling of any field of the pose (benchmarks/training_ceiling.py), trained on
  the same split, loss and optimiser as ours.

Imitation (every model): the held-out demonstrations (``train.default_validation_trajectories``) rolled out in
task space from their first poses at the demonstrations' own dt (``liesvf.measure``): nearest-point path
error and equal-time position / rotation errors; for ours also the straight-line prior (chart error decaying as
``exp(-kappa t)`` with ours' kappa).

The torch-only baselines run the *same* C++ VelocityController, stepped in lockstep for all starts at once so the
torch model is evaluated once per control step for the whole batch (:func:`closed_loop.lockstep_simulate`; it reproduces
``control.simulate`` exactly, tested). Start sets (fixed, the same for every model and seed):
- ``close``: the paper's 10 initial configurations (``pouring_task.PAPER_INITIAL_CONFIGURATIONS``);
- ``far``: 10 configurations drawn uniformly inside the joint limits shrunk by 10 % of each range, kept if the tool
  is more than 0.3 m AND more than 1 rad from the target;
- ``random``: configurations drawn uniformly inside the full joint limits (200; 40 with --quick), unfiltered;
- ``push``: the close starts with two random joint pushes (t = 3 s, 6 s; N(0, 0.2 rad) per joint);
- ``target_change``: the close starts with the target moved at t = 4 s (0.1 m, 0.1 m, -0.05 m; 0.4 rad about z).
Success: final pose within 1 cm and 0.05 rad of the (last) target (``demo.SUCCESS_*``). Every failure is
classified (:func:`failures.classify`): joint limit, singularity, field equilibrium, field discontinuity (chattering),
arm local minimum, still moving, fault.

Writes ``out/results.json``, ``out/results.md`` and PNG plots (tool paths, error curves, success rates).
"""
from .experiment import run

__all__ = ["run"]
