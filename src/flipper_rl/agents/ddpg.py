"""DDPG (Lillicrap et al. 2016) as used by Paolo, Tai & Liu (2017), Algorithm 1.

Read top to bottom: the agent holds an actor mu(s) and a critic Q(s, a), each
with its own observation encoder, their target copies (theta' = theta at
start) and one Adam optimiser each. :meth:`DDPG.update` performs one gradient
step on a replay minibatch:

1. critic: minimise (Q(s, a) - y)^2 with y = r + gamma (1 - terminated) Q'(s', mu'(s')),
   where truncated transitions (time limit) keep bootstrapping;
2. actor: maximise Q(s, mu(s)) (gradients flow through the critic to the
   action only; the critic's weights are frozen for this backward);
3. targets: theta' <- tau theta + (1 - tau) theta' for both networks.

The online, synchronous loop of Algorithm 1 (act, store, sample, update,
interleaved) lives in :mod:`flipper_rl.training.trainer`; exploration noise in
:mod:`flipper_rl.agents.noise`. TD3 and other agents reuse the networks,
:func:`td_target`, :func:`~flipper_rl.agents.common.soft_update` and the replay.
"""

from __future__ import annotations

import contextlib
import copy
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from flipper_rl.agents.common import frozen, make_adam, make_target, soft_update
from flipper_rl.agents.config import AgentConfig
from flipper_rl.agents.networks import build_actor_critic, input_memory_format
from flipper_rl.agents.obs import ObsSpec
from flipper_rl.agents.replay import Batch


def td_target(rewards: torch.Tensor, terminated: torch.Tensor, next_q: torch.Tensor,
              gamma: float) -> torch.Tensor:
    """One-step TD target y = r + gamma (1 - terminated) Q'(s', a').

    Only true terminations (flip, goal) stop bootstrapping; a truncation at the
    time limit has ``terminated = 0`` and bootstraps from Q'.
    """
    return rewards + gamma * (1.0 - terminated) * next_q


class DDPG:
    """Deep deterministic policy gradient agent.

    Args:
        spec: Observation layout (from the env's observation space).
        action_dim: Number of action components (actions live in [-1, 1]).
        config: Network sizes, learning rates, tau, gamma, device, bf16 switch.

    Networks are initialised from torch's global RNG: seed it before construction.
    """

    def __init__(self, spec: ObsSpec, action_dim: int, config: AgentConfig) -> None:
        self.spec, self.action_dim, self.cfg = spec, action_dim, config
        self.device = torch.device(config.device)
        self.actor, self.critic = build_actor_critic(
            spec, action_dim, net=config.net, conv_filters=config.conv_filters,
            vector_dim=config.vector_dim, hidden=config.hidden, leaky_slope=config.leaky_slope)
        self.actor.to(self.device)
        self.critic.to(self.device)
        self.actor_target = make_target(self.actor)
        self.critic_target = make_target(self.critic)
        self.actor_opt = make_adam(self.actor.parameters(), config.actor_lr)
        self.critic_opt = make_adam(self.critic.parameters(), config.critic_lr)
        self.n_updates = 0

    @property
    def memory_format(self) -> torch.memory_format:
        """Layout the replay should give depth batches in."""
        return input_memory_format(self.cfg.net)

    def _autocast(self) -> contextlib.AbstractContextManager:
        if not self.cfg.amp_bf16:
            return contextlib.nullcontext()
        return torch.autocast(self.device.type, dtype=torch.bfloat16)

    @torch.inference_mode()
    def act(self, obs: dict[str, torch.Tensor]) -> np.ndarray:
        """Deterministic action mu(s) in [-1, 1] for a batch-of-one observation dict."""
        with self._autocast():
            action = self.actor(obs)
        return action.float().cpu().numpy()[0]

    def update(self, batch: Batch) -> dict[str, torch.Tensor]:
        """One DDPG gradient step on ``batch``; returns detached scalar diagnostics."""
        # 1. critic towards the TD target of the target networks
        with torch.no_grad(), self._autocast():
            next_q = self.critic_target(batch.next_obs, self.actor_target(batch.next_obs))
        y = td_target(batch.rewards, batch.terminated, next_q.float(), self.cfg.gamma)
        with self._autocast():
            q = self.critic(batch.obs, batch.actions).float()
        critic_loss = F.mse_loss(q, y)
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_opt.step()

        # 2. actor up the (just updated) critic's action gradient
        with frozen(self.critic), self._autocast():
            actor_loss = -self.critic(batch.obs, self.actor(batch.obs)).float().mean()
        self.actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward()
        self.actor_opt.step()

        # 3. slow-moving targets
        soft_update(self.critic_target, self.critic, self.cfg.tau)
        soft_update(self.actor_target, self.actor, self.cfg.tau)
        self.n_updates += 1
        return {"critic_loss": critic_loss.detach(), "actor_loss": actor_loss.detach(),
                "q_mean": q.detach().mean()}

    def state_dict(self) -> dict[str, Any]:
        """Networks, targets, optimisers and update counter."""
        return {
            "actor": self.actor.state_dict(), "critic": self.critic.state_dict(),
            "actor_target": self.actor_target.state_dict(),
            "critic_target": self.critic_target.state_dict(),
            "actor_opt": self.actor_opt.state_dict(), "critic_opt": self.critic_opt.state_dict(),
            "n_updates": self.n_updates,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict` output (same architecture)."""
        for name in ("actor", "critic", "actor_target", "critic_target"):
            getattr(self, name).load_state_dict(state[name])
        # optimisers keep the given tensors (no copy): copy so ``state`` stays untouched
        self.actor_opt.load_state_dict(copy.deepcopy(state["actor_opt"]))
        self.critic_opt.load_state_dict(copy.deepcopy(state["critic_opt"]))
        self.n_updates = int(state["n_updates"])
