"""The seam between the run skeleton and every learning algorithm.

The skeleton (:mod:`flipper_rl.training.run`) owns the env loop, seeding,
logging, evaluation, checkpoints and resume; an algorithm owns only what it
learns. Each step it does, for any agent::

    options = agent.begin_episode()              # before each training reset
    action = agent.act(obs, env)                 # exploring, in [-1, 1]
    next_obs, reward, terminated, truncated, info = env.step(scale(action))
    agent.observe(Transition(obs, action, reward, next_obs, terminated, truncated, info))
    metrics = agent.update()                     # {} when the agent has nothing to do this step

and, at episode ends, evaluates ``agent.policy()`` when due (or when the agent
sets ``milestone``), and saves ``agent.state_dict()`` when a checkpoint is due.
Checkpoints are written only at episode ends, so an agent's state never has to
hold a half-finished episode of the env. An agent may end the run itself
(``finished``: e.g. DAgger after its last round).

An algorithm is one module with a config dataclass (an :class:`AgentConfig`) and a class
implementing :class:`Agent`, registered by name in :mod:`flipper_rl.agents.registry`; a
replay-based one subclasses :class:`~flipper_rl.agents.off_policy.OffPolicyAgent`, which
implements all of this but the algorithm's own parts. The protocols declare every attribute the
skeleton reads.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar, Protocol, runtime_checkable

import gymnasium as gym
import numpy as np

from flipper_rl.agents.policies.actor import Policy


@dataclass
class Transition:
    """One env step as the agent sees it (observations as the env returned them).

    Attributes:
        obs: Observation the action was chosen on.
        action: The executed action in the agent's [-1, 1] scale.
        reward: Reward of the step.
        next_obs: Observation after the step.
        terminated: The episode ended in a terminal state (no bootstrapping).
        truncated: The episode was cut by the time limit (bootstraps).
        info: The env's info dict of the step.
        env_index: Which env of a vectorised run took the step (0 with one env): the stream whose
            episode it continues, for a replay that links each step to its env's next one.
        first: The step starts an episode (``obs`` came from a reset): whatever that env's stream
            had in progress before (an episode cut by a resume) does not continue.
    """

    obs: Any
    action: np.ndarray
    reward: float
    next_obs: Any
    terminated: bool
    truncated: bool
    info: dict[str, Any]
    env_index: int = 0
    first: bool = False

    @property
    def done(self) -> bool:
        """The episode ended (terminated or truncated)."""
        return self.terminated or self.truncated


@runtime_checkable
class AgentConfig(Protocol):
    """What the skeleton reads of an algorithm's config dataclass (besides its fields, which it
    validates, saves in ``config.json`` and sets from ``--set``)."""

    RESUME_MAY_CHANGE: ClassVar[tuple[str, ...]]
    """Names of the fields a resumed run may change (e.g. DAgger's ``iterations``); every other
    field of a resumed run must equal the saved one."""


@runtime_checkable
class Agent(Protocol):
    """What the run skeleton drives.

    Construction: ``AgentClass(config, spec, action_space, seed_sequence, env_id, device)``; every random
    draw of the agent comes from ``seed_sequence`` (and torch's global RNG, seeded by the
    skeleton before construction, for network initialisation).
    """

    ends_itself: ClassVar[bool]
    """The agent has a budget of its own and sets ``finished`` (the run may then have no
    ``total_steps``)."""
    needs_env: ClassVar[bool]
    """``act`` reads the unwrapped env (its true state) or ``begin_episode`` returns reset options:
    the run steps one env in its own process."""
    one_episode_at_a_time: ClassVar[bool]
    """``act`` keeps state of the episode in progress (a recurrent memory) and is not told which
    env an observation comes from: the run steps one env."""
    finished: bool
    """True once the agent's own budget is spent (the run then ends)."""
    milestone: bool
    """Set by :meth:`update` at a natural evaluation point; the skeleton evaluates and clears it."""

    def begin_episode(self) -> dict | None:
        """Called before each training reset; returns ``reset`` options (or None)."""

    def act(self, obs: Any, env: gym.Env) -> np.ndarray:
        """Exploring action for ``obs``: in [-1, 1] for a Box env (the skeleton scales it to the
        bounds), the action index as a one-element array for a Discrete env; ``env`` is the
        unwrapped training env."""

    def observe(self, transition: Transition) -> None:
        """Record a step."""

    def update(self) -> dict[str, float]:
        """Learn what is due after the last observed step; returns named scalar metrics."""

    def policy(self) -> Policy:
        """The deployable deterministic policy as it stands (shares the live weights)."""

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue bit for bit (tensors, numbers, lists, dicts)."""

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict` output."""
