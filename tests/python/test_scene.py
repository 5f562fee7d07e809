"""liesvf.Scene (the bindings of cpp/include/liesvf/scene): distances of random points against coal (an independent
distance library; a tiny sphere is the query point), gradients against central differences, the batch calls, the
obstacle listing, YAML and URDF loading, and the errors (ValueError / OSError subclasses naming the entry)."""
import os

import numpy as np
import pytest

import liesvf
from liesvf import DomainError, FormatError, IoError, ModelError, Scene, ShapeError

EXAMPLE = """obstacles:
  - {type: sphere, center: [0.5, 0.0, 1.1], radius: 0.08}
  - {type: box, center: [0.6, -0.2, 0.9], half_extents: [0.1, 0.1, 0.05], rpy: [0, 0, 0.3]}
  - {type: capsule, a: [0.4, 0.3, 0.8], b: [0.4, 0.3, 1.2], radius: 0.03}
  - {type: cylinder, a: [0.0, 0.5, 0.8], b: [0.0, 0.5, 1.0], radius: 0.05}
  - {type: plane, point: [0, 0, 0.75], normal: [0, 0, 1]}
margin: 0.02
"""


def rpy_matrix(rpy):
    """URDF's R = Rz(yaw) Ry(pitch) Rx(roll), written out here (not taken from the scene)."""
    r, p, y = rpy
    rx = np.array([[1, 0, 0], [0, np.cos(r), -np.sin(r)], [0, np.sin(r), np.cos(r)]])
    ry = np.array([[np.cos(p), 0, np.sin(p)], [0, 1, 0], [-np.sin(p), 0, np.cos(p)]])
    rz = np.array([[np.cos(y), -np.sin(y), 0], [np.sin(y), np.cos(y), 0], [0, 0, 1]])
    return rz @ ry @ rx


def z_to(u):
    """A rotation taking e_z to the unit vector u (Rodrigues about e_z x u)."""
    axis = np.cross([0.0, 0.0, 1.0], u)
    s, c = np.linalg.norm(axis), u[2]
    if s < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    k = axis / s
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + s * K + (1 - c) * K @ K


def fmt(v):
    return "[" + ", ".join(repr(float(x)) for x in v) + "]"


def random_entry(rng, kind):
    """One obstacle: its YAML line and its parameters."""
    c = rng.uniform(-1, 1, 3)
    if kind == "sphere":
        r = rng.uniform(0.05, 0.5)
        return f"{{type: sphere, center: {fmt(c)}, radius: {r!r}}}", dict(center=c, radius=r)
    if kind == "box":
        h, rpy = rng.uniform(0.05, 0.5, 3), rng.uniform(-np.pi, np.pi, 3)
        return (f"{{type: box, center: {fmt(c)}, half_extents: {fmt(h)}, rpy: {fmt(rpy)}}}",
                dict(center=c, half_extents=h, rpy=rpy))
    if kind in ("capsule", "cylinder"):
        u = rng.normal(size=3)
        b = c + rng.uniform(0.1, 1.0) * u / np.linalg.norm(u)
        r = rng.uniform(0.05, 0.4)
        return f"{{type: {kind}, a: {fmt(c)}, b: {fmt(b)}, radius: {r!r}}}", dict(a=c, b=b, radius=r)
    n = rng.normal(size=3)
    return f"{{type: plane, point: {fmt(c)}, normal: {fmt(n)}}}", dict(point=c, normal=n)


def coal_object(coal, kind, p):
    """The obstacle as a coal geometry and its placement (coal's boxes take full sizes, its capsules and cylinders a
    radius and a full length along their local z axis, its half-spaces {x : n . x <= d})."""
    if kind == "sphere":
        return coal.Sphere(p["radius"]), coal.Transform3s(np.eye(3), p["center"])
    if kind == "box":
        return coal.Box(*(2 * p["half_extents"])), coal.Transform3s(rpy_matrix(p["rpy"]), p["center"])
    if kind in ("capsule", "cylinder"):
        axis = p["b"] - p["a"]
        length = np.linalg.norm(axis)
        geom = (coal.Capsule if kind == "capsule" else coal.Cylinder)(p["radius"], length)
        return geom, coal.Transform3s(z_to(axis / length), 0.5 * (p["a"] + p["b"]))
    n = p["normal"] / np.linalg.norm(p["normal"])
    return coal.Halfspace(n, float(n @ p["point"])), coal.Transform3s(np.eye(3), np.zeros(3))


