"""NAF: normalized advantage functions (Gu, Lillicrap, Sutskever & Levine 2016), the paper's "continuous DQN".

Q-learning with continuous actions by making Q quadratic in the action, so its maximum is known:

    Q(s, a) = V(s) - 1/2 (a - mu(s))^T P(s) (a - mu(s)),   P(s) = L(s) L(s)^T,

with L lower-triangular and a positive (exponentiated) diagonal, so P is positive definite and
argmax_a Q(s, a) = mu(s). Here mu is an :class:`~flipper_rl.agents.networks.Actor` (its own
encoder; it is the deployed policy, as DDPG's actor) and V, L come from one head network with
another encoder; both learn from the one TD loss through the quadratic. Read top to bottom: the
config (NAF's own settings; the shared ones are :class:`~flipper_rl.agents.off_policy.OffPolicyConfig`'s);
the agent (mu, the V/L head, a target copy of V, one Adam, Gaussian exploration; the
:class:`~flipper_rl.agents.off_policy.OffPolicyAgent` base does the rest). With
``asymmetric_critic`` the V/L head reads the privileged state and mu does not. Each gradient step:

1. target: y = r + gamma^m (1 - terminated) V'(s') (V' is the target value head: max_a Q' = V';
   m = 1, or the n-step window's length);
2. loss: (Q(s, a) - y)^2 into mu, V and L;
3. V' <- tau V + (1 - tau) V'.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from flipper_rl.agents.batch import Batch
from flipper_rl.agents.common import descend, make_adam, make_target, soft_update, td_target
from flipper_rl.agents.encoder import build_encoder
from flipper_rl.agents.net_config import NetConfig
from flipper_rl.agents.networks import build_actor, mlp
from flipper_rl.agents.noise import GaussianNoise
from flipper_rl.agents.obs import PRIVILEGED_KEY, ObsSpec
from flipper_rl.agents.off_policy import OffPolicyAgent, OffPolicyConfig
from flipper_rl.agents.policies.actor import Policy
from flipper_rl.validation import bounds


@dataclass
class NAFConfig(OffPolicyConfig):
    """NAF's own settings (the shared replay settings are :class:`OffPolicyConfig`'s)."""

    lr: float = field(default=1e-3, metadata=bounds(gt=0, le=1))
    """Adam learning rate of mu and the head together."""
    exploration_std: float = field(default=0.2, metadata=bounds(ge=0, le=10))
    """Std of the Gaussian noise added to mu(s) when acting."""
    max_grad_norm: float = field(default=10.0, metadata=bounds(gt=0, le=1e6))
    """Gradient norm clip of each update."""


class ValueHead(nn.Module):
    """V(s) and the lower-triangular factor L(s) of the advantage's precision matrix."""

    def __init__(self, spec: ObsSpec, action_dim: int, cfg: NetConfig, privileged: bool = False) -> None:
        super().__init__()
        self.encoder = build_encoder(spec if privileged else spec.without(PRIVILEGED_KEY), cfg)
        self.trunk = mlp(self.encoder.features_dim, cfg.hidden, cfg.leaky_slope)
        self.value = nn.Linear(cfg.hidden[-1], 1)
        self.rows, self.cols = torch.tril_indices(action_dim, action_dim)
        self.factor = nn.Linear(cfg.hidden[-1], len(self.rows))
        self.action_dim = action_dim

    def forward(self, obs: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        """``(B, 1)`` values and ``(B, d, d)`` lower-triangular L with a positive diagonal."""
        h = self.trunk(self.encoder(obs))
        entries = self.factor(h)
        diagonal = self.rows == self.cols
        entries = torch.where(diagonal, entries.clamp(-10.0, 5.0).exp(), entries)
        L = h.new_zeros(h.shape[0], self.action_dim, self.action_dim)
        L[:, self.rows, self.cols] = entries
        return self.value(h), L


def naf_q(value: torch.Tensor, L: torch.Tensor, mu: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
    """Q = V - 1/2 (a - mu)^T L L^T (a - mu), ``(B, 1)``."""
    u = torch.bmm(L.transpose(1, 2), (action - mu).unsqueeze(2))  # L^T (a - mu)
    return value - 0.5 * (u * u).sum(dim=(1, 2)).unsqueeze(1)


class NAF(OffPolicyAgent):
    """NAF agent (an :class:`~flipper_rl.agents.off_policy.OffPolicyAgent`).

    Its random streams: the replay's sampler, the exploration noise, the warm-up actions.
    """

    SEED_STREAMS = ("replay", "noise", "warmup")
    SAVED = ("actor", "head", "head_target", "optimizer", "noise")

    def build(self) -> None:
        c = self.cfg
        self.actor = build_actor(self.spec, self.action_dim, c.network).to(self.device)
        self.head = ValueHead(self.spec, self.action_dim, c.network, c.asymmetric_critic).to(self.device)
        self.head_target = make_target(self.head)
        self.optimizer = make_adam([*self.actor.parameters(), *self.head.parameters()], c.lr)
        self.noise = GaussianNoise(self.action_dim, np.random.default_rng(self.streams["noise"]),
                                   sigma=c.exploration_std)

    def policy(self) -> Policy:
        return Policy(self.actor, self.spec, self.low, self.high, self.cfg.network, "naf", self.env_id,
                      device=self.device)

    def q_values(self, obs: dict[str, torch.Tensor], action: torch.Tensor) -> torch.Tensor:
        """Q(s, a) of the quadratic model."""
        value, L = self.head(obs)
        return naf_q(value, L, self.actor(obs), action)

    def gradient_step(self, batch: Batch) -> dict[str, torch.Tensor]:
        """One NAF gradient step on ``batch``; returns detached scalar diagnostics."""
        with torch.no_grad():
            next_value, _ = self.head_target(batch.next_obs)  # max_a Q'(s', a) = V'(s')
        y = td_target(batch.rewards, batch.terminated, next_value, batch.discounts(self.cfg.gamma))
        q = self.q_values(batch.obs, batch.actions)
        loss = F.mse_loss(q, y)
        descend(self.optimizer, loss, clip=([*self.actor.parameters(), *self.head.parameters()],
                                            self.cfg.max_grad_norm))
        soft_update(self.head_target, self.head, self.cfg.tau)
        self.n_updates += 1
        return {"critic_loss": loss.detach(), "q_mean": q.detach().mean()}
