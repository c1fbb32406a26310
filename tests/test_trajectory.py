import numpy as np
import pytest
import torch

from concept2robot.trajectory import TrajectoryModel, rollout_torch


def test_step_response_matches_independent_recurrence():
    m = TrajectoryModel()
    g = np.array([0.1, -0.2, 0.05, 0.02, 0.0, -0.03, 0.5])
    y = m.rollout(g)
    # independent closed-form of the linear recurrence: state s = [y, v], s' = A s + b
    dt = m.dt
    A = np.array([[1 - m.kp * dt * dt, dt * (1 - m.kd * dt)], [-m.kp * dt, 1 - m.kd * dt]])
    for d in range(7):
        s = np.zeros(2)
        for t in range(m.steps):
            s = A @ s + np.array([m.kp * dt * dt, m.kp * dt]) * g[d]
            assert y[t, d] == pytest.approx(s[0], abs=1e-12)
    # critically damped: reaches ~98% of the goal at the last step, never overshoots
    frac = y[-1, 0] / g[0]
    assert 0.97 < frac < 0.995
    assert np.all(y[:, 0] <= g[0] + 1e-12)


def test_torch_matches_numpy_and_gradcheck():
    m = TrajectoryModel()
    rng = np.random.default_rng(0)
    g = rng.normal(size=(3, 7)) * 0.1
    f = rng.normal(size=(3, m.steps, 7))
    yt = rollout_torch(m, torch.tensor(g), torch.tensor(f)).numpy()
    for b in range(3):
        np.testing.assert_allclose(yt[b], m.rollout(g[b], f[b]), atol=1e-12)
    small = TrajectoryModel(steps=6)
    gg = torch.randn(2, 7, dtype=torch.float64, requires_grad=True)
    ff = torch.randn(2, 6, 7, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(lambda a, b: rollout_torch(small, a, b), (gg, ff))


def test_inverse_then_forward_reproduces_path():
    m = TrajectoryModel()
    t = np.linspace(0, 1, m.steps)
    path = np.stack([0.1 * np.sin(2 * np.pi * t) * (1 - t), 0.05 * t, -0.02 * t**2, 0 * t, 0 * t, 0.01 * t, t], 1)
    g, f = m.forces_for_path(path)
    np.testing.assert_allclose(m.rollout(g, f), path, atol=1e-9)


def test_validate_action_errors_and_clipping():
    m = TrajectoryModel()
    with pytest.raises(ValueError, match="shape"):
        m.validate_action(np.zeros(10))
    bad = np.zeros(m.action_dim)
    bad[20] = np.nan
    with pytest.raises(ValueError, match="NaN or inf"):
        m.validate_action(bad)
    big = np.full(m.action_dim, 1e3)
    clipped = m.validate_action(big)
    low, high = m.action_low_high()
    assert np.all(clipped <= high + 1e-6)
    assert clipped[0] == pytest.approx(0.5) and clipped[-1] == pytest.approx(1.0)  # envelope 1 at t = T-1
    assert m.force_envelope()[0] == 49 and m.force_envelope()[-1] == 1
    go = TrajectoryModel(goal_only=True).validate_action(big)
    assert np.all(go[7:] == 0)