def coal_distance(coal, geom, placement, x):
    point = coal.Sphere(1e-9)
    request, result = coal.DistanceRequest(), coal.DistanceResult()
    request.gjk_tolerance = 1e-12
    return coal.distance(geom, placement, point, coal.Transform3s(np.eye(3), x), request, result) + 1e-9


KINDS = ["sphere", "box", "capsule", "cylinder", "plane"]


@pytest.mark.parametrize("kind", KINDS)
def test_distances_match_coal_outside_the_obstacles(kind, rng):
    coal = pytest.importorskip("coal")
    compared = 0
    for _ in range(10):
        line, p = random_entry(rng, kind)
        scene = Scene.from_yaml(f"obstacles:\n  - {line}\n")
        geom, placement = coal_object(coal, kind, p)
        X = rng.uniform(-2.5, 2.5, (60, 3))
        d = scene.distances(X)
        for x, dx in zip(X, d):
            if dx <= 1e-3:   # outside only: coal's penetration depths are another quantity
                continue
            assert dx == pytest.approx(coal_distance(coal, geom, placement, x), abs=1e-6), (line, x)
            compared += 1
    assert compared > 200


def test_scene_distance_is_the_minimum_and_matches_coal(rng):
    coal = pytest.importorskip("coal")
    entries = [random_entry(rng, k) for k in KINDS[:4] * 2]
    scene = Scene.from_yaml("obstacles:\n" + "".join(f"  - {line}\n" for line, _ in entries) + "margin: 0.05\n")
    objects = [coal_object(coal, k, p) for k, (_, p) in zip(KINDS[:4] * 2, entries)]
    assert len(scene) == 8 and scene.margin == 0.05
    compared = 0
    for x in rng.uniform(-2.5, 2.5, (300, 3)):
        d = scene.distance(x)
        if d <= 1e-3:
            continue
        assert d == pytest.approx(min(coal_distance(coal, g, T, x) for g, T in objects), abs=1e-6)
        compared += 1
    assert compared > 100


def test_gradients_are_unit_and_the_derivative_of_the_distance(rng):
    scene = Scene.from_yaml(EXAMPLE)
    h = 1e-6
    checked = 0
    for x in rng.uniform([-0.3, -0.5, 0.6], [1.0, 0.9, 1.4], (300, 3)):
        d, g = scene.distance_and_gradient(x)
        assert g.shape == (3,) and np.linalg.norm(g) == pytest.approx(1.0, abs=1e-12)
        # away from the surfaces and from the set where two obstacles are equally near (where the minimum kinks)
        fd = np.array([(scene.distance(x + h * e) - scene.distance(x - h * e)) / (2 * h) for e in np.eye(3)])
        if abs(d) > 1e-2 and np.linalg.norm(fd) == pytest.approx(1.0, abs=1e-4):
            assert np.allclose(fd, g, atol=1e-6), (x, fd, g)
            checked += 1
    assert checked > 200


def test_batches_match_single_points(rng):
    scene = Scene.from_yaml(EXAMPLE)
    P = rng.uniform(-1, 2, (2, 7, 3))
    d = scene.distances(P)
    d2, G = scene.distances_and_gradients(P)
    assert d.shape == (2, 7) and d2.shape == (2, 7) and G.shape == (2, 7, 3)
    for i in np.ndindex(2, 7):
        di, gi = scene.distance_and_gradient(P[i])
        assert d[i] == d2[i] == di == scene.distance(P[i])
        assert np.array_equal(G[i], gi)
    assert scene.distances(np.zeros((0, 3))).shape == (0,)
    assert scene.distances([[0.5, 0.0, 1.1]]).shape == (1,)   # lists are converted


