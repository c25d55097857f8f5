"""Ornstein-Uhlenbeck and Gaussian exploration noise."""

from __future__ import annotations

import numpy as np
import pytest

from flipper_rl.agents.noise import GaussianNoise, OUNoise, make_noise


def test_ou_mean_reversion_without_diffusion():
    noise = OUNoise(3, np.random.default_rng(0), theta=0.2, sigma=0.0, dt=0.5, mu=1.0)
    noise.x[:] = 6.0
    for _ in range(10):
        x = noise.sample()
    np.testing.assert_allclose(x, 1.0 + 5.0 * (1 - 0.2 * 0.5) ** 10, rtol=1e-6)


def test_ou_stationary_statistics():
    theta, sigma, dt, mu = 0.15, 0.2, 0.1, 0.3
    noise = OUNoise(400, np.random.default_rng(1), theta=theta, sigma=sigma, dt=dt, mu=mu)
    for _ in range(1000):  # burn-in: 15 correlation times
        noise.sample()
    samples = np.stack([noise.sample() for _ in range(3000)])
    assert abs(samples.mean() - mu) < 0.02
    assert samples.var() == pytest.approx(sigma**2 / (2 * theta), rel=0.05)
    # one-step autocorrelation of the Euler scheme: 1 - theta dt
    centred = samples - mu
    rho = (centred[1:] * centred[:-1]).mean() / centred.var()
    assert rho == pytest.approx(1 - theta * dt, abs=0.01)


def test_ou_reset_seed_and_state_round_trip():
    a = OUNoise(2, np.random.default_rng(7))
    b = OUNoise(2, np.random.default_rng(7))
    np.testing.assert_array_equal([a.sample() for _ in range(5)], [b.sample() for _ in range(5)])
    state = a.state_dict()
    expected = [a.sample() for _ in range(5)]
    c = OUNoise(2, np.random.default_rng(123))
    c.load_state_dict(state)
    np.testing.assert_array_equal([c.sample() for _ in range(5)], expected)
    a.reset()
    np.testing.assert_array_equal(a.x, [0.0, 0.0])


def test_gaussian_and_factory():
    g = GaussianNoise(2, np.random.default_rng(0), sigma=0.5)
    assert np.std([g.sample() for _ in range(4000)]) == pytest.approx(0.5, rel=0.05)
    kw = dict(sigma=0.1, theta=0.15, dt=1.0, mu=0.0)
    assert isinstance(make_noise("ou", 2, np.random.default_rng(0), **kw), OUNoise)
    assert not make_noise("none", 2, np.random.default_rng(0), **kw).sample().any()
    with pytest.raises(ValueError, match="noise"):
        make_noise("pink", 2, np.random.default_rng(0), **kw)
