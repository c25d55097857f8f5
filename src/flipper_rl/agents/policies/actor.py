"""The deployable policy of every algorithm: an actor network plus what it needs to act.

A trained policy is stored in a checkpoint as one ``policy`` entry::

    {"kind": "actor", "algo": "ddpg", "network": NetConfig, "obs_spec": ObsSpec,
     "action_low": [...], "action_high": [...], "env_id": "...", "env_kwargs": {...},
     "state_dict": actor weights}

so that it loads without the training code, the agent or an env. A discrete-action agent's
policy has kind ``"q"`` (a Q network and its greedy action:
:class:`~flipper_rl.agents.policies.discrete.DiscretePolicy`),
a recurrent agent's kind ``"recurrent"`` (an LSTM actor that keeps its memory between calls:
:class:`~flipper_rl.agents.policies.recurrent.RecurrentPolicy`).
Checkpoints of
format version 1 (the first DDPG / DAgger code, e.g. the shipped ``climb.pt``
before it was re-exported, or old run directories) are read too.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch
from gymnasium import spaces

from flipper_rl.agents.net_config import NetConfig
from flipper_rl.agents.networks import Actor, actor_view, build_actor
from flipper_rl.agents.obs import ObsSpec, obs_to_tensors
from flipper_rl.agents.policies.discrete import discrete_actions
from flipper_rl.storage import CheckpointError, find_checkpoint, load_checkpoint

POLICY_KINDS: dict[str, tuple[str, str]] = {
    "actor": ("flipper_rl.agents.policies.actor", "Policy"),
    "q": ("flipper_rl.agents.policies.discrete", "DiscretePolicy"),
    "recurrent": ("flipper_rl.agents.policies.recurrent", "RecurrentPolicy"),
}
"""Kinds of deployable policy -> (module, class with ``from_payload``); an algorithm whose policy is of
another kind adds one line here. Imported when a checkpoint of that kind is loaded (a kind's module
may build on this one)."""


def scale_action(action: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """Map the agent's [-1, 1] action onto the env's Box bounds."""
    return (low + (np.asarray(action, np.float32) + 1.0) * 0.5 * (high - low)).astype(np.float32)


def env_action_fn(space: spaces.Space) -> Callable[[np.ndarray], Any]:
    """How an agent's action becomes the env's: a Box agent acts in [-1, 1] (scaled to the
    bounds), a Discrete one gives its action index as a one-element array.

    Raises:
        ValueError: Another action space.
    """
    if isinstance(space, spaces.Discrete):
        discrete_actions(space)
        return lambda action: int(np.asarray(action).reshape(-1)[0])
    low, high = action_bounds(space)
    return lambda action: scale_action(action, low, high)


def action_bounds(space: spaces.Space) -> tuple[np.ndarray, np.ndarray]:
    """Low / high of a finite 1-D Box action space.

    Raises:
        ValueError: For other action spaces (the continuous agents need bounded Box actions).
    """
    if not isinstance(space, spaces.Box) or len(space.shape) != 1:
        raise ValueError(f"action space {space!r}: a 1-D Box is needed")
    if not (np.all(np.isfinite(space.low)) and np.all(np.isfinite(space.high))):
        raise ValueError(f"action space {space!r}: finite bounds are needed")
    return space.low.astype(np.float32), space.high.astype(np.float32)


class Policy:
    """obs (as the env returns it) -> env-scale action, with a deterministic actor.

    Depth is quantized exactly as in training (encode -> decode).

    Args:
        actor: Trained actor network.
        spec: Observation layout the actor was trained with.
        action_low: Env action lower bounds.
        action_high: Env action upper bounds.
        network: Architecture of ``actor``.
        algo: Algorithm that trained it.
        env_id: Gymnasium id of the training env.
        env_kwargs: Keyword arguments the training env was made with.
        device: Torch device of ``actor``.
    """

    def __init__(self, actor: Actor, spec: ObsSpec, action_low: np.ndarray, action_high: np.ndarray,
                 network: NetConfig, algo: str = "", env_id: str = "", env_kwargs: dict[str, Any] | None = None,
                 device: str | torch.device = "cpu") -> None:
        # what the actor reads: never the privileged state, which a deployed robot does not have (but a
        # teacher's, which runs only in the simulator)
        self.actor, self.spec = actor, actor_view(spec, network)
        self.network, self.device = network, torch.device(device)
        self.algo, self.env_id, self.env_kwargs = algo, env_id, dict(env_kwargs or {})
        self.low = np.asarray(action_low, np.float32)
        self.high = np.asarray(action_high, np.float32)

    def __call__(self, obs: Any) -> np.ndarray:
        """Action for one observation, in the env's units."""
        was_training = self.actor.training
        self.actor.eval()
        with torch.inference_mode():
            action = self.actor(obs_to_tensors(self.spec, obs, self.device))
        self.actor.train(was_training)
        return scale_action(action.float().cpu().numpy()[0], self.low, self.high)

    def check_spaces(self, observation_space: spaces.Space, action_space: spaces.Space, env_name: str) -> None:
        """Refuse an env whose spaces differ from the training env's.

        Raises:
            ValueError: Naming the env and what differs.
        """
        try:
            got = actor_view(ObsSpec.from_space(observation_space), self.network)
        except ValueError as exc:
            raise ValueError(f"env {env_name}: {exc}") from None
        if got != self.spec:
            raise ValueError(f"env {env_name} gives observations {_keys(got)}; this policy was trained on "
                             f"{_keys(self.spec)} ({self.env_id or 'unknown env'})")
        low, high = action_bounds(action_space)
        if low.shape != self.low.shape or not (np.allclose(low, self.low) and np.allclose(high, self.high)):
            raise ValueError(f"env {env_name} takes actions in [{low.tolist()}, {high.tolist()}]; this policy "
                             f"acts in [{self.low.tolist()}, {self.high.tolist()}]")

    def to_payload(self) -> dict[str, Any]:
        """The checkpoint ``policy`` entry (weights copied to the CPU)."""
        return {"kind": "actor", "algo": self.algo, "network": self.network.to_json(),
                "obs_spec": self.spec.to_json(), "action_low": self.low.tolist(),
                "action_high": self.high.tolist(), "env_id": self.env_id, "env_kwargs": self.env_kwargs,
                "state_dict": {k: v.detach().cpu().clone() for k, v in self.actor.state_dict().items()}}

    @classmethod
    def from_payload(cls, payload: dict[str, Any]) -> Policy:
        """Rebuild from a checkpoint (its ``policy`` entry, or a version-1 checkpoint's entries).

        Raises:
            ValueError: An unknown policy kind.
        """
        if "policy" not in payload:  # version 1: the network fields sit in the run's flat config
            cfg = payload["config"]
            entry = {"kind": "actor", "algo": "dagger" if "climb_config" in payload else "ddpg",
                     "network": cfg, "obs_spec": payload["obs_spec"], "action_low": payload["action_low"],
                     "action_high": payload["action_high"], "env_id": cfg.get("env_id", ""),
                     "env_kwargs": cfg.get("env_kwargs", {}), "state_dict": payload["actor"]}
        else:
            entry = payload["policy"]
        kind = entry.get("kind")
        if kind not in POLICY_KINDS:
            raise ValueError(f"policy kind {kind!r} is not known; known: {', '.join(POLICY_KINDS)}")
        if kind != "actor":
            module, name = POLICY_KINDS[kind]
            return getattr(importlib.import_module(module), name).from_payload(entry)
        network = NetConfig.from_json(entry["network"])
        spec = ObsSpec.from_json(entry["obs_spec"])
        low, high = np.asarray(entry["action_low"]), np.asarray(entry["action_high"])
        actor = build_actor(spec, len(low), network)
        actor.load_state_dict(entry["state_dict"])
        return cls(actor.eval(), spec, low, high, network, entry.get("algo", ""), entry.get("env_id", ""),
                   entry.get("env_kwargs", {}))