def test_shapes_and_nan_are_refused():
    scene = Scene.from_yaml(EXAMPLE)
    for bad in (np.zeros(2), np.zeros((1, 3)), np.zeros(4), 1.0):
        with pytest.raises(ShapeError):
            scene.distance(bad)
        with pytest.raises(ShapeError):
            scene.distance_and_gradient(bad)
    for bad in (np.zeros((4, 2)), np.zeros(()), np.zeros((3, 0))):
        with pytest.raises(ShapeError):
            scene.distances(bad)
        with pytest.raises(ShapeError):
            scene.distances_and_gradients(bad)
    assert issubclass(ShapeError, ValueError) and issubclass(DomainError, ValueError)
    with pytest.raises(DomainError, match="not finite"):
        scene.distance([np.nan, 0.0, 0.0])
    P = np.zeros((5, 3))
    P[3, 1] = np.inf
    with pytest.raises(DomainError, match="point 3 of the batch"):
        scene.distances(P)
    with pytest.raises(DomainError, match="point 3 of the batch"):
        scene.distances_and_gradients(P)


def test_the_example_lists_its_obstacles():
    scene = Scene.from_yaml(EXAMPLE)
    assert len(scene) == 5 and scene.margin == 0.02
    assert repr(scene) == "Scene(obstacles=5, margin=0.02)"
    obs = scene.obstacles()
    assert [o["type"] for o in obs] == KINDS
    assert np.array_equal(obs[0]["center"], [0.5, 0.0, 1.1]) and obs[0]["radius"] == 0.08
    assert np.array_equal(obs[1]["half_extents"], [0.1, 0.1, 0.05])
    assert np.allclose(obs[1]["rotation"], rpy_matrix([0, 0, 0.3]), atol=1e-15)
    assert np.array_equal(obs[2]["a"], [0.4, 0.3, 0.8]) and np.array_equal(obs[2]["b"], [0.4, 0.3, 1.2])
    assert obs[3]["radius"] == 0.05
    assert np.array_equal(obs[4]["normal"], [0, 0, 1]) and np.array_equal(obs[4]["point"], [0, 0, 0.75])
    # the plane's obstacle is below it; the nearest to a point above the sphere is the sphere
    assert scene.distance([2.0, 2.0, 0.7]) == pytest.approx(-0.05, abs=1e-15)
    d, g = scene.distance_and_gradient([0.5, 0.0, 1.3])
    assert d == pytest.approx(0.12, abs=1e-15) and np.allclose(g, [0, 0, 1], atol=1e-15)
    assert Scene.from_yaml("obstacles: []\n").distance([0, 0, 0]) == np.inf


def test_load_reads_a_file_and_refuses_unreadable_paths(tmp_path):
    path = tmp_path / "scene.yaml"
    path.write_text(EXAMPLE)
    assert len(Scene.load(path)) == 5 and len(Scene.load(str(path))) == 5
    for bad in (tmp_path / "missing.yaml", tmp_path, "/dev/null", ""):
        with pytest.raises(IoError):
            Scene.load(bad)
    assert issubclass(IoError, OSError)


