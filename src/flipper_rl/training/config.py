"""Run configuration: the env, loop and algorithm parts of a run, built from presets and overrides.

A :class:`RunConfig` holds an :class:`EnvConfig`, a :class:`LoopConfig` and the
algorithm's own config dataclass (e.g. :class:`~flipper_rl.agents.algorithms.ddpg.DDPGConfig`,
which nests a :class:`~flipper_rl.agents.net_config.NetConfig`). Every field of
every part is validated on construction by :mod:`flipper_rl.validation`
(a ValueError naming the field, the bad value and what is allowed), can be set
from the command line with ``--set name=value`` (a leaf field's name, unique
across the parts, or its dotted path such as ``agent.network.hidden``:
:mod:`flipper_rl.training.overrides`), and is stored in the run's ``config.json``.
"""

from __future__ import annotations

import copy
import dataclasses
import typing
from dataclasses import dataclass, field
from typing import Any, Literal

import torch

from flipper_rl.agents.registry import algorithm
from flipper_rl.training.curriculum import CurriculumParams
from flipper_rl.training.overrides import apply_sets, is_tuple, replace_fields
from flipper_rl.training.presets import PRESETS
from flipper_rl.validation import bounds, validate_fields

FLIPPER_ENV_ID = "flipper_rl/FlipperStairs-v0"
"""Gymnasium id of the stairs environment."""
CURRICULUM_ENV_IDS = (FLIPPER_ENV_ID, "flipper_rl/FlipperStairsDiscrete-v0")
"""The stairs envs a stair-difficulty curriculum (``curriculum=True``) applies to."""
CURRICULUM_TERRAINS = (None, "train")
"""``env_kwargs["terrain"]`` values a curriculum accepts: it draws from the training split itself."""


@dataclass
class EnvConfig:
    """Which env a run trains and evaluates on."""

    env_id: str = FLIPPER_ENV_ID
    """Gymnasium id of the training env (any Box-action env with Box / Dict-of-Box obs)."""
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    """Extra keyword arguments for ``gymnasium.make`` (JSON on the command line)."""
    eval_env_kwargs: dict[str, Any] = field(default_factory=dict)
    """Overrides of ``env_kwargs`` for the evaluation env (e.g. ``{"terrain": "standard"}``)."""
    eval_also_terrains: tuple[str, ...] = ()
    """More terrains each in-run evaluation scores (the eval env with only its terrain changed), each on
    the same episodes; the best snapshot is then the best on the worst of them
    (:mod:`~flipper_rl.training.evaluation`). For example ``("heldout",)`` beside ``standard``."""
    reward: Literal["paper", "shaped", "comfort"] | None = "paper"
    """Reward variant passed as ``reward=`` to the flipper env only (None: env default)."""
    max_episode_steps: int | None = field(default=None, metadata=bounds(ge=1, le=1_000_000))
    """Episode length limit (truncation; bootstrapped). None keeps the env's own limit."""
    curriculum: bool = False
    """Train on a curriculum over stair difficulty (:class:`~flipper_rl.training.curriculum.StairCurriculum`):
    training flights from the easiest of the ``train`` split up to all of it, a level up each time
    the recent success rate is high enough. Training env only: evaluation is unchanged."""
    curriculum_kwargs: dict[str, Any] = field(default_factory=dict)
    """Parameters of the curriculum (:class:`~flipper_rl.training.curriculum.CurriculumParams`: ``levels``,
    ``window``, ``promote_at``, ``demote_at``, ``start_level``, ``hard_share``, ``hard_fraction``);
    only with ``curriculum``."""

    def __post_init__(self) -> None:
        validate_fields(self)
        if self.curriculum_kwargs and not self.curriculum:
            raise ValueError(f"curriculum_kwargs={self.curriculum_kwargs!r} given with curriculum=False; "
                             "allowed: set curriculum=true too, or give no curriculum_kwargs")
        if self.curriculum:
            if self.env_id not in CURRICULUM_ENV_IDS:
                raise ValueError(f"curriculum=True with env_id={self.env_id!r}; allowed: a stairs env "
                                 f"({', '.join(CURRICULUM_ENV_IDS)})")
            terrain = self.env_kwargs.get("terrain")
            if not any(terrain == t and type(terrain) is type(t) for t in CURRICULUM_TERRAINS):
                raise ValueError(f"curriculum=True draws training flights from the 'train' split, not "
                                 f"env_kwargs terrain={terrain!r}; allowed: terrain 'train' or none")
            try:
                CurriculumParams.from_kwargs(self.curriculum_kwargs)
            except ValueError as exc:
                raise ValueError(f"curriculum_kwargs: {exc}") from None


