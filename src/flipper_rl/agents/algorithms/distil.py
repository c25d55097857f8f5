"""Teacher-student training from scratch: an RL teacher on the simulator's state, distilled into the
camera policy (Lee et al. 2020; Miki et al. 2022). The ``teacher-student`` preset.

No scripted controller takes part. Read top to bottom:

1. **The teacher** is :class:`~flipper_rl.agents.algorithms.sac.SAC` whose actor and critics read the
   privileged state (the robot's pose, velocities and the obstacle's geometry,
   :mod:`flipper_rl.sim.privileged`), the IMU and the proprioception, not the depth stacks
   (``teacher.network.actor_privileged``): small MLPs, whose updates cost a fraction of the camera
   actor's, and a replay without depth frames. It trains on the run's env until its last
   ``switch_window`` training episodes reached the goal at a rate of at least ``switch_success``
   without a flip (with ``switch_per_kind``, the last ``switch_window`` of every terrain kind it has
   met, each at that rate: on a mixture of kinds the easy ones would otherwise carry the rate), or
   ``teacher_steps`` env steps are spent. With ``switch_eval_terrains`` the window only calls a check:
   the teacher's deterministic policy on ``switch_eval_episodes`` fresh episodes of each of those terrains
   (each on its own env, the training env's arguments with the terrain changed), and the hand-over waits
   until every one of them reaches ``switch_success`` without a flip; after a failed check the teacher
   trains ``switch_window`` more episodes before the next one. Exploring training episodes overrate a
   teacher on terrain it has not seen (docs/results.md: 0.9 in its window, 0.47-0.58 on held-out flights).
2. **The student** is :class:`~flipper_rl.agents.algorithms.dagger.DAgger` with the teacher's
   deterministic action tanh(mu(s)) as the expert: the paper's camera actor, which sees only what a
   robot has (depth, IMU, proprioception), learns to act like the teacher in the states it visits
   itself. The run ends after the student's ``iterations`` rounds.

The switch happens between two episodes, after the teacher's last one has been logged, and a
checkpoint holds the phase, so a run resumes in either. :meth:`Distil.policy` is always the student (the
deployable policy); the teacher's progress is on the training curves (``train/success``,
``train/episode_return``, ``train/phase`` 0) and the student's on the evaluations at the end of each
of its rounds (``train/phase`` 1). The teacher itself stays in ``last.pt``: it reads the privileged
state, which no robot has.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from flipper_rl import ENV_ID
from flipper_rl.agents.algorithms.dagger import DAgger, DAggerConfig
from flipper_rl.agents.algorithms.sac import SAC, SACConfig
from flipper_rl.agents.net_config import NetConfig
from flipper_rl.agents.obs import ObsSpec, obs_to_tensors
from flipper_rl.agents.policies.actor import Policy, PolicyController
from flipper_rl.agents.protocol import Transition
from flipper_rl.control.evaluation import FLIP_KEYS, SUCCESS_KEYS, evaluate_env, info_flag
from flipper_rl.sim.terrain.catalogue import TERRAINS, env_id_for
from flipper_rl.validation import bounds, validate_fields


def _teacher_default() -> SACConfig:
    # MLPs sized like the `scratch` preset's critic. An update of these costs ~10 ms on this project's
    # 2-core CPU at batch 128 or 256 alike (per-op overhead, not arithmetic, profiled 2026-12-23), so
    # the batch is large and the updates per env step half
    return SACConfig(network=NetConfig(actor_privileged=True, critic_depth=False, vector_dim=32, hidden=(128, 128)),
                     asymmetric_critic=True, batch_size=256, buffer_size=100_000, learning_starts=2000, n_step=3,
                     updates_per_step=0.5)


@dataclass
class DistilConfig:
    """The teacher's settings, the switch between the phases, and the student's settings."""

    RESUME_MAY_CHANGE = ("student.iterations",)
    """Fields a resumed run may change (more student rounds)."""

    teacher: SACConfig = field(default_factory=_teacher_default)
    """The RL teacher (SAC; its actor reads the privileged state: ``network.actor_privileged``)."""
    teacher_steps: int = field(default=60_000, metadata=bounds(ge=1, le=100_000_000))
    """Most env steps the teacher trains for before the student takes over."""
    switch_success: float = field(default=0.9, metadata=bounds(ge=0, le=1))
    """The teacher hands over once this share of its last ``switch_window`` training episodes reached
    the goal without a flip (its exploring actions, so a lower bar than its deterministic policy's)."""
    switch_window: int = field(default=20, metadata=bounds(ge=1, le=10_000))
    """Training episodes the hand-over rate is measured over (per terrain kind with ``switch_per_kind``)."""
    switch_per_kind: bool = False
    """Measure the hand-over rate per terrain kind (the step info's ``terrain_kind``): the teacher hands
    over once its last ``switch_window`` episodes of every kind it has met reached ``switch_success``."""
    switch_eval_terrains: tuple[str, ...] = ()
    """Terrains the teacher is checked on before it hands over (empty: the training window decides alone)."""
    switch_eval_episodes: int = field(default=20, metadata=bounds(ge=1, le=10_000))
    """Episodes of each ``switch_eval_terrains`` terrain per check."""
    switch_eval_success: float | None = field(default=None, metadata=bounds(ge=0, le=1))
    """The share of each check terrain's episodes that must reach the goal without a flip (None:
    ``switch_success``): a margin over the bar a user scores the student by, since a check of a few tens of
    episodes passes a teacher a few points below its bar (docs/results.md: 19 of 20 for a teacher at 0.87)."""
    switch_eval_seed: int = field(default=20_000_000, metadata=bounds(ge=0, le=2**31 - 1))
    """Seed of the first check's first episode; each check takes the next ``switch_eval_episodes`` seeds
    (fresh episodes every time, so that repeated checks do not select a teacher for one set of episodes)."""
    student: DAggerConfig = field(default_factory=DAggerConfig)
    """The camera student (DAgger, with the teacher as its expert)."""

    def __post_init__(self) -> None:
        validate_fields(self)  # a teacher or student of another config type is refused here, by name
        bad = [t for t in self.switch_eval_terrains if t not in TERRAINS]
        if bad:
            raise ValueError(f"switch_eval_terrains={list(self.switch_eval_terrains)!r}: {bad} are not terrains; "
                             f"allowed: {sorted(TERRAINS)}")
        if self.student.network.actor_privileged:
            raise ValueError("student.network.actor_privileged=True: the student is the deployable camera policy "
                             "and may not read the privileged state; allowed: False")


class TeacherExpert:
    """The teacher's deterministic action as DAgger's expert (``reset``, ``act(obs, env)`` in [-1, 1])."""

    def __init__(self, teacher: SAC) -> None:
        self.teacher = teacher

    def reset(self, seed: int | None = None) -> None:
        """The teacher keeps no state between steps."""

    def act(self, obs: Any, env: Any = None) -> np.ndarray:
        t = self.teacher
        return t.deterministic(obs_to_tensors(t.spec, obs, t.device))


class Distil:
    """Teacher-student agent (implements :class:`~flipper_rl.agents.protocol.Agent`): the teacher's SAC
    until the hand-over, then the student's DAgger.

    Args:
        config: The two phases' settings.
        spec: Observation layout (the env must carry the privileged state: ``privileged=True``).
        action_space: The env's action Box.
        seeds: Seed sequence, spawned into the teacher's and the student's.
        env_id: Gymnasium id of the training env.
        device: Torch device.
    """

    ends_itself = True
    """The run ends after the student's last round."""
    needs_env = True
    """The student picks flights (reset options), as DAgger does: one env in this process."""
    one_episode_at_a_time = False
    """Both phases act on each observation alone."""

    def __init__(self, config: DistilConfig, spec: ObsSpec, action_space: spaces.Box,
                 seeds: np.random.SeedSequence, env_id: str = ENV_ID, device: str = "cpu") -> None:
        self.cfg = config
        teacher_ss, student_ss = seeds.spawn(2)
        net = config.teacher.network
        # a teacher that reads no depth stores none: its replay holds the vectors alone
        teacher_spec = spec.without(*(k.name for k in spec.stack_keys)) if (
            net.actor_privileged and not net.critic_depth) else spec
        self.teacher = SAC(config.teacher, teacher_spec, action_space, teacher_ss, env_id, device)
        self.student = DAgger(config.student, spec, action_space, student_ss, env_id, device,
                              expert=TeacherExpert(self.teacher))
        self.phase = "teacher"
        self.recent: dict[str, deque[bool]] = {}
        """Outcomes of the teacher's last training episodes, by terrain kind ("all" unless per kind)."""
        self.hand_over_due = False
        self._milestone = False
        self.checks = 0
        """Hand-over checks run so far (each on its own seeds)."""
        self.since_check = 0
        """Teacher episodes since the last check."""
        self.last_check: dict[str, float] = {}
        """The last check's success without a flip, by terrain (terrains after a miss are not run)."""
        self._env_spec: Any = None  # the training env's spec: the checks' envs are built from its arguments

    @property
    def current(self) -> SAC | DAgger:
        """The phase's learner."""
        return self.teacher if self.phase == "teacher" else self.student

    @property
    def teacher_success(self) -> float | None:
        """Share of the teacher's last ``switch_window`` training episodes that reached the goal without a
        flip, the lowest over the terrain kinds with ``switch_per_kind`` (None before its first episode ends)."""
        return min(sum(d) / len(d) for d in self.recent.values()) if self.recent else None

    @property
    def finished(self) -> bool:
        return self.phase == "student" and self.student.finished

    @property
    def milestone(self) -> bool:
        return self._milestone or self.student.milestone

    @milestone.setter
    def milestone(self, value: bool) -> None:
        self._milestone = self.student.milestone = value

    # --- the Agent protocol ---------------------------------------------------------------
    def begin_episode(self) -> dict | None:
        if self.hand_over_due:
            self.phase, self.hand_over_due = "student", False
            self.teacher.buffer = None  # the teacher learns no more: its replay is freed
        return self.current.begin_episode()

    def act(self, obs: Any, env: Any) -> np.ndarray:
        if self._env_spec is None:
            self._env_spec = getattr(env, "spec", None)
        return self.current.act(obs, env)

    def observe(self, t: Transition) -> None:
        self.current.observe(t)
        if self.phase == "teacher" and t.done:
            kind = str(t.info.get("terrain_kind")) if self.cfg.switch_per_kind else "all"
            window = self.recent.setdefault(kind, deque(maxlen=self.cfg.switch_window))
            window.append(bool(info_flag(t.info, SUCCESS_KEYS)) and not info_flag(t.info, FLIP_KEYS))
            self.since_check += 1
            full = all(len(d) == d.maxlen for d in self.recent.values())
            good_enough = full and self.teacher_success >= self.cfg.switch_success
            if good_enough and self.cfg.switch_eval_terrains:
                good_enough = self.since_check >= self.cfg.switch_window and self._teacher_passes_check()
            if self.teacher.steps >= self.cfg.teacher_steps or good_enough:
                self.hand_over_due = True  # at the next episode's start: this one is logged first

    def _teacher_passes_check(self) -> bool:
        """Score the teacher's deterministic policy on each check terrain, in order, until one misses."""
        if self._env_spec is None:  # needs_env: every collector passes the env to act, so this is a caller's bug
            raise RuntimeError("switch_eval_terrains: the checks build their envs from the training env's arguments, "
                               "but act() was never given an env with a Gymnasium spec")
        kwargs = dict(self._env_spec.kwargs)
        controller = PolicyController(self.teacher_policy())
        episodes = self.cfg.switch_eval_episodes
        seed = self.cfg.switch_eval_seed + self.checks * episodes
        self.checks, self.since_check, self.last_check = self.checks + 1, 0, {}
        bar = self.cfg.switch_success if self.cfg.switch_eval_success is None else self.cfg.switch_eval_success
        for terrain in self.cfg.switch_eval_terrains:
            env = gym.make(env_id_for(terrain), **{**kwargs, "terrain": terrain})
            try:
                _, results = evaluate_env(env, controller, episodes, seed)
            finally:
                env.close()
            rate = sum(bool(r.success) and not r.flipped for r in results) / episodes
            self.last_check[terrain] = rate
            if rate < bar:
                return False
        return True

    def update(self) -> dict[str, float]:
        if self.phase == "student":
            # the teacher's step count stays on the curves: where the hand-over was, to the step
            return {**self.student.update(), "phase": 1.0, "teacher_steps": float(self.teacher.steps)}
        metrics = {} if self.hand_over_due else self.teacher.update()
        if self.recent:
            metrics = {**metrics, "teacher_success": self.teacher_success}
        if self.last_check:  # the last check: its worst terrain (a missed one ends it) and each one it ran
            metrics = {**metrics, "teacher_check": min(self.last_check.values()), "teacher_checks": float(self.checks),
                       **{f"teacher_check/{name}": rate for name, rate in self.last_check.items()}}
        return {**metrics, "phase": 0.0}

    def policy(self) -> Policy:
        """The student: the deployable camera policy (untrained until the hand-over)."""
        deployed = self.student.policy()
        deployed.algo = "distil"
        return deployed

    def teacher_policy(self) -> Policy:
        """The teacher as a policy (it needs the env's ``privileged`` observation; simulator only)."""
        deployed = self.teacher.policy()
        deployed.algo = "distil-teacher"
        return deployed

    # --- checkpoints ------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        teacher = self.teacher.state_dict() if self.phase == "teacher" else {
            "actor": self.teacher.actor.state_dict(), "steps": self.teacher.steps}
        return {"phase": self.phase, "hand_over_due": self.hand_over_due,
                "recent": {kind: list(d) for kind, d in self.recent.items()},
                "checks": self.checks, "since_check": self.since_check, "last_check": dict(self.last_check),
                "teacher": teacher, "student": self.student.state_dict()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.phase, self.hand_over_due = str(state["phase"]), bool(state["hand_over_due"])
        recent = state["recent"]
        if isinstance(recent, list):  # a checkpoint from before the per-kind windows: one window
            recent = {"all": recent} if recent else {}
        self.recent = {str(kind): deque((bool(v) for v in d), maxlen=self.cfg.switch_window)
                       for kind, d in recent.items()}
        # checkpoints from before the hand-over checks hold none
        self.checks, self.since_check = int(state.get("checks", 0)), int(state.get("since_check", 0))
        self.last_check = {str(k): float(v) for k, v in state.get("last_check", {}).items()}
        if self.phase == "teacher":
            self.teacher.load_state_dict(state["teacher"])
        else:
            self.teacher.actor.load_state_dict(state["teacher"]["actor"])
            self.teacher.steps = int(state["teacher"]["steps"])
            self.teacher.buffer = None
        self.student.load_state_dict(state["student"])
