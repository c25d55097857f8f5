"""Trained policies as controllers: load a run, a checkpoint or the shipped pretrained actor."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from flipper_rl.training.checkpoint import load_policy


def pretrained_path() -> Path:
    """Path of the actor shipped in the package (``flipper_rl/pretrained/climb.pt``)."""
    return Path(str(resources.files("flipper_rl").joinpath("pretrained/climb.pt")))


class PolicyController:
    """Adapts a trained policy (obs -> action) to the controller interface."""

    def __init__(self, policy):
        self.policy = policy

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
    return PolicyController(load_policy(path))


def evaluate_other_env(spec: str, env_id: str, episodes: int, seed: int) -> dict:
    """Mean return of a trained policy on another Gymnasium env (e.g. Pendulum-v1)."""
    from flipper_rl.agents.policy import evaluate_gym

    return evaluate_gym(load_policy(Path(spec)), env_id, episodes, seed)