def _keys(spec: ObsSpec) -> str:
    return "{" + ", ".join(f"{k.name}: {k.shape}" for k in spec.keys) + "}"


class PolicyController:
    """A policy (obs -> action) as a controller (``reset(seed)``, ``act(obs, env)``) for evaluation.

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


def load_policy(path: Path | str) -> Policy:
    """Deterministic policy (``policy(obs) -> action``) from a run dir or checkpoint file.

    Raises:
        CheckpointError: If the checkpoint is missing, corrupt or incomplete.
    """
    ckpt = find_checkpoint(Path(path))
    payload = load_checkpoint(ckpt, require=())
    if "policy" not in payload and "actor" not in payload:
        raise CheckpointError(f"checkpoint {ckpt} holds no policy (kind {payload.get('kind')!r})")
    try:
        return Policy.from_payload(payload)
    except (KeyError, RuntimeError, ValueError, TypeError) as exc:
        raise CheckpointError(f"checkpoint {ckpt}: cannot rebuild the policy: {exc}") from exc


def load_start_policy(field_name: str, name: str, action_space: spaces.Box) -> Policy:
    """The trained policy a config field names (a shipped name, a run directory or a checkpoint), acting
    in the bounds of ``action_space``: a fine-tuning's start (``init_policy``), DAgger's ``expert``.

    Raises:
        ValueError: Naming the field: it cannot be loaded, or acts in other bounds than the env.
    """
    from flipper_rl.control.shipped import policy_path  # reads files only; a low layer

    try:
        policy = load_policy(policy_path(name))
    except (FileNotFoundError, CheckpointError) as exc:
        raise ValueError(f"{field_name}={name!r}: {exc}") from None
    low, high = action_bounds(action_space)
    if not (np.allclose(low, policy.low) and np.allclose(high, policy.high)):
        raise ValueError(f"{field_name}={name!r} acts in [{policy.low.tolist()}, {policy.high.tolist()}], "
                         f"the env in [{low.tolist()}, {high.tolist()}]")
    return policy
