"""Pictures of fields (liesvf.plots, `liesvf plot`): every group draws from a file, with and without demos;
wrong input is a ValueError and leaves no picture behind."""
import numpy as np
import pytest

from liesvf import cli, lie
from liesvf.data import Demonstrations
from liesvf.field.model import StableVectorField
from liesvf.plots import plot_field
from liesvf.train import fit

S = 3 * np.linspace(0, 1, 40) ** 2 - 2 * np.linspace(0, 1, 40) ** 3


def trajectories(group):
    out = []
    for k in range(3):
        u = 1 - S
        if group == "S2":
            v = np.stack([1.5 * u * np.cos(0.5 + 0.3 * k), 1.5 * u * np.sin(0.5 + 0.3 * k)], 1)
            out.append(lie.S2.exp(v, np.broadcast_to([0, 0, 1.0], (len(S), 3))))
        elif group == "SO2":
            out.append(lie.SO2.exp(2.0 * u * (k - 1)))
        elif group == "SE2":
            x = np.tile(np.eye(3), (len(S), 1, 1))
            x[:, :2, :2] = lie.SO2.exp(u * (k - 1))
            x[:, 0, 2], x[:, 1, 2] = 0.5 * u, 0.2 * (k - 1) * u
            out.append(x)
        elif group == "SO3":
            out.append(lie.SO3.exp(u[:, None] * np.array([0.8, 0.3 * k, -0.5])))
        else:
            x = np.tile(np.eye(4), (len(S), 1, 1))
            x[:, :3, :3] = lie.SO3.exp(u[:, None] * np.array([0.8, 0.3 * k, -0.5]))
            x[:, :3, 3] = u[:, None] * np.array([0.3, 0.1 * k, 0.2])
            out.append(x)
    return out


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    root = tmp_path_factory.mktemp("plots")
    out = {}
    for group in ("S2", "SO2", "SE2", "SO3", "SE3"):
        trajs = trajectories(group)
        demos = Demonstrations.from_trajectories(group, trajs, dt=0.05)
        bounds = {"SE2": [1.0, 1.0], "SE3": [0.5, 0.5, 0.5]}.get(group)
        m = StableVectorField(group, target=trajs[0][-1], bounds=bounds)
        fit(m, demos, steps=20, progress=False)
        path = root / f"{group}.safetensors"
        m.export(str(path))
        out[group] = (str(path), demos)
    return out


@pytest.mark.parametrize("group", ["S2", "SO2", "SE2", "SO3", "SE3"])
def test_every_group_draws(models, tmp_path, group):
    path, demos = models[group]
    for with_demos in (True, False):
        png = tmp_path / f"{group}-{with_demos}.png"
        assert plot_field(path, demos if with_demos else None, str(png), seconds=2.0) == str(png)
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000


def test_wrong_demos_are_a_value_error_and_leave_no_file(models, tmp_path):
    png = tmp_path / "x.png"
    with pytest.raises(ValueError, match="on SO3, the field on S2"):
        plot_field(models["S2"][0], models["SO3"][1], str(png))
    assert not png.exists() and not list(tmp_path.iterdir())


def test_cli_plot_with_csv_demonstrations(models, tmp_path, capsys):
    path, _ = models["SE3"]
    csv = tmp_path / "demos.csv"
    trajs = trajectories("SE3")
    from scipy.spatial.transform import Rotation

    with open(csv, "w") as f:
        f.write("demo,t,x,y,z,qx,qy,qz,qw\n")
        for k, tr in enumerate(trajs):
            q = Rotation.from_matrix(tr[:, :3, :3]).as_quat()
            for i in range(len(tr)):
                f.write(",".join(map(str, [k, 0.05 * i, *tr[i, :3, 3], *q[i]])) + "\n")
    png = tmp_path / "pic.png"
    assert cli.main(["plot", path, "--data", str(csv), "--out", str(png), "--seconds", "2"]) == 0
    assert f"wrote {png}" in capsys.readouterr().out and png.stat().st_size > 20_000
    assert cli.main(["plot", str(tmp_path / "missing.safetensors")]) == 2
