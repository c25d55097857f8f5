"""DQN with double Q-learning and a dueling head (Mnih et al. 2015; van Hasselt et al. 2016; Wang et al. 2016).

For discrete actions: the paper's future-work increment/decrement flipper moves
(``flipper_rl/FlipperStairsDiscrete-v0``, 9 actions) or any ``Discrete(n)`` env; the AT-D3QN of
Pan et al. (2023) uses this family on a similar tracked robot. Read top to bottom: the config;
the agent, which holds the online Q network, its target copy, one Adam, the replay memory and
an epsilon-greedy schedule. Per env step the run skeleton calls :meth:`DQN.act` (random with
probability epsilon, falling linearly from ``eps_start`` to ``eps_end`` over ``eps_decay_steps``,
else argmax Q), :meth:`DQN.observe` and :meth:`DQN.update`, which runs ``updates_per_step``
gradient steps (:meth:`DQN.gradient_step`):

1. target: y = r + gamma (1 - terminated) Q'(s', a*), with a* = argmax_a Q(s', a) from the
   *online* network (double: the target network only evaluates it) or from Q' (plain DQN);
2. loss: Huber(Q(s, a) - y), gradients clipped to ``max_grad_norm``;
3. every ``target_update_every`` gradient steps, Q' <- tau Q + (1 - tau) Q' (tau 1: a copy).

The action the agent hands the skeleton is the index as a one-element array; the deployed
policy is greedy in Q (:class:`~flipper_rl.agents.policies.discrete.DiscretePolicy`).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from gymnasium import spaces

from flipper_rl.agents.batch import Batch
from flipper_rl.agents.common import check_batch_fits, make_adam, make_target, soft_update, td_target
from flipper_rl.agents.heads import UpdateSchedule, run_updates
from flipper_rl.agents.networks import NetConfig, input_memory_format
from flipper_rl.agents.obs import ObsSpec, obs_to_tensors
from flipper_rl.agents.policies.discrete import DiscretePolicy, build_q_network, discrete_actions, greedy
from flipper_rl.agents.protocol import Transition
from flipper_rl.agents.replay import ReplayBuffer
from flipper_rl.validation import bounds, validate_fields


@dataclass
class DQNConfig:
    """DQN's own settings (the run's env and loop parts live in the run config)."""

    network: NetConfig = field(default_factory=NetConfig)
    """Architecture of the Q network (its ``hidden`` is the trunk before the head)."""
    lr: float = field(default=1e-4, metadata=bounds(gt=0, le=1))
    """Adam learning rate."""
    gamma: float = field(default=0.99, metadata=bounds(ge=0, le=1))
    """Discount factor."""
    batch_size: int = field(default=64, metadata=bounds(ge=1, le=65_536))
    """Minibatch size of each gradient update."""
    buffer_size: int = field(default=45000, metadata=bounds(ge=1, le=2_000_000))
    """Replay capacity in transitions."""
    learning_starts: int = field(default=1000, metadata=bounds(ge=0, le=1_000_000_000))
    """Env steps before the first gradient update."""
    updates_per_step: float = field(default=0.25, metadata=bounds(ge=0, le=64))
    """Gradient updates per env step (DQN's one every 4 steps: 0.25)."""
    target_update_every: int = field(default=500, metadata=bounds(ge=1, le=10_000_000))
    """Gradient steps between target updates."""
    tau: float = field(default=1.0, metadata=bounds(gt=0, le=1))
    """Target update rate (1: copy the online network)."""
    eps_start: float = field(default=1.0, metadata=bounds(ge=0, le=1))
    """Exploration probability at step 0."""
    eps_end: float = field(default=0.05, metadata=bounds(ge=0, le=1))
    """Exploration probability after ``eps_decay_steps``."""
    eps_decay_steps: int = field(default=10_000, metadata=bounds(ge=1, le=1_000_000_000))
    """Env steps of the linear fall of epsilon."""
    double: bool = True
    """Double Q-learning: the online network picks the target's action, the target network values it."""
    dueling: bool = True
    """Dueling head: Q = V + A - mean(A)."""
    max_grad_norm: float = field(default=10.0, metadata=bounds(gt=0, le=1e6))
    """Gradient norm clip of each update."""

    def __post_init__(self) -> None:
        validate_fields(self)  # a network that is not a NetConfig is refused here, by name
        check_batch_fits(self)


class DQN:
    """DQN agent (implements :class:`~flipper_rl.agents.protocol.Agent`).

    Args:
        config: DQN settings.
        spec: Observation layout (from the env's observation space).
        action_space: The env's ``Discrete(n)``.
        seeds: Seed sequence of the agent's draws (replay sampling, exploration).
        env_id: Gymnasium id of the training env (recorded in the policy).
        device: Torch device of the networks and batches.

    Raises:
        ValueError: An action space that is not ``Discrete(n)``.
    """

    ends_itself = False
    """Runs until the loop's ``total_steps``."""

    def __init__(self, config: DQNConfig, spec: ObsSpec, action_space: spaces.Space,
                 seeds: np.random.SeedSequence, env_id: str = "", device: str = "cpu") -> None:
        self.n_actions = discrete_actions(action_space)
        self.spec, self.cfg, self.env_id = spec, config, env_id
        self.device = torch.device(device)
        self.q = build_q_network(spec, self.n_actions, config.network, config.dueling).to(self.device)
        self.q_target = make_target(self.q)
        self.optimizer = make_adam(self.q.parameters(), config.lr)
        replay_ss, explore_ss = seeds.spawn(2)
        self.buffer = ReplayBuffer(spec, 1, config.buffer_size, seed=int(replay_ss.generate_state(1)[0]),
                                   memory_format=input_memory_format(config.network.net), device=self.device)
        self.rng = np.random.default_rng(explore_ss)
        self.schedule = UpdateSchedule(config.updates_per_step)
        self.steps, self.n_updates = 0, 0
        self.finished, self.milestone = False, False

    @property
    def epsilon(self) -> float:
        """Exploration probability at the current step (linear decay)."""
        c = self.cfg
        frac = min(self.steps / c.eps_decay_steps, 1.0)
        return c.eps_start + frac * (c.eps_end - c.eps_start)

    # --- the Agent protocol ---------------------------------------------------------------
    def begin_episode(self) -> dict | None:
        return None

    def act(self, obs: Any, env: Any = None) -> np.ndarray:
        """Epsilon-greedy action index, as a one-element float array (the replay's action)."""
        if self.rng.random() < self.epsilon:
            index = int(self.rng.integers(self.n_actions))
        else:
            index = int(greedy(self.q, obs_to_tensors(self.spec, obs, self.device))[0])
        return np.array([index], np.float32)

    def observe(self, t: Transition) -> None:
        self.buffer.add(t.obs, t.action, float(t.reward), t.next_obs, t.terminated, t.truncated,
                        t.env_index, t.first)
        self.steps += 1

    def update(self) -> dict[str, float]:
        """The due gradient steps once ``learning_starts`` steps are stored (mean metrics)."""
        if self.steps < self.cfg.learning_starts or len(self.buffer) < self.cfg.batch_size:
            return {}
        return run_updates(self.gradient_step, self.buffer, self.cfg.batch_size, self.schedule.due()) | {
            "epsilon": self.epsilon}

    def policy(self) -> DiscretePolicy:
        return DiscretePolicy(self.q, self.spec, self.cfg.network, "dqn", self.env_id, device=self.device)

    # --- the algorithm ----------------------------------------------------------------------
    def target_values(self, batch: Batch) -> torch.Tensor:
        """Q'(s', a*) with a* from the online network (double) or from Q' itself (step 1)."""
        with torch.no_grad():
            next_target = self.q_target(batch.next_obs)
            chooser = self.q(batch.next_obs) if self.cfg.double else next_target
            best = chooser.argmax(dim=1, keepdim=True)
            return next_target.gather(1, best)

    def gradient_step(self, batch: Batch) -> dict[str, torch.Tensor]:
        """One DQN gradient step on ``batch``; returns detached scalar diagnostics."""
        y = td_target(batch.rewards, batch.terminated, self.target_values(batch), self.cfg.gamma)
        q = self.q(batch.obs).gather(1, batch.actions.long())
        loss = F.smooth_l1_loss(q, y)
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(self.q.parameters(), self.cfg.max_grad_norm)
        self.optimizer.step()
        self.n_updates += 1
        if self.n_updates % self.cfg.target_update_every == 0:
            soft_update(self.q_target, self.q, self.cfg.tau)
        return {"td_loss": loss.detach(), "q_mean": q.detach().mean()}

    # --- checkpoints ------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """Networks, optimiser, replay, RNG and counters."""
        return {"q": self.q.state_dict(), "q_target": self.q_target.state_dict(),
                "optimizer": self.optimizer.state_dict(), "replay": self.buffer.state_dict(),
                "rng": self.rng.bit_generator.state, "steps": self.steps, "n_updates": self.n_updates,
                "update_credit": self.schedule.credit}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict` output (same architecture)."""
        self.q.load_state_dict(state["q"])
        self.q_target.load_state_dict(state["q_target"])
        self.optimizer.load_state_dict(copy.deepcopy(state["optimizer"]))
        self.buffer.load_state_dict(state["replay"])
        self.rng.bit_generator.state = state["rng"]
        self.steps, self.n_updates = int(state["steps"]), int(state["n_updates"])
        self.schedule.credit = float(state["update_credit"])
