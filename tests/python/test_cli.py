"""The liesvf command line end to end: train -> check -> run -> demo, and one-line errors for bad input."""
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from liesvf import lie
from liesvf.cli import main
from liesvf.experiments.pouring_task import PAPER_INITIAL_CONFIGURATIONS
from liesvf.control.robots import repo_urdf


def write_so3_data(path, n=5, length=30):
    rng = np.random.default_rng(0)
    poses, lengths = [], []
    for _ in range(n):
        r = lie.SO3.exp(rng.normal(size=3))
        for _ in range(length):
            poses.append(r)
            r = lie.SO3.exp(-0.05 * lie.SO3.log(r)) @ r
        lengths.append(length)
    np.savez(path, poses=np.stack(poses), lengths=np.array(lengths), dt=0.1, group="SO3")


@pytest.mark.slow
def test_train_then_check(tmp_path, capsys):
    data = tmp_path / "so3.npz"
    write_so3_data(data)
    out = tmp_path / "so3.safetensors"
    assert main(["train", "--data", str(data), "--out", str(out), "--iterations", "60", "--hidden", "16",
                 "--steps", "4", "--no-progress"]) == 0
    assert out.exists()
    assert main(["check", str(out), "--starts", "300", "--seconds", "30", "--dt", "0.05"]) == 0
    text = capsys.readouterr().out
    assert "300/300 random starts reached the target" in text


def test_train_with_latent_rates_and_speed(tmp_path, capsys):
    """--latent-rates / --latent-speed reach the exported file (per-axis kappa, latent_speed); bad values are a
    one-line error."""
    from liesvf.field import VectorField

    data = tmp_path / "so3.npz"
    write_so3_data(data)
    out = tmp_path / "so3.safetensors"
    assert main(["train", "--data", str(data), "--out", str(out), "--iterations", "30", "--hidden", "8",
                 "--flow", "euler", "--steps", "3", "--latent-rates", "1,2,4", "--latent-speed", "0.5",
                 "--no-progress"]) == 0
    field = VectorField.load(str(out))
    np.testing.assert_allclose(field.latent_rates / field.kappa, [1, 2, 4], rtol=1e-12)
    assert 0 < field.latent_speed < math.inf
    assert main(["check", str(out), "--starts", "200", "--dt", "0.05"]) == 0
    capsys.readouterr()
    assert main(["train", "--data", str(data), "--out", str(tmp_path / "bad.safetensors"), "--iterations", "2",
                 "--latent-rates", "1,2", "--no-progress"]) == 2
    assert "latent_rates must be 3 positive finite numbers" in capsys.readouterr().err
    assert not (tmp_path / "bad.safetensors").exists()


def test_train_with_a_speed_factor(tmp_path, capsys):
    """--speed-factor reaches the file (format_version 3, speed_range) and check passes on it; a bad range is a
    one-line error and writes nothing."""
    from liesvf.field import VectorField

    data = tmp_path / "so3.npz"
    write_so3_data(data)
    out = tmp_path / "so3.safetensors"
    assert main(["train", "--data", str(data), "--out", str(out), "--iterations", "30", "--hidden", "8",
                 "--spline-layers", "4", "--speed-factor", "0.5,2", "--no-progress"]) == 0
    field = VectorField.load(str(out))
    assert field.speed_range == (0.5, 2.0) and field.metadata["format_version"] == "3"
    assert main(["check", str(out), "--starts", "200", "--dt", "0.05"]) == 0
    capsys.readouterr()
    assert main(["train", "--data", str(data), "--out", str(tmp_path / "bad.safetensors"), "--iterations", "2",
                 "--speed-factor", "2,1", "--no-progress"]) == 2
    assert "speed_factor needs 0 < s_min < s_max" in capsys.readouterr().err
    assert not (tmp_path / "bad.safetensors").exists()


def test_train_flow_options_reach_the_file(tmp_path, capsys):
    """--flow spline (the default) and its --spline-* options reach the file; check reports the certificate and
    the largest speed met at the fixed step; --flow euler still writes an Euler file."""
    from liesvf.field import VectorField

    data = tmp_path / "so3.npz"
    write_so3_data(data)
    out = tmp_path / "s.safetensors"
    assert main(["train", "--data", str(data), "--out", str(out), "--iterations", "20", "--hidden", "8",
                 "--spline-layers", "4", "--spline-bins", "6", "--spline-log-slope", "0.7", "--spline-lipschitz", "3",
                 "--no-progress"]) == 0
    field = VectorField.load(str(out))
    assert field.flow_type == "spline" and field.flow_layers == 4 and field.spline_bins == 6
    assert field.conditioning["slope_max"] == pytest.approx(math.exp(1.4), rel=1e-12)
    capsys.readouterr()
    assert main(["check", str(out), "--starts", "100", "--dt", "0.05", "--seconds", "20"]) == 0
    text = capsys.readouterr().out
    assert "dt = 0.05" in text and "largest speed" in text and "slope in [" in text
    assert main(["train", "--data", str(data), "--out", str(tmp_path / "e.safetensors"), "--iterations", "5",
                 "--flow", "euler", "--steps", "2", "--no-progress"]) == 0
    assert VectorField.load(str(tmp_path / "e.safetensors")).flow_type == "euler"
    assert main(["train", "--data", str(data), "--out", str(tmp_path / "bad.safetensors"), "--iterations", "2",
                 "--spline-bins", "1", "--no-progress"]) == 2
    assert not (tmp_path / "bad.safetensors").exists()


