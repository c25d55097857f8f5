"""Index arithmetic of n-step returns over the replay ring (numpy, vectorised over the batch).

For a sampled transition t the n-step window is the steps t, t+1, ..., t+m-1 with

    m = min(n, steps until the episode ends (terminated or truncated) at or after t,
            steps stored from t on),

and the batch gets the discounted reward sum_{k<m} gamma^k r_{t+k}, the ``next_obs`` and
``terminated`` of step t+m-1 and the bootstrap discount gamma^m. A truncated end is not
terminal: its target bootstraps from the final ``next_obs`` with gamma^m.

At the head of the buffer (the episode still running and fewer than n later steps stored) the
window takes the steps available: an m-step return with m < n, bootstrapped from the newest
``next_obs`` (still a valid Bellman target; every live transition stays sampleable, uniformly).
Windows only run forward from a live transition and are clipped at the newest one, so an
evicted (overwritten) step is never gathered.
"""

from __future__ import annotations

import numpy as np


def nstep_window(ids: np.ndarray, count: int, n: int, gamma: float, rewards: np.ndarray,
                 ended: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The n-step window of each sampled transition.

    Args:
        ids: ``(B,)`` transition ids (ever-added positions, each live: ``start <= id < count``).
        count: Transitions ever added (the newest live id is ``count - 1``).
        n: Steps per window (>= 1).
        gamma: Discount factor.
        rewards: ``(capacity,)`` or ``(capacity, 1)`` per-step rewards of the ring (slot = id % capacity).
        ended: ``(capacity,)`` or ``(capacity, 1)`` True (nonzero) where the step ended its episode.

    Returns:
        ``(last, reward, discount)``: ``(B,)`` ring slot of step t+m-1 (int64), the discounted
        reward sum (float64) and gamma^m (float64).
    """
    capacity = len(rewards)
    rewards, ended = rewards.reshape(capacity), ended.reshape(capacity)
    ids = np.asarray(ids, np.int64)
    steps = ids[:, None] + np.arange(n)  # (B, n)
    stored = steps < count
    slots = np.minimum(steps, count - 1) % capacity  # never past the newest step
    ends = (ended[slots] != 0) & stored
    # step k is in the window iff it is stored and no earlier step of the window ended the episode
    inside = stored & ((np.cumsum(ends, axis=1) - ends) == 0)
    m = inside.sum(axis=1)  # >= 1: step 0 is always inside
    weights = np.where(inside, np.float64(gamma) ** np.arange(n), 0.0)
    reward = (rewards[slots].astype(np.float64) * weights).sum(axis=1)
    last = (ids + m - 1) % capacity
    return last, reward, np.float64(gamma) ** m
