"""DAgger with a recurrent student: the paper's future work "recurrent networks", distilled.

The feed-forward camera student (:mod:`flipper_rl.agents.algorithms.dagger`) sees the last second: four
depth frames 0.25 s apart. Where the chair rolls towards the top edge of a descent across a landing,
every ray of the front camera (0.42 m ahead of the chassis centre, tilted 20 deg down, 43 deg high)
passes the edge from about 0.4 m before the centre reaches it and meets the lower floor, and a
depth image of a level floor does not change as the camera moves along it: in those last 0.4 m
(1.5-2 s at the approach speed) the student's input is the same image step after step, while the
teacher, which reads the distance to the edge, slows the belts from 0.9 to -0.7 just there
(docs/carry-mixed.md measures both). What tells the two apart is how long ago the edge left the view:
a memory.

Here the student is :class:`~flipper_rl.agents.policies.recurrent.RecurrentActor` (one depth frame per
camera per step, the IMU and the proprioception, an LSTM; the policy kind ``"recurrent"``, exported
with its memory as any recurrent SAC policy is). Everything else is DAgger's: the rounds, the expert
and its labels, beta mixing, the action noise, the episodes and their terrains. Only the student's
parts differ (:meth:`DAgger.build_student` and the methods beside it):

- the dataset is a :class:`~flipper_rl.agents.seq_replay.SequenceReplay` in arrival order, the expert's
  label stored as the step's action; each behaviour-cloning pass samples ``ceil(steps / (batch_size *
  train_len))`` windows of ``burn_in + train_len`` steps and minimises the squared error between the
  student's actions and the labels over the train steps of the window's episode (R2D2's burn-in:
  the first rows only warm the memory up);
- acting advances the student's memory at every step, also where the expert acts (beta), so that its
  memory is the episode's whoever drives; each episode starts from the zero state;
- ``augment_shift_px`` shifts each window's depth frames by one random offset per camera (the whole
  window alike, as DrQ shifts the frames of one stack alike).

``aux_privileged_weight`` is not offered (its head reads the feed-forward encoder's features).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from torch import nn

from flipper_rl.agents.algorithms.dagger import DAgger, DAggerConfig
from flipper_rl.agents.augment import random_shift
from flipper_rl.agents.common import make_adam
from flipper_rl.agents.obs import obs_to_tensors
from flipper_rl.agents.policies.recurrent import (
    MEMORY_KEY,
    RecurrentActor,
    RecurrentPolicy,
    State,
    newest_frames,
    step_spec,
    window_memories,
)
from flipper_rl.agents.protocol import Transition
from flipper_rl.agents.seq_replay import SequenceReplay
from flipper_rl.validation import bounds


@dataclass
class RDAggerConfig(DAggerConfig):
    """DAgger's settings and the recurrent student's (its memory, its windows)."""

    lstm_hidden: int = field(default=64, metadata=bounds(ge=1, le=1024))
    """Width of the student's LSTM state (its memory of the episode)."""
    burn_in: int = field(default=8, metadata=bounds(ge=0, le=256))
    """Steps before each train window that only warm the memory up (no gradient)."""
    train_len: int = field(default=16, metadata=bounds(ge=1, le=256))
    """Train steps per sampled window."""
    batch_size: int = field(default=16, metadata=bounds(ge=1, le=4096))
    """Windows per behaviour-cloning update; each has ``train_len`` train steps."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.aux_privileged_weight != 0:
            raise ValueError(f"aux_privileged_weight={self.aux_privileged_weight}; allowed: 0 with rdagger (the "
                             "head reads the feed-forward student's encoder features)")
        if self.burn_in + self.train_len + 1 > self.capacity:
            raise ValueError(f"burn_in={self.burn_in} + train_len={self.train_len} + 1 rows exceed "
                             f"capacity={self.capacity}: one window must fit the dataset")


class RDAgger(DAgger):
    """DAgger whose student is recurrent (module docstring)."""

    one_episode_at_a_time = True
    """``act`` carries the student's memory of one episode in progress: the run needs ``num_envs=1``."""

    def build_student(self) -> None:
        c = self.cfg
        steps = step_spec(self.spec)
        self.actor = RecurrentActor(steps, len(self.low), c.network, c.lstm_hidden).eval()
        self.aux = None
        self.optimizer = make_adam(self.actor.parameters(), c.lr)
        self.dataset = SequenceReplay(self.spec, len(self.low), c.capacity, c.burn_in, c.train_len,
                                      seed=int(self.rng.integers(2**63)))
        self.memory: State | None = None  # the student's LSTM state in the episode in progress

    def begin_episode(self) -> dict | None:
        """A new episode: the student's memory starts from zero."""
        self.memory = None
        return super().begin_episode()

    def act(self, obs: Any, env: Any) -> np.ndarray:
        """Advance the student's memory by ``obs`` (whoever acts), then DAgger's act."""
        x = obs_to_tensors(self.actor.spec, newest_frames(self.spec, obs))
        with torch.inference_mode():
            self._student, self.memory = self.actor(x, self.memory)
        return super().act(obs, env)

    def student_action(self, obs: Any) -> np.ndarray:
        return self._student.numpy()[0]  # computed by act() on this very observation

    def store(self, t: Transition, label: np.ndarray) -> None:
        self.dataset.add(t.obs, label, float(t.reward), t.next_obs, t.terminated, t.done)

    def dataset_size(self) -> int:
        return len(self.dataset)

    def fit_epoch(self) -> float:
        """``ceil(steps / (batch_size * train_len))`` updates on sampled windows; the mean masked action loss."""
        c = self.cfg
        updates = max(1, math.ceil(len(self.dataset) / (c.batch_size * c.train_len)))
        generator = torch.Generator().manual_seed(int(self.rng.integers(2**63))) if c.augment_shift_px else None
        stacks = {k.name for k in self.spec.stack_keys}
        losses = []
        self.actor.train()
        for _ in range(updates):
            batch = self.dataset.sample(c.batch_size)
            obs = batch.obs
            if generator is not None:  # one offset per window and camera: (B, S, 1, H, W) as (B, S, H, W)
                obs = {k: random_shift(v.squeeze(2), c.augment_shift_px, generator).unsqueeze(2)
                       if k in stacks else v for k, v in obs.items()}
            h = window_memories(self.actor, obs, batch.reset, c.burn_in)[:, :-1]  # the train rows
            predicted = self.actor.head({MEMORY_KEY: h.flatten(0, 1)})
            mask = batch.mask.flatten(0, 1)
            error = nn.functional.mse_loss(predicted, batch.actions.flatten(0, 1), reduction="none")
            loss = (error * mask).sum() / (mask.sum().clamp(min=1.0) * error.shape[1])
            self.optimizer.zero_grad(set_to_none=True)
            loss.backward()
            self.optimizer.step()
            losses.append(loss.item())
        self.actor.eval()
        return float(np.mean(losses))

    def policy(self) -> RecurrentPolicy:
        """The recurrent student (shares the live weights; its own memory)."""
        return RecurrentPolicy(self.actor, self.spec, self.low, self.high, self.cfg.network, "rdagger", self.env_id)

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore a checkpoint (taken at an episode's end: no memory in progress)."""
        super().load_state_dict(state)
        self.memory = None
