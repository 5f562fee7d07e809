"""docs/tutorial.md works as written: every bash command in it runs (quick settings: fewer training iterations
and audit starts), in order, in a scratch folder, and does what the text says it does."""
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("rosbags")
pytest.importorskip("mujoco")

ROOT = Path(__file__).resolve().parents[2]
QUICK = {"--iterations 1500": "--iterations 60", "--starts 10000": "--starts 200"}


def tutorial_commands():
    text = (ROOT / "docs" / "tutorial.md").read_text()
    blocks = re.findall(r"```bash\n(.*?)```", text, flags=re.S)
    return [line for b in blocks for line in b.strip().splitlines() if line.strip()]


def test_the_tutorial_names_each_step():
    cmds = tutorial_commands()
    starts = [" ".join(shlex.split(c)[:3]) for c in cmds]
    assert starts[0] == "python -m liesvf.data.example"
    assert [s.split()[1] for s in starts[1:]] == ["train", "plot", "check", "run"]
    assert all(k in " ".join(cmds) for k in QUICK)      # the substitutions below still apply


@pytest.mark.slow
def test_every_tutorial_command_runs(tmp_path):
    os.symlink(ROOT / "urdf", tmp_path / "urdf")
    outputs = []
    for cmd in tutorial_commands():
        for full, quick in QUICK.items():
            cmd = cmd.replace(full, quick)
        argv = shlex.split(cmd)
        if argv[0] == "liesvf":
            argv = [sys.executable, "-m", "liesvf.cli"] + argv[1:]
        elif argv[0] == "python":
            argv = [sys.executable] + argv[1:]
        res = subprocess.run(argv, cwd=tmp_path, capture_output=True, text=True, timeout=600)
        assert res.returncode == 0, f"{cmd}\n{res.stdout}\n{res.stderr}"
        outputs.append(res.stdout)
    example, train, plot, check, run = outputs
    assert "read 7 SE3 demonstration(s)" in train                       # one per bag, as the text says
    out = tmp_path / "out" / "tutorial"
    assert (out / "pour.safetensors").exists() and (out / "pour.png").stat().st_size > 20_000
    assert "200/200 random starts reached the target (0 failed" in check, check
    assert "reached" in run and "MuJoCo: joint tracking error" in run and (out / "run.png").exists()
