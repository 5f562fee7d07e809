"""The paper's SE(2) peg-in-a-hole experiment (Fig. 5): a 5-DoF planar arm puts its tool (the peg) into the hole of
a wall; success rate from random collision-free starts vs the amount of training data.

``liesvf experiment se2-peg [--quick] [--seeds N] [--backend local|ray] [--out DIR] [--plan]``
(``python -m liesvf.experiments.se2_peg plan --n N`` plans and caches N demonstrations explicitly; ``... tune``
chooses the hyper-parameters on validation starts; ``... folds`` and ``... winding`` are the folded-arm
diagnostics, :func:`.diagnostics.folds` and :func:`.diagnostics.winding`)

Scene (urdf/planar5_robot.urdf, urdf/planar_wall_with_hole.urdf, all in the base frame's x-y plane):
- The arm: 5 revolute joints about z, links 0.54, 0.48, 0.48, 0.48 m and the tool 0.28 m (joint 5 -> link_ee);
  limits +-170 deg (joint 1), +-120 deg (the others). For collisions every link is a capsule around the segment
  between its joints: radius 0.04 m for links 1-4 (their 0.03 m cylinders and the 0.04 m joint balls), 0.03 m for
  the tool (the peg, up to the tool point). Self-collision is not checked (the links of the paper's planar arm
  are not modelled as colliding with each other).
- The wall: axis-aligned boxes, the back wall x in [1.6, 2.0], y in [-2, 2] and two pieces x in [1.315, 1.585],
  y in [0.1, 2] and [-2, -0.1]: the hole is the 0.2 m wide slot between the pieces.
- Collision test (:func:`.scene.in_collision`): exact capsule / box test, the distance from a segment to a box (0
  when they intersect, slab clipping) <= the radius, vectorised in numpy over configurations x links x boxes.
- The goal: the fixed configuration :data:`.scene.GOAL_Q` that puts the tool along +x with its tip at
  :data:`.scene.GOAL_TIP` = (1.54, 0) m, 22.5 cm deep in the slot (yaw 0). The tool pose's SE(2) is (x, y, yaw) of
  link_ee, yaw = the sum of the joint angles.

Demonstrations (:func:`.planning.plan_demonstrations`): RRT-Connect (OMPL, ``ompl`` on PyPI) in joint space from
random configurations (uniform inside the joint limits shrunk by START_SHRINK) to APPROACH_Q, the tool 0.54 m in
front of the hole on its axis, keeping APPROACH_MARGIN (15 cm) from the wall, simplified by OMPL (shortcutting +
smoothing); then the straight insertion (the tool along +x into the hole, IK, :func:`.planning.insertion_path`,
PLAN_MARGIN = 2 cm from the wall). Without the approach point, RRT-Connect's shortcut paths slid the tool along the
pieces' front faces, 2 cm away. The whole path is densely re-interpolated, smoothed by a Gaussian filter (kept only
when it keeps the margins), then time-parametrised along its joint-space arc length ``s`` by
``s_dot = min(V_MAX, K_S (S - s))`` (a cruise that slows down exponentially into the goal), sampled every DEMO_DT s.
The tool's SE(2) trajectory is the FK of the samples; its velocities are the finite differences (liesvf.data).
Planning is slow: the demonstrations are cached (:func:`.planning.load_demonstrations`; a small cache ships in
liesvf/resources for the quick run); a missing cache is planned only when asked (``plan=True``, logged), never silently.

Models, each trained on the first ``p %`` of the demonstrations (p in PERCENTAGES):
- ``ours``: StableVectorField("SE2", flow=OURS_FLOW) with the latent dynamics LATENT["ours"] (a slow latent x
  axis, the hole's axis, so that every trajectory ends moving along the hole's axis; a learned latent speed
  limit), exported to C++ and driven by the C++ VelocityController through the SE2FieldAdapter
  (``VectorField.task_field()``; docs/conventions.md) inside ``control.simulate``. With the paper's isotropic
  ``y_dot = -kappa y`` the bounded flow could not bend the field enough (0 % success: the peg hit the pieces
  beside the hole; docs/results.md).
- ``mlp``: a plain MLP from the chart coordinates of SE(2) to the chart velocity (no stability guarantee),
  through the same controller (lockstep with a batched torch field, as se3_pour).
- ``joint``: a stable field in joint space R^5 driven directly (q_dot = f(q), no controller): latent-linear
  ``y_dot = -kappa y`` with an invertible additive-coupling map ``y = D Phi(D^-1 (q - q_goal))``, pulled back
  exactly, ``q_dot = -kappa D J_Phi^-1 Phi`` (globally asymptotically stable at GOAL_Q in R^5).
- ``inn``: our architecture (its latent dynamics LATENT["inn"]) with the bounded flow replaced by an unbounded NICE
  coupling flow (``liesvf.baselines.VanillaINNField``), through the controller like ``mlp``.
- ``prior`` (ablation, no demonstrations): ours with the flow the identity (gamma ~ 0) and kappa = v = 1, i.e. the
  latent dynamics alone (LATENT["prior"]), a hand-made field: what the demonstrations add to it.
Hyper-parameters: each model's latent dynamics are chosen by :func:`.tuning.tune` (``python -m
liesvf.experiments.se2_peg tune``) from LATENT_CANDIDATES on VALIDATION_STARTS validation starts of their own seed
(VALIDATION_SEED), with the 100 shipped demonstrations; the evaluation starts are used for nothing but the results.
Evaluation: ``n_starts`` random collision-free start configurations (drawn as the demonstrations' starts, more than
APPROACH_MARGIN from the wall, another seed, the same for every model); the arm is simulated kinematically for
``seconds`` at ``rate`` Hz (SETTINGS); success = at the end the tool tip is within SUCCESS_POSITION of GOAL_TIP and
its yaw within SUCCESS_YAW of 0 ("reached"), and no configuration of the run was in collision (evaluated at every
control step, with the true geometry, no margin). A start whose arm is wound more than half a turn from GOAL_Q
(:func:`.diagnostics.wrapped`: 10 of the 100 evaluation starts) is out of reach of every field of the SE(2) chart,
whatever its flow or data: such a field never turns the tool through the cut at yaw = +-pi, so the arm ends a whole
turn off (:func:`.diagnostics.winding`, docs/results.md).

Writes ``out/results.json``, ``out/results.md`` and PNG plots (success vs data, tool paths).

Modules: ``scene`` (the arm, the wall, collisions, the goal), ``planning`` (starts, planner, demonstrations and
their cache), ``models`` (the fields and their training), ``evaluation`` (settings, starts, closed loops, one job),
``tuning`` (:func:`.tuning.tune`), ``diagnostics`` (folds, winding), ``report`` (summary, table, plots),
``__main__`` (the command line); the package itself holds only :func:`run`.
"""
from __future__ import annotations

