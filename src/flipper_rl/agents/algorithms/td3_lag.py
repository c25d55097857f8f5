"""TD3 with a Lagrange multiplier on the env's safety cost (:mod:`flipper_rl.agents.lagrange`): TD3 (and
TD3+BC from a trained policy, ``init_policy``) on the reward penalised by lambda times the step's cost, and
lambda following each episode's cost against ``cost_limit``. It fine-tunes a deterministic camera student
under the same constraint as its teacher (the ``carry-finetune`` preset), with the asymmetric critic
reading the privileged state."""

from __future__ import annotations

from dataclasses import dataclass

from flipper_rl.agents.algorithms.td3 import TD3, TD3Config
from flipper_rl.agents.lagrange import LagrangeConfig, LagrangianPenalty


@dataclass
class TD3LagConfig(LagrangeConfig, TD3Config):
    """TD3's settings and the constraint's."""


class TD3Lag(LagrangianPenalty, TD3):
    """TD3 on the reward penalised by lambda times the step's cost, lambda updated per episode."""

    SAVED = (*TD3.SAVED, "lagrange")
