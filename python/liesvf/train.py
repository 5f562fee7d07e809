"""Behavioural cloning (the paper's Algorithm 1): fit a StableVectorField to demonstration velocities.

``fit`` minimises the MSE between demonstrated and predicted velocities (public convention), with AdamW and a
cosine schedule, a validation split by trajectory, seed control, a progress bar, atomic checkpoints every
``checkpoint_every`` steps and an exact ``resume`` (same batches, same optimiser state, same loss curve).
"""
from __future__ import annotations

import hashlib
import math
import os
import time
from dataclasses import dataclass, field
from typing import List, Optional, Sequence

import numpy as np
import torch

from .data import Demonstrations
from .field.chart import chart_differential, chart_log
from .field.file_format import atomic_write
from .field.model import StableVectorField

CHECKPOINT_NAME = "checkpoint.pt"
PREVIOUS_CHECKPOINT_NAME = "checkpoint.prev.pt"   # the one before, kept in case the newest is damaged


@dataclass
class TrainResult:
    """What ``fit`` measured. MSEs are over all velocity components."""

    steps: int
    seconds: float
    train_mse: List[float] = field(default_factory=list)     # one per step
    val_steps: List[int] = field(default_factory=list)
    val_mse: List[float] = field(default_factory=list)
    val_zero_mse: float = float("nan")                       # MSE of predicting zero velocity on the val set

    @property
    def final_val_ratio(self) -> float:
        """Final validation MSE / zero-velocity MSE (lower is better; 1 = no better than standing still)."""
        return self.val_mse[-1] / self.val_zero_mse if self.val_mse else float("nan")


def default_validation_trajectories(num_trajectories: int, every: int = 9) -> List[int]:
    """Every ``every``-th trajectory (0, 9, 18, ...) is held out."""
    return list(range(0, num_trajectories, every))


class _Prepared:
    """Chart coordinates z [N, d] and chart differentials A [N, m, d] of the demos: data-only, computed once."""

    def __init__(self, model: StableVectorField, demos: Demonstrations):
        with torch.no_grad():
            x = torch.as_tensor(demos.poses, dtype=torch.float64)
            z64 = chart_log(model.group, x, model._target)
            a64 = chart_differential(model.group, z64, model._target)
        self.z = z64.to(model.dtype)
        self.a = a64.to(model.dtype)
        self.v = torch.as_tensor(demos.velocities, dtype=model.dtype)

    def __len__(self):
        return len(self.v)

    def loss(self, model: StableVectorField, idx=None) -> torch.Tensor:
        z, a, v = (self.z, self.a, self.v) if idx is None else (self.z[idx], self.a[idx], self.v[idx])
        pred = (a @ model.chart_velocity(z).unsqueeze(-1)).squeeze(-1)
        return ((pred - v) ** 2).mean()


def _data_fingerprint(demos: Demonstrations) -> str:
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(demos.poses).tobytes())
    h.update(np.ascontiguousarray(demos.velocities).tobytes())
    return h.hexdigest()[:16]


