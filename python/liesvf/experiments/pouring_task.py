"""The SE(3) pouring task of the paper: its demonstrations, target, workspace box and the arm configurations its
authors evaluated from (used by ``liesvf demo`` and the se3-pour and pour-physics experiments)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from ..data import Demonstrations, load_pouring, se3_mean

#: Initial joint configurations the paper's authors used on the KUKA LWR arm (rad), from shared/README.md.
PAPER_INITIAL_CONFIGURATIONS = np.array([
    [0.2466, 1.234, 1.971, -1.0153, -1.81158, 0.20280, -1.17],
    [-0.6033, 1.202, 1.920, -1.69, -1.86, 0.078, -1.19],
    [0.447, 1.116, 2.01, -1.161, -1.910, 0.403, -1.209],
    [-0.3618, 1.089, 2.524, -1.584, -1.646, 0.085, -1.209],
    [0.50484, 1.3375860, 1.6416, -1.1276, -1.81, 0.108, -1.208],
    [-0.360, 1.231, 1.346, -2.0469, -1.845, 0.104, -1.207],
    [0.645, 1.444, 1.256, -0.7008, -1.824, 0.1562, -1.207],
    [0.6385, 1.439, 1.252, -1.152, -1.80, 0.160, -1.207],
    [0.1602, 1.564, 1.147, -1.163, -1.8047, 0.195, -1.2192],
    [0.2523, 1.634, 1.091, -1.440, -1.803, 0.1945, -1.219],
])
#: The null-space home posture they used.
PAPER_HOME_POSTURE = np.array([-0.361, 1.08, 2.52, -1.58, -1.64, 0.08, -1.20])



@dataclass
class PouringTask:
    demos: Demonstrations
    target: np.ndarray        # [4, 4], the mean end pose on SE(3)
    bounds: np.ndarray        # [3], workspace half-widths in the target frame (m)


def pouring_task(path: Optional[str] = None, margin: float = 1.5, pad: float = 0.05) -> PouringTask:
    """Load the demos, take their mean end pose as the target and size the workspace box to hold them."""
    demos = load_pouring(path)
    ends = np.stack([t[-1] for t in demos.trajectories])
    target = se3_mean(ends)
    local = (demos.poses[:, :3, 3] - target[:3, 3]) @ target[:3, :3]      # R_H^T (p - p_H), row form
    bounds = np.abs(local).max(axis=0) * margin + pad
    return PouringTask(demos, target, bounds)
