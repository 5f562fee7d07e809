"""The Python package's layers (lie <- field <- control, as the C++ side): every old import path still gives the
same object as the new one, the packages re-export what the old modules did, and the lower layers do not import the
higher ones."""
import ast
import importlib
import os
import subprocess
import sys
from pathlib import Path

import pytest

import liesvf

PACKAGE = Path(liesvf.__file__).resolve().parent

# (old module, name, new module): the old path must give the very object of the new one
MOVED = [
    *[("liesvf.models", n, "liesvf.field.model") for n in ("StableVectorField", "FLOWS", "ArrayLike", "_as_target")],
    ("liesvf.models", "SpectralLinear", "liesvf.field.euler_flow"),
    *[("liesvf.models", n, "liesvf.field.file_format")
      for n in ("FORMAT_NAME", "FORMAT_VERSION", "FORMAT_VERSION_SPLINE", "FORMAT_VERSION_SPEED", "atomic_write")],
    ("liesvf.models", "SpeedFactor", "liesvf.field.speed_factor"),
    ("liesvf.models", "SplineCouplingFlow", "liesvf.field.spline_flow"),
    *[("liesvf.spline", n, "liesvf.field.spline_flow")
      for n in ("SplineCouplingFlow", "spline_certificate", "BETA_FACTOR_SLOPE", "_sigma_max_2x2")],
    *[("liesvf.speed_factor", n, "liesvf.field.speed_factor") for n in ("SpeedFactor", "check_speed_range")],
    *[("liesvf.lie.torch", n, "liesvf.field.chart")
      for n in ("chart_log", "chart_exp", "chart_differential", "_group", "_POSE", "_DIM", "_like")],
    ("liesvf.field", "VectorField", "liesvf.field.evaluator"),
    *[("liesvf.field", n, "liesvf.field.task_space")
      for n in ("TaskSpaceField", "SE3FieldAdapter", "SE2FieldAdapter", "make_task_field")],
    *[("liesvf.field", n, "liesvf.field.motion") for n in ("move", "rollout")],
    ("liesvf.control", "simulate", "liesvf.control.kinematic"),
    *[("liesvf.mujoco_sim", n, "liesvf.control.mujoco")
      for n in ("MujocoArm", "PhysicsParams", "mujoco_urdf", "simulate_mujoco", "_require", "_origin",
                "_rpy_aligning_z", "_efforts")],
    *[("liesvf.robots", n, "liesvf.control.robots") for n in ("NAMES", "PANDA_URDF", "model")],
    *[("liesvf", n, "liesvf.field.evaluator") for n in ("VectorField",)],
    *[("liesvf", n, "liesvf.field.task_space")
      for n in ("TaskSpaceField", "SE3FieldAdapter", "SE2FieldAdapter", "make_task_field", "LogLinearField")],
    *[("liesvf", n, "liesvf.control.robot") for n in ("Robot", "JointLimits")],
    *[("liesvf", n, "liesvf.control.controller") for n in ("VelocityController", "ControllerParams", "Fault")],
]


@pytest.mark.parametrize("old, name, new", MOVED, ids=[f"{o}.{n}" for o, n, _ in MOVED])
def test_old_path_gives_the_same_object(old, name, new):
    assert getattr(importlib.import_module(old), name) is getattr(importlib.import_module(new), name)


def test_from_imports_of_the_old_paths():
    from liesvf.control import simulate
    from liesvf.field import VectorField, move, rollout
    from liesvf.lie.torch import chart_differential, chart_exp, chart_log  # lazy re-export (PEP 562)

    from liesvf.control.kinematic import simulate as simulate_new
    from liesvf.field.chart import chart_differential as cd, chart_exp as ce, chart_log as cl
    from liesvf.field.motion import move as move_new, rollout as rollout_new

    assert (simulate, VectorField, move, rollout) == (simulate_new, liesvf._core.VectorField, move_new, rollout_new)
    assert (chart_log, chart_exp, chart_differential) == (cl, ce, cd)


def test_packages_export_what_the_modules_did():
    import liesvf.control
    import liesvf.field

    assert liesvf.field.__all__ == ["VectorField", "TaskSpaceField", "SE3FieldAdapter", "SE2FieldAdapter",
                                    "make_task_field", "move", "rollout"]
    assert liesvf.control.__all__ == ["simulate"]
    assert callable(liesvf.field.rollout) and callable(liesvf.control.simulate)
    from liesvf.lie import torch as lt

    assert {"chart_log", "chart_exp", "chart_differential"} <= set(lt.__all__) and "chart_log" in dir(lt)
    with pytest.raises(AttributeError):
        lt.no_such_name


def test_classes_live_at_importable_module_paths():
    """What torch.save / pickle would record: ``cls.__module__`` is importable and gives the class back."""
    from liesvf.baselines import CouplingFlowField
    from liesvf.field.model import StableVectorField
    from liesvf.field.spline_flow import SplineCouplingFlow

    for cls in (StableVectorField, SplineCouplingFlow, CouplingFlowField):
        assert getattr(importlib.import_module(cls.__module__), cls.__qualname__) is cls