def test_check_samples_se3_starts_in_the_fields_own_box(repo_dir, capsys):
    """SE(n) starts are drawn in the workspace box the file stores (its chart scale), not at the target alone."""
    from liesvf.measure import field_bounds, random_poses
    from liesvf.field import VectorField

    path = os.path.join(repo_dir, "tests", "data", "fields", "exported_se3.safetensors")
    field = VectorField.load(path)
    bounds = field_bounds(field)
    assert bounds.shape == (3,) and np.all(bounds > 0)
    x = random_poses("SE3", 2000, np.asarray(field.target), bounds, seed=1)
    local = np.einsum("ji,nj->ni", np.asarray(field.target)[:3, :3], x[:, :3, 3] - np.asarray(field.target)[:3, 3])
    assert np.all(np.abs(local) <= bounds + 1e-12) and np.all(np.abs(local).max(axis=0) > 0.9 * bounds)
    assert main(["check", path, "--starts", "200", "--dt", "0.05"]) == 0
    assert "200/200 random starts reached the target" in capsys.readouterr().out


def test_check_gives_a_slow_field_time_to_arrive(tmp_path, capsys):
    """A stable but slow field (kappa = 0.3) has not arrived within 20 s from every start; the default horizon
    scales with 1 / kappa, so `liesvf check` does not count it as unstable."""
    import torch

    from liesvf.measure import default_audit_seconds
    from liesvf.field.model import StableVectorField

    torch.manual_seed(0)
    model = StableVectorField("S2", hidden=8, steps=3).double()
    with torch.no_grad():
        model.log_kappa.fill_(math.log(0.3))
    path = str(tmp_path / "slow.safetensors")
    model.export(path)
    assert main(["check", path, "--starts", "200", "--dt", "0.05", "--seconds", "20"]) == 1
    assert "failed" in capsys.readouterr().out
    assert default_audit_seconds(0.3, 1e-3) > 60
    # a latent speed limit v adds the time to cross the chart at v
    assert default_audit_seconds(1.0, 1e-3, latent_speed=0.5, extent=5.0) == pytest.approx(
        3 * math.log(5.0 / 1e-3) + 30.0)
    assert main(["check", path, "--starts", "200", "--dt", "0.05"]) == 0
    assert "200/200 random starts reached the target" in capsys.readouterr().out


@pytest.mark.parametrize("argv, words", [
    (["train", "--data", "missing.npz", "--out", "x.safetensors"], "no such data file"),
    (["check", "missing.safetensors"], "missing.safetensors"),
    (["run", "--urdf", "nope.urdf", "--base", "a", "--tip", "b", "--field", "f", "--q0", "0,0"], "nope.urdf"),
])
def test_bad_inputs_give_one_line_errors(argv, words, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("liesvf: error:") and words in err[0]


def test_bad_arguments_exit_cleanly():
    proc = subprocess.run([sys.executable, "-m", "liesvf.cli", "train", "--data", "x", "--out", "y",
                           "--iterations", "-3"], capture_output=True, text=True)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr and "--iterations" in proc.stderr


@pytest.mark.slow
def test_demo_end_to_end_quick(tmp_path, capsys):
    """The README's main job, shortened: train the pouring field briefly, export, C++ closed loop x10."""
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--iterations", "40", "--seconds", "8", "--no-progress"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["starts"] == 10
    # The field is globally stable by construction, so even a briefly trained one brings the arm home.
    assert summary["success"] == 10
    assert (out / "demo.png").stat().st_size > 10000
    text = capsys.readouterr().out
    assert "10/10 starts reached the target" in text


def test_run_on_the_kuka_arm(tmp_path, capsys):
    from liesvf.field.model import StableVectorField
    from liesvf.experiments.pouring_task import pouring_task

    task = pouring_task()
    model = StableVectorField("SE3", target=task.target, bounds=task.bounds, hidden=16, steps=4)
    field = tmp_path / "f.safetensors"
    model.export(field)
    q0 = ",".join(str(v) for v in PAPER_INITIAL_CONFIGURATIONS[0])
    assert main(["run", "--urdf", repo_urdf("kuka_lwr4.urdf"), "--base", "world", "--tip", "R_endeffector_link",
                 "--field", str(field), "--q0", q0, "--seconds", "8", "--plot", str(tmp_path / "run.png")]) == 0
    assert "reached" in capsys.readouterr().out
    assert (tmp_path / "run.png").exists()
