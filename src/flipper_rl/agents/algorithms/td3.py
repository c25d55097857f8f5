"""TD3: twin delayed deep deterministic policy gradient (Fujimoto, van Hoof & Meger 2018).

DDPG's critic overestimates: the actor climbs Q's errors and the bootstrapped
target feeds them back. TD3 makes three changes to DDPG and keeps the rest.
Read top to bottom: the config; the agent, which holds a deterministic actor
mu(s), *two* critics Q1 and Q2 (each with its own encoder; one
:class:`~flipper_rl.agents.heads.TwinCritic`), target copies of all three, one
Adam for the actor and one for both critics, the replay memory and Gaussian
exploration noise. Per env step the run skeleton calls :meth:`TD3.act` (mu(s) +
N(0, exploration_std^2), or uniform random before ``learning_starts``),
:meth:`TD3.observe` and :meth:`TD3.update`, which runs ``updates_per_step``
gradient steps (:meth:`TD3.gradient_step`):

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
from 1.00 to 0.10 (docs/results.md).
``actor_delay_updates`` critic
steps come first, with the actor frozen: a fresh critic's gradient would otherwise first undo
what the starting policy knows.

The deployed policy is the actor (as DDPG's). The loop itself (seeding, logging,
evaluation, checkpoints) is the shared :mod:`flipper_rl.training.run`.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from gymnasium import spaces

from flipper_rl.agents.augment import augment_batch
from flipper_rl.agents.batch import Batch
from flipper_rl.agents.common import check_batch_fits, frozen, make_adam, make_target, soft_update, td_target
from flipper_rl.agents.heads import TwinCritic, UpdateSchedule, run_updates
from flipper_rl.agents.networks import NetConfig, build_actor, input_memory_format
from flipper_rl.agents.noise import GaussianNoise
from flipper_rl.agents.obs import PRIVILEGED_KEY, ObsSpec, obs_to_tensors
from flipper_rl.agents.policies.actor import Policy, action_bounds, load_policy
from flipper_rl.agents.protocol import Transition
from flipper_rl.agents.replay import ReplayBuffer
from flipper_rl.control.shipped import policy_path
from flipper_rl.storage import CheckpointError
from flipper_rl.validation import bounds, validate_fields


@dataclass
class TD3Config:
    """TD3's own settings (the run's env and loop parts live in the run config).

    Noise scales are in the agent's [-1, 1] action units.
    """

    network: NetConfig = field(default_factory=NetConfig)
    """Architecture of the actor and both critics (each has its own encoder)."""
    actor_lr: float = field(default=3e-4, metadata=bounds(gt=0, le=1))
    """Adam learning rate of the actor."""
    critic_lr: float = field(default=1e-3, metadata=bounds(gt=0, le=1))
    """Adam learning rate of the two critics."""
    tau: float = field(default=5e-3, metadata=bounds(gt=0, le=1))
    """Target-network soft-update rate: theta' <- tau theta + (1 - tau) theta'."""
    gamma: float = field(default=0.99, metadata=bounds(ge=0, le=1))
    """Discount factor."""
    n_step: int = field(default=1, metadata=bounds(ge=1, le=100))
    """Steps per TD target: r_t + ... + gamma^(m-1) r_(t+m-1) + gamma^m Q', m = n or fewer at an episode end."""
    batch_size: int = field(default=64, metadata=bounds(ge=1, le=65_536))
    """Minibatch size of each gradient update."""
    buffer_size: int = field(default=45000, metadata=bounds(ge=1, le=2_000_000))
    """Replay capacity in transitions (each holds 4-frame observations; ~2.6 kB on the stairs)."""
    learning_starts: int = field(default=1000, metadata=bounds(ge=0, le=1_000_000_000))
    """Env steps before the first gradient update."""
    updates_per_step: float = field(default=1.0, metadata=bounds(ge=0, le=64))
    """Gradient updates (critic steps) per env step (0.5 = one every 2 steps)."""
    random_warmup: bool = True
    """Uniform random actions until ``learning_starts`` (False: policy + noise from step 0)."""
    exploration_std: float = field(default=0.1, metadata=bounds(ge=0, le=10))
    """Std of the Gaussian noise added to mu(s) when acting."""
    target_noise_std: float = field(default=0.2, metadata=bounds(ge=0, le=10))
    """Std of the target policy smoothing noise on mu'(s')."""
    target_noise_clip: float = field(default=0.5, metadata=bounds(ge=0, le=10))
    """The smoothing noise is clipped to +- this before it is added."""
    policy_delay: int = field(default=2, metadata=bounds(ge=1, le=1000))
    """Critic steps per actor step (and per target update)."""
    augment_shift_px: int = field(default=0, metadata=bounds(ge=0, le=8))
    """DrQ random shift of the depth stacks in every update, up to this many pixels (0: off)."""
    asymmetric_critic: bool = False
    """The critics also see the env's privileged state (env_kwargs ``privileged=true``); the actor
    never does (Pinto et al. 2018)."""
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
        validate_fields(self)
        if not isinstance(self.network, NetConfig):
            raise ValueError(f"network={self.network!r} is not a NetConfig")
        if self.bc_alpha > 0 and not self.init_policy:
            raise ValueError(f"bc_alpha={self.bc_alpha} needs init_policy (the policy to stay near)")
        if self.bc_q_filter and self.bc_alpha <= 0:
            raise ValueError("bc_q_filter=True needs bc_alpha > 0 (a BC term to filter)")
        check_batch_fits(self)


