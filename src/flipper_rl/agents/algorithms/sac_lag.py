"""SAC with a Lagrange multiplier on the env's safety cost (:mod:`flipper_rl.agents.lagrange`): the policy
learns with ordinary :class:`~flipper_rl.agents.algorithms.sac.SAC` on the reward penalised by lambda times
the step's cost, and lambda follows each episode's cost against ``cost_limit`` (the ``carry-teacher``
preset)."""

from __future__ import annotations

from dataclasses import dataclass

from flipper_rl.agents.algorithms.sac import SAC, SACConfig
from flipper_rl.agents.lagrange import COST_KEY, LagrangeConfig, LagrangianPenalty

__all__ = ["COST_KEY", "SACLag", "SACLagConfig"]


@dataclass
class SACLagConfig(LagrangeConfig, SACConfig):
    """SAC's settings and the constraint's."""


class SACLag(LagrangianPenalty, SAC):
    """SAC on the reward penalised by lambda times the step's cost, lambda updated per episode."""

    SAVED = (*SAC.SAVED, "lagrange")
