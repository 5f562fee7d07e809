"""A trained field checked on its own, without the arm: held-out imitation and the stability audit (liesvf check)."""
from __future__ import annotations

from typing import Optional

import numpy as np


def held_out_reproduction(model, task, kappa: Optional[float] = None) -> dict:
    """The held-out demonstrations rolled out from their first poses (task space, the demos' dt): the model's
    errors and, with ``kappa``, the straight-line prior's (``liesvf.measure``). ``model``: an exported
    ``VectorField`` whose stored target is the task's (its C++ rollout), or a twist function ``fn(X, H)``."""
    from ...field import VectorField
    from ...measure import reproduce_demonstrations
    from ...train import default_validation_trajectories

    trajs = [task.demos.trajectories[i] for i in default_validation_trajectories(task.demos.num_trajectories)]
    if isinstance(model, VectorField):
        if not np.array_equal(model.target, task.target):
            raise ValueError("held_out_reproduction: the field's target is not the task's")
        velocity = model
    else:
        def velocity(X):
            return model(X, np.broadcast_to(task.target, X.shape).copy())

    errs, _ = reproduce_demonstrations("SE3", {"model": velocity}, trajs, task.demos.dt,
                                       prior_kappa=kappa, target=task.target)
    return {name: vars(e) for name, e in errs.items()}


def stability_audit(field, starts: int, rate: float, seed: int) -> dict:
    """``liesvf.measure.audit`` of an exported field (``starts`` random starts on SE(3), 20 s at the controller's
    period), as the job's ``audit_*`` entries and the field's conditioning."""
    from ...measure import audit

    a = audit(field, starts=starts, seconds=20.0, dt=1.0 / rate, seed=seed)
    return dict(audit_starts=a.starts, audit_failures=a.failures, audit_worst_position=a.worst_position_error,
                audit_worst_rotation=a.worst_rotation_error, audit_dt=a.dt, audit_max_speed=a.max_speed,
                conditioning=field.conditioning)
