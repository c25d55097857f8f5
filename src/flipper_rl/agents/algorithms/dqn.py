"""DQN with double Q-learning and a dueling head (Mnih et al. 2015; van Hasselt et al. 2016; Wang et al. 2016).

For discrete actions: the paper's future-work increment/decrement flipper moves
(``flipper_rl/FlipperStairsDiscrete-v0``, 9 actions) or any ``Discrete(n)`` env; the AT-D3QN of
Pan et al. (2023) uses this family on a similar tracked robot. Read top to bottom: the config
(DQN's own settings; the shared ones are :class:`~flipper_rl.agents.off_policy.OffPolicyConfig`'s);
the agent, which builds the online Q network, its target copy and one Adam, and explores
epsilon-greedily (random with probability epsilon, falling linearly from ``eps_start`` to
``eps_end`` over ``eps_decay_steps``, else argmax Q); the
:class:`~flipper_rl.agents.off_policy.OffPolicyAgent` base stores transitions and runs
``updates_per_step`` gradient steps (:meth:`DQN.gradient_step`) per env step:

1. target: y = r + gamma^m (1 - terminated) Q'(s', a*) (m = 1, or the n-step window's length),
   with a* = argmax_a Q(s', a) from the *online* network (double: the target network only
   evaluates it) or from Q' (plain DQN);
2. loss: Huber(Q(s, a) - y), gradients clipped to ``max_grad_norm``;
3. every ``target_update_every`` gradient steps, Q' <- tau Q + (1 - tau) Q' (tau 1: a copy).

The action the agent hands the skeleton is the index as a one-element array; the deployed
policy is greedy in Q (:class:`~flipper_rl.agents.policies.discrete.DiscretePolicy`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from gymnasium import spaces

from flipper_rl.agents.batch import Batch
from flipper_rl.agents.common import descend, make_adam, make_target, soft_update, td_target
from flipper_rl.agents.obs import obs_to_tensors
from flipper_rl.agents.off_policy import OffPolicyAgent, OffPolicyConfig, own_default
from flipper_rl.agents.policies.discrete import DiscretePolicy, build_q_network, discrete_actions, greedy
from flipper_rl.validation import bounds


@dataclass
class DQNConfig(OffPolicyConfig):
    """DQN's own settings (the shared replay settings are :class:`OffPolicyConfig`'s)."""

    UNSUPPORTED = {"asymmetric_critic": "its Q network is also its policy, which never reads the privileged state"}

    lr: float = field(default=1e-4, metadata=bounds(gt=0, le=1))
    """Adam learning rate."""
    updates_per_step: float = own_default("updates_per_step", 0.25)
    """Gradient updates per env step (DQN's one every 4 steps: 0.25)."""
    random_warmup: bool = False
    """Uniform random action indices until ``learning_starts`` (False: epsilon-greedy from step 0)."""
    target_update_every: int = field(default=500, metadata=bounds(ge=1, le=10_000_000))
    """Gradient steps between target updates."""
    tau: float = own_default("tau", 1.0)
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


class DQN(OffPolicyAgent):
    """DQN agent (an :class:`~flipper_rl.agents.off_policy.OffPolicyAgent` on a ``Discrete(n)`` env).

    Its random streams: the replay's sampler and the exploration draws (``warmup``: the epsilon
    coin and the random indices).

    Raises:
        ValueError: An action space that is not ``Discrete(n)``.
    """

    SAVED = ("q", "q_target", "optimizer")

    def action_layout(self, action_space: spaces.Space) -> int:
        """One stored action component: the index."""
        self.n_actions = discrete_actions(action_space)
        return 1

    def build(self) -> None:
        c = self.cfg
        self.q = build_q_network(self.spec, self.n_actions, c.network, c.dueling).to(self.device)
        self.q_target = make_target(self.q)
        self.optimizer = make_adam(self.q.parameters(), c.lr)

    @property
    def epsilon(self) -> float:
        """Exploration probability at the current step (linear decay)."""
        c = self.cfg
        frac = min(self.steps / c.eps_decay_steps, 1.0)
        return c.eps_start + frac * (c.eps_end - c.eps_start)

    def warmup_action(self) -> np.ndarray:
        """A uniform random action index, as a one-element float array (the replay's action)."""
        return np.array([int(self.rng.integers(self.n_actions))], np.float32)

    def explore(self, obs: Any) -> np.ndarray:
        """Epsilon-greedy action index, as a one-element float array (the replay's action)."""
        if self.rng.random() < self.epsilon:
            return self.warmup_action()
        return np.array([int(greedy(self.q, obs_to_tensors(self.spec, obs, self.device))[0])], np.float32)

    def update(self) -> dict[str, float]:
        """The due gradient steps (mean metrics) and the exploration probability."""
        metrics = super().update()
        return metrics | {"epsilon": self.epsilon} if self.learning() else metrics

    def policy(self) -> DiscretePolicy:
        return DiscretePolicy(self.q, self.spec, self.cfg.network, "dqn", self.env_id, device=self.device)

    def target_values(self, batch: Batch) -> torch.Tensor:
        """Q'(s', a*) with a* from the online network (double) or from Q' itself (step 1)."""
        with torch.no_grad():
            next_target = self.q_target(batch.next_obs)
            chooser = self.q(batch.next_obs) if self.cfg.double else next_target
            best = chooser.argmax(dim=1, keepdim=True)
            return next_target.gather(1, best)

    def gradient_step(self, batch: Batch) -> dict[str, torch.Tensor]:
        """One DQN gradient step on ``batch``; returns detached scalar diagnostics."""
        y = td_target(batch.rewards, batch.terminated, self.target_values(batch), batch.discounts(self.cfg.gamma))
        q = self.q(batch.obs).gather(1, batch.actions.long())
        loss = F.smooth_l1_loss(q, y)
        descend(self.optimizer, loss, clip=(self.q.parameters(), self.cfg.max_grad_norm))
        self.n_updates += 1
        if self.n_updates % self.cfg.target_update_every == 0:
            soft_update(self.q_target, self.q, self.cfg.tau)
        return {"td_loss": loss.detach(), "q_mean": q.detach().mean()}
