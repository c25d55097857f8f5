"""Environment construction from a run's :class:`~flipper_rl.training.config.EnvConfig`."""

from __future__ import annotations

import importlib

import gymnasium as gym

from flipper_rl.training.config import EnvConfig
from flipper_rl.training.curriculum import StairCurriculum


def make_env(cfg: EnvConfig, evaluation: bool = False) -> gym.Env:
    """``gymnasium.make`` for ``cfg.env_id`` with the config's env options.

    ``reward`` goes to the flipper env only; ``max_episode_steps`` (if set) to any env;
    ``evaluation`` applies ``eval_env_kwargs`` on top of ``env_kwargs`` (a ``robot`` there replaces
    ``env_kwargs``' robot and its ``robot_map``). ``curriculum`` wraps the
    training env (never the evaluation env: every result is scored the same way) in a
    :class:`~flipper_rl.training.curriculum.StairCurriculum` with ``curriculum_kwargs``, outside its time limit.

    Raises:
        ValueError: An env id that is not registered, or env arguments the env refuses.
    """
    kwargs = dict(cfg.env_kwargs)
    if evaluation:
        if "robot" in cfg.eval_env_kwargs:  # another robot to evaluate on: a URDF's map goes with the robot it maps
            kwargs.pop("robot_map", None)
        kwargs.update(cfg.eval_env_kwargs)
    if cfg.env_id.startswith("flipper_rl/"):
        importlib.import_module("flipper_rl")  # registers the package's envs
    if cfg.env_id not in gym.registry:
        raise ValueError(f"env_id={cfg.env_id!r} is not a registered Gymnasium env")
    if cfg.env_id.startswith("flipper_rl/") and cfg.reward is not None:
        kwargs.setdefault("reward", cfg.reward)
    if cfg.max_episode_steps is not None:
        kwargs["max_episode_steps"] = cfg.max_episode_steps
    try:
        env = gym.make(cfg.env_id, **kwargs)
    except TypeError as exc:  # an argument the env's constructor does not take
        raise ValueError(f"env_kwargs={kwargs!r} do not fit env_id={cfg.env_id!r}: {exc}") from None
    if cfg.curriculum and not evaluation:
        env = StairCurriculum(env, **cfg.curriculum_kwargs)
    return env