_LAYER_CHECK = r"""
import sys, types
pkg = types.ModuleType("liesvf")   # the bare package: liesvf/__init__.py imports every layer, so skip it
pkg.__path__ = [PACKAGE]
sys.modules["liesvf"] = pkg
import importlib
for name in MODULES:
    importlib.import_module(name)
loaded = sorted(m for m in sys.modules if m.startswith("liesvf."))
bad = [m for m in loaded if any(m == f or m.startswith(f + ".") for f in FORBIDDEN)]
assert not bad, f"importing {MODULES} loaded {bad}"
print("ok", loaded)
"""


def _layer_check(modules, forbidden):
    code = f"PACKAGE = {str(PACKAGE)!r}\nMODULES = {modules!r}\nFORBIDDEN = {forbidden!r}\n" + _LAYER_CHECK
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(PACKAGE.parent), os.environ.get("PYTHONPATH", "")]))
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr


def _submodules(layer):
    return [f"liesvf.{layer}"] + sorted(f"liesvf.{layer}.{p.stem}" for p in (PACKAGE / layer).glob("*.py")
                                        if p.stem != "__init__")


def test_lie_does_not_import_field_or_control():
    _layer_check(["liesvf.lie", "liesvf.lie.torch"], ["liesvf.field", "liesvf.control"])


def test_field_does_not_import_control():
    _layer_check(_submodules("field"), ["liesvf.control"])


def test_import_liesvf_stays_light():
    """``import liesvf`` (every layer's C++ part) loads no torch module: field/__init__ imports no torch code."""
    code = "import sys, liesvf; bad = [m for m in sys.modules if m == 'torch' or m.startswith('liesvf.field.model')]; " \
           "assert not bad, bad"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(PACKAGE.parent), os.environ.get("PYTHONPATH", "")]))
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr


def _module_level_imports(path):
    """Modules imported by ``path`` outside functions (what runs when it is imported), as absolute names."""
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    package = parts if path.stem == "__init__" else parts[:-1]
    out = []

    def visit(nodes):
        for node in nodes:
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
                continue
            if isinstance(node, ast.Import):
                out.extend(a.name for a in node.names)
            elif isinstance(node, ast.ImportFrom):
                base = package[:len(package) - node.level + 1] if node.level else []
                mod = ".".join(base + ([node.module] if node.module else []))
                out.extend([mod] + [f"{mod}.{a.name}" for a in node.names])
            else:
                visit(ast.iter_child_nodes(node))

    visit(ast.parse(path.read_text()).body)
    return out


@pytest.mark.parametrize("layer, forbidden", [("lie", ("liesvf.field", "liesvf.control")),
                                              ("field", ("liesvf.control",))])
def test_no_upward_imports_in_the_sources(layer, forbidden):
    for path in sorted((PACKAGE / layer).glob("*.py")):
        bad = [m for m in _module_level_imports(path) if any(m == f or m.startswith(f + ".") for f in forbidden)]
        assert not bad, f"{path.name} imports {bad} at module level"


def test_group_table_comes_from_cpp_and_agrees_with_the_lie_maps():
    """liesvf.groups is read from the C++ table (not retyped); its sizes match what the group maps produce."""
    import numpy as np

    import liesvf
    from liesvf import groups
    from liesvf.lie import S2, SE2, SE3, SO2, SO3

    facts = liesvf._core.group_facts()
    assert tuple(facts) == groups.GROUPS == ("SO2", "SO3", "SE2", "SE3", "S2")
    maps = {"SO2": SO2, "SO3": SO3, "SE2": SE2, "SE3": SE3, "S2": S2}
    rng = np.random.default_rng(0)
    for g, lie in maps.items():
        assert groups.TANGENT_DIM[g] == facts[g]["tangent_dim"]
        assert groups.POSE_SHAPE[g] == tuple(facts[g]["pose_shape"])
        if g == "SO2":
            x = lie.exp(0.3)
            tangent = np.atleast_1d(lie.log(x))
        elif g == "S2":
            x = lie.exp(rng.normal(size=2) * 0.3)
            tangent = lie.log(x)
        else:
            x = lie.exp(rng.normal(size=groups.TANGENT_DIM[g]) * 0.3)
            tangent = lie.log(x)
        assert np.shape(x) == groups.POSE_SHAPE[g]
        assert tangent.shape == (groups.TANGENT_DIM[g],)
        # positions: the translation column of a homogeneous pose
        rows = groups.POSE_SHAPE[g][0]
        assert groups.POSITION_DIM[g] == (rows - 1 if g in ("SE2", "SE3") else 0)
        # the public velocity: a twist of the group, or an ambient tangent vector of S2
        assert groups.VELOCITY_DIM[g] == (3 if g == "S2" else groups.TANGENT_DIM[g])


