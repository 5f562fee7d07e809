"""Optional dependencies: the extras in pyproject.toml are the ones liesvf.extras checks, and a command whose
extra is missing stops before any work with one line naming the extra."""
import importlib.util
import re
import tomllib
from pathlib import Path

import pytest

from liesvf import cli, extras

ROOT = Path(__file__).resolve().parents[2]


def _pip_name(requirement: str) -> str:
    return re.split(r"[<>=!~\[; ]", requirement, maxsplit=1)[0].lower()


def test_extras_match_pyproject():
    declared = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    for extra, packages in extras.EXTRAS.items():
        assert extra in declared, extra
        assert sorted(_pip_name(r) for r in declared[extra]) == sorted(p for p, _ in packages), extra
    assert set(extras.EXPERIMENT_EXTRAS.values()) <= set(extras.EXTRAS)


def test_every_extra_is_installed_in_the_test_environment():
    for extra in extras.EXTRAS:
        assert extras.missing(extra) == [], extra


def _hide(monkeypatch, module):
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == module else real(name, *a))


def test_missing_package_names_the_extra(monkeypatch, tmp_path, capsys):
    _hide(monkeypatch, "shapely")
    with pytest.raises(extras.MissingDependency, match=r"needs shapely: pip install 'liesvf\[experiments\]'"):
        extras.require("experiments", "liesvf experiment s2-lasa")
    assert cli.main(["experiment", "s2-lasa", "--quick", "--out", str(tmp_path / "x")]) == 2
    assert "pip install 'liesvf[experiments]'" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()                       # stopped before any work


def test_importing_a_bag_without_rosbags_names_the_import_extra(monkeypatch, tmp_path, capsys):
    _hide(monkeypatch, "rosbags")
    bag = tmp_path / "d.bag"
    bag.write_bytes(b"#ROSBAG V2.0\n")
    rc = cli.main(["train", "--data", str(bag), "--topic", "/pose", "--out", str(tmp_path / "m.safetensors")])
    assert rc == 2 and "needs rosbags: pip install 'liesvf[import]'" in capsys.readouterr().err
