"""DAgger (Ross, Gordon & Bagnell 2011) from the scripted expert: the ``climb`` preset.

The paper's future work lists "imitation RL": learn from a teacher's demonstrations first.
Here the teacher is :class:`~flipper_rl.control.reference.ScriptedController` (it reads the true
pose and the stair geometry), another reference controller or a trained policy named by the config's
``expert`` (the ``carry-student`` preset: the constrained RL teacher, which reads the privileged state),
or any controller given as ``expert`` (the ``distil`` algorithm gives its RL teacher,
:mod:`flipper_rl.agents.algorithms.distil`); the student is the paper's
actor network and sees only what a real robot has: the two depth cameras, the IMU, and (with
the env's ``proprioception``) its flipper angles and previous action. DAgger fixes plain behaviour cloning's compounding
errors: in round ``i`` the expert acts at a step with probability ``beta_decay ** i`` and the
student otherwise, every visited state is labelled with the expert's action (never the
executed one), and after ``episodes_per_iteration`` episodes the student is retrained on
everything gathered so far. The run ends after ``iterations`` rounds.

Terrains come from the run's training env (the ``climb`` preset: the ``train`` half of the
random flights; ``climb-multi``: ``multi-train``, the train half of every kind) and, for a
share ``standard_fraction`` of episodes, the ``standard`` flight; the ``heldout`` halves are
never visited in training.
"""

from __future__ import annotations

import copy
import itertools
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from torch import nn

from flipper_rl import ENV_ID, FLIPPER_ENV_IDS
from flipper_rl.agents.common import make_adam
from flipper_rl.agents.imitation import AuxTarget, DemoDataset, bc_epoch
from flipper_rl.agents.net_config import NetConfig
from flipper_rl.agents.networks import build_actor
from flipper_rl.agents.obs import PRIVILEGED_KEY, ObsSpec, obs_to_tensors
from flipper_rl.agents.policies.actor import Policy, action_bounds, load_start_policy
from flipper_rl.agents.protocol import Transition
from flipper_rl.control.reference import REFERENCE_CONTROLLERS, make_controller
from flipper_rl.sim.terrain.stairs import PRESETS
from flipper_rl.validation import bounds, validate_fields


@dataclass
class DAggerConfig:
    """DAgger's own settings (the run's env and loop parts live in the run config)."""

    RESUME_MAY_CHANGE = ("iterations",)
    """Fields a resumed run may change (more rounds)."""

    network: NetConfig = field(default_factory=NetConfig)
    """Architecture of the student actor."""
    iterations: int = field(default=12, metadata=bounds(ge=1, le=1000))
    """DAgger rounds (collect, aggregate, retrain)."""
    episodes_per_iteration: int = field(default=24, metadata=bounds(ge=1, le=10_000))
    """Episodes collected per round."""
    beta_decay: float = field(default=0.5, metadata=bounds(ge=0, le=1))
    """Probability that the expert, not the student, acts at a step: beta_decay ** round."""
    action_noise_std: float = field(default=0.1, metadata=bounds(ge=0, le=2))
    """Gaussian noise on executed actions (labels stay clean), for state diversity."""
    standard_fraction: float = field(default=0.25, metadata=bounds(ge=0, le=1))
    """Share of training episodes on the ``standard`` flight; the rest on the training env's terrain."""
    epochs_per_iteration: int = field(default=4, metadata=bounds(ge=1, le=1000))
    """Passes over the aggregated data per round."""
    batch_size: int = field(default=128, metadata=bounds(ge=1, le=65_536))
    """Minibatch size of the behaviour-cloning updates."""
    lr: float = field(default=1e-3, metadata=bounds(gt=0, lt=1))
    """Adam learning rate."""
    capacity: int = field(default=200_000, metadata=bounds(ge=1, le=2_000_000))
    """Most samples kept (oldest overwritten)."""
    augment_shift_px: int = field(default=0, metadata=bounds(ge=0, le=8))
    """DrQ random shift of the depth stacks in the behaviour-cloning minibatches (pixels; 0: off)."""
    aux_privileged_weight: float = field(default=0.0, metadata=bounds(ge=0, le=100))
    """Weight of an auxiliary loss: a linear head on the student's encoder features predicts the
    ``privileged`` state (standardised; :class:`~flipper_rl.agents.imitation.AuxTarget`), so that its
    features must carry what the expert reads from it (0: off; needs ``privileged=True``). The head is
    used in training only: the policy and its export are the actor alone."""
    expert: str = "scripted"
    """Who labels the states: a reference controller (``"scripted"``,
    :class:`~flipper_rl.control.reference.ScriptedController`, reads the true state) or a trained policy
    (a shipped name, a run directory or a checkpoint), for
    example a teacher that reads the ``privileged`` observation (the env must then give it:
    ``privileged=True``). The student never reads what the expert alone reads."""

    def __post_init__(self) -> None:
        validate_fields(self)  # a network that is not a NetConfig is refused here, by name


