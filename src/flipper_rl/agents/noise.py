"""Exploration noise processes, seeded from a numpy Generator and checkpointable."""

from __future__ import annotations

from typing import Any

import numpy as np


class OUNoise:
    """Ornstein-Uhlenbeck process: dx = theta (mu - x) dt + sigma sqrt(dt) dW.

    Euler-Maruyama steps; the stationary variance is sigma^2 / (2 theta) for
    small ``theta * dt`` (exactly sigma^2 dt / (1 - (1 - theta dt)^2)).

    Args:
        size: Number of action components.
        rng: Generator for the Gaussian increments (owned by the caller's seeding).
        theta: Mean-reversion rate.
        sigma: Diffusion scale.
        dt: Time step of one sample.
        mu: Mean the process reverts to.
    """

    def __init__(self, size: int, rng: np.random.Generator, theta: float = 0.15,
                 sigma: float = 0.2, dt: float = 1.0, mu: float = 0.0) -> None:
        self.size, self.rng = size, rng
        self.theta, self.sigma, self.dt, self.mu = theta, sigma, dt, mu
        self.x = np.full(size, mu, dtype=np.float64)

    def reset(self) -> None:
        """Start a new episode at the mean."""
        self.x[:] = self.mu

    def sample(self) -> np.ndarray:
        """Advance one step and return the new state (float32 copy)."""
        dw = self.rng.standard_normal(self.size)
        self.x += self.theta * (self.mu - self.x) * self.dt + self.sigma * np.sqrt(self.dt) * dw
        return self.x.astype(np.float32)

    def state_dict(self) -> dict[str, Any]:
        """Process state and generator state (for exact resume)."""
        return {"x": self.x.tolist(), "rng": self.rng.bit_generator.state}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict` output."""
        self.x = np.asarray(state["x"], dtype=np.float64)
        self.rng.bit_generator.state = state["rng"]


class GaussianNoise:
    """Independent N(mu, sigma^2) noise per step (same interface as :class:`OUNoise`)."""

    def __init__(self, size: int, rng: np.random.Generator, sigma: float = 0.1,
                 mu: float = 0.0) -> None:
        self.size, self.rng, self.sigma, self.mu = size, rng, sigma, mu

    def reset(self) -> None:
        """Nothing to reset: samples are independent."""

    def sample(self) -> np.ndarray:
        """One noise vector (float32)."""
        return (self.mu + self.sigma * self.rng.standard_normal(self.size)).astype(np.float32)

    def state_dict(self) -> dict[str, Any]:
        """Generator state."""
        return {"rng": self.rng.bit_generator.state}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict` output."""
        self.rng.bit_generator.state = state["rng"]


class NoNoise(GaussianNoise):
    """Zero noise (pure exploitation); keeps the generator for a uniform interface."""

    def sample(self) -> np.ndarray:
        """Zeros."""
        return np.zeros(self.size, dtype=np.float32)


def make_noise(kind: str, size: int, rng: np.random.Generator, *, sigma: float,
               theta: float, dt: float, mu: float):
    """Noise process by name: ``"ou"``, ``"gaussian"`` or ``"none"``."""
    if kind == "ou":
        return OUNoise(size, rng, theta=theta, sigma=sigma, dt=dt, mu=mu)
    if kind == "gaussian":
        return GaussianNoise(size, rng, sigma=sigma, mu=mu)
    if kind == "none":
        return NoNoise(size, rng)
    raise ValueError(f"noise must be 'ou', 'gaussian' or 'none', got {kind!r}")
