"""DDPG (Lillicrap et al. 2016) as used by Paolo, Tai & Liu (2017), Algorithm 1.

Read top to bottom: the config; the agent, which holds an actor mu(s) and a
critic Q(s, a), each with its own observation encoder, their target copies
(theta' = theta at start), one Adam optimiser each, the replay memory and the
exploration noise. Per env step the run skeleton calls :meth:`DDPG.act`
(policy + noise, or uniform random before ``learning_starts``),
:meth:`DDPG.observe` (store the transition) and :meth:`DDPG.update`, which runs
``updates_per_step`` gradient steps (:meth:`DDPG.gradient_step`):

1. critic: minimise (Q(s, a) - y)^2 with y = r + gamma (1 - terminated) Q'(s', mu'(s')),
   where truncated transitions (time limit) keep bootstrapping;
2. actor: maximise Q(s, mu(s)) (gradients flow through the critic to the
   action only; the critic's weights are frozen for this backward);
3. targets: theta' <- tau theta + (1 - tau) theta' for both networks.

The loop itself (seeding, logging, evaluation, checkpoints) is the shared
:mod:`flipper_rl.training.run`; exploration noise is :mod:`flipper_rl.agents.noise`.
"""

from __future__ import annotations

import contextlib
import copy
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import torch
import torch.nn.functional as F
from gymnasium import spaces

from flipper_rl.agents.batch import Batch
from flipper_rl.agents.common import check_batch_fits, frozen, make_adam, make_target, soft_update, td_target  # noqa: F401
from flipper_rl.agents.networks import NetConfig, build_actor, build_critic, input_memory_format
from flipper_rl.agents.noise import make_noise
from flipper_rl.agents.obs import ObsSpec, obs_to_tensors
from flipper_rl.agents.policies.actor import Policy, action_bounds
from flipper_rl.agents.protocol import Transition
from flipper_rl.agents.replay import ReplayBuffer
from flipper_rl.validation import bounds, validate_fields


@dataclass
class DDPGConfig:
    """DDPG's own settings (the run's env and loop parts live in the run config)."""

    network: NetConfig = field(default_factory=NetConfig)
    """Architecture of the actor and the critic (each has its own encoder)."""
    actor_lr: float = field(default=1e-4, metadata=bounds(gt=0, le=1))
    """Adam learning rate of the actor."""
    critic_lr: float = field(default=1e-3, metadata=bounds(gt=0, le=1))
    """Adam learning rate of the critic."""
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
    """Gradient updates per env step (update-to-data ratio; 0.5 = one every 2 steps)."""
    random_warmup: bool = True
    """Uniform random actions until ``learning_starts`` (False: policy + noise from step 0)."""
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
    asymmetric_critic: bool = False
    """The critic also sees the env's privileged state (env_kwargs ``privileged=true``); the actor
    never does (Pinto et al. 2018)."""
    amp_bf16: bool = False
    """bfloat16 autocast of network forwards. A speed-up only on CPUs with native bf16 (AVX512-BF16,
    AMX); on one without (this project's 2-core AMD EPYC, Zen 1, in session 7) the update ran at
    0.2x its float32 speed. Off by default; learning quality under it is not validated."""

    def __post_init__(self) -> None:
        validate_fields(self)
        if not isinstance(self.network, NetConfig):
            raise ValueError(f"network={self.network!r} is not a NetConfig")
        check_batch_fits(self)
        if self.noise_theta * self.noise_dt > 1:
            raise ValueError(f"noise_theta={self.noise_theta} with noise_dt={self.noise_dt}: their product "
                             "must be at most 1 (the OU step overshoots its mean beyond that)")


