"""Q networks over a discrete action set, and the deployable greedy policy they give.

For the discrete increment/decrement flipper actions (:class:`~flipper_rl.envs.discrete.DiscreteFlipperActions`)
and any other ``Discrete(n)`` env. The encoder is the one every network here uses
(:class:`~flipper_rl.agents.networks.ObsEncoder`); the head is either plain (one output per
action) or dueling (Wang et al. 2016: Q(s, a) = V(s) + A(s, a) - mean_a A(s, a), which learns the
state's value once for every action).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from torch import nn

from flipper_rl.agents.encoder import ObsEncoder, build_encoder
from flipper_rl.agents.net_config import NetConfig
from flipper_rl.agents.networks import mlp
from flipper_rl.agents.obs import PRIVILEGED_KEY, ObsSpec, obs_to_tensors


class QNetwork(nn.Module):
    """Q(s, .) for ``n_actions`` discrete actions.

    Args:
        encoder: Observation encoder (owned by this network).
        n_actions: Number of actions.
        hidden: Trunk widths.
        dueling: Separate value and advantage streams.
        leaky_slope: Negative slope of the LeakyReLUs.
    """

    def __init__(self, encoder: ObsEncoder, n_actions: int, hidden: Sequence[int] = (256, 256),
                 dueling: bool = True, leaky_slope: float = 0.01) -> None:
        super().__init__()
        self.encoder, self.dueling, self.n_actions = encoder, dueling, n_actions
        self.trunk = mlp(encoder.features_dim, hidden, leaky_slope)
        self.advantage = nn.Linear(hidden[-1], n_actions)
        self.value = nn.Linear(hidden[-1], 1) if dueling else None

    def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        """``(B, n_actions)`` action values."""
        h = self.trunk(self.encoder(obs))
        a = self.advantage(h)
        if self.value is None:
            return a
        return self.value(h) + a - a.mean(dim=1, keepdim=True)


def build_q_network(spec: ObsSpec, n_actions: int, cfg: NetConfig, dueling: bool = True) -> QNetwork:
    """A fresh Q network with its own encoder; like an actor it never sees the privileged state."""
    return QNetwork(build_encoder(spec.without(PRIVILEGED_KEY), cfg), n_actions, cfg.hidden, dueling,
                    cfg.leaky_slope)


def discrete_actions(space: spaces.Space) -> int:
    """The number of actions of a ``Discrete`` space starting at 0.

    Raises:
        ValueError: For any other action space.
    """
    if not isinstance(space, spaces.Discrete) or int(space.start) != 0:
        raise ValueError(f"action space {space!r}: a Discrete(n) space starting at 0 is needed")
    return int(space.n)


class DiscretePolicy:
    """obs -> the action of highest Q (an int), as :class:`~flipper_rl.agents.policies.actor.Policy` does
    for continuous actors (same interface: call, ``check_spaces``, payloads)."""

    kind = "q"

    def __init__(self, q: QNetwork, spec: ObsSpec, network: NetConfig, algo: str = "", env_id: str = "",
                 env_kwargs: dict[str, Any] | None = None, device: str | torch.device = "cpu") -> None:
        self.q, self.spec, self.network = q, spec.without(PRIVILEGED_KEY), network
        self.n_actions, self.device = q.n_actions, torch.device(device)
        self.algo, self.env_id, self.env_kwargs = algo, env_id, dict(env_kwargs or {})

    def __call__(self, obs: Any) -> int:
        was_training = self.q.training
        self.q.eval()
        with torch.inference_mode():
            values = self.q(obs_to_tensors(self.spec, obs, self.device))
        self.q.train(was_training)
        return int(values.argmax(dim=1)[0])

    def check_spaces(self, observation_space: spaces.Space, action_space: spaces.Space, env_name: str) -> None:
        """Refuse an env whose spaces differ from the training env's.

        Raises:
            ValueError: Naming the env and what differs.
        """
        got = ObsSpec.from_space(observation_space).without(PRIVILEGED_KEY)
        if got != self.spec:
            raise ValueError(f"env {env_name} gives other observations than this policy was trained on "
                             f"({self.env_id or 'unknown env'})")
        if not isinstance(action_space, spaces.Discrete) or int(action_space.n) != self.n_actions:
            raise ValueError(f"env {env_name} takes actions {action_space}; this policy chooses among "
                             f"Discrete({self.n_actions})")

    def to_payload(self) -> dict[str, Any]:
        return {"kind": self.kind, "algo": self.algo, "network": self.network.to_json(),
                "obs_spec": self.spec.to_json(), "n_actions": self.n_actions, "dueling": self.q.dueling,
                "env_id": self.env_id, "env_kwargs": self.env_kwargs,
                "state_dict": {k: v.detach().cpu().clone() for k, v in self.q.state_dict().items()}}

    @classmethod
    def from_payload(cls, entry: dict[str, Any]) -> DiscretePolicy:
        network = NetConfig.from_json(entry["network"])
        spec = ObsSpec.from_json(entry["obs_spec"])
        q = build_q_network(spec, int(entry["n_actions"]), network, bool(entry["dueling"]))
        q.load_state_dict(entry["state_dict"])
        return cls(q.eval(), spec, network, entry.get("algo", ""), entry.get("env_id", ""),
                   entry.get("env_kwargs", {}))


def greedy(q: QNetwork, obs: dict[str, torch.Tensor]) -> np.ndarray:
    """Greedy action indices for a batch (no gradient)."""
    with torch.inference_mode():
        return q(obs).argmax(dim=1).cpu().numpy()
