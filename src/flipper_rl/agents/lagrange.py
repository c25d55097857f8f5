"""A Lagrange multiplier on the env's safety cost for any off-policy agent: a constraint, not a fixed weight.

The constrained MDP (Altman 1999): maximise the return subject to E[sum_t c_t] <= ``cost_limit`` per
episode, where c_t is the env's ``info["cost"]`` (:mod:`flipper_rl.sim.costs`: tipping over, a chassis
tilted past 45 deg, a seat past 15 deg from level). Its Lagrangian max_pi min_{lambda >= 0}
E[sum r] - lambda (E[sum c] - limit) is solved as Reward Constrained Policy Optimization does it (Tessler,
Mankowitz and Mannor 2019): the policy learns on the penalised reward r - lambda c with the ordinary
algorithm, and lambda, on a slower timescale, follows the constraint's violation after every episode:
lambda <- clip(lambda + ``lambda_lr`` (C_episode - ``cost_limit``), 0, ``lambda_max``). While episodes
cost more than the limit the penalty grows; once they keep within it, it shrinks back, so the constraint
is met without a weight tuned by hand. (OmniSafe's and Safety Gym's Lagrangian baselines keep a separate
cost critic; penalising the stored reward instead keeps the replay and the update the algorithm's own.
The price: a stored transition carries the lambda of the step it was taken at.)

:class:`LagrangeConfig` holds the constraint's fields and :class:`LagrangianPenalty` the agent's part;
an algorithm's constrained form is the two put before it (``sac-lag``, ``td3-lag``). The multiplier, the
episodes' running costs and the last episodes' totals are part of the agent's state (its ``SAVED`` entry
``"lagrange"``), so a resumed run continues bit for bit. ``train/lambda`` and ``train/episode_cost`` are
logged.
"""

from __future__ import annotations

import dataclasses
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from flipper_rl.agents.protocol import Transition
from flipper_rl.validation import bounds

COST_KEY = "cost"
"""The info entry summed into an episode's cost."""


@dataclass
class LagrangeConfig:
    """The constraint's settings (a base put before the algorithm's config: its fields come last)."""

    cost_limit: float = field(default=1.0, metadata=bounds(ge=0, le=1e6))
    """The most an episode may cost on average (a sum of per-step costs, each 0-3)."""
    lambda_lr: float = field(default=0.05, metadata=bounds(gt=0, le=1e3))
    """Step of lambda per unit of an episode's cost over the limit."""
    lambda_init: float = field(default=0.0, metadata=bounds(ge=0, le=1e6))
    """lambda at the start."""
    lambda_max: float = field(default=100.0, metadata=bounds(gt=0, le=1e6))
    """The largest lambda: a bound on the penalty (a tip-over already costs the paper's 1000)."""


class Multiplier:
    """lambda and the cost of each env's episode in progress (checkpointed as the agent's state)."""

    def __init__(self, value: float, window: int = 20) -> None:
        self.value = float(value)
        self.running: dict[int, float] = {}
        self.recent: deque[float] = deque(maxlen=window)

    def state_dict(self) -> dict[str, Any]:
        return {"value": self.value, "running": dict(self.running), "recent": list(self.recent)}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.value = float(state["value"])
        self.running = {int(k): float(v) for k, v in state["running"].items()}
        self.recent.clear()
        self.recent.extend(float(c) for c in state["recent"])


class LagrangianPenalty:
    """The agent's part, put before an off-policy agent class: it stores the reward penalised by lambda
    times the step's cost, and updates lambda at every episode's end (its config: a
    :class:`LagrangeConfig`)."""

    def build(self) -> None:
        super().build()
        self.lagrange = Multiplier(self.cfg.lambda_init)

    @property
    def lagrange_multiplier(self) -> float:
        """The current lambda."""
        return self.lagrange.value

    def observe(self, t: Transition) -> None:
        cost = float(t.info.get(COST_KEY, 0.0))
        if not np.isfinite(cost) or cost < 0:
            raise ValueError(f"info[{COST_KEY!r}]={cost!r}; allowed: a finite cost >= 0 (the env's safety cost)")
        m, c = self.lagrange, self.cfg
        if t.first:
            m.running.pop(t.env_index, None)
        super().observe(dataclasses.replace(t, reward=float(t.reward) - m.value * cost))
        total = m.running.get(t.env_index, 0.0) + cost
        if t.done:
            m.running.pop(t.env_index, None)
            m.recent.append(total)
            m.value = float(np.clip(m.value + c.lambda_lr * (total - c.cost_limit), 0.0, c.lambda_max))
        else:
            m.running[t.env_index] = total

    def update(self) -> dict[str, float]:
        metrics = super().update()
        if metrics and self.lagrange.recent:
            metrics = {**metrics, "lambda": self.lagrange.value,
                       "episode_cost": float(np.mean(self.lagrange.recent))}
        return metrics
