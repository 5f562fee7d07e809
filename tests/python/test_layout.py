"""The Python package's layout: one import path per name (the old, forwarding paths are gone), no deprecated names,
and layers that never import upward (core <- lie <- scene <- field <- control <- tools, as docs/architecture.md states) or
in a circle, for every module and every import in it (at module level or inside a function)."""
import ast
import importlib
import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

import liesvf

PACKAGE = Path(liesvf.__file__).resolve().parent
#: the source tree these tests came from (the package under test may be the installed copy)
REPO = Path(__file__).resolve().parents[2] if (Path(__file__).resolve().parents[2] / "cpp").is_dir() else None

#: Modules that forwarded to a layer's module, removed: nothing may import them, and they must not come back.
GONE_MODULES = ["liesvf.models", "liesvf.spline", "liesvf.speed_factor", "liesvf.mujoco_sim", "liesvf.robots",
                "liesvf.pouring", "liesvf.audit", "liesvf.reproduction"]
#: Forwarding headers of the C++ side, removed (each class has its layer header: liesvf/field/..., liesvf/control/...).
GONE_HEADERS = ["vector_field.hpp", "controller.hpp", "robot.hpp", "sim.hpp", "rate_loop.hpp", "realtime_buffer.hpp",
                "safetensors.hpp", "task_field.hpp", "analytic_field.hpp"]
#: The layers, lowest first: a module may import its own layer and the ones before it only.
LAYERS = {"core": 0, "lie": 1, "scene": 2, "field": 3, "control": 4, "tools": 5}
CORE = ("liesvf._core", "liesvf.groups", "liesvf.extras")


def layer_of(module: str) -> str:
    """The layer of a module of the package (``liesvf`` itself, which gathers the public names, is a tool)."""
    if module in CORE:
        return "core"
    parts = module.split(".")
    if len(parts) > 1 and parts[1] in ("lie", "scene", "field", "control"):
        return parts[1]
    return "tools"


def _all_modules():
    """(module name, path) of every Python module of the package, sub-packages included."""
    out = []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE.parent).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out.append((".".join(parts), path))
    return out


def _is_module(name: str) -> bool:
    return name in _MODULE_NAMES or name == "liesvf._core"


def _imports(module: str, path: Path):
    """Every package module that ``path`` imports, anywhere in it (module level, functions, branches)."""
    package = module.split(".") if path.stem == "__init__" else module.split(".")[:-1]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = package[:len(package) - node.level + 1] if node.level else []
            mod = ".".join(base + ([node.module] if node.module else []))
            # ``from pkg import name``: the submodule pkg.name where there is one, else pkg itself
            names = [f"{mod}.{a.name}" if _is_module(f"{mod}.{a.name}") else mod for a in node.names]
        else:
            continue
        for name in names:
            if name == "liesvf" or name.startswith("liesvf."):
                # the deepest package module the name refers to
                while name and not _is_module(name) and name != "liesvf":
                    name = name.rpartition(".")[0]
                out.add(name)
    out.discard(module)
    return out


_MODULE_NAMES = {name for name, _ in _all_modules()}
GRAPH = {name: _imports(name, path) for name, path in _all_modules()}


@pytest.mark.parametrize("module", GONE_MODULES)
def test_forwarding_modules_are_gone(module):
    assert importlib.util.find_spec(module) is None, f"{module} is back"
    users = [m for m, deps in GRAPH.items() if module in deps or any(d.startswith(module + ".") for d in deps)]
    assert not users, f"{users} import {module}"


@pytest.mark.skipif(REPO is None, reason="needs the source tree (cpp/include)")
def test_forwarding_headers_are_gone_and_nothing_includes_them():
    include = REPO / "cpp" / "include" / "liesvf"
    assert not [h for h in GONE_HEADERS if (include / h).exists()]
    pattern = re.compile(r'#include\s*[<"]liesvf/(' + "|".join(re.escape(h) for h in GONE_HEADERS) + r')[>"]')
    sources = [p for d in ("cpp", "bindings", "tests", "benchmarks", "examples") for p in (REPO / d).rglob("*")
               if p.suffix in (".hpp", ".cpp", ".h")]
    assert sources
    bad = [str(p.relative_to(REPO)) for p in sources if pattern.search(p.read_text(errors="replace"))]
    assert not bad, f"{bad} include a removed forwarding header"


@pytest.mark.skipif(REPO is None, reason="needs the source tree")
def test_no_deprecated_names_are_left():
    """Nothing is released, so nothing is kept under an old name: no [[deprecated]] in C++, no DeprecationWarning
    raised by the package."""
    cpp = [p for d in ("cpp", "bindings") for p in (REPO / d).rglob("*") if p.suffix in (".hpp", ".cpp")]
    assert not [str(p) for p in cpp if "[[deprecated" in p.read_text()]
    py = [p for _, p in _all_modules() if "DeprecationWarning" in p.read_text()]
    assert not py, f"{py} still warn about deprecated names"


