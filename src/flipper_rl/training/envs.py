"""Environment construction from a run config."""

from __future__ import annotations

import importlib

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from flipper_rl.agents.config import FLIPPER_ENV_ID, AgentConfig


def make_env(cfg: AgentConfig, **extra) -> gym.Env:
    """``gymnasium.make`` for ``cfg.env_id`` with the config's env options.

    ``reward`` goes to the flipper env only; ``max_episode_steps`` (if set) to any env.

    Raises:
        ValueError: If a ``flipper_rl/`` id is not registered.
    """
    kwargs = dict(cfg.env_kwargs)
    if cfg.env_id.startswith("flipper_rl/"):
        importlib.import_module("flipper_rl")  # registers the package's envs
        if cfg.env_id not in gym.registry:
            raise ValueError(f"env {cfg.env_id!r} is not registered by flipper_rl")
        if cfg.env_id == FLIPPER_ENV_ID and cfg.reward is not None:
            kwargs.setdefault("reward", cfg.reward)
    if cfg.max_episode_steps is not None:
        kwargs["max_episode_steps"] = cfg.max_episode_steps
    kwargs.update(extra)
    return gym.make(cfg.env_id, **kwargs)


def action_bounds(space: spaces.Space) -> tuple[np.ndarray, np.ndarray]:
    """Low / high of a finite 1-D Box action space.

    Raises:
        ValueError: For other action spaces (DDPG needs bounded continuous actions).
    """
    if not isinstance(space, spaces.Box) or len(space.shape) != 1:
        raise ValueError(f"DDPG needs a 1-D Box action space, got {space!r}")
    if not (np.all(np.isfinite(space.low)) and np.all(np.isfinite(space.high))):
        raise ValueError(f"DDPG needs finite action bounds, got {space!r}")
    return space.low.astype(np.float32), space.high.astype(np.float32)