@dataclass
class LoopConfig:
    """What the run skeleton does around the algorithm: budget, seeds, evaluation, checkpoints."""

    total_steps: int | None = field(default=100_000, metadata=bounds(ge=0, le=1_000_000_000))
    """Env steps to train for (None: until the algorithm ends the run, e.g. DAgger's rounds)."""
    seed: int = field(default=0, metadata=bounds(ge=0, le=2**32 - 1))
    """Seed of every random draw of the run (networks, replay sampling, noise, env resets)."""
    eval_every: int | None = field(default=5000, metadata=bounds(ge=1))
    """Env steps between deterministic-policy evaluations (at episode ends; None: only at the
    algorithm's milestones and at the end)."""
    eval_episodes: int = field(default=5, metadata=bounds(ge=0, le=10_000))
    """Episodes per evaluation (seeds eval_seed, eval_seed + 1, ...); 0 disables evaluation."""
    eval_seed: int = field(default=1_000_000, metadata=bounds(ge=0, le=2**31 - 10_001))
    """First env seed of the evaluation episodes (fixed across evaluations)."""
    checkpoint_every: int | None = field(default=5000, metadata=bounds(ge=1))
    """Env steps between ``last.pt`` checkpoints (at the next episode end; None: by time only)."""
    checkpoint_every_s: float = field(default=180.0, metadata=bounds(gt=0, le=86_400))
    """Wall-clock seconds between ``last.pt`` checkpoints (at the next episode end): a killed run
    loses at most this much work, plus one episode."""
    log_every: int = field(default=1000, metadata=bounds(ge=1))
    """Env steps between loss / speed log rows."""
    num_envs: int = field(default=1, metadata=bounds(ge=1, le=64))
    """Envs collecting experience: 1 in this process (exact resume), more in subprocesses that
    step while the agent learns (both cores busy; agents that read the env's state need 1). They
    step together, so a run may end up to ``num_envs - 1`` steps past ``total_steps``."""
    vector_env: Literal["subprocess", "threads", "runahead"] = "subprocess"
    """How ``num_envs`` > 1 envs step: ``subprocess`` (Gymnasium's AsyncVectorEnv, one process each),
    ``threads`` (all in this process, one thread each, in lockstep: :mod:`flipper_rl.envs.threaded`) or
    ``runahead`` (one thread each, each stepping as soon as its action is chosen, transitions taken in a
    fixed order: reproducible, but not the lockstep run; :mod:`flipper_rl.training.runahead`)."""
    torch_threads: int = field(default=0, metadata=bounds(ge=0, le=256))
    """Torch intra-op threads; 0 = auto = 1. Set 2 only on an otherwise idle 2-core machine:
    it speeds conv updates ~1.6x there, but slows them ~30x when another process holds a core."""
    device: str = "cpu"
    """Torch device of the networks and batches (``cpu``, or ``cuda`` where available)."""

    def __post_init__(self) -> None:
        validate_fields(self)
        try:
            device = torch.device(self.device)
        except (RuntimeError, TypeError):
            raise ValueError(f"device={self.device!r} is not a torch device; allowed: 'cpu', 'cuda'") from None
        if device.type == "cuda" and not torch.cuda.is_available():
            raise ValueError(f"device={self.device!r}: no CUDA device on this machine; allowed: 'cpu'")
        if device.type not in ("cpu", "cuda"):
            raise ValueError(f"device={self.device!r}; allowed: 'cpu', 'cuda'")


RESUME_MAY_CHANGE = ("loop.total_steps", "loop.eval_every", "loop.eval_episodes", "loop.checkpoint_every",
                     "loop.checkpoint_every_s", "loop.log_every", "loop.torch_threads", "loop.vector_env")
"""Fields a resumed run may change; an algorithm adds its own (``RESUME_MAY_CHANGE`` on its config)."""


