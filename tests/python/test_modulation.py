"""liesvf.ModulatedField (C++) against an independent numpy writing of its rule (analytic distances of spheres,
capsules and planes, the header's formula) on SE3, SE2 and S2; the avoidance audit from random starts (no path
enters, the share that reaches, saddles, slowdown); ``liesvf check --scene``; bad arguments."""
import json

import numpy as np
import pytest

import liesvf
from liesvf.measure import avoidance_audit, random_poses
from test_spline_parity import BOUNDS, make_spline

INFLUENCE = 0.1


@pytest.fixture(scope="module")
def fields(tmp_path_factory):
    d = tmp_path_factory.mktemp("modulation")
    out = {}
    for i, g in enumerate(("SE3", "SE2", "S2", "SO3")):
        model, _ = make_spline(g, 500 + i)
        model.export(d / f"{g}.safetensors")
        out[g] = liesvf.VectorField.load(d / f"{g}.safetensors")
    return out


def tool_point(group, x):
    if group == "SE3":
        return x[..., :3, 3]
    if group == "SE2":
        return np.concatenate([x[..., :2, 2], np.zeros(x.shape[:-2] + (1,))], -1)
    return x


def obstacles_near(field):
    """A sphere, a capsule and a plane 0.2-0.3 m from the target's tool point (S2: two caps, one of them a plane)."""
    if field.group == "S2":
        t = np.asarray(field.target)
        a = np.cross(t, [0.3, 0.5, 0.8])
        a /= np.linalg.norm(a)
        c = np.cos(0.9) * t + np.sin(0.9) * a            # 0.9 rad from the target
        b = np.cross(t, a)
        return [{"type": "sphere", "center": c.tolist(), "radius": 0.5},
                {"type": "plane", "point": (0.8 * b).tolist(), "normal": (-b).tolist()}]  # cuts off the cap b . x > 0.8
    p = tool_point(field.group, np.asarray(field.target))
    return [{"type": "sphere", "center": (p + [0.3, 0.0, 0.0]).tolist(), "radius": 0.08},
            {"type": "capsule", "a": (p + [-0.1, 0.3, -0.5]).tolist(), "b": (p + [-0.1, 0.3, 0.5]).tolist(),
             "radius": 0.05},
            {"type": "plane", "point": (p + [0.0, -0.3, 0.0]).tolist(), "normal": [0.0, 1.0, 0.0]}]


def scene_yaml(obstacles, margin):
    """A scene file's text (JSON's flow mappings are YAML)."""
    return "obstacles:\n" + "".join(f"  - {json.dumps(o)}\n" for o in obstacles) + f"margin: {margin}\n"


def distance_and_normal(o, p):
    """Signed distance and gradient of one obstacle at points p [N, 3], from the primitives' definitions."""
    if o["type"] == "sphere":
        r = p - np.asarray(o["center"])
        n = np.linalg.norm(r, axis=-1, keepdims=True)
        return n[:, 0] - o["radius"], r / n
    if o["type"] == "capsule":
        a, b = np.asarray(o["a"]), np.asarray(o["b"])
        t = np.clip(((p - a) @ (b - a)) / ((b - a) @ (b - a)), 0, 1)
        r = p - (a + t[:, None] * (b - a))
        n = np.linalg.norm(r, axis=-1, keepdims=True)
        return n[:, 0] - o["radius"], r / n
    normal = np.asarray(o["normal"], dtype=float) / np.linalg.norm(o["normal"])
    return (p - np.asarray(o["point"])) @ normal, np.broadcast_to(normal, p.shape).copy()


def reference_modulation(group, obstacles, margin, tool_radius, x, v):
    """The rule of cpp/include/liesvf/field/modulated_field.hpp, one pose at a time."""
    v = v.copy()
    P = tool_point(group, x)
    for i in range(len(x)):
        p = P[i]
        u = v[i, :3].copy() if group != "SE2" else np.array([v[i, 0], v[i, 1], 0.0])
        act = []
        for o in obstacles:
            d, n = distance_and_normal(o, p[None])
            d, n = float(d[0]) - margin - tool_radius, n[0].copy()
            if d >= INFLUENCE:
                continue
            if group == "SE2":
                n[2] = 0.0
            if group == "S2":
                n -= (n @ p) * p
            if np.linalg.norm(n) <= 1e-12:
                continue
            act.append((max(d, 0.0), n / np.linalg.norm(n)))
        for k, (dk, nk) in enumerate(act):
            omega = 1.0
            if dk > 0:
                for j, (dj, _) in enumerate(act):
                    if j != k:
                        omega *= dj / (dj + dk)
            w = omega * (1 - dk / INFLUENCE) ** 2
            a = nk @ u
            if a < 0:
                u = u - w * a * nk
        if group == "SE2":
            v[i, :2] = u[:2]
        else:
            v[i, :3] = u
    return v