BAD = [
    (EXAMPLE.replace("type: capsule", "type: cone"), FormatError, "obstacles[2]: unknown type 'cone'"),
    (EXAMPLE.replace(", radius: 0.08", ""), FormatError, "obstacles[0] (sphere): missing key 'radius'"),
    (EXAMPLE.replace("radius: 0.08", "radius: 0.08, color: red"), FormatError, "obstacles[0] (sphere): unknown key"),
    (EXAMPLE.replace("[0.5, 0.0, 1.1]", "[0.5, 0.0]"), FormatError, "center must be a list of 3 numbers"),
    (EXAMPLE.replace("radius: 0.03", "radius: -0.03"), ModelError, "obstacles[2] (capsule): radius must be > 0"),
    (EXAMPLE.replace("[0.1, 0.1, 0.05]", "[0.1, 0.0, 0.05]"), ModelError, "obstacles[1] (box): half_extents must be > 0"),
    (EXAMPLE.replace("normal: [0, 0, 1]", "normal: [0, 0, 0]"), ModelError, "obstacles[4] (plane): normal must be non-zero"),
    (EXAMPLE.replace("[0.0, 0.5, 1.0]", "[0.0, 0.5, 0.8]"), ModelError, "obstacles[3] (cylinder): a and b must be distinct"),
    (EXAMPLE.replace("radius: 0.08", "radius: .nan"), DomainError, "obstacles[0] (sphere): radius is not finite"),
    (EXAMPLE.replace("rpy: [0, 0, 0.3]", "rpy: [0, .inf, 0.3]"), DomainError, "obstacles[1] (box): rpy[1] is not finite"),
    (EXAMPLE.replace("margin: 0.02", "margin: -0.02"), ModelError, "margin must be >= 0"),
    ("obstacles: [{type: sphere", FormatError, "malformed YAML"),
]


@pytest.mark.parametrize("text, error, words", BAD, ids=[w for _, _, w in BAD])
def test_bad_yaml_files_are_liesvf_errors_naming_the_entry_and_leave_nothing(tmp_path, text, error, words):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    scene = Scene.from_yaml(EXAMPLE)
    with pytest.raises(error) as info:
        scene = Scene.load(path)
    assert issubclass(error, ValueError) and type(info.value) is error   # the liesvf type itself
    assert words in str(info.value) and str(path) in str(info.value)
    assert len(scene) == 5                      # the name still holds the scene before: nothing partial came back
    assert sorted(os.listdir(tmp_path)) == ["bad.yaml"]
    with pytest.raises(error, match="scene YAML \\(string\\)"):
        Scene.from_yaml(text)


def test_urdf_wall_is_where_the_peg_experiment_puts_it(repo_dir):
    from liesvf.experiments.se2_peg.scene import BOXES

    scene = Scene.from_urdf(os.path.join(repo_dir, "urdf", "planar_wall_with_hole.urdf"), margin=0.01)
    assert len(scene) == 3 and scene.margin == 0.01
    boxes = []
    for o in scene.obstacles():
        assert o["type"] == "box" and np.array_equal(o["rotation"], np.eye(3))
        lo, hi = o["center"] - o["half_extents"], o["center"] + o["half_extents"]
        assert lo[2] == pytest.approx(-0.05) and hi[2] == pytest.approx(0.05)
        boxes.append([lo[0], lo[1], hi[0], hi[1]])
    assert np.allclose(sorted(boxes), sorted(BOXES.tolist()), atol=1e-12)
    assert scene.distance([1.54, 0.0, 0.0]) == pytest.approx(0.06, abs=1e-12)   # the goal tip, 6 cm from the back


def test_urdf_meshes_and_bad_text_are_refused(repo_dir):
    with pytest.raises(ModelError, match=r"link '.*', collision \d+: a mesh"):
        Scene.from_urdf(os.path.join(repo_dir, "urdf", "kuka_lwr4.urdf"))
    with pytest.raises(FormatError):
        Scene.from_urdf_string("<robot")
    with pytest.raises(IoError):
        Scene.from_urdf(os.path.join(repo_dir, "urdf", "missing.urdf"))
    with pytest.raises(ModelError, match="margin must be >= 0"):
        Scene.from_urdf(os.path.join(repo_dir, "urdf", "planar_wall_with_hole.urdf"), margin=-1.0)


def test_the_package_exports_one_scene_class():
    import liesvf.scene

    assert liesvf.Scene is liesvf.scene.Scene is liesvf._core.Scene
    assert liesvf.scene.__all__ == ["Scene"] and "Scene" in liesvf.scene.__doc__
