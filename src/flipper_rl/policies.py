"""Trained policies as controllers: load a run, a checkpoint or the shipped pretrained actor."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from flipper_rl.training.checkpoint import (
    POLICY_KEYS,
    find_checkpoint,
    load_checkpoint,
    load_policy,
    save_checkpoint,
)

OBSERVATION_KWARGS = ("proprioception",)
"""Env arguments that change the observation, so an evaluation must match the training run."""


def pretrained_path() -> Path:
    """Path of the actor shipped in the package (``flipper_rl/pretrained/climb.pt``)."""
    return Path(str(resources.files("flipper_rl").joinpath("pretrained/climb.pt")))


class PolicyController:
    """Adapts a trained policy (obs -> action) to the controller interface.

    Args:
        policy: Callable obs -> action.
        env_kwargs: Env arguments the policy's observations need (e.g. ``proprioception``).
    """

    def __init__(self, policy, env_kwargs: dict | None = None):
        self.policy = policy
        self.env_kwargs = dict(env_kwargs or {})

    def reset(self, seed: int | None = None) -> None:
        reset = getattr(self.policy, "reset", None)
        if reset is not None:
            reset()

    def act(self, obs, env):
        return self.policy(obs)


def load_controller(spec: str) -> PolicyController:
    """A controller from ``"pretrained"``, a run directory or a checkpoint file."""
    path = pretrained_path() if spec == "pretrained" else Path(spec)
    if spec == "pretrained" and not path.exists():
        raise FileNotFoundError(f"no pretrained policy shipped at {path}")
    policy = load_policy(path)
    env_kwargs = {k: v for k, v in policy.env_kwargs.items() if k in OBSERVATION_KWARGS}
    return PolicyController(policy, env_kwargs)


def controller_factory(spec: str):
    """(controller factory from a seed, env kwargs it needs) for a reference controller name,
    ``"pretrained"``, a run directory or a checkpoint file.

    Raises:
        FileNotFoundError, ValueError, RuntimeError: The trained policy cannot be loaded.
    """
    from flipper_rl.controllers import REFERENCE_CONTROLLERS, make_controller

    if spec in REFERENCE_CONTROLLERS:
        return (lambda seed: make_controller(spec, seed)), {}
    import torch

    # Acting is one observation at a time: a second intra-op thread only adds sync cost, and
    # on a 2-core machine whose other core is busy it stalls each forward (0.07 -> 28 ms).
    torch.set_num_threads(1)
    controller = load_controller(spec)
    return (lambda seed: controller), controller.env_kwargs


def evaluate_other_env(spec: str, env_id: str, episodes: int, seed: int) -> dict:
    """Mean return of a trained policy on another Gymnasium env (e.g. Pendulum-v1)."""
    from flipper_rl.agents.policy import evaluate_gym

    return evaluate_gym(load_policy(Path(spec)), env_id, episodes, seed)


def export_policy(source: str | Path, destination: str | Path) -> Path:
    """Write only what a policy needs (networks, spaces, config, evaluation) from a run's
    checkpoint to ``destination``: this is how ``pretrained/climb.pt`` is made."""
    payload = load_checkpoint(find_checkpoint(Path(source)))
    keep = {k: payload[k] for k in (*POLICY_KEYS, "climb_config", "eval", "state") if k in payload}
    destination = Path(destination)
    destination.parent.mkdir(parents=True, exist_ok=True)
    save_checkpoint(destination, keep)
    return destination
