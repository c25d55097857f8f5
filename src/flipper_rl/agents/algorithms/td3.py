"""TD3: twin delayed deep deterministic policy gradient (Fujimoto, van Hoof & Meger 2018).

DDPG's critic overestimates: the actor climbs Q's errors and the bootstrapped
target feeds them back. TD3 makes three changes to DDPG and keeps the rest.
Read top to bottom: the config (TD3's own settings; the shared ones are
:class:`~flipper_rl.agents.off_policy.OffPolicyConfig`'s); the agent, which builds a deterministic
actor mu(s), *two* critics Q1 and Q2 (each with its own encoder; one
:class:`~flipper_rl.agents.heads.TwinCritic`), target copies of all three, one
Adam for the actor and one for both critics, and Gaussian exploration noise. It explores with
mu(s) + N(0, exploration_std^2) (uniform random before ``learning_starts``); the
:class:`~flipper_rl.agents.off_policy.OffPolicyAgent` base stores transitions and runs
``updates_per_step`` gradient steps (:meth:`TD3.gradient_step`) per env step:

1. target policy smoothing: a' = clip(mu'(s') + clip(N(0, target_noise_std^2), +-target_noise_clip), -1, 1);
2. clipped double Q: y = r + gamma (1 - terminated) min(Q1'(s', a'), Q2'(s', a'));
3. critics: minimise (Q1(s, a) - y)^2 + (Q2(s, a) - y)^2;
4. every ``policy_delay``-th gradient step only: the actor maximises Q1(s, mu(s)) (critic
   frozen), then the targets of the actor and both critics move by tau (theta' <- tau theta
   + (1 - tau) theta').

Fine-tuning a trained policy (``init_policy``, e.g. the DAgger controller): the actor and its
target start as that policy's actor, and with ``bc_alpha`` > 0 the actor loss is TD3+BC's
(Fujimoto & Gu 2021) with the frozen starting policy pi_0 as the behaviour to stay near:
``-bc_alpha * Q1(s, mu(s)) / mean|Q1| + mean((mu(s) - pi_0(s))^2)``; Q is normalised so that
``bc_alpha`` weighs the two terms whatever the reward's scale. With ``bc_q_filter`` the BC term
counts only on the samples where the critics still rate the starting policy's action above the
actor's, min(Q1, Q2)(s, pi_0(s)) > min(Q1, Q2)(s, mu(s)) (the Q-filter of Nair et al. 2018): the
actor may leave the teacher where the critics have found better, and is pulled back where it has
drifted to worse. The clipped double-Q value, not Q1: the actor climbs Q1's errors, so a filter on
Q1 alone rated the drifting actor above the teacher on 90-95 % of the samples while its success fell
from 1.00 to 0.10 (docs/results-history.md).
``actor_delay_updates`` critic
steps come first, with the actor frozen: a fresh critic's gradient would otherwise first undo
what the starting policy knows.

The deployed policy is the actor (as DDPG's). The loop itself (seeding, logging,
evaluation, checkpoints) is the shared :mod:`flipper_rl.training.run`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch
import torch.nn.functional as F
from gymnasium import spaces

from flipper_rl.agents.batch import Batch
from flipper_rl.agents.common import descend, frozen, make_adam, make_target, soft_update, td_target
from flipper_rl.agents.gemm import update_kernels
from flipper_rl.agents.heads import TwinCritic
from flipper_rl.agents.networks import build_actor
from flipper_rl.agents.noise import GaussianNoise
from flipper_rl.agents.obs import PRIVILEGED_KEY, ObsSpec
from flipper_rl.agents.off_policy import OffPolicyAgent, OffPolicyConfig
from flipper_rl.agents.policies.actor import Policy, load_start_policy
from flipper_rl.validation import bounds


@dataclass
class TD3Config(OffPolicyConfig):
    """TD3's own settings (the shared replay settings are :class:`OffPolicyConfig`'s).

    Noise scales are in the agent's [-1, 1] action units.
    """

    actor_lr: float = field(default=3e-4, metadata=bounds(gt=0, le=1))
    """Adam learning rate of the actor."""
    critic_lr: float = field(default=1e-3, metadata=bounds(gt=0, le=1))
    """Adam learning rate of the two critics."""
    exploration_std: float = field(default=0.1, metadata=bounds(ge=0, le=10))
    """Std of the Gaussian noise added to mu(s) when acting."""
    target_noise_std: float = field(default=0.2, metadata=bounds(ge=0, le=10))
    """Std of the target policy smoothing noise on mu'(s')."""
    target_noise_clip: float = field(default=0.5, metadata=bounds(ge=0, le=10))
    """The smoothing noise is clipped to +- this before it is added."""
    policy_delay: int = field(default=2, metadata=bounds(ge=1, le=1000))
    """Critic steps per actor step (and per target update)."""
    init_policy: str | None = None
    """Start the actor from this policy: a shipped name (``pretrained-dagger``) or a checkpoint / run
    directory (None: a fresh actor). Its architecture replaces ``network``'s actor part."""
    bc_alpha: float = field(default=0.0, metadata=bounds(ge=0, le=1e6))
    """TD3+BC weight of the normalised Q term against staying near the starting policy (0: plain TD3;
    needs ``init_policy``)."""
    bc_q_filter: bool = False
    """Apply the BC term only where min(Q1, Q2) rates pi_0(s) above mu(s) (Nair et al. 2018; needs ``bc_alpha``)."""
    actor_delay_updates: int = field(default=0, metadata=bounds(ge=0, le=1_000_000_000))
    """Critic-only gradient steps before the actor learns (critic warm-up for a fine-tuning)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.bc_alpha > 0 and not self.init_policy:
            raise ValueError(f"bc_alpha={self.bc_alpha} needs init_policy (the policy to stay near)")
        if self.bc_q_filter and self.bc_alpha <= 0:
            raise ValueError("bc_q_filter=True needs bc_alpha > 0 (a BC term to filter)")


def _start_policy(spec_name: str, spec: ObsSpec, action_space: spaces.Box) -> Policy:
    """The policy a fine-tuning starts from, checked against the training env's spaces.

    Raises:
        ValueError: It cannot be loaded, or was trained on other observations or actions.
    """
    policy = load_start_policy("init_policy", spec_name, action_space)
    if spec.without(PRIVILEGED_KEY) != policy.spec:
        raise ValueError(f"init_policy={spec_name!r} reads {[k.name for k in policy.spec.keys]} but the env gives "
                         f"{[k.name for k in spec.without(PRIVILEGED_KEY).keys]} (match proprioception=...)")
    return policy


class TD3(OffPolicyAgent):
    """TD3 agent (an :class:`~flipper_rl.agents.off_policy.OffPolicyAgent`).

    Its random streams: the replay's sampler, the exploration noise, the warm-up actions, and a
    torch generator for the target smoothing noise (and the DrQ shifts).
    """

    SEED_STREAMS = ("replay", "noise", "warmup", "smooth")
    AUGMENT_GENERATOR = "smooth_gen"
    # The anchor is not saved: it is the starting policy, loaded again from init_policy.
    SAVED = ("actor", "critic", "actor_target", "critic_target", "actor_opt", "critic_opt", "noise", "smooth_gen")

    def build(self) -> None:
        c = self.cfg
        self.anchor = None  # the frozen starting policy of a fine-tuning (TD3+BC's behaviour)
        if c.init_policy:
            start = _start_policy(c.init_policy, self.spec, self.action_space)
            self.actor = start.actor.to(self.device).train()
            self.actor_network = start.network
            if c.bc_alpha > 0:
                self.anchor = make_target(self.actor)
        else:
            self.actor = build_actor(self.spec, self.action_dim, c.network).to(self.device)
            self.actor_network = c.network
        self.critic = TwinCritic(self.spec, self.action_dim, c.network, c.asymmetric_critic).to(self.device)
        self.actor_target = make_target(self.actor)
        self.critic_target = make_target(self.critic)
        self.actor_opt = make_adam(self.actor.parameters(), c.actor_lr)
        self.critic_opt = make_adam(self.critic.parameters(), c.critic_lr)
        self.noise = GaussianNoise(self.action_dim, np.random.default_rng(self.streams["noise"]),
                                   sigma=c.exploration_std)
        self.smooth_gen = self.torch_stream("smooth")

    def policy(self) -> Policy:
        return Policy(self.actor, self.spec, self.low, self.high, self.actor_network, "td3", self.env_id,
                      device=self.device)

    def target_actions(self, next_obs: dict[str, torch.Tensor]) -> torch.Tensor:
        """Smoothed target actions clip(mu'(s') + clipped noise, -1, 1) (step 1)."""
        with torch.no_grad():
            a = self.actor_target(next_obs)
            noise = torch.randn(a.shape, generator=self.smooth_gen, device=a.device, dtype=a.dtype)
            noise = (noise * self.cfg.target_noise_std).clamp(-self.cfg.target_noise_clip, self.cfg.target_noise_clip)
            return (a + noise).clamp(-1.0, 1.0)

    @update_kernels
    def gradient_step(self, batch: Batch) -> dict[str, torch.Tensor]:
        """One TD3 gradient step on ``batch``; returns detached scalar diagnostics."""
        # 1.-2. clipped double-Q target on smoothed target actions
        with torch.no_grad():
            next_q = self.critic_target.min_q(batch.next_obs, self.target_actions(batch.next_obs))
        y = td_target(batch.rewards, batch.terminated, next_q, batch.discounts(self.cfg.gamma))
        # 3. both critics towards the one target
        critic_loss, q1 = self.critic.td_loss(batch.obs, batch.actions, y)
        descend(self.critic_opt, critic_loss)
        self.n_updates += 1
        metrics = {"critic_loss": critic_loss.detach(), "q_mean": q1.detach().mean()}
        if self.n_updates % self.cfg.policy_delay or self.n_updates <= self.cfg.actor_delay_updates:
            return metrics

        # 4. delayed: the actor up Q1's action gradient (Q2 only guards the target), then the targets
        with frozen(self.critic.q1):
            mu = self.actor(batch.obs)
            q = self.critic.q1(batch.obs, mu)
        if self.anchor is None:
            actor_loss = -q.mean()
        else:  # TD3+BC around the starting policy
            with torch.no_grad():
                anchor_action = self.anchor(batch.obs)
            if self.cfg.bc_q_filter:  # imitate only where the critic still prefers the teacher
                with torch.no_grad():
                    keep = (self.critic.min_q(batch.obs, anchor_action) > self.critic.min_q(batch.obs, mu)).float()
                bc_loss = (((mu - anchor_action) ** 2).mean(-1, keepdim=True) * keep).mean()
                metrics["bc_kept"] = keep.mean()
            else:
                bc_loss = F.mse_loss(mu, anchor_action)
            actor_loss = -self.cfg.bc_alpha * q.mean() / q.abs().mean().detach().clamp_min(1e-6) + bc_loss
            metrics["bc_loss"] = bc_loss.detach()
        descend(self.actor_opt, actor_loss)
        soft_update(self.critic_target, self.critic, self.cfg.tau)
        soft_update(self.actor_target, self.actor, self.cfg.tau)
        return metrics | {"actor_loss": actor_loss.detach()}