def load_start_policy(spec_name: str, spec: ObsSpec, action_space: spaces.Box) -> Policy:
    """The policy a fine-tuning starts from, checked against the training env's spaces.

    Raises:
        ValueError: It cannot be loaded, or was trained on other observations or actions.
    """
    try:
        policy = load_policy(policy_path(spec_name))
    except (FileNotFoundError, CheckpointError) as exc:
        raise ValueError(f"init_policy={spec_name!r}: {exc}") from None
    if spec.without(PRIVILEGED_KEY) != policy.spec:
        raise ValueError(f"init_policy={spec_name!r} reads {[k.name for k in policy.spec.keys]} but the env gives "
                         f"{[k.name for k in spec.without(PRIVILEGED_KEY).keys]} (match proprioception=...)")
    low, high = action_bounds(action_space)
    if not (np.allclose(low, policy.low) and np.allclose(high, policy.high)):
        raise ValueError(f"init_policy={spec_name!r} acts in other bounds than the env's")
    return policy


class TD3:
    """TD3 agent (implements :class:`~flipper_rl.agents.protocol.Agent`).

    Args:
        config: TD3 settings.
        spec: Observation layout (from the env's observation space).
        action_space: The env's 1-D finite Box; the agent acts in [-1, 1] per component.
        seeds: Seed sequence of the agent's draws (replay sampling, exploration and smoothing
            noise, warm-up actions).
        env_id: Gymnasium id of the training env (recorded in the policy).
        device: Torch device of the networks and batches.

    Networks are initialised from torch's global RNG: the skeleton seeds it before construction.
    """

    ends_itself = False
    """Runs until the loop's ``total_steps``."""

    def __init__(self, config: TD3Config, spec: ObsSpec, action_space: spaces.Box,
                 seeds: np.random.SeedSequence, env_id: str = "", device: str = "cpu") -> None:
        self.low, self.high = action_bounds(action_space)
        action_dim = len(self.low)
        self.spec, self.action_dim, self.cfg, self.env_id = spec, action_dim, config, env_id
        self.device = torch.device(device)
        self.anchor = None  # the frozen starting policy of a fine-tuning (TD3+BC's behaviour)
        if config.init_policy:
            start = load_start_policy(config.init_policy, spec, action_space)
            self.actor = start.actor.to(self.device).train()
            self.actor_network = start.network
            if config.bc_alpha > 0:
                self.anchor = make_target(self.actor)
        else:
            self.actor = build_actor(spec, action_dim, config.network).to(self.device)
            self.actor_network = config.network
        self.critic = TwinCritic(spec, action_dim, config.network, config.asymmetric_critic).to(self.device)
        self.actor_target = make_target(self.actor)
        self.critic_target = make_target(self.critic)
        self.actor_opt = make_adam(self.actor.parameters(), config.actor_lr)
        self.critic_opt = make_adam(self.critic.parameters(), config.critic_lr)
        replay_ss, noise_ss, warmup_ss, smooth_ss = seeds.spawn(4)
        self.buffer = ReplayBuffer(spec, action_dim, config.buffer_size,
                                   seed=int(replay_ss.generate_state(1)[0]),
                                   memory_format=input_memory_format(config.network.net), device=self.device,
                                   n_step=config.n_step, gamma=config.gamma)
        self.noise = GaussianNoise(action_dim, np.random.default_rng(noise_ss), sigma=config.exploration_std)
        self.rng = np.random.default_rng(warmup_ss)
        # the smoothing noise has its own generator: reproducible, saved, and independent of torch's global RNG
        self.smooth_gen = torch.Generator(self.device).manual_seed(int(smooth_ss.generate_state(1)[0]))
        self.schedule = UpdateSchedule(config.updates_per_step)
        self.steps, self.n_updates = 0, 0
        self.finished, self.milestone = False, False

    # --- the Agent protocol ---------------------------------------------------------------
    def begin_episode(self) -> dict | None:
        self.noise.reset()
        return None

    def act(self, obs: Any, env: Any = None) -> np.ndarray:
        """Exploring action: uniform random during warm-up, else mu(s) + Gaussian noise, clipped to [-1, 1]."""
        if self.cfg.random_warmup and self.steps < self.cfg.learning_starts:
            return self.rng.uniform(-1.0, 1.0, self.action_dim).astype(np.float32)
        mu = self.deterministic(obs_to_tensors(self.spec, obs, self.device))
        return np.clip(mu + self.noise.sample(), -1.0, 1.0).astype(np.float32)

    def observe(self, t: Transition) -> None:
        self.buffer.add(t.obs, t.action, float(t.reward), t.next_obs, t.terminated, t.truncated,
                        t.env_index, t.first)
        self.steps += 1

    def update(self) -> dict[str, float]:
        """The due gradient steps once ``learning_starts`` steps are stored (mean metrics)."""
        if self.steps < self.cfg.learning_starts or len(self.buffer) < self.cfg.batch_size:
            return {}
        return run_updates(self.gradient_step, self.buffer, self.cfg.batch_size, self.schedule.due())

    def policy(self) -> Policy:
        return Policy(self.actor, self.spec, self.low, self.high, self.actor_network, "td3", self.env_id,
                      device=self.device)

    # --- the algorithm ----------------------------------------------------------------------
    @torch.inference_mode()
    def deterministic(self, obs: dict[str, torch.Tensor]) -> np.ndarray:
        """Deterministic action mu(s) in [-1, 1] for a batch-of-one observation dict."""
        return self.actor(obs).float().cpu().numpy()[0]

    def target_actions(self, next_obs: dict[str, torch.Tensor]) -> torch.Tensor:
        """Smoothed target actions clip(mu'(s') + clipped noise, -1, 1) (step 1)."""
        with torch.no_grad():
            a = self.actor_target(next_obs)
            noise = torch.randn(a.shape, generator=self.smooth_gen, device=a.device, dtype=a.dtype)
            noise = (noise * self.cfg.target_noise_std).clamp(-self.cfg.target_noise_clip, self.cfg.target_noise_clip)
            return (a + noise).clamp(-1.0, 1.0)

    def gradient_step(self, batch: Batch) -> dict[str, torch.Tensor]:
        """One TD3 gradient step on ``batch``; returns detached scalar diagnostics."""
        batch = augment_batch(batch, self.spec, self.cfg.augment_shift_px, self.smooth_gen)
        # 1.-2. clipped double-Q target on smoothed target actions
        with torch.no_grad():
            next_q = self.critic_target.min_q(batch.next_obs, self.target_actions(batch.next_obs))
        y = td_target(batch.rewards, batch.terminated, next_q, batch.discounts(self.cfg.gamma))
        # 3. both critics towards the one target
        q1, q2 = self.critic(batch.obs, batch.actions)
        critic_loss = F.mse_loss(q1, y) + F.mse_loss(q2, y)
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_opt.step()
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
        self.actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward()
        self.actor_opt.step()
        soft_update(self.critic_target, self.critic, self.cfg.tau)
        soft_update(self.actor_target, self.actor, self.cfg.tau)
        return metrics | {"actor_loss": actor_loss.detach()}

    # --- checkpoints ------------------------------------------------------------------------
    # The anchor is not saved: it is the starting policy, loaded again from init_policy.
    def state_dict(self) -> dict[str, Any]:
        """Networks, targets, optimisers, replay, noise, RNGs and counters."""
        return {
            "actor": self.actor.state_dict(), "critic": self.critic.state_dict(),
            "actor_target": self.actor_target.state_dict(), "critic_target": self.critic_target.state_dict(),
            "actor_opt": self.actor_opt.state_dict(), "critic_opt": self.critic_opt.state_dict(),
            "replay": self.buffer.state_dict(), "noise": self.noise.state_dict(),
            "rng": self.rng.bit_generator.state, "smooth_gen": self.smooth_gen.get_state(),
            "steps": self.steps, "n_updates": self.n_updates, "update_credit": self.schedule.credit,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict` output (same architecture)."""
        for name in ("actor", "critic", "actor_target", "critic_target"):
            getattr(self, name).load_state_dict(state[name])
        # optimisers keep the given tensors (no copy): copy so ``state`` stays untouched
        self.actor_opt.load_state_dict(copy.deepcopy(state["actor_opt"]))
        self.critic_opt.load_state_dict(copy.deepcopy(state["critic_opt"]))
        self.buffer.load_state_dict(state["replay"])
        self.noise.load_state_dict(state["noise"])
        self.rng.bit_generator.state = state["rng"]
        self.smooth_gen.set_state(state["smooth_gen"])
        self.steps, self.n_updates = int(state["steps"]), int(state["n_updates"])
        self.schedule.credit = float(state["update_credit"])