import os
import time
from typing import List, Optional, Sequence

__all__ = ["run"]


def run(out: str, quick: bool = False, shapes: Optional[List[str]] = None, seeds: int = 1,
        backend: str = "local", models: Optional[Sequence[str]] = None, settings: Optional[dict] = None,
        plan: bool = False) -> dict:
    """The experiment entry point (liesvf.experiments): train + evaluate every model x data percentage x seed.

    ``models``: default every model of ``models.MODELS``. ``plan``: plan the demonstrations when their cache is
    missing (else a missing cache is an error).
    """
    from ..common import check_run_arguments, environment, write_json, write_text
    from ..executor import run_jobs
    from .diagnostics import wrapped_starts
    from .evaluation import CONTROLLER, SETTINGS, SUCCESS_POSITION, SUCCESS_YAW, run_job
    from .models import MODELS
    from .planning import PLAN_MARGIN, load_demonstrations
    from .report import markdown, plot, summarize_records
    from .scene import GOAL_TIP, _goal_q, tool_se2

    models = MODELS if models is None else models
    check_run_arguments("se2-peg", shapes, seeds, models, MODELS)
    cfg = dict(SETTINGS["quick" if quick else "full"], **(settings or {}))
    cfg["percentages"] = [float(p) for p in cfg["percentages"]]
    os.makedirs(out, exist_ok=True)
    t0 = time.perf_counter()
    data = load_demonstrations(cfg["n_demos"], cfg.get("cache"), plan=plan)   # fail (or plan) before any job
    cfg["cache"] = data["path"]
    keys = ("n_demos", "n_starts", "train_steps", "seconds", "rate", "cache")
    jobs = [dict(model=m, seed=s, percent=p, out=out, **{k: cfg[k] for k in keys})
            for s in range(int(seeds)) for p in cfg["percentages"] for m in models]
    done = run_jobs(run_job, jobs, backend=backend)
    wall = time.perf_counter() - t0
    records = [r for j in done for r in j["records"]]
    summary = summarize_records(records, models, cfg["percentages"], int(seeds))
    demo_paths = [tool_se2(q[::10])[:, :2].tolist() for q in data["q"][:60]]
    results = {"experiment": "se2-peg", "quick": bool(quick), "seeds": int(seeds), "settings": cfg,
               "goal_q": _goal_q().tolist(), "goal_tip": GOAL_TIP.tolist(), "success_position": SUCCESS_POSITION,
               "success_yaw": SUCCESS_YAW, "plan_margin": PLAN_MARGIN,
               "controller": {"home": _goal_q().tolist(), "nullspace_gain": CONTROLLER["nullspace_gain"]},
               "demonstrations": {"path": data["path"], "cached": data["cached"],
                                  "planned_seconds": data["planned_seconds"]},
               "wall_seconds": wall, "environment": environment(), "summary": summary, "records": records,
               "jobs_full": done, "demo_paths": demo_paths}
    wound = results["wrapped_starts"] = wrapped_starts(cfg["n_starts"])
    files = plot(results, out)
    table = markdown(summary, cfg["percentages"], cfg["n_demos"], int(seeds))
    info = "\n".join(f"- {j['info']['model']} {j['info']['percent']:g} % seed {j['info']['seed']}: trained "
                     f"{j['info']['train_seconds']:.0f} s on {j['info']['demos']} demos, {j['info']['starts']} runs "
                     f"{j['info']['sim_seconds']:.0f} s" for j in done)
    text = (f"# SE(2) peg-in-a-hole{' (quick)' if quick else ''}\n\nSuccess rate (tool tip within "
            f"{SUCCESS_POSITION * 100:g} cm and {SUCCESS_YAW} rad of the goal in the hole after {cfg['seconds']:g} s "
            f"at {cfg['rate']:g} Hz, and no collision on the way) from {cfg['n_starts']} random collision-free "
            f"starts, vs training data (% of {cfg['n_demos']} planned demonstrations; number of demonstrations in "
            f"brackets), {seeds} seed(s); reach = ended in the hole, coll. = touched the wall:\n\n{table}\n"
            f"{len(wound)} of the {cfg['n_starts']} starts have the arm wound more than half a turn from the goal "
            f"posture (se2_peg.wrapped): no field of the SE(2) chart (ours, prior) reaches them.\n\n{info}\n\n"
            f"Wall time {wall:.0f} s. Plots: " + ", ".join(os.path.basename(f) for f in files) + "\n")
    results["jobs"] = [{"info": j["info"]} for j in done]
    del results["jobs_full"], results["demo_paths"]
    write_json(os.path.join(out, "results.json"), results)
    write_text(os.path.join(out, "results.md"), text)
    print(text)
    return results
