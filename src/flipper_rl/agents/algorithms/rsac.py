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
count. Per train step t, as SAC (:mod:`flipper_rl.agents.algorithms.sac`, whose settings, streams and
temperature it takes over; the rest of the off-policy base too):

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

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from flipper_rl.agents.algorithms.sac import SAC, SACConfig
from flipper_rl.agents.common import descend, frozen, make_adam, make_target, soft_update, td_target
from flipper_rl.agents.heads import SquashedGaussianActor, Temperature, TwinCritic
from flipper_rl.agents.net_config import NetConfig
from flipper_rl.agents.obs import PRIVILEGED_KEY, obs_to_tensors
from flipper_rl.agents.off_policy import own_default
from flipper_rl.agents.policies.recurrent import (
    MEMORY_KEY,
    RecurrentActor,
    RecurrentPolicy,
    State,
    memory_spec,
    newest_frames,
    step_spec,
    window_memories,
)
from flipper_rl.agents.protocol import Transition
from flipper_rl.agents.seq_replay import SeqBatch, SequenceReplay
from flipper_rl.validation import bounds


@dataclass
class RSACConfig(SACConfig):
    """Recurrent SAC's own settings on top of SAC's (the run's env and loop parts live in the run config)."""

    UNSUPPORTED = {
        "n_step": "its windows learn from one-step targets",
        "augment_shift_px": "its sequence replay keeps one frame per step, unaugmented",
        "asymmetric_critic": "its critics always read the privileged state",
    }

    network: NetConfig = field(default_factory=lambda: NetConfig(critic_depth=False))
    """Architecture of the actor's encoder and head and of both critics (camera-free by default)."""
    asymmetric_critic: bool = True
    """The critics read the env's privileged state (always: the actor's memory is not a Markov state)."""
    lstm_hidden: int = field(default=64, metadata=bounds(ge=1, le=1024))
    """Width of the actor's LSTM state (its memory of the episode)."""
    burn_in: int = field(default=8, metadata=bounds(ge=0, le=256))
    """Steps before each train window that only warm the LSTM up (no gradient)."""
    train_len: int = field(default=16, metadata=bounds(ge=1, le=256))
    """Train steps per sampled window."""
    batch_size: int = field(default=16, metadata=bounds(ge=1, le=4096))
    """Windows (sequences) per gradient update; each has ``train_len`` train steps."""
    buffer_size: int = own_default("buffer_size", 45000)
    """Replay capacity in rows: one per step plus one per episode (~2.5 kB each on the stairs)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.burn_in + self.train_len + 1 > self.buffer_size:
            raise ValueError(f"burn_in={self.burn_in} + train_len={self.train_len} + 1 rows exceed "
                             f"buffer_size={self.buffer_size}: one window must fit the replay")


class RSAC(SAC):
    """Recurrent soft actor-critic agent (SAC's streams, temperature and off-policy base).

    Raises:
        ValueError: An observation without the privileged state.
    """

    one_episode_at_a_time = True
    """``act`` carries the memory of one episode in progress: the run needs ``num_envs=1``."""
    SAVED = ("actor", "log_std", "critic", "critic_target", "actor_opt", "critic_opt", "log_alpha", "alpha_opt",
             "gen")

    def build(self) -> None:
        c, spec = self.cfg, self.spec
        if PRIVILEGED_KEY not in {k.name for k in spec.keys}:
            raise ValueError(f"rsac's critics read the {PRIVILEGED_KEY!r} observation, which env_id={self.env_id!r} "
                             f"does not give (keys: {[k.name for k in spec.keys]}): make the env with "
                             "privileged=True (env_kwargs)")
        steps = step_spec(spec)
        self.gauss = SquashedGaussianActor(memory_spec(c.lstm_hidden), self.action_dim, c.network).to(self.device)
        self.actor = RecurrentActor(steps, self.action_dim, c.network, c.lstm_hidden,
                                    self.gauss.mean_actor).to(self.device)
        self.critic = TwinCritic(steps, self.action_dim, c.network, privileged=True).to(self.device)
        self.critic_target = make_target(self.critic)
        self.actor_opt = make_adam([*self.actor.parameters(), *self.gauss.log_std.parameters()], c.actor_lr)
        self.critic_opt = make_adam(self.critic.parameters(), c.critic_lr)
        self.temperature = Temperature(self.action_dim, c.initial_alpha, c.alpha_lr, c.autotune, self.device)
        self.gen = self.torch_stream("sample")
        self.state: State | None = None  # LSTM state of the episode in progress (None: zero)

    log_std = property(lambda self: self.gauss.log_std)  # saved under this name
    actor_spec = property(lambda self: self.actor.spec)  # what the actor reads: one step, no privileged state

    def make_replay(self) -> SequenceReplay:
        c = self.cfg
        return SequenceReplay(self.spec, self.action_dim, c.buffer_size, c.burn_in, c.train_len,
                              seed=int(self.streams["replay"].generate_state(1)[0]), device=self.device)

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
                return self.warmup_action()
            action, _ = self.gauss.sample({MEMORY_KEY: h}, self.gen)
        return action.float().cpu().numpy()[0]

    def observe(self, t: Transition) -> None:
        self.buffer.add(t.obs, t.action, float(t.reward), t.next_obs, t.terminated, t.done)
        self.steps += 1

    def policy(self) -> RecurrentPolicy:
        """The deterministic policy tanh(mu(h_t)) (shares the live weights; its own memory)."""
        return RecurrentPolicy(self.actor, self.spec, self.low, self.high, self.cfg.network, "rsac", self.env_id,
                               device=self.device)

    # --- the algorithm ----------------------------------------------------------------------
    def memories(self, batch: SeqBatch) -> torch.Tensor:
        """LSTM outputs ``(B, train_len + 1, hidden)`` at the train rows and the row after them:
        a burn-in unroll from zero without gradient, then the rest with gradient."""
        return window_memories(self.actor, batch.obs, batch.reset, self.cfg.burn_in)

    def gradient_step(self, batch: SeqBatch) -> dict[str, torch.Tensor]:
        """One RSAC gradient step on a batch of windows; returns detached scalar diagnostics."""
        b0, n_train = self.cfg.burn_in, self.cfg.train_len
        alpha = self.temperature.alpha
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
        descend(self.critic_opt, critic_loss)

        # 3. actor: through the head, the LSTM and the encoder, up the critics' soft value
        a, logp = self.gauss.sample(now, self.gen)
        with frozen(self.critic):
            actor_loss = mean(alpha * logp - self.critic.min_q(p, a))
        descend(self.actor_opt, actor_loss)
        metrics = {"critic_loss": critic_loss.detach(), "actor_loss": actor_loss.detach(),
                   "q_mean": mean(q1.detach()), "entropy": -mean(logp.detach()), "alpha": alpha[0],
                   "valid_steps": count}

        # 4. temperature
        metrics |= self.temperature.step(logp, mean)

        # 5. slow-moving critic targets
        soft_update(self.critic_target, self.critic, self.cfg.tau)
        self.n_updates += 1
        return metrics

    # --- checkpoints (at episode ends: the memory of an episode in progress is never saved) -------
    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict` output (same architecture and ``autotune``); no memory in progress."""
        super().load_state_dict(state)
        self.state = None