@dataclass
class RunConfig:
    """Everything that defines a run."""

    algo: str
    env: EnvConfig
    loop: LoopConfig
    agent: Any
    preset: str | None = None

    def __post_init__(self) -> None:
        config_cls, _ = algorithm(self.algo)
        if not isinstance(self.agent, config_cls):
            raise ValueError(f"agent config {type(self.agent).__name__} does not belong to algo={self.algo!r}")

    def to_json(self) -> dict[str, Any]:
        """JSON-able nested dict (what ``config.json`` holds)."""
        return {"algo": self.algo, "preset": self.preset, "env": dataclasses.asdict(self.env),
                "loop": dataclasses.asdict(self.loop), "agent": dataclasses.asdict(self.agent)}

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> RunConfig:
        """Inverse of :meth:`to_json`.

        Raises:
            ValueError: Not a run config, an unknown algorithm or field, or a bad value.
        """
        if not isinstance(data, dict) or "algo" not in data:
            raise ValueError("not a run config (no 'algo'); was it written by an older flipper_rl?")
        unknown = sorted(set(data) - {"algo", "preset", "env", "loop", "agent"})
        if unknown:
            raise ValueError(f"unknown config section(s) {unknown}")
        config_cls, _ = algorithm(data["algo"])
        return cls(data["algo"], _from_dict(EnvConfig, data.get("env", {}), "env"),
                   _from_dict(LoopConfig, data.get("loop", {}), "loop"),
                   _from_dict(config_cls, data.get("agent", {}), "agent"), data.get("preset"))

    def leaves(self) -> dict[str, tuple[Any, dataclasses.Field]]:
        """Every leaf field by dotted path: ``{"agent.network.hidden": (owner, field), ...}``."""
        out: dict[str, tuple[Any, dataclasses.Field]] = {}

        def walk(obj: Any, prefix: str) -> None:
            for f in dataclasses.fields(obj):
                value = getattr(obj, f.name)
                if dataclasses.is_dataclass(value):
                    walk(value, f"{prefix}{f.name}.")
                else:
                    out[prefix + f.name] = (obj, f)

        for section in ("env", "loop", "agent"):
            walk(getattr(self, section), section + ".")
        return out

    def resume_may_change(self) -> tuple[str, ...]:
        """Dotted paths of the fields a resume may change."""
        extra = type(self.agent).RESUME_MAY_CHANGE
        return (*RESUME_MAY_CHANGE, *(f"agent.{name}" for name in extra))


def _from_dict(cls: type, data: dict[str, Any], where: str) -> Any:
    if not isinstance(data, dict):
        raise ValueError(f"config section {where!r}: expected an object, got {data!r}")
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ValueError(f"unknown config field(s) {[f'{where}.{u}' for u in unknown]}; "
                         f"allowed: {sorted(names)}")
    values = {}
    for k, v in data.items():
        tp = hints[k]
        if dataclasses.is_dataclass(tp):
            values[k] = _from_dict(tp, v, f"{where}.{k}")
        else:
            values[k] = tuple(v) if is_tuple(tp) and isinstance(v, list) else v
    return cls(**values)


def make_config(preset: str | None = None, algo: str | None = None, overrides: dict[str, Any] | None = None,
                sets: list[str] | None = None) -> RunConfig:
    """A run config: the algorithm's defaults, then a preset's values, then ``overrides``
    (typed values by field name or dotted path), then ``"name=value"`` strings.

    With neither ``preset`` nor ``algo``, the ``fast`` preset (DDPG).

    Raises:
        ValueError: Unknown preset, algorithm or field; a preset of another algorithm; a bad value.
    """
    values: dict[str, Any] = {}
    if preset is None and algo is None:
        preset = "fast"
    if preset is not None:
        if preset not in PRESETS:
            raise ValueError(f"preset={preset!r} is not known; allowed: {', '.join(PRESETS)}")
        preset_algo, values = PRESETS[preset]
        values = copy.deepcopy(values)  # a run's config never aliases the preset table's dicts (shared by presets)
        if algo is not None and algo != preset_algo:
            raise ValueError(f"preset={preset!r} is for algo={preset_algo!r}, not algo={algo!r}")
        algo = preset_algo
    config_cls, _ = algorithm(algo)
    cfg = RunConfig(algo, EnvConfig(), LoopConfig(), config_cls(), preset)
    cfg = replace_fields(cfg, {**values, **(overrides or {})})
    return apply_sets(cfg, sets or [])
