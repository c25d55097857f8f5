"""Recurrent SAC with an asymmetric critic: memory in the actor, the simulator's state in the critic.

The paper's future work "recurrent networks". The actor reads one depth frame per camera per
step (the newest of each stack the env returns), the IMU and the proprioception, and keeps an
LSTM memory of the episode instead of a 4-frame stack
(:class:`~flipper_rl.agents.policies.recurrent.RecurrentActor`: encoder -> LSTM -> tanh-squashed Gaussian
head; the head is a :class:`~flipper_rl.agents.heads.SquashedGaussianActor` over the LSTM
output). The critics are asymmetric (Pinto et al. 2018, "Asymmetric actor critic"): twin
feed-forward Q(p, a) on the env's privileged state p (``privileged=True``), camera-free by
default (``critic_depth=False``; with True they also read the newest frames). The privileged
state is Markov, so the critics need no memory, and only the actor is recurrent.

Experience is kept in arrival order (:class:`~flipper_rl.agents.seq_replay.SequenceReplay`)
and learnt from in windows of ``burn_in + train_len`` steps (R2D2, Kapturowski et al. 2019;
RDPG, Heess et al. 2015): the LSTM is unrolled from the zero state over the ``burn_in`` rows
without gradient (they only warm the memory up), then over the ``train_len`` train steps and
the next observation after them with gradient, giving h_t and h_{t+1} for every train step t.
Windows are padded and masked at episode boundaries; every loss is a mean over the steps that
count. Per train step t, as SAC (:mod:`flipper_rl.agents.algorithms.sac`):

1. soft target: a' ~ pi(.|h_{t+1}),
   y = r + gamma (1 - terminated) (min(Q1', Q2')(p_{t+1}, a') - alpha log pi(a'|h_{t+1}));
2. critics: minimise (Q1(p_t, a_t) - y)^2 + (Q2(p_t, a_t) - y)^2;
3. actor (encoder, LSTM and head; critics frozen): a~ ~ pi(.|h_t), minimise alpha log pi(a~|h_t) - min Q(p_t, a~);
4. temperature (``autotune``): minimise -log_alpha (log pi(a~|h_t) + target_entropy), target -action_dim;
5. critic targets: theta' <- tau theta + (1 - tau) theta'.

Acting keeps the LSTM state of the episode in progress: :meth:`RSAC.begin_episode` zeroes it,
and every :meth:`RSAC.act` advances it, also during the uniform random warm-up (so that the
memory is the episode's when sampling starts mid-episode). ``act`` is not told which env an
observation comes from, so only ``num_envs=1`` works (``one_episode_at_a_time``: the vector
collector refuses the agent). The deployed policy is tanh(mu(h_t)), kind ``"recurrent"``
(:class:`~flipper_rl.agents.policies.recurrent.RecurrentPolicy`).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from gymnasium import spaces

from flipper_rl.agents.common import check_batch_fits, frozen, make_adam, make_target, soft_update, td_target
from flipper_rl.agents.heads import SquashedGaussianActor, TwinCritic, UpdateSchedule, run_updates
from flipper_rl.agents.networks import NetConfig
from flipper_rl.agents.obs import PRIVILEGED_KEY, ObsSpec, obs_to_tensors
from flipper_rl.agents.policies.actor import action_bounds
from flipper_rl.agents.policies.recurrent import (
    MEMORY_KEY,
    RecurrentActor,
    RecurrentPolicy,
    State,
    memory_spec,
    newest_frames,
    step_spec,
)
from flipper_rl.agents.protocol import Transition
from flipper_rl.agents.seq_replay import SeqBatch, SequenceReplay
from flipper_rl.validation import bounds, validate_fields


@dataclass
class RSACConfig:
    """Recurrent SAC's own settings (the run's env and loop parts live in the run config)."""

    network: NetConfig = field(default_factory=lambda: NetConfig(critic_depth=False))
    """Architecture of the actor's encoder and head and of both critics (camera-free by default)."""
    lstm_hidden: int = field(default=64, metadata=bounds(ge=1, le=1024))
    """Width of the actor's LSTM state (its memory of the episode)."""
    burn_in: int = field(default=8, metadata=bounds(ge=0, le=256))
    """Steps before each train window that only warm the LSTM up (no gradient)."""
    train_len: int = field(default=16, metadata=bounds(ge=1, le=256))
    """Train steps per sampled window."""
    actor_lr: float = field(default=3e-4, metadata=bounds(gt=0, le=1))
    """Adam learning rate of the actor (encoder, LSTM and head)."""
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
    batch_size: int = field(default=16, metadata=bounds(ge=1, le=4096))
    """Windows (sequences) per gradient update; each has ``train_len`` train steps."""
    buffer_size: int = field(default=45000, metadata=bounds(ge=1, le=2_000_000))
    """Replay capacity in rows: one per step plus one per episode (~2.5 kB each on the stairs)."""
    learning_starts: int = field(default=1000, metadata=bounds(ge=0, le=1_000_000_000))
    """Env steps before the first gradient update."""
    updates_per_step: float = field(default=1.0, metadata=bounds(ge=0, le=64))
    """Gradient updates per env step (update-to-data ratio; 0.5 = one every 2 steps)."""
    random_warmup: bool = True
    """Uniform random actions until ``learning_starts`` (False: policy samples from step 0)."""

    def __post_init__(self) -> None:
        validate_fields(self)
        if not isinstance(self.network, NetConfig):
            raise ValueError(f"network={self.network!r} is not a NetConfig")
        check_batch_fits(self)
        if self.burn_in + self.train_len + 1 > self.buffer_size:
            raise ValueError(f"burn_in={self.burn_in} + train_len={self.train_len} + 1 rows exceed "
                             f"buffer_size={self.buffer_size}: one window must fit the replay")


