"""SAC: soft actor-critic with automatic entropy tuning (Haarnoja et al. 2018, "SAC and applications").

SAC maximises return plus the policy's entropy, E[sum_t r_t + alpha H(pi(.|s_t))],
with a stochastic policy, so exploration is part of the objective rather than
added noise. Read top to bottom: the config (SAC's own settings; the shared ones are
:class:`~flipper_rl.agents.off_policy.OffPolicyConfig`'s); the agent, which builds a
tanh-squashed Gaussian actor pi(a|s) (:class:`~flipper_rl.agents.heads.SquashedGaussianActor`:
a = tanh(mu(s) + sigma(s) eps)), two critics Q1, Q2 (each with its own encoder;
one :class:`~flipper_rl.agents.heads.TwinCritic`) and their target copy (no
target actor), the temperature alpha = exp(log_alpha) (:class:`~flipper_rl.agents.heads.Temperature`),
one Adam each for the actor, the critics and log_alpha, and one torch Generator for
every policy sample. It explores with samples of pi (uniform random before ``learning_starts``);
the :class:`~flipper_rl.agents.off_policy.OffPolicyAgent` base stores transitions and runs
``updates_per_step`` gradient steps (:meth:`SAC.gradient_step`) per env step:

1. soft target: a' ~ pi(.|s'), y = r + gamma (1 - terminated) (min(Q1'(s', a'), Q2'(s', a')) - alpha log pi(a'|s'));
2. critics: minimise (Q1(s, a) - y)^2 + (Q2(s, a) - y)^2;
3. actor: a~ ~ pi(.|s) reparameterised, minimise alpha log pi(a~|s) - min(Q1, Q2)(s, a~)
   (critics frozen; gradients reach the actor through a~ and log pi);
4. temperature (``autotune``): minimise -log_alpha (log pi(a~|s) + target_entropy) with
   target_entropy = -action_dim: alpha falls while the entropy is above the target, rises below;
5. critic targets: theta' <- tau theta + (1 - tau) theta'.

The deployed policy is deterministic: tanh(mu(s)), which is exactly the actor's
``mean_actor`` (an ordinary :class:`~flipper_rl.agents.networks.Actor`), so SAC
policies save and load like every other actor policy. The loop itself is the
shared :mod:`flipper_rl.training.run`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from flipper_rl.agents.batch import Batch
from flipper_rl.agents.common import descend, frozen, make_adam, make_target, soft_update, td_target
from flipper_rl.agents.gemm import update_kernels
from flipper_rl.agents.heads import SquashedGaussianActor, Temperature, TwinCritic
from flipper_rl.agents.obs import obs_to_tensors
from flipper_rl.agents.off_policy import OffPolicyAgent, OffPolicyConfig
from flipper_rl.agents.policies.actor import Policy
from flipper_rl.validation import bounds


@dataclass
class SACConfig(OffPolicyConfig):
    """SAC's own settings (the shared replay settings are :class:`OffPolicyConfig`'s)."""

    actor_lr: float = field(default=3e-4, metadata=bounds(gt=0, le=1))
    """Adam learning rate of the actor."""
    critic_lr: float = field(default=1e-3, metadata=bounds(gt=0, le=1))
    """Adam learning rate of the two critics."""
    alpha_lr: float = field(default=1e-3, metadata=bounds(gt=0, le=1))
    """Adam learning rate of log alpha (with ``autotune``)."""
    initial_alpha: float = field(default=1.0, metadata=bounds(gt=0, le=100))
    """Entropy temperature alpha at the start (all along without ``autotune``)."""
    autotune: bool = True
    """Tune alpha so the policy's entropy tracks the target -action_dim (False: alpha stays fixed)."""


class SAC(OffPolicyAgent):
    """Soft actor-critic agent (an :class:`~flipper_rl.agents.off_policy.OffPolicyAgent`).

    Its random streams: the replay's sampler, a torch generator for every Gaussian draw of the
    policy (acting and updates; the DrQ shifts too), the warm-up actions.
    """

    SEED_STREAMS = ("replay", "sample", "warmup")
    AUGMENT_GENERATOR = "gen"
    SAVED = ("actor", "critic", "critic_target", "actor_opt", "critic_opt", "log_alpha", "alpha_opt", "gen")

    def build(self) -> None:
        c = self.cfg
        self.actor = SquashedGaussianActor(self.spec, self.action_dim, c.network).to(self.device)
        self.critic = TwinCritic(self.spec, self.action_dim, c.network, c.asymmetric_critic).to(self.device)
        self.critic_target = make_target(self.critic)
        self.actor_opt = make_adam(self.actor.parameters(), c.actor_lr)
        self.critic_opt = make_adam(self.critic.parameters(), c.critic_lr)
        self.temperature = Temperature(self.action_dim, c.initial_alpha, c.alpha_lr, c.autotune, self.device)
        self.gen = self.torch_stream("sample")

    # the temperature's parts, under the names checkpoints and tests use
    log_alpha = property(lambda self: self.temperature.log_alpha)
    alpha_opt = property(lambda self: self.temperature.opt)
    target_entropy = property(lambda self: self.temperature.target_entropy)

    @property
    def alpha(self) -> float:
        """Current entropy temperature."""
        return float(self.temperature.alpha)

    def explore(self, obs: Any) -> np.ndarray:
        """A sample of pi(.|s)."""
        with torch.inference_mode():
            action, _ = self.actor.sample(obs_to_tensors(self.spec, obs, self.device), self.gen)
        return action.float().cpu().numpy()[0]

    def policy(self) -> Policy:
        """The deterministic policy tanh(mu(s)): the actor's mean path, an ordinary Actor."""
        return Policy(self.actor.mean_actor, self.spec, self.low, self.high, self.cfg.network, "sac",
                      self.env_id, device=self.device)

    @update_kernels
    def gradient_step(self, batch: Batch) -> dict[str, torch.Tensor]:
        """One SAC gradient step on ``batch``; returns detached scalar diagnostics."""
        alpha = self.temperature.alpha
        # 1. soft target: clipped double Q of a fresh next action, minus its entropy cost
        with torch.no_grad():
            next_a, next_logp = self.actor.sample(batch.next_obs, self.gen)
            next_v = self.critic_target.min_q(batch.next_obs, next_a) - alpha * next_logp
        y = td_target(batch.rewards, batch.terminated, next_v, batch.discounts(self.cfg.gamma))
        # 2. both critics towards the one target
        critic_loss, q1 = self.critic.td_loss(batch.obs, batch.actions, y)
        descend(self.critic_opt, critic_loss)

        # 3. actor: up the (just updated) critics' soft value of its own reparameterised sample
        a, logp = self.actor.sample(batch.obs, self.gen)
        with frozen(self.critic):
            actor_loss = (alpha * logp - self.critic.min_q(batch.obs, a)).mean()
        descend(self.actor_opt, actor_loss)
        metrics = {"critic_loss": critic_loss.detach(), "actor_loss": actor_loss.detach(),
                   "q_mean": q1.detach().mean(), "entropy": -logp.detach().mean(), "alpha": alpha[0]}

        # 4. temperature, 5. slow-moving critic targets
        metrics |= self.temperature.step(logp)
        soft_update(self.critic_target, self.critic, self.cfg.tau)
        self.n_updates += 1
        return metrics
