"""Index arithmetic of n-step returns over the replay ring (numpy, vectorised over the batch).

For a sampled transition t the n-step window is the steps t = t_0, t_1, ..., t_(m-1) of its
episode (t_(k+1) is the successor of t_k: the next transition *its env* added, which with several
envs is not the next id of the ring), with

    m = min(n, steps until the episode ends (terminated or truncated) at or after t,
            steps stored from t on),

and the batch gets the discounted reward sum_{k<m} gamma^k r_(t_k), the ``next_obs`` and
``terminated`` of step t_(m-1) and the bootstrap discount gamma^m. A truncated end is not
terminal: its target bootstraps from the final ``next_obs`` with gamma^m.

At the head of the buffer (the episode still running and fewer than n later steps stored) the
window takes the steps available: an m-step return with m < n, bootstrapped from the newest
``next_obs`` (still a valid Bellman target; every live transition stays sampleable, uniformly).
Windows only run forward from a live transition and are clipped at the newest one, so an
evicted (overwritten) step is never gathered.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch


def nstep_window(ids: np.ndarray, n: int, gamma: float, rewards: np.ndarray,
                 succ: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The n-step window of each sampled transition, walked along the successor links.

    Args:
        ids: ``(B,)`` transition ids (ever-added positions, each live).
        n: Steps per window (>= 1).
        gamma: Discount factor.
        rewards: ``(capacity,)`` or ``(capacity, 1)`` per-step rewards of the ring (slot = id % capacity).
        succ: ``(capacity,)`` or ``(capacity, 1)`` id of the next step of the same episode (its env's
            next transition), -1 where the episode ended at that step or its next step is not stored yet.

    Returns:
        ``(last, reward, discount)``: ``(B,)`` ring slot of the window's last step t_(m-1) (int64),
        the discounted reward sum (float64) and gamma^m (float64).
    """
    capacity = len(rewards)
    rewards, succ = rewards.reshape(capacity), succ.reshape(capacity)
    cur = np.asarray(ids, np.int64)
    reward = rewards[cur % capacity].astype(np.float64)
    m = np.ones(len(cur), np.int64)
    for k in range(1, n):
        nxt = succ[cur % capacity]
        go = nxt >= 0  # once a window stops it stays stopped: its last step keeps succ -1
        if not go.any():
            break
        cur = np.where(go, nxt, cur)
        reward += np.where(go, np.float64(gamma) ** k * rewards[cur % capacity], 0.0)
        m += go
    return cur % capacity, reward, np.float64(gamma) ** m


def links_from_episode_ends(state: dict[str, Any], capacity: int) -> dict[str, Any]:
    """A replay checkpoint from before the successor links (one env, ``ended`` flags per slot),
    as the links that env made: each step followed by the next id until its episode ended.

    Args:
        state: The checkpoint (``count``, ``start``, ``arrays["ended"]`` of min(count, capacity)
            rows: a checkpoint keeps only the filled slots).
        capacity: Slots of the ring.

    Returns:
        The checkpoint with ``arrays["succ"]`` (int64, -1: ended, or the newest step) instead of
        ``ended``, and ``last`` (the stream's newest step where its episode is still open).
    """
    count, start = state["count"], state["start"]
    ended = state["arrays"]["ended"].numpy()
    rows = len(ended)
    succ = np.full((rows, 1), -1, np.int64)
    ids = np.arange(start, count - 1, dtype=np.int64)
    linked = ended.reshape(rows)[ids % capacity] == 0
    succ[ids[linked] % capacity, 0] = ids[linked] + 1
    newest_open = count > 0 and not ended[(count - 1) % capacity, 0]
    arrays = {k: v for k, v in state["arrays"].items() if k != "ended"}
    return {**state, "arrays": {**arrays, "succ": torch.from_numpy(succ)},
            "last": {0: count - 1} if newest_open else {}}
