"""SAC: soft actor-critic with automatic entropy tuning (Haarnoja et al. 2018, "SAC and applications").

SAC maximises return plus the policy's entropy, E[sum_t r_t + alpha H(pi(.|s_t))],
with a stochastic policy, so exploration is part of the objective rather than
added noise. Read top to bottom: the config; the agent, which holds a
tanh-squashed Gaussian actor pi(a|s) (:class:`~flipper_rl.agents.heads.SquashedGaussianActor`:
a = tanh(mu(s) + sigma(s) eps)), two critics Q1, Q2 (each with its own encoder;
one :class:`~flipper_rl.agents.heads.TwinCritic`) and their target copy (no
target actor), the temperature alpha = exp(log_alpha), one Adam each for the
actor, the critics and log_alpha, the replay memory and one torch Generator for
every policy sample. Per env step the run skeleton calls :meth:`SAC.act` (a sample
of pi, or uniform random before ``learning_starts``), :meth:`SAC.observe` and
:meth:`SAC.update`, which runs ``updates_per_step`` gradient steps
(:meth:`SAC.gradient_step`):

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

import copy
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from gymnasium import spaces

from flipper_rl.agents.augment import augment_batch
from flipper_rl.agents.batch import Batch
from flipper_rl.agents.common import check_batch_fits, frozen, make_adam, make_target, soft_update, td_target
from flipper_rl.agents.heads import SquashedGaussianActor, TwinCritic, UpdateSchedule, run_updates
from flipper_rl.agents.networks import NetConfig, input_memory_format
from flipper_rl.agents.obs import ObsSpec, obs_to_tensors
from flipper_rl.agents.policies.actor import Policy, action_bounds
from flipper_rl.agents.protocol import Transition
from flipper_rl.agents.replay import ReplayBuffer
from flipper_rl.validation import bounds, validate_fields


@dataclass
class SACConfig:
    """SAC's own settings (the run's env and loop parts live in the run config)."""

    network: NetConfig = field(default_factory=NetConfig)
    """Architecture of the actor and both critics (each has its own encoder)."""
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
    """Uniform random actions until ``learning_starts`` (False: policy samples from step 0)."""
    augment_shift_px: int = field(default=0, metadata=bounds(ge=0, le=8))
    """DrQ random shift of the depth stacks in every update, up to this many pixels (0: off)."""
    asymmetric_critic: bool = False
    """The critics also see the env's privileged state (env_kwargs ``privileged=true``); the actor
    never does (Pinto et al. 2018)."""

    def __post_init__(self) -> None:
        validate_fields(self)
        if not isinstance(self.network, NetConfig):
            raise ValueError(f"network={self.network!r} is not a NetConfig")
        check_batch_fits(self)


class SAC:
    """Soft actor-critic agent (implements :class:`~flipper_rl.agents.protocol.Agent`).

    Args:
        config: SAC settings.
        spec: Observation layout (from the env's observation space).
        action_space: The env's 1-D finite Box; the agent acts in [-1, 1] per component.
        seeds: Seed sequence of the agent's draws (replay sampling, policy samples, warm-up actions).
        env_id: Gymnasium id of the training env (recorded in the policy).
        device: Torch device of the networks and batches.

    Networks are initialised from torch's global RNG: the skeleton seeds it before construction.
    """

    ends_itself = False
    """Runs until the loop's ``total_steps``."""

    def __init__(self, config: SACConfig, spec: ObsSpec, action_space: spaces.Box,
                 seeds: np.random.SeedSequence, env_id: str = "", device: str = "cpu") -> None:
        self.low, self.high = action_bounds(action_space)
        action_dim = len(self.low)
        self.spec, self.action_dim, self.cfg, self.env_id = spec, action_dim, config, env_id
        self.device = torch.device(device)
        self.actor = SquashedGaussianActor(spec, action_dim, config.network).to(self.device)
        self.critic = TwinCritic(spec, action_dim, config.network, config.asymmetric_critic).to(self.device)
        self.critic_target = make_target(self.critic)
        self.actor_opt = make_adam(self.actor.parameters(), config.actor_lr)
        self.critic_opt = make_adam(self.critic.parameters(), config.critic_lr)
        self.target_entropy = -float(action_dim)
        self.log_alpha = torch.full((1,), math.log(config.initial_alpha), device=self.device,
                                    requires_grad=config.autotune)
        self.alpha_opt = make_adam([self.log_alpha], config.alpha_lr) if config.autotune else None
        replay_ss, sample_ss, warmup_ss = seeds.spawn(3)
        self.buffer = ReplayBuffer(spec, action_dim, config.buffer_size,
                                   seed=int(replay_ss.generate_state(1)[0]),
                                   memory_format=input_memory_format(config.network.net), device=self.device,
                                   n_step=config.n_step, gamma=config.gamma)
        # every Gaussian draw of the policy (acting and updates) comes from here: reproducible and saved
        self.gen = torch.Generator(self.device).manual_seed(int(sample_ss.generate_state(1)[0]))
        self.rng = np.random.default_rng(warmup_ss)
        self.schedule = UpdateSchedule(config.updates_per_step)
        self.steps, self.n_updates = 0, 0
        self.finished, self.milestone = False, False

    @property
    def alpha(self) -> float:
        """Current entropy temperature."""
        return float(self.log_alpha.detach().exp())

    # --- the Agent protocol ---------------------------------------------------------------
    def begin_episode(self) -> dict | None:
        return None

    def act(self, obs: Any, env: Any = None) -> np.ndarray:
        """Exploring action: uniform random during warm-up, else a sample of pi(.|s)."""
        if self.cfg.random_warmup and self.steps < self.cfg.learning_starts:
            return self.rng.uniform(-1.0, 1.0, self.action_dim).astype(np.float32)
        with torch.inference_mode():
            action, _ = self.actor.sample(obs_to_tensors(self.spec, obs, self.device), self.gen)
        return action.float().cpu().numpy()[0]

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
        """The deterministic policy tanh(mu(s)): the actor's mean path, an ordinary Actor."""
        return Policy(self.actor.mean_actor, self.spec, self.low, self.high, self.cfg.network, "sac",
                      self.env_id, device=self.device)

    # --- the algorithm ----------------------------------------------------------------------
    @torch.inference_mode()
    def deterministic(self, obs: dict[str, torch.Tensor]) -> np.ndarray:
        """Deterministic action tanh(mu(s)) in [-1, 1] for a batch-of-one observation dict."""
        return self.actor(obs).float().cpu().numpy()[0]

    def gradient_step(self, batch: Batch) -> dict[str, torch.Tensor]:
        """One SAC gradient step on ``batch``; returns detached scalar diagnostics."""
        batch = augment_batch(batch, self.spec, self.cfg.augment_shift_px, self.gen)
        alpha = self.log_alpha.detach().exp()
        # 1. soft target: clipped double Q of a fresh next action, minus its entropy cost
        with torch.no_grad():
            next_a, next_logp = self.actor.sample(batch.next_obs, self.gen)
            next_v = self.critic_target.min_q(batch.next_obs, next_a) - alpha * next_logp
        y = td_target(batch.rewards, batch.terminated, next_v, batch.discounts(self.cfg.gamma))
        # 2. both critics towards the one target
        q1, q2 = self.critic(batch.obs, batch.actions)
        critic_loss = F.mse_loss(q1, y) + F.mse_loss(q2, y)
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_opt.step()

        # 3. actor: up the (just updated) critics' soft value of its own reparameterised sample
        a, logp = self.actor.sample(batch.obs, self.gen)
        with frozen(self.critic):
            actor_loss = (alpha * logp - self.critic.min_q(batch.obs, a)).mean()
        self.actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward()
        self.actor_opt.step()
        metrics = {"critic_loss": critic_loss.detach(), "actor_loss": actor_loss.detach(),
                   "q_mean": q1.detach().mean(), "entropy": -logp.detach().mean(), "alpha": alpha[0]}

        # 4. temperature: log alpha (not alpha) as the variable, so its step size does not shrink with alpha
        if self.alpha_opt is not None:
            alpha_loss = -(self.log_alpha * (logp.detach() + self.target_entropy)).mean()
            self.alpha_opt.zero_grad(set_to_none=True)
            alpha_loss.backward()
            self.alpha_opt.step()
            metrics["alpha_loss"] = alpha_loss.detach()

        # 5. slow-moving critic targets
        soft_update(self.critic_target, self.critic, self.cfg.tau)
        self.n_updates += 1
        return metrics

    # --- checkpoints ------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """Networks, target, optimisers, temperature, replay, RNGs and counters."""
        return {
            "actor": self.actor.state_dict(), "critic": self.critic.state_dict(),
            "critic_target": self.critic_target.state_dict(),
            "actor_opt": self.actor_opt.state_dict(), "critic_opt": self.critic_opt.state_dict(),
            "log_alpha": self.log_alpha.detach().clone(),
            "alpha_opt": None if self.alpha_opt is None else self.alpha_opt.state_dict(),
            "replay": self.buffer.state_dict(), "gen": self.gen.get_state(), "rng": self.rng.bit_generator.state,
            "steps": self.steps, "n_updates": self.n_updates, "update_credit": self.schedule.credit,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict` output (same architecture and ``autotune``)."""
        for name in ("actor", "critic", "critic_target"):
            getattr(self, name).load_state_dict(state[name])
        # optimisers keep the given tensors (no copy): copy so ``state`` stays untouched
        self.actor_opt.load_state_dict(copy.deepcopy(state["actor_opt"]))
        self.critic_opt.load_state_dict(copy.deepcopy(state["critic_opt"]))
        with torch.no_grad():
            self.log_alpha.copy_(state["log_alpha"])
        if self.alpha_opt is not None:
            self.alpha_opt.load_state_dict(copy.deepcopy(state["alpha_opt"]))
        self.buffer.load_state_dict(state["replay"])
        self.gen.set_state(state["gen"])
        self.rng.bit_generator.state = state["rng"]
        self.steps, self.n_updates = int(state["steps"]), int(state["n_updates"])
        self.schedule.credit = float(state["update_credit"])