def optimizer_and_schedule(parameters, steps: int, lr: float, weight_decay: float = 0.0):
    """AdamW and its learning-rate schedule for ``steps`` steps: linear warm-up over the first 2 %, then a cosine
    decay to 2 % of ``lr`` (``sched.step()`` after every ``opt.step()``). Shared by :func:`fit` and the
    experiments' baselines, so that every model trains with the same schedule."""
    opt = torch.optim.AdamW(parameters, lr=lr, weight_decay=weight_decay)
    warmup = max(1, steps // 50)
    sched = torch.optim.lr_scheduler.LambdaLR(
        opt, lambda k: min(1.0, (k + 1) / warmup) * (0.02 + 0.98 * 0.5 * (1 + math.cos(math.pi * min(k, steps) / steps))))
    return opt, sched


def regress(predict, parameters, x: torch.Tensor, v: torch.Tensor, steps: int, seed: int, batch_size: int = 256,
            lr: float = 5e-3, clip: float = 10.0) -> float:
    """Minimise the mean of ``|predict(x_b) - v_b|^2`` over ``steps`` random batches (with replacement, from a
    generator seeded with ``seed``) with :func:`optimizer_and_schedule` and gradient-norm clipping: the
    behavioural-cloning loop of the experiments' baselines. ``x [N, ...]``, ``v [N, m]``. Returns the seconds."""
    params = list(parameters)
    gen = torch.Generator().manual_seed(seed)
    opt, sched = optimizer_and_schedule(params, steps, lr)
    t0 = time.perf_counter()
    for _ in range(steps):
        idx = torch.randint(len(x), (min(batch_size, len(x)),), generator=gen)
        loss = ((predict(x[idx]) - v[idx]) ** 2).mean()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(params, clip)
        opt.step()
        sched.step()
    return time.perf_counter() - t0


def fit(model: StableVectorField, demos: Demonstrations, *, steps: int = 3000, batch_size: int = 256,
        lr: float = 5e-3, weight_decay: float = 0.0, val_trajectories: Optional[Sequence[int]] = None,
        eval_every: int = 100, seed: int = 0, checkpoint_dir: Optional[str] = None, checkpoint_every: int = 200,
        resume: bool = False, progress: bool = True, stop_after: Optional[int] = None) -> TrainResult:
    """Train ``model`` in place on ``demos`` and return the measured curves.

    Args:
        val_trajectories: held-out trajectory indices (default: every 9th); ``[]`` for none.
        checkpoint_dir: where ``checkpoint.pt`` is written atomically every ``checkpoint_every`` steps and at the
            end; with ``resume=True`` training continues exactly from it (identical to an uninterrupted run).
        stop_after: stop (after checkpointing) once this many steps are done — for tests of resume.
    """
    if demos.group != model.group:
        raise ValueError(f"demonstrations are on {demos.group}, the model on {model.group}")
    if steps < 1 or batch_size < 1:
        raise ValueError("steps and batch_size must be >= 1")
    if val_trajectories is None:
        val_trajectories = default_validation_trajectories(demos.num_trajectories) if demos.num_trajectories > 2 else []
    target = getattr(model, "_target", None)
    crossing = demos.cut_crossings(target.detach().cpu().numpy()) if target is not None else []
    if crossing:
        import warnings

        warnings.warn(f"{len(crossing)} of {demos.num_trajectories} demonstrations cross the cut of the chart at "
                      f"the target (a rotation of pi from it; trajectories {crossing[:10]}"
                      f"{' ...' if len(crossing) > 10 else ''}): no stable field of the chart follows those "
                      "segments, and their velocities conflict with it (docs/conventions.md)", UserWarning,
                      stacklevel=2)
    val_set = set(int(t) for t in val_trajectories)
    train_ids = [t for t in range(demos.num_trajectories) if t not in val_set]
    train = _Prepared(model, demos.subset(train_ids))
    val = _Prepared(model, demos.subset(sorted(val_set))) if val_set else None

    torch.manual_seed(seed)
    gen = torch.Generator().manual_seed(seed)
    opt, sched = optimizer_and_schedule(model.parameters(), steps, lr, weight_decay)
    result = TrainResult(steps=0, seconds=0.0)
    if val is not None:
        result.val_zero_mse = float((val.v ** 2).mean())
    fingerprint = _data_fingerprint(demos)

    ckpt_path = os.path.join(checkpoint_dir, CHECKPOINT_NAME) if checkpoint_dir else None
    prev_path = os.path.join(checkpoint_dir, PREVIOUS_CHECKPOINT_NAME) if checkpoint_dir else None
    start = 0
    if checkpoint_dir:
        _remove_stale_temporaries(checkpoint_dir)
    state = latest_checkpoint(checkpoint_dir) if resume and checkpoint_dir else None
    if state is not None:
        if state["config"] != model.config():
            raise ValueError(f"{ckpt_path} was written for a different model: {state['config']}")
        if state["data"] != fingerprint:
            raise ValueError(f"{ckpt_path} was written for different demonstrations")
        model.load_state_dict(state["model"])
        opt.load_state_dict(state["optimizer"])
        sched.load_state_dict(state["scheduler"])
        gen.set_state(state["generator"])
        torch.set_rng_state(state["torch_rng"])
        start = state["step"]
        r = state["result"]
        result = TrainResult(**r)

    def save(step):
        if not ckpt_path:
            return
        result.steps = step
        state = {"config": model.config(), "data": fingerprint, "model": model.state_dict(),
                 "optimizer": opt.state_dict(), "scheduler": sched.state_dict(), "generator": gen.get_state(),
                 "torch_rng": torch.get_rng_state(), "step": step, "result": result.__dict__.copy()}
        # Both files are always complete (atomic rename); the newest is written last.
        if os.path.exists(ckpt_path):
            os.replace(ckpt_path, prev_path)
        atomic_write(ckpt_path, lambda tmp: torch.save(state, tmp))

    def validate(step):
        if val is None:
            return
        model.eval()
        with torch.no_grad():
            result.val_mse.append(float(val.loss(model)))
            result.val_steps.append(step)
        model.train()

    bar = None
    if progress:
        from tqdm.auto import tqdm
        bar = tqdm(total=steps, initial=start, desc=f"train {model.group}", unit="step", leave=False)
    t0 = time.perf_counter()
    model.train()
    end = steps if stop_after is None else min(steps, stop_after)
    for step in range(start, end):
        idx = torch.randint(len(train), (min(batch_size, len(train)),), generator=gen)
        loss = train.loss(model, idx)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 10.0)
        opt.step()
        sched.step()
        result.train_mse.append(loss.item())
        done = step + 1
        if done % eval_every == 0 or done == steps:
            validate(done)
        if done % checkpoint_every == 0 and done != end:
            save(done)
        if bar is not None:
            bar.update(1)
            if result.val_mse:
                bar.set_postfix(loss=f"{float(loss):.4g}", val=f"{result.val_mse[-1]:.4g}")
    if bar is not None:
        bar.close()
    result.seconds += time.perf_counter() - t0
    result.steps = end
    model.eval()
    save(end)
    return result