class DDPG:
    """Deep deterministic policy gradient agent (implements :class:`~flipper_rl.agents.protocol.Agent`).

    Args:
        config: DDPG settings.
        spec: Observation layout (from the env's observation space).
        action_space: The env's 1-D finite Box; the agent acts in [-1, 1] per component and the
            skeleton (and the deployed policy) rescale to the Box.
        seeds: Seed sequence of the agent's draws (replay sampling, noise, warm-up actions).
        env_id: Gymnasium id of the training env (recorded in the policy).
        device: Torch device of the networks and batches.

    Networks are initialised from torch's global RNG: the skeleton seeds it before construction.
    """

    ends_itself = False
    """Runs until the loop's ``total_steps``."""

    def __init__(self, config: DDPGConfig, spec: ObsSpec, action_space: spaces.Box,
                 seeds: np.random.SeedSequence, env_id: str = "", device: str = "cpu") -> None:
        self.low, self.high = action_bounds(action_space)
        action_dim = len(self.low)
        self.spec, self.action_dim, self.cfg, self.env_id = spec, action_dim, config, env_id
        self.device = torch.device(device)
        self.actor = build_actor(spec, action_dim, config.network).to(self.device)
        self.critic = build_critic(spec, action_dim, config.network, config.asymmetric_critic).to(self.device)
        self.actor_target = make_target(self.actor)
        self.critic_target = make_target(self.critic)
        self.actor_opt = make_adam(self.actor.parameters(), config.actor_lr)
        self.critic_opt = make_adam(self.critic.parameters(), config.critic_lr)
        replay_ss, noise_ss, warmup_ss = seeds.spawn(3)
        self.buffer = ReplayBuffer(spec, action_dim, config.buffer_size,
                                   seed=int(replay_ss.generate_state(1)[0]),
                                   memory_format=self.memory_format, device=self.device,
                                   n_step=config.n_step, gamma=config.gamma)
        self.noise = make_noise(config.noise, action_dim, np.random.default_rng(noise_ss),
                                sigma=config.noise_sigma, theta=config.noise_theta, dt=config.noise_dt,
                                mu=config.noise_mu)
        self.rng = np.random.default_rng(warmup_ss)
        self.steps, self.n_updates, self.update_credit = 0, 0, 0.0
        self.finished, self.milestone = False, False

    @property
    def memory_format(self) -> torch.memory_format:
        """Layout the replay should give depth batches in."""
        return input_memory_format(self.cfg.network.net)

    def _autocast(self) -> contextlib.AbstractContextManager:
        if not self.cfg.amp_bf16:
            return contextlib.nullcontext()
        return torch.autocast(self.device.type, dtype=torch.bfloat16)

    # --- the Agent protocol ---------------------------------------------------------------
    def begin_episode(self) -> dict | None:
        self.noise.reset()
        return None

    def act(self, obs: Any, env: Any = None) -> np.ndarray:
        """Exploring action: uniform random during warm-up, else mu(s) + noise, clipped to [-1, 1]."""
        if self.cfg.random_warmup and self.steps < self.cfg.learning_starts:
            return self.rng.uniform(-1.0, 1.0, self.action_dim).astype(np.float32)
        mu = self.deterministic(obs_to_tensors(self.spec, obs, self.device))
        return np.clip(mu + self.noise.sample(), -1.0, 1.0).astype(np.float32)

    def observe(self, t: Transition) -> None:
        self.buffer.add(t.obs, t.action, float(t.reward), t.next_obs, t.terminated, t.truncated,
                        t.env_index, t.first)
        self.steps += 1

    def update(self) -> dict[str, float]:
        """``updates_per_step`` gradient steps once ``learning_starts`` steps are stored (mean metrics)."""
        if self.steps < self.cfg.learning_starts or len(self.buffer) < self.cfg.batch_size:
            return {}
        self.update_credit += self.cfg.updates_per_step
        sums: dict[str, float] = {}
        n = 0
        while self.update_credit >= 1.0:
            for k, v in self.gradient_step(self.buffer.sample(self.cfg.batch_size)).items():
                sums[k] = sums.get(k, 0.0) + float(v)
            self.update_credit -= 1.0
            n += 1
        return {k: v / n for k, v in sums.items()} | ({"updates": float(n)} if n else {})

    def policy(self) -> Policy:
        return Policy(self.actor, self.spec, self.low, self.high, self.cfg.network, "ddpg", self.env_id,
                      device=self.device)

    # --- the algorithm ----------------------------------------------------------------------
    @torch.inference_mode()
    def deterministic(self, obs: dict[str, torch.Tensor]) -> np.ndarray:
        """Deterministic action mu(s) in [-1, 1] for a batch-of-one observation dict."""
        with self._autocast():
            action = self.actor(obs)
        return action.float().cpu().numpy()[0]

    def gradient_step(self, batch: Batch) -> dict[str, torch.Tensor]:
        """One DDPG gradient step on ``batch``; returns detached scalar diagnostics."""
        # 1. critic towards the TD target of the target networks
        with torch.no_grad(), self._autocast():
            next_q = self.critic_target(batch.next_obs, self.actor_target(batch.next_obs))
        y = td_target(batch.rewards, batch.terminated, next_q.float(), batch.discounts(self.cfg.gamma))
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

    # --- checkpoints ------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """Networks, targets, optimisers, replay, noise, warm-up RNG and counters."""
        return {
            "actor": self.actor.state_dict(), "critic": self.critic.state_dict(),
            "actor_target": self.actor_target.state_dict(),
            "critic_target": self.critic_target.state_dict(),
            "actor_opt": self.actor_opt.state_dict(), "critic_opt": self.critic_opt.state_dict(),
            "replay": self.buffer.state_dict(), "noise": self.noise.state_dict(),
            "rng": self.rng.bit_generator.state, "steps": self.steps, "n_updates": self.n_updates,
            "update_credit": self.update_credit,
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
        self.steps, self.n_updates = int(state["steps"]), int(state["n_updates"])
        self.update_credit = float(state["update_credit"])
