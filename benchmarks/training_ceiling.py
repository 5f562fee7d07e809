"""How well can *any* field of the pose predict the pouring demos' velocities on the held-out trajectories?

The training target of docs/benchmarks.md asks for a held-out velocity MSE <= 0.4x the zero-velocity MSE. This
measures the ceiling that the data allows, without the stability constraint: an unconstrained MLP from the pose
(position in metres + the 9 rotation entries, standardised) to the twist [p_dot; omega], trained on the same
training trajectories with the same held-out split as ``liesvf.train.fit`` (every 9th: 0, 9, ..., 54) and the
same loss, is evaluated on the held-out trajectories every 100 steps; the best ratio it ever reaches (an
optimistic, early-stopped figure) is printed per width and seed.

    .venv/bin/python benchmarks/training_ceiling.py [--steps 3000] [--seeds 3]
"""
from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from liesvf.experiments.pouring_task import pouring_task
from liesvf.train import default_validation_trajectories


def features(poses: np.ndarray) -> np.ndarray:
    return np.concatenate([poses[:, :3, 3], poses[:, :3, :3].reshape(len(poses), 9)], axis=1)


def best_ratio(width: int, seed: int, steps: int, train, val) -> float:
    torch.manual_seed(seed)
    (xt, vt), (xv, vv) = train, val
    net = torch.nn.Sequential(torch.nn.Linear(xt.shape[1], width), torch.nn.Tanh(), torch.nn.Linear(width, width),
                              torch.nn.Tanh(), torch.nn.Linear(width, vt.shape[1])).double()
    opt = torch.optim.Adam(net.parameters(), lr=3e-3)
    zero = float((vv ** 2).mean())
    gen = torch.Generator().manual_seed(seed)
    best = float("inf")
    for step in range(1, steps + 1):
        idx = torch.randint(len(xt), (256,), generator=gen)
        loss = ((net(xt[idx]) - vt[idx]) ** 2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        if step % 100 == 0:
            with torch.no_grad():
                best = min(best, float(((net(xv) - vv) ** 2).mean()) / zero)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--widths", default="64,256")
    args = ap.parse_args()
    torch.set_num_threads(1)
    demos = pouring_task().demos
    held_out = default_validation_trajectories(demos.num_trajectories)
    train_ids = [t for t in range(demos.num_trajectories) if t not in set(held_out)]
    tr, va = demos.subset(train_ids), demos.subset(held_out)
    ft = features(tr.poses)
    mean, std = ft.mean(0), ft.std(0) + 1e-9
    as_t = lambda a: torch.as_tensor(a, dtype=torch.float64)
    train = (as_t((ft - mean) / std), as_t(tr.velocities))
    val = (as_t((features(va.poses) - mean) / std), as_t(va.velocities))
    print(f"held-out trajectories {held_out}: {len(va)} samples; training: {len(tr)} samples")
    for width in (int(w) for w in args.widths.split(",")):
        t0 = time.perf_counter()
        ratios = [best_ratio(width, s, args.steps, train, val) for s in range(args.seeds)]
        print(f"unconstrained MLP 12-{width}-{width}-6: best held-out MSE / zero-velocity MSE "
              f"{np.mean(ratios):.3f} (seeds: {', '.join(f'{r:.3f}' for r in ratios)}; "
              f"{time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