def _remove_stale_temporaries(checkpoint_dir: str) -> None:
    """Temporaries left by a process killed mid-write (never read: only complete files are renamed in)."""
    if not os.path.isdir(checkpoint_dir):
        return
    for name in os.listdir(checkpoint_dir):
        if name.startswith(CHECKPOINT_NAME + ".tmp-"):
            try:
                os.unlink(os.path.join(checkpoint_dir, name))
            except OSError:
                pass


def latest_checkpoint(checkpoint_dir: str) -> Optional[dict]:
    """The newest readable checkpoint in ``checkpoint_dir`` (falling back to the previous one if the newest is
    damaged), or None if there is none. Raises ValueError only if checkpoints exist and none is readable."""
    errors = []
    for name in (CHECKPOINT_NAME, PREVIOUS_CHECKPOINT_NAME):
        path = os.path.join(checkpoint_dir, name)
        if not os.path.exists(path):
            continue
        try:
            return load_checkpoint(path)
        except ValueError as exc:
            errors.append(str(exc))
            import warnings

            warnings.warn(f"{exc}; trying the previous checkpoint", RuntimeWarning)
    if errors:
        raise ValueError("; ".join(errors))
    return None


def load_checkpoint(path: str) -> dict:
    """Read a checkpoint written by ``fit``; a corrupt file raises ValueError (never a half state)."""
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises several types for a truncated/corrupt zip
        raise ValueError(f"{path}: corrupt checkpoint ({exc})") from exc
    missing = {"config", "model", "optimizer", "scheduler", "generator", "step", "result"} - set(state)
    if missing:
        raise ValueError(f"{path}: checkpoint lacks {sorted(missing)}")
    return state