def test_no_module_imports_a_later_layer():
    assert len(GRAPH) > 40 and all(layer_of(m) in LAYERS for m in GRAPH)
    bad = [f"{m} ({layer_of(m)}) imports {d} ({layer_of(d)})" for m, deps in sorted(GRAPH.items()) for d in sorted(deps)
           if LAYERS[layer_of(d)] > LAYERS[layer_of(m)]]
    assert not bad, "\n".join(bad)


def test_import_graph_has_no_circle():
    """Tarjan's strongly connected components of the module graph: every component is one module. A package's
    ``__init__`` importing its own submodules is an edge like any other."""
    index, low, stack, on_stack, circles, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in GRAPH.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                circles.append(sorted(component))

    for v in sorted(GRAPH):
        if v not in index:
            visit(v)
    assert not circles, f"import circles: {circles}"


def test_the_graph_sees_function_level_imports():
    """The checks above would miss a circle hidden in a function if the graph skipped those imports."""
    assert "liesvf.measure" in GRAPH["liesvf.cli"]          # cmd_check imports it inside the function
    assert "liesvf.field.chart" in GRAPH["liesvf.measure"]  # straight_line_prior imports it inside the function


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


def _layer_modules(layer):
    return sorted(m for m in GRAPH if layer_of(m) == layer and m != "liesvf._core")


@pytest.mark.parametrize("layer, forbidden", [("lie", ["liesvf.scene", "liesvf.field", "liesvf.control"]),
                                              ("scene", ["liesvf.field", "liesvf.control"]),
                                              ("field", ["liesvf.control"])])
def test_importing_a_layer_loads_no_later_layer(layer, forbidden):
    """At run time too: importing every module of the layer (the bare package, so liesvf/__init__ does not pull
    the rest in) loads no module of a later layer."""
    _layer_check(_layer_modules(layer), forbidden + [m for m in GRAPH if layer_of(m) == "tools" and m != "liesvf"])


def test_import_liesvf_stays_light():
    """``import liesvf`` (every layer's C++ part) loads no torch module: field/__init__ imports no torch code."""
    code = "import sys, liesvf; bad = [m for m in sys.modules if m == 'torch' or m.startswith('liesvf.field.model')]; " \
           "assert not bad, bad"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(PACKAGE.parent), os.environ.get("PYTHONPATH", "")]))
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr


def test_packages_export_what_their_docstrings_name():
    import liesvf.control
    import liesvf.field
    import liesvf.scene

    assert liesvf.scene.__all__ == ["Scene"]
    assert liesvf.field.__all__ == ["VectorField", "ModulatedField", "TaskSpaceField", "SE3FieldAdapter",
                                    "SE2FieldAdapter", "make_task_field", "move", "rollout"]
    assert liesvf.control.__all__ == ["simulate"]
    for pkg in (liesvf.scene, liesvf.field, liesvf.control):
        for name in pkg.__all__:
            assert name in pkg.__doc__, f"{pkg.__name__}.{name} is not named in its docstring"


def test_classes_live_at_importable_module_paths():
    """What torch.save / pickle would record: ``cls.__module__`` is importable and gives the class back."""
    from liesvf.baselines import CouplingFlowField
    from liesvf.field.model import StableVectorField
    from liesvf.field.spline_flow import SplineCouplingFlow

    for cls in (StableVectorField, SplineCouplingFlow, CouplingFlowField):
        assert getattr(importlib.import_module(cls.__module__), cls.__qualname__) is cls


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


def test_torch_argument_names_are_numpys():
    """lt.so3_exp(xi), lt.se3_log(X), ... : every torch group map takes numpy's argument names (liesvf.lie), and
    only those."""
    import inspect

    import torch

    import liesvf.lie as nl
    import liesvf.lie.torch as lt

    for name in ("SO2", "SO3", "SE2", "SE3"):
        for m in lt._GROUP_MAPS:
            torch_names = list(inspect.signature(getattr(lt, f"{name.lower()}_{m}")).parameters)
            assert torch_names == list(inspect.signature(getattr(getattr(nl, name), m)).parameters), (name, m)
    with pytest.raises(TypeError):
        lt.so3_exp(w=torch.randn(4, 3, dtype=torch.float64))


@pytest.mark.skipif(REPO is None, reason="needs the source tree")
def test_long_source_files_state_why():
    """One job per file: a source file over 500 lines says why in its first lines ("Over 500 lines: ...")."""
    sources = [p for d in ("python", "cpp", "bindings", "tests", "benchmarks", "examples", "scripts")
               for p in (REPO / d).rglob("*") if p.suffix in (".py", ".cpp", ".hpp", ".sh") and "build" not in p.parts]
    assert len(sources) > 100
    long = [p for p in sources if len(p.read_text(errors="replace").splitlines()) > 500]
    silent = [str(p.relative_to(REPO)) for p in long
              if "Over 500 lines:" not in "\n".join(p.read_text(errors="replace").splitlines()[:3])]
    assert not silent, f"over 500 lines without a stated reason: {silent}"
