"""Training killed with SIGKILL at random moments and resumed ends with the same weights as an uninterrupted run;
no checkpoint on disk is ever half written; a damaged newest checkpoint falls back to the previous one.

Each training run is a process of its own, forked from a multiprocessing forkserver that has imported torch and
liesvf once (fresh interpreters, one per run, spent 40 % of the test's time importing them); SIGKILL ends it as it
would any process."""
import multiprocessing
import os
import random
import signal
import sys
import time

import pytest
import torch

from liesvf.train import CHECKPOINT_NAME, PREVIOUS_CHECKPOINT_NAME, latest_checkpoint, load_checkpoint

CHILD = r"""
import sys, numpy as np, torch
torch.set_num_threads(1)
from liesvf import lie
from liesvf.data import Demonstrations
from liesvf.field.model import StableVectorField
from liesvf.train import fit
rng = np.random.default_rng(0)
trajs = []
for _ in range(6):
    r = lie.SO3.exp(rng.normal(size=3)); t = [r]
    for _ in range(30):
        r = lie.SO3.exp(-0.05 * lie.SO3.log(r)) @ r; t.append(r)
    trajs.append(np.stack(t))
demos = Demonstrations.from_trajectories("SO3", trajs, 0.1)
torch.manual_seed(0)
model = StableVectorField("SO3", hidden=16, layers=2, steps=4)
fit(model, demos, steps=int(sys.argv[2]), batch_size=32, eval_every=50, checkpoint_dir=sys.argv[1],
    checkpoint_every=5, resume=True, progress=False)
"""

STEPS = 100   # 5-10 steps pass between kills (measured: the sixth at step 35), so all six land before the end


# torch._dynamo: torch imports it when the first optimiser is made
_FORKSERVER = multiprocessing.get_context("forkserver")
_FORKSERVER.set_forkserver_preload(["torch", "torch._dynamo", "liesvf.train"])


def _train(directory, steps):
    sys.argv = ["child", directory, str(steps)]
    exec(compile(CHILD, "<child>", "exec"), {"__name__": "__child__"})


def start_child(directory, steps):
    proc = _FORKSERVER.Process(target=_train, args=(directory, steps))
    proc.start()
    return proc


def run_child(directory, kill_after=None):
    proc = start_child(directory, STEPS)
    if kill_after is None:
        proc.join(timeout=600)
        assert proc.exitcode == 0
        return
    kill_after(proc)
    os.kill(proc.pid, signal.SIGKILL)
    proc.join(timeout=60)


def checkpoint_step(directory):
    try:
        state = latest_checkpoint(directory)
    except ValueError:
        return -1
    return -1 if state is None else state["step"]


@pytest.mark.slow
def test_sigkill_at_random_moments_then_resume_is_exact(tmp_path):
    reference = str(tmp_path / "reference")
    run_child(reference)
    interrupted = str(tmp_path / "interrupted")
    rnd = random.Random(1)
    kills = 0
    last = -1
    while kills < 6:
        def wait_then_kill(proc, last=last):
            # wait until this process has written a new checkpoint, then kill it at a random moment
            deadline = time.time() + 300
            while time.time() < deadline and proc.is_alive() and checkpoint_step(interrupted) <= last:
                time.sleep(0.02)
            time.sleep(rnd.uniform(0.0, 0.4))
        run_child(interrupted, wait_then_kill)
        step = checkpoint_step(interrupted)
        if step >= STEPS:
            break
        kills += 1
        # every file on disk is complete: both checkpoints load
        for name in (CHECKPOINT_NAME, PREVIOUS_CHECKPOINT_NAME):
            path = os.path.join(interrupted, name)
            if os.path.exists(path):
                load_checkpoint(path)
        last = step
    assert kills >= 5, f"only {kills} kills landed before training finished"
    run_child(interrupted)
    a = load_checkpoint(os.path.join(reference, CHECKPOINT_NAME))
    b = load_checkpoint(os.path.join(interrupted, CHECKPOINT_NAME))
    assert a["step"] == b["step"] == STEPS
    for key, value in a["model"].items():
        assert torch.equal(value, b["model"][key]), key
    assert a["result"]["train_mse"] == b["result"]["train_mse"]


def test_damaged_newest_checkpoint_falls_back_to_previous(tmp_path):
    d = str(tmp_path)
    saved = sys.argv
    try:
        _train(d, 30)        # in this process: nothing is killed here, and the forkserver costs a torch import
    finally:
        sys.argv = saved
    newest = os.path.join(d, CHECKPOINT_NAME)
    with open(newest, "r+b") as f:
        f.truncate(os.path.getsize(newest) // 3)
    with pytest.warns(RuntimeWarning):
        state = latest_checkpoint(d)
    assert state["step"] == 25
