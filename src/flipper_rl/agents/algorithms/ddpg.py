"""DDPG (Lillicrap et al. 2016) as used by Paolo, Tai & Liu (2017), Algorithm 1.

Read top to bottom: the config (DDPG's own settings; the shared ones, replay, warm-up,
n-step returns, augmentation and the asymmetric critic, are
:class:`~flipper_rl.agents.off_policy.OffPolicyConfig`'s); the agent, which builds an actor
mu(s) and a critic Q(s, a), each with its own observation encoder, their target copies
(theta' = theta at start), one Adam optimiser each and the exploration noise. It explores with
mu(s) + noise (the base's ``explore``; uniform random before ``learning_starts``, in the
:class:`~flipper_rl.agents.off_policy.OffPolicyAgent` base, which also stores transitions and
runs ``updates_per_step`` gradient steps per env step). One gradient step
(:meth:`DDPG.gradient_step`):

1. critic: minimise (Q(s, a) - y)^2 with y = r + gamma^m (1 - terminated) Q'(s', mu'(s')) (m = 1, or
   the n-step window's length), where truncated transitions (time limit) keep bootstrapping;
2. actor: maximise Q(s, mu(s)) (gradients flow through the critic to the
   action only; the critic's weights are frozen for this backward);
3. targets: theta' <- tau theta + (1 - tau) theta' for both networks.

This module is the template for a new algorithm (docs/algorithms.md). The loop itself (seeding,
logging, evaluation, checkpoints) is the shared :mod:`flipper_rl.training.run`; exploration noise
is :mod:`flipper_rl.agents.noise`.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import torch
import torch.nn.functional as F

from flipper_rl.agents.batch import Batch
from flipper_rl.agents.common import descend, frozen, make_adam, make_target, soft_update, td_target
from flipper_rl.agents.gemm import update_kernels
from flipper_rl.agents.networks import build_actor, build_critic
from flipper_rl.agents.noise import make_noise
from flipper_rl.agents.off_policy import OffPolicyAgent, OffPolicyConfig
from flipper_rl.agents.policies.actor import Policy
from flipper_rl.validation import bounds


@dataclass
class DDPGConfig(OffPolicyConfig):
    """DDPG's own settings (the shared replay settings are :class:`OffPolicyConfig`'s)."""

    actor_lr: float = field(default=1e-4, metadata=bounds(gt=0, le=1))
    """Adam learning rate of the actor."""
    critic_lr: float = field(default=1e-3, metadata=bounds(gt=0, le=1))
    """Adam learning rate of the critic."""
    noise: Literal["ou", "gaussian", "none"] = "ou"
    """Exploration noise added to the actor's [-1, 1] action."""
    noise_sigma: float = field(default=0.2, metadata=bounds(ge=0, le=10))
    """Noise scale (OU diffusion sigma, or Gaussian std)."""
    noise_theta: float = field(default=0.15, metadata=bounds(ge=0, le=10))
    """OU mean-reversion rate (``noise_theta * noise_dt`` at most 1, or the process oscillates)."""
    noise_dt: float = field(default=1.0, metadata=bounds(gt=0, le=10))
    """OU time step per env step."""
    noise_mu: float = field(default=0.0, metadata=bounds(ge=-1, le=1))
    """Noise mean."""
    amp_bf16: bool = False
    """bfloat16 autocast of network forwards. A speed-up only on CPUs with native bf16 (AVX512-BF16,
    AMX); on one without (the 2-core AMD EPYC, Zen 1, measured on 2026-12-16) the update ran at
    0.2x its float32 speed. Off by default; learning quality under it is not validated."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.noise_theta * self.noise_dt > 1:
            raise ValueError(f"noise_theta={self.noise_theta} with noise_dt={self.noise_dt}: their product "
                             "must be at most 1 (the OU step overshoots its mean beyond that)")


class DDPG(OffPolicyAgent):
    """Deep deterministic policy gradient agent (an :class:`~flipper_rl.agents.off_policy.OffPolicyAgent`).

    Its random streams: the replay's sampler, the exploration noise, the warm-up actions.
    """

    SEED_STREAMS = ("replay", "noise", "warmup")
    SAVED = ("actor", "critic", "actor_target", "critic_target", "actor_opt", "critic_opt", "noise")

    def build(self) -> None:
        c = self.cfg
        self.actor = build_actor(self.spec, self.action_dim, c.network).to(self.device)
        self.critic = build_critic(self.spec, self.action_dim, c.network, c.asymmetric_critic).to(self.device)
        self.actor_target = make_target(self.actor)
        self.critic_target = make_target(self.critic)
        self.actor_opt = make_adam(self.actor.parameters(), c.actor_lr)
        self.critic_opt = make_adam(self.critic.parameters(), c.critic_lr)
        self.noise = make_noise(c.noise, self.action_dim, np.random.default_rng(self.streams["noise"]),
                                sigma=c.noise_sigma, theta=c.noise_theta, dt=c.noise_dt, mu=c.noise_mu)

    def _autocast(self) -> contextlib.AbstractContextManager:
        if not self.cfg.amp_bf16:
            return contextlib.nullcontext()
        return torch.autocast(self.device.type, dtype=torch.bfloat16)

    def policy(self) -> Policy:
        return Policy(self.actor, self.spec, self.low, self.high, self.cfg.network, "ddpg", self.env_id,
                      device=self.device)

    @torch.inference_mode()
    def deterministic(self, obs: dict[str, torch.Tensor]) -> np.ndarray:
        """Deterministic action mu(s) in [-1, 1] for a batch-of-one observation dict."""
        with self._autocast():
            action = self.actor(obs)
        return action.float().cpu().numpy()[0]

    @update_kernels
    def gradient_step(self, batch: Batch) -> dict[str, torch.Tensor]:
        """One DDPG gradient step on ``batch``; returns detached scalar diagnostics."""
        # 1. critic towards the TD target of the target networks
        with torch.no_grad(), self._autocast():
            next_q = self.critic_target(batch.next_obs, self.actor_target(batch.next_obs))
        y = td_target(batch.rewards, batch.terminated, next_q.float(), batch.discounts(self.cfg.gamma))
        with self._autocast():
            q = self.critic(batch.obs, batch.actions).float()
        critic_loss = F.mse_loss(q, y)
        descend(self.critic_opt, critic_loss)

        # 2. actor up the (just updated) critic's action gradient
        with frozen(self.critic), self._autocast():
            actor_loss = -self.critic(batch.obs, self.actor(batch.obs)).float().mean()
        descend(self.actor_opt, actor_loss)

        # 3. slow-moving targets
        soft_update(self.critic_target, self.critic, self.cfg.tau)
        soft_update(self.actor_target, self.actor, self.cfg.tau)
        self.n_updates += 1
        return {"critic_loss": critic_loss.detach(), "actor_loss": actor_loss.detach(),
                "q_mean": q.detach().mean()}