class RSAC:
    """Recurrent soft actor-critic agent (implements :class:`~flipper_rl.agents.protocol.Agent`).

    Args:
        config: RSAC settings.
        spec: Observation layout; must hold the privileged state.
        action_space: The env's 1-D finite Box; the agent acts in [-1, 1] per component.
        seeds: Seed sequence of the agent's draws (replay sampling, policy samples, warm-up actions).
        env_id: Gymnasium id of the training env (recorded in the policy).
        device: Torch device of the networks and batches.

    Raises:
        ValueError: An observation without the privileged state.
    """

    ends_itself = False
    """Runs until the loop's ``total_steps``."""
    one_episode_at_a_time = True
    """``act`` carries the memory of one episode in progress: the run needs ``num_envs=1``."""

    def __init__(self, config: RSACConfig, spec: ObsSpec, action_space: spaces.Box,
                 seeds: np.random.SeedSequence, env_id: str = "", device: str = "cpu") -> None:
        if PRIVILEGED_KEY not in {k.name for k in spec.keys}:
            raise ValueError(f"rsac's critics read the {PRIVILEGED_KEY!r} observation, which env_id={env_id!r} "
                             f"does not give (keys: {[k.name for k in spec.keys]}): make the env with "
                             "privileged=True (env_kwargs)")
        self.low, self.high = action_bounds(action_space)
        action_dim = len(self.low)
        self.spec, self.action_dim, self.cfg, self.env_id = spec, action_dim, config, env_id
        self.device = torch.device(device)
        cfg, steps = config.network, step_spec(spec)
        self.actor_spec = steps.without(PRIVILEGED_KEY)
        self.gauss = SquashedGaussianActor(memory_spec(config.lstm_hidden), action_dim, cfg).to(self.device)
        self.actor = RecurrentActor(steps, action_dim, cfg, config.lstm_hidden, self.gauss.mean_actor).to(self.device)
        self.critic = TwinCritic(steps, action_dim, cfg, privileged=True).to(self.device)
        self.critic_target = make_target(self.critic)
        self.actor_opt = make_adam([*self.actor.parameters(), *self.gauss.log_std.parameters()], config.actor_lr)
        self.critic_opt = make_adam(self.critic.parameters(), config.critic_lr)
        self.target_entropy = -float(action_dim)
        self.log_alpha = torch.full((1,), math.log(config.initial_alpha), device=self.device,
                                    requires_grad=config.autotune)
        self.alpha_opt = make_adam([self.log_alpha], config.alpha_lr) if config.autotune else None
        replay_ss, sample_ss, warmup_ss = seeds.spawn(3)
        self.buffer = SequenceReplay(spec, action_dim, config.buffer_size, config.burn_in, config.train_len,
                                     seed=int(replay_ss.generate_state(1)[0]), device=self.device)
        self.gen = torch.Generator(self.device).manual_seed(int(sample_ss.generate_state(1)[0]))
        self.rng = np.random.default_rng(warmup_ss)
        self.schedule = UpdateSchedule(config.updates_per_step)
        self.state: State | None = None  # LSTM state of the episode in progress (None: zero)
        self.steps, self.n_updates = 0, 0
        self.finished, self.milestone = False, False

    @property
    def alpha(self) -> float:
        """Current entropy temperature."""
        return float(self.log_alpha.detach().exp())

    # --- the Agent protocol ---------------------------------------------------------------
    def begin_episode(self) -> dict | None:
        """A new episode: the memory starts from zero."""
        self.state = None
        return None

    def act(self, obs: Any, env: Any = None) -> np.ndarray:
        """Advance the memory by ``obs``; uniform random during warm-up, else a sample of pi(.|h_t)."""
        x = obs_to_tensors(self.actor_spec, newest_frames(self.spec, obs), self.device)
        with torch.inference_mode():
            h, self.state = self.actor.step(x, self.state)
            if self.cfg.random_warmup and self.steps < self.cfg.learning_starts:
                return self.rng.uniform(-1.0, 1.0, self.action_dim).astype(np.float32)
            action, _ = self.gauss.sample({MEMORY_KEY: h}, self.gen)
        return action.float().cpu().numpy()[0]

    def observe(self, t: Transition) -> None:
        self.buffer.add(t.obs, t.action, float(t.reward), t.next_obs, t.terminated, t.done)
        self.steps += 1

    def update(self) -> dict[str, float]:
        """The due gradient steps once ``learning_starts`` steps are stored (mean metrics)."""
        if self.steps < self.cfg.learning_starts or len(self.buffer) < self.cfg.batch_size:
            return {}
        return run_updates(self.gradient_step, self.buffer, self.cfg.batch_size, self.schedule.due())

    def policy(self) -> RecurrentPolicy:
        """The deterministic policy tanh(mu(h_t)) (shares the live weights; its own memory)."""
        return RecurrentPolicy(self.actor, self.spec, self.low, self.high, self.cfg.network, "rsac", self.env_id,
                               device=self.device)

    # --- the algorithm ----------------------------------------------------------------------
    def memories(self, batch: SeqBatch) -> torch.Tensor:
        """LSTM outputs ``(B, train_len + 1, hidden)`` at the train rows and the row after them:
        a burn-in unroll from zero without gradient, then the rest with gradient."""
        b0 = self.cfg.burn_in
        actor_obs = {k.name: batch.obs[k.name] for k in self.actor_spec.keys}
        with torch.no_grad():
            _, state = self.actor.unroll({k: v[:, :b0] for k, v in actor_obs.items()}, batch.reset[:, :b0],
                                         self.actor.zero_state(len(batch.reset), self.device))
        h, _ = self.actor.unroll({k: v[:, b0:] for k, v in actor_obs.items()}, batch.reset[:, b0:], state)
        return h

    def gradient_step(self, batch: SeqBatch) -> dict[str, torch.Tensor]:
        """One RSAC gradient step on a batch of windows; returns detached scalar diagnostics."""
        b0, n_train = self.cfg.burn_in, self.cfg.train_len
        alpha = self.log_alpha.detach().exp()
        h = self.memories(batch)
        now = {MEMORY_KEY: h[:, :-1].flatten(0, 1)}

        def rows(lo: int) -> dict[str, torch.Tensor]:  # the critics' inputs of rows lo ... lo + train_len - 1
            return {k: v[:, lo:lo + n_train].flatten(0, 1) for k, v in batch.obs.items()}

        p, p_next = rows(b0), rows(b0 + 1)
        actions, rewards, terminated = (x.flatten(0, 1) for x in (batch.actions, batch.rewards, batch.terminated))
        mask = batch.mask.flatten(0, 1)
        count = mask.sum().clamp(min=1.0)

        def mean(x: torch.Tensor) -> torch.Tensor:  # over the train steps that count
            return (x * mask).sum() / count

        # 1. soft target from pi(.|h_{t+1})
        with torch.no_grad():
            next_a, next_logp = self.gauss.sample({MEMORY_KEY: h[:, 1:].flatten(0, 1)}, self.gen)
            next_v = self.critic_target.min_q(p_next, next_a) - alpha * next_logp
        y = td_target(rewards, terminated, next_v, self.cfg.gamma)
        # 2. both critics towards the one target
        q1, q2 = self.critic(p, actions)
        critic_loss = mean((q1 - y).square()) + mean((q2 - y).square())
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_opt.step()

        # 3. actor: through the head, the LSTM and the encoder, up the critics' soft value
        a, logp = self.gauss.sample(now, self.gen)
        with frozen(self.critic):
            actor_loss = mean(alpha * logp - self.critic.min_q(p, a))
        self.actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward()
        self.actor_opt.step()
        metrics = {"critic_loss": critic_loss.detach(), "actor_loss": actor_loss.detach(),
                   "q_mean": mean(q1.detach()), "entropy": -mean(logp.detach()), "alpha": alpha[0],
                   "valid_steps": count}

        # 4. temperature
        if self.alpha_opt is not None:
            alpha_loss = -mean(self.log_alpha * (logp.detach() + self.target_entropy))
            self.alpha_opt.zero_grad(set_to_none=True)
            alpha_loss.backward()
            self.alpha_opt.step()
            metrics["alpha_loss"] = alpha_loss.detach()

        # 5. slow-moving critic targets
        soft_update(self.critic_target, self.critic, self.cfg.tau)
        self.n_updates += 1
        return metrics

    # --- checkpoints (at episode ends: the memory of an episode in progress is never saved) -------
    def state_dict(self) -> dict[str, Any]:
        """Networks, target, optimisers, temperature, replay, RNGs and counters."""
        return {
            "actor": self.actor.state_dict(), "log_std": self.gauss.log_std.state_dict(),
            "critic": self.critic.state_dict(), "critic_target": self.critic_target.state_dict(),
            "actor_opt": self.actor_opt.state_dict(), "critic_opt": self.critic_opt.state_dict(),
            "log_alpha": self.log_alpha.detach().clone(),
            "alpha_opt": None if self.alpha_opt is None else self.alpha_opt.state_dict(),
            "replay": self.buffer.state_dict(), "gen": self.gen.get_state(), "rng": self.rng.bit_generator.state,
            "steps": self.steps, "n_updates": self.n_updates, "update_credit": self.schedule.credit,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict` output (same architecture and ``autotune``)."""
        self.actor.load_state_dict(state["actor"])
        self.gauss.log_std.load_state_dict(state["log_std"])
        self.critic.load_state_dict(state["critic"])
        self.critic_target.load_state_dict(state["critic_target"])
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
        self.state = None
