"""Trained deterministic policies as plain callables, and their evaluation on gym envs."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import torch

from flipper_rl.agents.config import AgentConfig
from flipper_rl.agents.networks import Actor, build_actor_critic
from flipper_rl.agents.obs import ObsSpec, obs_to_tensors

SUCCESS_KEYS = ("success", "is_success", "goal_reached")
"""``info`` keys read (at the last step of an episode) as "reached the goal"."""
FLIP_KEYS = ("flipped", "flip")
"""``info`` keys read (at the last step of an episode) as "the robot flipped"."""


def scale_action(action: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """Map the agent's [-1, 1] action onto the env's Box bounds."""
    return (low + (np.asarray(action, np.float32) + 1.0) * 0.5 * (high - low)).astype(np.float32)


def info_flag(info: dict[str, Any], keys: tuple[str, ...]) -> bool | None:
    """First of ``keys`` present in ``info`` as a bool, None if the env reports none."""
    for key in keys:
        if key in info:
            return bool(info[key])
    return None


class Policy:
    """obs (as the env returns it) -> env-scale action, with the deterministic actor.

    Depth is quantized exactly as in training (encode -> decode).

    Args:
        actor: Trained actor network.
        spec: Observation layout the actor was trained with.
        action_low: Env action lower bounds.
        action_high: Env action upper bounds.
        device: Torch device of ``actor``.
        env_kwargs: The ``env_kwargs`` of the training config (what the env was made with).
    """

    def __init__(self, actor: Actor, spec: ObsSpec, action_low: np.ndarray,
                 action_high: np.ndarray, device: str | torch.device = "cpu",
                 env_kwargs: dict[str, Any] | None = None) -> None:
        self.actor, self.spec, self.device = actor.eval(), spec, torch.device(device)
        self.env_kwargs = dict(env_kwargs or {})
        self.low = np.asarray(action_low, np.float32)
        self.high = np.asarray(action_high, np.float32)

    def __call__(self, obs: Any) -> np.ndarray:
        """Action for one observation, in the env's units."""
        with torch.inference_mode():
            action = self.actor(obs_to_tensors(self.spec, obs, self.device))
        return scale_action(action.float().cpu().numpy()[0], self.low, self.high)

    @classmethod
    def from_payload(cls, payload: dict[str, Any]) -> Policy:
        """Rebuild from a checkpoint payload (``config``, ``obs_spec``, ``action_*``, ``actor``)."""
        cfg = AgentConfig.from_json(payload["config"])
        spec = ObsSpec.from_json(payload["obs_spec"])
        low, high = np.asarray(payload["action_low"]), np.asarray(payload["action_high"])
        actor, _ = build_actor_critic(spec, len(low), net=cfg.net, conv_filters=cfg.conv_filters,
                                      vector_dim=cfg.vector_dim, hidden=cfg.hidden,
                                      leaky_slope=cfg.leaky_slope)
        actor.load_state_dict(payload["actor"])
        return cls(actor, spec, low, high, env_kwargs=cfg.env_kwargs)


def evaluate_env(policy, env: gym.Env, episodes: int, seed: int) -> dict[str, Any]:
    """Run ``episodes`` episodes with seeds ``seed, seed + 1, ...``.

    Returns:
        ``mean_return``, ``std_return``, ``returns``, ``mean_length``, and
        ``success_rate`` / ``flip_rate`` when the env reports them in ``info``.
    """
    returns, lengths, successes, flips = [], [], [], []
    for i in range(episodes):
        obs, info = env.reset(seed=seed + i)
        total, steps, done = 0.0, 0, False
        while not done:
            obs, reward, terminated, truncated, info = env.step(policy(obs))
            total, steps, done = total + float(reward), steps + 1, terminated or truncated
        returns.append(total)
        lengths.append(steps)
        for keys, out in ((SUCCESS_KEYS, successes), (FLIP_KEYS, flips)):
            flag = info_flag(info, keys)
            if flag is not None:
                out.append(flag)
    result: dict[str, Any] = {
        "mean_return": float(np.mean(returns)) if returns else float("nan"),
        "std_return": float(np.std(returns)) if returns else float("nan"),
        "returns": returns, "mean_length": float(np.mean(lengths)) if lengths else float("nan"),
    }
    if successes:
        result["success_rate"] = float(np.mean(successes))
    if flips:
        result["flip_rate"] = float(np.mean(flips))
    return result


def evaluate_gym(policy, env_id: str, episodes: int = 10, seed: int = 0,
                 **make_kwargs: Any) -> dict[str, Any]:
    """Evaluate ``policy`` (obs -> action callable) on ``gymnasium.make(env_id)``.

    Returns:
        The dict of :func:`evaluate_env` (``mean_return`` etc.).
    """
    env = gym.make(env_id, **make_kwargs)
    try:
        return evaluate_env(policy, env, episodes, seed)
    finally:
        env.close()
