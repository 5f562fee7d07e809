"""liesvf.measure: rollouts from a demonstration's first pose, the straight-line prior and the error metrics."""
import numpy as np
import pytest
import torch

from liesvf.field.chart import chart_differential, chart_log
from liesvf.measure import compare, random_poses, reproduce_demonstrations, rollout, straight_line_prior


@pytest.mark.parametrize("group", ["SE3", "SO3", "S2"])
def test_prior_is_the_exponential_decay_of_the_chart(group):
    target = random_poses(group, 1, np.eye(4) if group == "SE3" else None, (0.2, 0.2, 0.2), seed=1)[0]
    x0 = random_poses(group, 3, target, (0.3, 0.3, 0.3), seed=2)
    t = np.linspace(0.0, 2.0, 5)
    path = straight_line_prior(group, target, x0, 0.7, t)
    assert path.shape == (5, *x0.shape)
    np.testing.assert_allclose(path[0], x0, atol=1e-12)
    H = torch.as_tensor(target)
    z0 = chart_log(group, torch.as_tensor(x0), H).numpy()
    z = chart_log(group, torch.as_tensor(path.reshape(-1, *x0.shape[1:])), H).numpy().reshape(5, 3, -1)
    np.testing.assert_allclose(z, np.exp(-0.7 * t)[:, None, None] * z0[None], atol=1e-10)


def test_metrics_are_zero_for_a_perfect_reproduction_and_measure_an_offset():
    demo = np.tile(np.eye(4), (20, 1, 1))
    demo[:, 0, 3] = np.linspace(0.0, 1.0, 20)
    same = compare("SE3", demo, demo)
    assert same.path == same.position == same.rotation == 0.0
    shifted = demo.copy()
    shifted[:, 1, 3] += 0.1
    r = compare("SE3", demo, shifted)
    assert r.path == pytest.approx(0.1) and r.position == pytest.approx(0.1) and r.rotation == 0.0
    pause = demo.copy()
    pause[:, 0, 3] = np.r_[np.linspace(0.0, 1.0, 15), np.ones(5)]    # the demo rests for its last samples
    late = np.concatenate([pause[:1].repeat(5, 0), pause[:-5]])        # the same path, 5 samples late
    r = compare("SE3", pause, late)
    assert r.path == pytest.approx(0.0, abs=1e-12) and r.position > 0.2


def test_a_field_equal_to_the_prior_reproduces_like_the_prior():
    """Rolling out the prior's own velocity (the chart error decaying at kappa) by small explicit steps gives
    the prior's errors, and the rollout starts at the demonstration's first pose."""
    target = np.eye(4)
    kappa = 1.3

    def prior_velocity(X):
        Xt, H = torch.as_tensor(X), torch.as_tensor(target).expand(len(X), 4, 4)
        z = chart_log("SE3", Xt, H)
        return (chart_differential("SE3", z, H) @ (-kappa * z).unsqueeze(-1)).squeeze(-1).numpy()

    x0 = random_poses("SE3", 2, target, (0.3, 0.3, 0.3), seed=5)
    demos = [rollout("SE3", prior_velocity, x0[i:i + 1], 0.001, 400)[:, 0] for i in range(2)]
    errs, paths = reproduce_demonstrations("SE3", {"field": prior_velocity}, demos, 0.001, prior_kappa=kappa,
                                           target=target)
    assert set(errs) == {"field", "prior"} and len(paths["field"]) == 2
    np.testing.assert_allclose(paths["field"][0][0], demos[0][0])
    assert errs["field"].path == 0.0 and errs["field"].position == 0.0
    assert errs["prior"].position < 1e-3 and errs["prior"].rotation < 1e-3
