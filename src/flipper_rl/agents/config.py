"""Run configuration: one dataclass, two presets, ``field=value`` overrides.

Every field is validated on construction (:class:`ValueError` naming the field,
the bad value and what is allowed) and can be overridden from the command line
with ``--set field=value``; a run stores its config as ``config.json``.
"""

from __future__ import annotations

import dataclasses
import json
import types
import typing
from dataclasses import dataclass, field
from typing import Any, Literal

FLIPPER_ENV_ID = "flipper_rl/FlipperStairs-v0"
"""Gymnasium id of the stairs environment."""


@dataclass
class AgentConfig:
    """Everything that defines a training run (DDPG; later agents add fields here)."""

    env_id: str = FLIPPER_ENV_ID
    """Gymnasium id of the training env (any Box-action env with Box / Dict-of-Box obs)."""
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    """Extra keyword arguments for ``gymnasium.make`` (JSON on the command line)."""
    reward: str | None = "paper"
    """Reward variant passed as ``reward=`` to the flipper env only (None: env default)."""
    max_episode_steps: int | None = None
    """Episode length limit (truncation; bootstrapped). None keeps the env's own limit."""
    net: Literal["2d", "3d"] = "2d"
    """Conv branches: ``2d`` (frames as channels) or ``3d`` (time kept to the dense layers)."""
    conv_filters: tuple[int, ...] = (16, 32)
    """Filters of each conv layer (stride 2; kernels 4, then 3)."""
    vector_dim: int = 64
    """Width of the dense branches for IMU / proprio / Box observations and the action."""
    hidden: tuple[int, ...] = (256, 256, 128)
    """Widths of the dense LeakyReLU layers after the branches are concatenated."""
    leaky_slope: float = 0.01
    """Negative slope of every LeakyReLU."""
    actor_lr: float = 1e-4
    """Adam learning rate of the actor."""
    critic_lr: float = 1e-3
    """Adam learning rate of the critic."""
    tau: float = 5e-3
    """Target-network soft-update rate: theta' <- tau theta + (1 - tau) theta'."""
    gamma: float = 0.99
    """Discount factor."""
    batch_size: int = 64
    """Minibatch size of each gradient update."""
    buffer_size: int = 45000
    """Replay capacity in transitions (each holds 4-frame observations)."""
    learning_starts: int = 1000
    """Env steps before the first gradient update."""
    updates_per_step: float = 1.0
    """Gradient updates per env step (update-to-data ratio; 0.5 = one every 2 steps)."""
    random_warmup: bool = True
    """Uniform random actions until ``learning_starts`` (False: policy + noise from step 0)."""
    noise: Literal["ou", "gaussian", "none"] = "ou"
    """Exploration noise added to the actor's [-1, 1] action."""
    noise_sigma: float = 0.2
    """Noise scale (OU diffusion sigma, or Gaussian std)."""
    noise_theta: float = 0.15
    """OU mean-reversion rate."""
    noise_dt: float = 1.0
    """OU time step per env step."""
    noise_mu: float = 0.0
    """Noise mean."""
    total_steps: int = 100_000
    """Env steps to train for."""
    seed: int = 0
    """Seed of every random draw of the run (networks, replay sampling, noise, env resets)."""
    eval_every: int = 5000
    """Env steps between deterministic-policy evaluations (done at episode ends)."""
    eval_episodes: int = 5
    """Episodes per evaluation (seeds eval_seed, eval_seed + 1, ...)."""
    eval_seed: int = 1_000_000
    """First env seed of the evaluation episodes (fixed across evaluations)."""
    checkpoint_every: int = 5000
    """Env steps between ``last.pt`` checkpoints (written at the next episode end)."""
    log_every: int = 1000
    """Env steps between loss / speed log rows."""
    torch_threads: int = 0
    """Torch intra-op threads; 0 = auto = 1. Set 2 only on an otherwise idle 2-core machine:
    it speeds conv updates ~1.6x there, but slows them ~30x when another process holds a core."""
    amp_bf16: bool = False
    """bfloat16 autocast of network forwards (CPU speed-up; off unless validated)."""
    device: str = "cpu"
    """Torch device of the networks and batches."""

    def __post_init__(self) -> None:
        _validate(self)

    def to_json(self) -> dict[str, Any]:
        """JSON-able dict of all fields."""
        return dataclasses.asdict(self)

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> AgentConfig:
        """Inverse of :meth:`to_json`; unknown fields raise ValueError."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ValueError(f"unknown config field(s) {unknown}; allowed: {sorted(names)}")
        hints = typing.get_type_hints(cls)
        values = {k: (tuple(v) if _is_tuple(hints[k]) and isinstance(v, list) else v)
                  for k, v in data.items()}
        return cls(**values)


PRESETS: dict[str, dict[str, Any]] = {
    # The paper's learning setup (section "Learning Setup"); what it leaves open
    # (batch, gamma, OU parameters) uses the DDPG paper's values.
    "paper": dict(actor_lr=1e-6, critic_lr=1e-6, tau=1e-5, buffer_size=45000, noise="ou",
                  noise_sigma=0.2, noise_theta=0.15, noise_dt=1.0, max_episode_steps=150,
                  reward="paper", batch_size=64, learning_starts=64, random_warmup=False),
    # Values that learn in reasonable CPU time (Pendulum-v1 in ~1 minute).
    "fast": dict(actor_lr=1e-4, critic_lr=1e-3, tau=5e-3, buffer_size=45000, noise="ou",
                 noise_sigma=0.2, noise_theta=0.15, noise_dt=1.0, reward="paper",
                 batch_size=64, learning_starts=1000, random_warmup=True),
}
"""Named starting points; overrides are applied on top."""


def make_config(preset: str = "fast", overrides: dict[str, Any] | None = None,
                sets: list[str] | None = None) -> AgentConfig:
    """A preset, then typed ``overrides``, then ``"field=value"`` strings.

    Raises:
        ValueError: Unknown preset or field, or a value of the wrong type / range.
    """
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r}; allowed: {sorted(PRESETS)}")
    values = {**PRESETS[preset], **(overrides or {})}
    cfg = AgentConfig(**_checked_names(values))
    return apply_sets(cfg, sets or [])


def apply_sets(cfg: AgentConfig, sets: list[str]) -> AgentConfig:
    """Apply ``["field=value", ...]`` (values parsed by the field's type) to a copy of ``cfg``."""
    hints = typing.get_type_hints(AgentConfig)
    changes: dict[str, Any] = {}
    for item in sets:
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep:
            raise ValueError(f"--set expects field=value, got {item!r}")
        _checked_names({name: None})
        changes[name] = parse_value(name, hints[name], text.strip())
    return dataclasses.replace(cfg, **changes)


def field_names() -> list[str]:
    """All config field names."""
    return [f.name for f in dataclasses.fields(AgentConfig)]


def _checked_names(values: dict[str, Any]) -> dict[str, Any]:
    unknown = sorted(set(values) - set(field_names()))
    if unknown:
        raise ValueError(f"unknown config field(s) {unknown}; allowed: {field_names()}")
    return values


def _is_tuple(tp: Any) -> bool:
    return typing.get_origin(tp) is tuple


def _describe(tp: Any) -> str:
    if typing.get_origin(tp) is Literal:
        return "one of " + ", ".join(repr(a) for a in typing.get_args(tp))
    if _optional_inner(tp) is not None:
        return _describe(_optional_inner(tp)) + " or none"
    if _is_tuple(tp):
        return "comma-separated integers"
    if tp is dict or typing.get_origin(tp) is dict:
        return "a JSON object"
    return getattr(tp, "__name__", str(tp))


def _optional_inner(tp: Any) -> Any:
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(args) == 1 and len(typing.get_args(tp)) == 2:
            return args[0]
    return None


def parse_value(name: str, tp: Any, text: str) -> Any:
    """Parse command-line ``text`` as field ``name`` of type ``tp``.

    Raises:
        ValueError: Naming the field, the text and the expected type.
    """
    inner = _optional_inner(tp)
    if inner is not None:
        return None if text.lower() in ("none", "null") else parse_value(name, inner, text)
    try:
        if typing.get_origin(tp) is Literal:
            if text not in typing.get_args(tp):
                raise ValueError
            return text
        if tp is bool:
            lowered = text.lower()
            if lowered not in ("true", "false", "1", "0", "yes", "no"):
                raise ValueError
            return lowered in ("true", "1", "yes")
        if tp is int:
            number = float(text.replace("_", ""))
            if not number.is_integer():
                raise ValueError
            return int(number)
        if tp is float:
            return float(text)
        if _is_tuple(tp):
            return tuple(int(x) for x in text.split(",") if x.strip())
        if tp is dict or typing.get_origin(tp) is dict:
            value = json.loads(text)
            if not isinstance(value, dict):
                raise ValueError
            return value
        return text
    except ValueError:
        raise ValueError(
            f"config field {name!r}: cannot use {text!r}; expected {_describe(tp)}"
        ) from None


# field -> (predicate, description of what is allowed)
_RANGES: dict[str, tuple[Any, str]] = {
    "actor_lr": (lambda v: v > 0, "> 0"), "critic_lr": (lambda v: v > 0, "> 0"),
    "tau": (lambda v: 0 < v <= 1, "in (0, 1]"), "gamma": (lambda v: 0 <= v <= 1, "in [0, 1]"),
    "batch_size": (lambda v: v >= 1, ">= 1"), "buffer_size": (lambda v: v >= 1, ">= 1"),
    "learning_starts": (lambda v: v >= 0, ">= 0"),
    "updates_per_step": (lambda v: v >= 0, ">= 0"),
    "noise_sigma": (lambda v: v >= 0, ">= 0"), "noise_theta": (lambda v: v >= 0, ">= 0"),
    "noise_dt": (lambda v: v > 0, "> 0"), "total_steps": (lambda v: v >= 0, ">= 0"),
    "eval_every": (lambda v: v >= 1, ">= 1"), "eval_episodes": (lambda v: v >= 0, ">= 0"),
    "checkpoint_every": (lambda v: v >= 1, ">= 1"), "log_every": (lambda v: v >= 1, ">= 1"),
    "torch_threads": (lambda v: v >= 0, ">= 0"), "vector_dim": (lambda v: v >= 1, ">= 1"),
    "leaky_slope": (lambda v: v >= 0, ">= 0"),
    "max_episode_steps": (lambda v: v is None or v >= 1, ">= 1 or none"),
    "hidden": (lambda v: len(v) >= 1 and all(x >= 1 for x in v), "one or more widths >= 1"),
    "conv_filters": (lambda v: 1 <= len(v) <= 5 and all(x >= 1 for x in v),
                     "1 to 5 filter counts >= 1"),
}


def _type_ok(tp: Any, value: Any) -> bool:
    inner = _optional_inner(tp)
    if inner is not None:
        return value is None or _type_ok(inner, value)
    if typing.get_origin(tp) is Literal:
        return value in typing.get_args(tp)
    if tp is bool:
        return isinstance(value, bool)
    if tp is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if tp is float:
        return isinstance(value, int | float) and not isinstance(value, bool)
    if _is_tuple(tp):
        return isinstance(value, tuple) and all(
            isinstance(x, int) and not isinstance(x, bool) for x in value)
    if tp is dict or typing.get_origin(tp) is dict:
        return isinstance(value, dict)
    return isinstance(value, tp)


def _validate(cfg: AgentConfig) -> None:
    hints = typing.get_type_hints(AgentConfig)
    for f in dataclasses.fields(cfg):
        value = getattr(cfg, f.name)
        if not _type_ok(hints[f.name], value):
            raise ValueError(f"config field {f.name!r}: got {value!r}; "
                             f"expected {_describe(hints[f.name])}")
        if f.name in _RANGES and not _RANGES[f.name][0](value):
            raise ValueError(f"config field {f.name!r}: got {value!r}; "
                             f"allowed: {_RANGES[f.name][1]}")
    if cfg.batch_size > cfg.buffer_size:
        raise ValueError(f"config field 'batch_size': {cfg.batch_size} exceeds "
                         f"buffer_size {cfg.buffer_size}")
