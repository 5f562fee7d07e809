"""VectorField.rollout (C++) against this package's numpy integration (liesvf.measure.integrate_step over
VectorField.evaluate, and liesvf.field.motion.move) on the same starts, for Euler and spline fields of every
group: paths, the audit's numbers, the reproductions; shapes and bad arguments."""
import numpy as np
import pytest

import liesvf
from liesvf.field.motion import move
from liesvf.groups import GROUPS
from liesvf.measure import audit, distance_to_target, integrate_step, random_poses, reproduce_demonstrations
from test_field_parity import make_model
from test_spline_parity import BOUNDS, make_spline


@pytest.fixture(scope="module")
def fields(tmp_path_factory):
    d = tmp_path_factory.mktemp("rollout")
    out = {}
    for i, g in enumerate(GROUPS):
        for kind, make in (("euler", make_model), ("spline", make_spline)):
            model = make(g, 300 + i)
            model = model[0] if isinstance(model, tuple) else model
            model.export(d / f"{g}-{kind}.safetensors")
            out[g, kind] = liesvf.VectorField.load(d / f"{g}-{kind}.safetensors")
    return out


CASES = [(g, k) for g in GROUPS for k in ("euler", "spline")]


def starts(field, n, seed):
    x = random_poses(field.group, n, np.asarray(field.target), BOUNDS.get(field.group, ()), seed=seed)
    pos, rot = distance_to_target(field.group, x, np.asarray(field.target))
    return x[rot < np.pi - 1e-2]   # away from the cut locus, where the chart (and so the path) is discontinuous


def close(a, b, what, rtol=1e-10):
    err = float(np.abs(np.asarray(a) - np.asarray(b)).max()) / max(1.0, float(np.abs(b).max()))
    assert err <= rtol, f"{what}: max relative error {err:.3e}"


@pytest.mark.parametrize("group,kind", CASES)
def test_path_is_the_numpy_integration(fields, group, kind):
    field = fields[group, kind]
    x = starts(field, 40, 1)
    r = field.rollout(x, 0.02, 100, keep_every=10, threads=2)
    assert r["path"].shape == (11,) + x.shape and r["final"].shape == x.shape
    ref, speed = [x], 0.0
    for k in range(100):
        v = field.evaluate(ref[-1])
        speed = max(speed, float(np.linalg.norm(v, axis=-1).max()))
        ref.append(integrate_step(group, ref[-1], v, 0.02))
    ref = np.stack(ref)
    close(r["path"], ref[::10], "path vs integrate_step")
    close(r["final"], ref[-1], "final")
    close(r["max_speed"].max(), speed, "largest speed")
    assert not r["non_finite"].any() and np.all(r["steps_taken"] == 100) and np.all(np.isinf(r["arrival_time"]))
    # liesvf.field.motion.move is a third writing of the same steps (and field.rollout takes it for a field)
    y = x.copy()
    for _ in range(100):
        y = move(group, y, field.evaluate(y), 0.02)
    close(liesvf.field.rollout(field, x, 0.02, 100)[-1], y, "field.motion.rollout vs move")


@pytest.mark.parametrize("group,kind", CASES)
def test_audit_matches_the_numpy_audit(fields, group, kind):
    field = fields[group, kind]
    a = audit(field, starts=200, seconds=15.0, dt=0.02, tol=1e-3, seed=2)
    b = audit(field, starts=200, seconds=15.0, dt=0.02, tol=1e-3, seed=2, velocity=field.evaluate)
    assert (a.failures, a.non_finite, a.starts) == (b.failures, b.non_finite, b.starts)
    close(a.max_speed, b.max_speed, "largest speed", 1e-12)
    close(a.worst_position_error, b.worst_position_error, "worst position", 1e-9)
    close(a.worst_rotation_error, b.worst_rotation_error, "worst rotation", 1e-9)


@pytest.mark.parametrize("group", GROUPS)
def test_arrival_times_are_the_first_step_within_tol(fields, group):
    field = fields[group, "spline"]
    x = starts(field, 30, 3)
    free = field.rollout(x, 0.05, 300, keep_every=1)["path"]
    r = field.rollout(x, 0.05, 300, tol=0.02, keep_every=1)
    t = np.asarray(field.target)
    for i in range(len(x)):
        pos, rot = distance_to_target(group, free[:, i], t)
        inside = np.flatnonzero((pos < 0.02) & (rot < 0.02))
        assert len(inside), "a start did not arrive"
        assert r["arrival_time"][i] == pytest.approx(0.05 * inside[0], abs=1e-12)
        assert r["steps_taken"][i] == inside[0]
        np.testing.assert_array_equal(r["final"][i], free[inside[0], i])
        np.testing.assert_array_equal(r["path"][inside[0]:, i], np.broadcast_to(free[inside[0], i],
                                                                                  r["path"][inside[0]:, i].shape))


def test_reproduction_by_the_field_is_the_numpy_one(fields):
    field, other = fields["SE3", "spline"], fields["SE3", "euler"]
    x = starts(field, 3, 5)
    # demonstrations of unequal lengths: another field's paths (towards this field's target)
    trajs = [other.rollout(x[i], 0.01, n, keep_every=1, target=field.target)["path"]
             for i, n in enumerate((30, 50, 40))]
    a, pa = reproduce_demonstrations("SE3", {"m": field}, trajs, 0.01)
    b, pb = reproduce_demonstrations("SE3", {"m": field.evaluate}, trajs, 0.01)
    for u, w in zip(pa["m"], pb["m"]):
        assert u.shape == w.shape
        close(u, w, "reproduction path")
    close([a["m"].path, a["m"].position, a["m"].rotation], [b["m"].path, b["m"].position, b["m"].rotation],
          "reproduction errors", 1e-9)


def test_shapes_and_bad_arguments(fields):
    field = fields["SO3", "euler"]
    x = starts(field, 20, 6)[:6].reshape(2, 3, 3, 3)
    r = field.rollout(x, 0.01, 5)
    assert r["final"].shape == (2, 3, 3, 3) and r["arrival_time"].shape == (2, 3) and r["path"] is None
    assert r["non_finite"].dtype == bool
    one = field.rollout(x[0, 0], 0.01, 5, keep_every=5)
    assert one["final"].shape == (3, 3) and one["path"].shape == (2, 3, 3) and one["max_speed"].shape == ()
    for kw in (dict(dt=0.0), dict(dt=float("nan")), dict(steps=-1), dict(tol=-1.0), dict(max_step=-1.0),
               dict(max_substeps=0), dict(keep_every=-1)):
        args = dict(dt=0.01, steps=5)
        args.update(kw)
        with pytest.raises(ValueError):
            field.rollout(x, args.pop("dt"), args.pop("steps"), **args)
    with pytest.raises(ValueError):
        field.rollout(np.zeros((2, 4, 4)), 0.01, 5)           # not SO(3)'s shape
    bad = x.copy()
    bad[1, 2, 0, 0] = np.nan
    with pytest.raises(ValueError, match="start 5"):
        field.rollout(bad, 0.01, 5)