@pytest.mark.parametrize("group", ["SE3", "SE2", "S2"])
def test_matches_the_numpy_writing_of_the_rule(fields, group):
    field = fields[group]
    obstacles, margin, tool = obstacles_near(field), 0.02, 0.01
    scene = liesvf.Scene.from_yaml(scene_yaml(obstacles, margin))
    mf = liesvf.ModulatedField(field, scene, tool_radius=tool, influence=INFLUENCE)
    # starts near the obstacles: the target's neighbourhood, many of them within the influence
    x = random_poses(group, 600, np.asarray(field.target), np.asarray(BOUNDS.get(group, ())) * 0.7, seed=3)
    clear = np.asarray(mf.clearance(x))
    x = x[clear > -0.5]
    near = (np.asarray(mf.clearance(x)) < INFLUENCE).sum()
    assert near > 60, near
    v = field.evaluate(x)
    got, want = mf(x), reference_modulation(group, obstacles, margin, tool, x, v)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    assert (np.abs(got - v).max(-1) > 1e-6).sum() > 20          # the modulation did something
    np.testing.assert_array_equal(got[clear[clear > -0.5] >= INFLUENCE], v[clear[clear > -0.5] >= INFLUENCE])
    # the clearance is the distance of the numpy primitives minus margin and tool radius
    P = tool_point(group, x)
    ref = np.min([distance_and_normal(o, P)[0] for o in obstacles], axis=0) - margin - tool
    np.testing.assert_allclose(mf.clearance(x), ref, rtol=0, atol=1e-12)


@pytest.mark.parametrize("group", ["SE3", "S2"])
def test_no_random_start_enters_an_obstacle_and_most_reach(fields, group):
    field = fields[group]
    scene = liesvf.Scene.from_yaml(scene_yaml(obstacles_near(field), 0.02))
    mf = liesvf.ModulatedField(field, scene, tool_radius=0.01, influence=INFLUENCE)
    assert mf.target_clearance > INFLUENCE
    res = avoidance_audit(mf, starts=1000, seconds=20.0, dt=0.01, tol=1e-3, seed=1, threads=2)
    print(res.summary())
    assert res.left_out > 0 and res.starts + res.left_out == 1000
    assert res.collisions == 0 and res.min_clearance >= 0, res.summary()
    assert res.reached >= 0.97 * res.starts, res.summary()
    assert res.reached + res.saddles <= res.starts and res.median_slowdown >= 1.0 - 1e-9
    assert res.reached_free == res.starts           # the field alone reaches from every start
    # without the modulation some of the same paths do go through the obstacles (the test is not vacuous)
    assert res.sampled == res.starts and res.crossed_free > 10, res.summary()


def test_check_with_a_scene(fields, tmp_path, capsys):
    from liesvf.cli import main

    field = fields["SE3"]
    path = tmp_path / "scene.yaml"
    path.write_text(scene_yaml(obstacles_near(field), 0.02))
    model = tmp_path / "f.safetensors"
    make_spline("SE3", 500)[0].export(model)
    assert main(["check", str(model), "--starts", "200", "--seconds", "10", "--scene", str(path),
                 "--tool-radius", "0.01"]) == 0
    out = capsys.readouterr().out
    assert "0 entered an obstacle's margin" in out and "3 obstacles, margin 0.02 m" in out
    assert main(["check", str(model), "--scene", str(tmp_path / "missing.yaml")]) == 2
    assert "missing.yaml" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:                         # argparse's usage error
        main(["check", str(model), "--scene", str(path), "--tool-radius", "-1"])
    assert e.value.code == 2


def test_bad_arguments_are_value_errors(fields):
    scene = liesvf.Scene.from_yaml(scene_yaml(obstacles_near(fields["SE3"]), 0.02))
    with pytest.raises(ValueError, match="no position"):
        liesvf.ModulatedField(fields["SO3"], scene)
    with pytest.raises(ValueError, match="tool_radius"):
        liesvf.ModulatedField(fields["SE3"], scene, tool_radius=-0.1)
    with pytest.raises(ValueError, match="influence"):
        liesvf.ModulatedField(fields["SE3"], scene, influence=0.0)
    target = np.asarray(fields["SE3"].target)
    inside = liesvf.Scene.from_yaml(scene_yaml([{"type": "sphere", "center": target[:3, 3].tolist(), "radius": 0.05}],
                                               0.0))
    with pytest.raises(liesvf.ModelError, match=r"obstacle 0 \(sphere\)"):
        liesvf.ModulatedField(fields["SE3"], inside)
    mf = liesvf.ModulatedField(fields["SE3"], scene)
    with pytest.raises(ValueError, match="pose"):
        mf(np.eye(3))
    bad = np.eye(4)
    bad[0, 3] = np.nan
    with pytest.raises(ValueError):
        mf.clearance(bad)
    moved = target.copy()
    moved[:3, 3] = np.asarray(scene.obstacles()[0]["center"])
    with pytest.raises(liesvf.ModelError, match="the target"):
        mf(target, target=moved)
    with pytest.raises(liesvf.ModelError, match="the target"):
        mf.rollout(target[None], 0.01, 10, target=moved)