def test_lie_struct_facts_from_cpp_feed_the_numpy_classes_and_the_field_table():
    """_core.lie.GROUPS is written by the C++ group structs; numpy's classes take names and shapes from it, and
    the field's table (liesvf.groups) agrees with it."""
    import numpy as np

    from liesvf import _core, groups, lie

    table = _core.lie.GROUPS
    assert tuple(table) == ("SO2", "SO3", "SE2", "SE3")
    for name, f in table.items():
        cls = getattr(lie, name)
        assert f["dof"] == groups.TANGENT_DIM[name] and (f["pose_rows"],) * 2 == groups.POSE_SHAPE[name]
        assert f["pos_dof"] == groups.POSITION_DIM[name] and f["dof"] == f["pos_dof"] + f["rot_dof"]
        assert f["rigid"] == (f["pos_dof"] > 0) and f["rot_begin"] == f["pos_dof"]
        # the pose shape the docstring names is the one exp returns
        x = cls.exp(np.full(f["dof"], 0.2) if f["dof"] > 1 else 0.2)
        assert f"(*, {x.shape[-2]}, {x.shape[-1]})" in cls.exp.__doc__
        assert f"{f['pose_name']} (*, {x.shape[-2]}, {x.shape[-1]})" in cls.__doc__
        # the rotation part sits where the facts say: the angle of a pure rotation is read there
        xi = np.zeros(f["dof"])
        xi[f["rot_begin"]] = 0.7
        log = np.atleast_1d(cls.log(cls.exp(xi if f["dof"] > 1 else 0.7)))
        np.testing.assert_allclose(np.linalg.norm(log[f["rot_begin"]:f["rot_begin"] + f["rot_dof"]]), 0.7)


def test_torch_groups_have_the_numpy_and_cpp_names():
    """One vocabulary: lt.SO3.left_jacobian is lt.so3_left_jacobian, and every torch map also exists, under the
    same name, in numpy (liesvf.lie.SO3) and in the C++ core (_core.lie.so3_left_jacobian)."""
    import liesvf.lie as nl
    import liesvf.lie.torch as lt
    from liesvf import _core

    for name in ("SO2", "SO3", "SE2", "SE3"):
        tg = getattr(lt, name)
        for m in lt._GROUP_MAPS:
            assert getattr(tg, m) is getattr(lt, f"{name.lower()}_{m}")
            assert callable(getattr(getattr(nl, name), m))
            assert callable(getattr(_core.lie, f"{name.lower()}_{m}"))
    for m in ("exp", "log", "tangent_basis", "base_rotation", "exp_derivative"):
        assert callable(getattr(lt.S2, m)) and callable(getattr(nl.S2, m))


def test_s2_argument_order_is_the_same_in_numpy_and_torch():
    """S2.exp(v, base) / S2.log(x, base): tangent or point first, base last, with and without a base, in both."""
    import numpy as np
    import torch

    import liesvf.lie as nl
    import liesvf.lie.torch as lt

    rng = np.random.default_rng(1)
    base = rng.normal(size=(5, 3))
    base /= np.linalg.norm(base, axis=-1, keepdims=True)
    v = rng.normal(size=(5, 2))
    x_np = nl.S2.exp(v, base)
    x_t = lt.S2.exp(torch.from_numpy(v), torch.from_numpy(base))
    np.testing.assert_allclose(x_t.numpy(), x_np, atol=1e-14)
    np.testing.assert_allclose(lt.S2.log(x_t, torch.from_numpy(base)).numpy(), nl.S2.log(x_np, base), atol=1e-12)
    np.testing.assert_allclose(lt.S2.exp(torch.from_numpy(v)).numpy(), nl.S2.exp(v), atol=1e-14)
    np.testing.assert_allclose(lt.S2.log(lt.S2.exp(torch.from_numpy(v))).numpy(), nl.S2.log(nl.S2.exp(v)), atol=1e-12)


def test_torch_argument_names_are_numpys_and_the_old_ones_still_work():
    """lt.so3_exp(xi), lt.se3_log(X), ... : every torch group map takes numpy's argument name (liesvf.lie); the
    names of before (w, r, h, m) still work, with a DeprecationWarning, and give the same result."""
    import inspect

    import torch

    import liesvf.lie as nl
    import liesvf.lie.torch as lt

    for name in ("SO2", "SO3", "SE2", "SE3"):
        for m in lt._GROUP_MAPS:
            torch_names = list(inspect.signature(getattr(lt, f"{name.lower()}_{m}")).parameters)
            assert torch_names == list(inspect.signature(getattr(getattr(nl, name), m)).parameters), (name, m)
    w = torch.randn(4, 3, dtype=torch.float64)
    with pytest.warns(DeprecationWarning, match="so3_exp"):
        old = lt.so3_exp(w=w)
    torch.testing.assert_close(old, lt.so3_exp(xi=w), rtol=0, atol=0)
    with pytest.warns(DeprecationWarning, match="se3_log"):
        lt.se3_log(h=lt.se3_exp(torch.randn(6, dtype=torch.float64)))