class PolicyExpert:
    """A trained policy as DAgger's expert (``reset``, ``act(obs, env)`` in [-1, 1]): its deterministic action.

    Args:
        name: A shipped policy's name, a run directory or a checkpoint.
        spec: The training env's observation layout (it must hold what the policy reads).
        action_space: The training env's action Box (the policy must act in its bounds).

    Raises:
        ValueError: It cannot be loaded, reads what the env does not give, or acts in other bounds.
    """

    def __init__(self, name: str, spec: ObsSpec, action_space: spaces.Box) -> None:
        self.policy = load_start_policy("expert", name, action_space)
        missing = [k.name for k in self.policy.spec.keys if k.name not in {key.name for key in spec.keys}]
        if missing:
            raise ValueError(f"expert={name!r} reads {missing}, which the training env does not give (for the "
                             "privileged state: privileged=True)")
        self.low, self.high = self.policy.low, self.policy.high

    def reset(self, seed: int | None = None) -> None:
        """The policy keeps no state between steps."""

    def act(self, obs: Any, env: Any = None) -> np.ndarray:
        action = self.policy(obs)  # in the env's bounds: back to [-1, 1], as the student learns it
        return (2.0 * (action - self.low) / (self.high - self.low) - 1.0).astype(np.float32)


class DAgger:
    """DAgger agent (implements :class:`~flipper_rl.agents.protocol.Agent`).

    Args:
        config: DAgger settings.
        spec: Observation layout.
        action_space: The env's action Box.
        seeds: Seed sequence of the agent's draws (flight choice, expert/student mixing, action
            noise, minibatch order).
        env_id: Gymnasium id of the training env: the stairs or the terrain env (the scripted expert
            reads its true state; another expert may run on any env).
        device: Torch device (behaviour cloning runs on the CPU here; kept for the protocol).
        expert: The controller whose actions label every state (``reset()``, ``act(obs, env)`` in
            [-1, 1]); None: the scripted controller.

    Raises:
        ValueError: Another env than those two, with the scripted expert; ``aux_privileged_weight`` > 0
            without the privileged observation.
    """

    needs_env = True
    """The expert reads the env's true state and the agent picks flights: one env in this process."""
    ends_itself = True
    """The run ends after ``iterations`` rounds."""
    one_episode_at_a_time = False
    """The student acts on each observation alone (but ``needs_env`` keeps the run to one env)."""

    def __init__(self, config: DAggerConfig, spec: ObsSpec, action_space: spaces.Box,
                 seeds: np.random.SeedSequence, env_id: str = ENV_ID, device: str = "cpu", expert: Any = None) -> None:
        reference = config.expert in REFERENCE_CONTROLLERS
        if expert is None and reference and env_id not in FLIPPER_ENV_IDS:
            raise ValueError(f"env_id={env_id!r}: dagger needs one of {', '.join(FLIPPER_ENV_IDS)} (its expert reads "
                             "the terrain's true state)")
        self.cfg, self.spec, self.env_id = config, spec, env_id
        self.low, self.high = action_bounds(action_space)
        self.rng = np.random.default_rng(seeds)
        self.build_student()
        if expert is None:
            # a reference controller's own draws (the random one's) from the run's seeds, never unseeded
            expert = (make_controller(config.expert, seed=int(seeds.generate_state(1)[0])) if reference
                      else PolicyExpert(config.expert, spec, action_space))
        self.expert = expert
        self.iteration, self.episodes_in_round = 0, 0
        self._label: np.ndarray | None = None
        self.finished, self.milestone = False, False

    # --- the student: what a subclass with another student changes (rdagger: a recurrent one) ---------
    def build_student(self) -> None:
        """The student actor, its optimiser and the aggregated dataset (a feed-forward actor on the stacks)."""
        config, spec = self.cfg, self.spec
        self.actor = build_actor(spec, len(self.low), config.network)
        self.actor.eval()
        self.aux = self._aux_target(config, spec)
        self.optimizer = make_adam(itertools.chain(self.actor.parameters(),
                                                   self.aux.head.parameters() if self.aux else ()), config.lr)
        self.dataset = DemoDataset(spec, len(self.low), config.capacity)

    def student_action(self, obs: Any) -> np.ndarray:
        """The student's action on ``obs`` in [-1, 1]."""
        with torch.inference_mode():
            return self.actor(obs_to_tensors(self.spec, obs)).numpy()[0]

    def store(self, t: Transition, label: np.ndarray) -> None:
        """Add the step's observation with the expert's label to the dataset."""
        self.dataset.add(t.obs, label)

    def fit_epoch(self) -> float:
        """One pass of behaviour cloning over the dataset; the mean action loss."""
        return bc_epoch(self.actor, self.optimizer, self.dataset, self.cfg.batch_size, self.rng,
                        self.cfg.augment_shift_px, self.aux)

    def dataset_size(self) -> int:
        """Samples (labelled steps) in the dataset."""
        return self.dataset.size

    def _aux_target(self, config: DAggerConfig, spec: ObsSpec) -> AuxTarget | None:
        if config.aux_privileged_weight == 0:
            return None
        privileged = next((k for k in spec.keys if k.name == PRIVILEGED_KEY), None)
        if privileged is None:
            raise ValueError(f"aux_privileged_weight={config.aux_privileged_weight} needs the "
                             f"{PRIVILEGED_KEY!r} observation: make the env with privileged=True (env_kwargs)")
        head = nn.Linear(self.actor.encoder.features_dim, privileged.shape[0])
        return AuxTarget(head, PRIVILEGED_KEY, config.aux_privileged_weight)

    @property
    def beta(self) -> float:
        """Probability that the expert acts at a step in the current round."""
        return self.cfg.beta_decay ** self.iteration

    # --- the Agent protocol ---------------------------------------------------------------
    def begin_episode(self) -> dict | None:
        self.expert.reset()
        return {"stairs": PRESETS["standard"]} if self.rng.random() < self.cfg.standard_fraction else None

    def act(self, obs: Any, env: Any) -> np.ndarray:
        """Label ``obs`` with the expert's action; execute the expert's or the student's, plus noise."""
        self._label = np.asarray(self.expert.act(obs, env), np.float32)
        if self.rng.random() < self.beta:
            action = self._label
        else:
            action = self.student_action(obs)
        noise = self.cfg.action_noise_std * self.rng.standard_normal(len(self.low))
        return np.clip(action + noise, -1.0, 1.0).astype(np.float32)

    def observe(self, t: Transition) -> None:
        if self._label is None:
            raise RuntimeError("observe() without act(): DAgger needs the expert's label of the state")
        self.store(t, self._label)  # the expert's label, not the executed action
        self._label = None
        if t.done:
            self.episodes_in_round += 1

    def update(self) -> dict[str, float]:
        """At the end of a round: retrain the student on everything gathered (a milestone)."""
        if self.episodes_in_round < self.cfg.episodes_per_iteration:
            return {}
        beta = self.beta
        loss = float("nan")
        for _ in range(self.cfg.epochs_per_iteration):
            loss = self.fit_epoch()
        self.iteration += 1
        self.episodes_in_round = 0
        self.milestone = True
        self.finished = self.iteration >= self.cfg.iterations
        stats = {"bc_loss": loss, "dataset_size": float(self.dataset_size()), "beta": beta,
                 "round": float(self.iteration)}
        return stats | ({"aux_loss": self.aux.last_loss} if self.aux else {})

    def policy(self) -> Policy:
        return Policy(self.actor, self.spec, self.low, self.high, self.cfg.network, "dagger", self.env_id)

    # --- checkpoints ------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        state = {"actor": self.actor.state_dict(), "optimizer": self.optimizer.state_dict(),
                 "dataset": self.dataset.state_dict(), "rng": self.rng.bit_generator.state,
                 "iteration": self.iteration, "episodes_in_round": self.episodes_in_round}
        return state | ({"aux_head": self.aux.head.state_dict()} if self.aux else {})

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.actor.load_state_dict(state["actor"])
        if self.aux:
            self.aux.head.load_state_dict(state["aux_head"])
        self.optimizer.load_state_dict(copy.deepcopy(state["optimizer"]))
        self.dataset.load_state_dict(state["dataset"])
        self.rng.bit_generator.state = state["rng"]
        self.iteration, self.episodes_in_round = int(state["iteration"]), int(state["episodes_in_round"])
        self.finished = self.iteration >= self.cfg.iterations  # a resume may have raised iterations
