"""One env spec composed of the env's parts, and the one table that maps every env keyword onto them.

:class:`FlipperEnvSpec` holds one part of each kind (:mod:`flipper_rl.envs.parts`, and the reward's
:class:`~flipper_rl.sim.rewards.RewardWeights`), checks what no part can check alone, and has a JSON
form. The env takes a spec, flat keywords, or both (the keywords replace the spec's fields)::

    gym.make("flipper_rl/FlipperStairs-v0", belt_speed_mps=0.3, robot="tracked-chair")
    spec = FlipperEnvSpec(chair=ChairPart(robot="tracked-chair"), actions=ActionsPart(belt_speed_mps=0.3))
    gym.make("flipper_rl/FlipperStairs-v0", env_spec=spec)      # the same env

:data:`KEYWORDS` is the table: every flat keyword the env has accepted is a field of one part, under
the same name (``reward`` is :attr:`RewardWeights.variant`). Run configs and model cards keep their
``env_kwargs`` as flat keywords: :meth:`FlipperEnvSpec.to_keywords` writes only those that differ from
the defaults, which is what those files hold, so every stored config reads the same as before.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from flipper_rl.envs.actions import ActionLayout, check_actions
from flipper_rl.envs.parts import (
    ActionsPart,
    ChairPart,
    EpisodePart,
    RandomizationPart,
    RenderPart,
    SensorsPart,
    TerrainPart,
    TimingPart,
)
from flipper_rl.envs.perturbed import check_randomization
from flipper_rl.sim.comfort import MIN_FS_HZ
from flipper_rl.sim.randomization import DomainRandomization
from flipper_rl.sim.rewards import RewardWeights
from flipper_rl.sim.robot_description import RobotDescription, from_dict
from flipper_rl.sim.sensors import DepthCameraSpec, ImuSpec, RobotCameraSpec
from flipper_rl.sim.terrain.angled import AngledStairSpec
from flipper_rl.sim.terrain.course import CourseSpec
from flipper_rl.sim.terrain.side_slope import SideSlopeSpec
from flipper_rl.sim.terrain.stairs import StairDistribution, StairSpec
from flipper_rl.validation import check_instance, show

PARTS: dict[str, type] = {
    "terrain": TerrainPart, "chair": ChairPart, "actions": ActionsPart, "sensors": SensorsPart,
    "reward": RewardWeights, "timing": TimingPart, "episode": EpisodePart, "randomization": RandomizationPart,
    "render": RenderPart,
}
"""The spec's parts: attribute name -> class."""
_RENAMED = {("reward", "variant"): "reward"}
"""Part fields whose env keyword has another name."""
KEYWORDS: dict[str, tuple[str, str]] = {
    _RENAMED.get((part, f.name), f.name): (part, f.name)
    for part, cls in PARTS.items() for f in dataclasses.fields(cls) if f.init
}
"""Every flat env keyword -> (part, field): the one table from ``gym.make(ID, **keywords)`` to the parts."""

_JSON_TYPES: dict[str, Any] = {
    "StairSpec": StairSpec, "AngledStairSpec": AngledStairSpec, "SideSlopeSpec": SideSlopeSpec,
    "StairDistribution": StairDistribution, "ImuSpec": ImuSpec,
    "DepthCameraSpec": DepthCameraSpec, "RobotCameraSpec": RobotCameraSpec,
    "DomainRandomization": DomainRandomization, "RobotDescription": from_dict,
}
"""Objects a part may hold, by the ``"type"`` their JSON form carries -> what builds one from it."""


@dataclass(frozen=True)
class FlipperEnvSpec:
    """The whole env, part by part; every part has its defaults, so ``FlipperEnvSpec()`` is
    ``FlipperStairs-v0`` with no keywords.

    Raises:
        ValueError: A part of the wrong class, or two parts that disagree: a comfort reward on a physics
            step too long to weight the seat's ride, an action delay as long as the control step, a seat
            action on a robot whose seat is fixed.
    """

    terrain: TerrainPart = field(default_factory=TerrainPart)
    chair: ChairPart = field(default_factory=ChairPart)
    actions: ActionsPart = field(default_factory=ActionsPart)
    sensors: SensorsPart = field(default_factory=SensorsPart)
    reward: RewardWeights = field(default_factory=RewardWeights)
    timing: TimingPart = field(default_factory=TimingPart)
    episode: EpisodePart = field(default_factory=EpisodePart)
    randomization: RandomizationPart = field(default_factory=RandomizationPart)
    render: RenderPart = field(default_factory=RenderPart)
    layout: ActionLayout = field(init=False, repr=False, compare=False)
    """Where each action component lives (the robot's seat decides whether there can be one)."""

    def __post_init__(self) -> None:
        for name, cls in PARTS.items():
            check_instance(name, getattr(self, name), cls)
        physics_dt_s = self.timing.physics_dt_s
        if self.reward.variant == "comfort" and not 1.0 / physics_dt_s >= MIN_FS_HZ:
            raise ValueError(
                f"physics_dt_s={physics_dt_s!r} with reward='comfort'; allowed: at most {1.0 / MIN_FS_HZ:g} s "
                f"(the comfort reward samples the seat at {MIN_FS_HZ:g} Hz or faster for the ISO 2631-1 weightings)")
        check_randomization(self.randomization.randomization, self.timing.control_dt_s)
        robot = self.chair.description
        layout = check_actions(self.actions.actions, robot.seat.mechanism == "pitch",
                               tuple(servo.name for servo in robot.flipper_servos))
        object.__setattr__(self, "layout", layout)

    # --- flat keywords --------------------------------------------------------------------------
    @classmethod
    def from_keywords(cls, base: FlipperEnvSpec | None = None, **keywords: Any) -> FlipperEnvSpec:
        """``base`` (default: every default) with the parts' fields that ``keywords`` name replaced.

        Each part touched is built anew, so it checks the values; an untouched part is kept as it is.

        Raises:
            TypeError: A keyword that is no part's field (naming it and the accepted ones), as a
                constructor does for an unexpected keyword.
            ValueError: A bad value, naming its keyword.
        """
        if base is not None:
            check_instance("env_spec", base, FlipperEnvSpec)
        unknown = [k for k in keywords if k not in KEYWORDS]
        if unknown:
            raise TypeError(f"unknown env keyword(s) {', '.join(map(show, unknown))}; allowed: {', '.join(KEYWORDS)}")
        by_part: dict[str, dict[str, Any]] = {}
        for keyword, value in keywords.items():
            part, name = KEYWORDS[keyword]
            by_part.setdefault(part, {})[name] = value
        base = base or cls()
        parts = {name: getattr(base, name) for name in PARTS}
        # Parts in the order of the table, so that the first bad keyword found is the first part's.
        for name in PARTS:
            if name in by_part:
                parts[name] = _rebuild(parts[name], by_part[name])
        return cls(**parts)

    def to_keywords(self) -> dict[str, Any]:
        """The flat keywords that build this spec: those whose value differs from the default."""
        default = FlipperEnvSpec()
        out = {}
        for keyword, (part, name) in KEYWORDS.items():
            value = getattr(getattr(self, part), name)
            if value != getattr(getattr(default, part), name):
                out[keyword] = value
        return out

    # --- JSON -----------------------------------------------------------------------------------
    def to_json(self) -> dict[str, Any]:
        """Every field of every part as plain data (objects carry their ``"type"``)."""
        return {part: {f.name: _encode(getattr(getattr(self, part), f.name))
                       for f in dataclasses.fields(PARTS[part]) if f.init} for part in PARTS}

    @classmethod
    def from_json(cls, data: Any) -> FlipperEnvSpec:
        """Inverse of :meth:`to_json`; parts or fields left out keep their defaults.

        Raises:
            ValueError: Not an object, an unknown part or field (naming it), an object of a type a part
                cannot hold, or a bad value.
        """
        if not isinstance(data, dict):
            raise ValueError(f"env spec JSON {show(data)} is not an object; allowed: an object of parts "
                             f"{', '.join(PARTS)}")
        parts = {}
        for part, values in data.items():
            if part not in PARTS:
                raise ValueError(f"env spec part {part!r}; allowed: {', '.join(PARTS)}")
            if not isinstance(values, dict):
                raise ValueError(f"env spec part {part!r}={show(values)} is not an object of fields")
            names = [f.name for f in dataclasses.fields(PARTS[part]) if f.init]
            unknown = [k for k in values if k not in names]
            if unknown:
                raise ValueError(f"env spec part {part!r} has unknown field(s) {', '.join(map(repr, unknown))}; "
                                 f"allowed: {', '.join(names)}")
            parts[part] = PARTS[part](**{k: _decode(v) for k, v in values.items()})
        return cls(**parts)


def _rebuild(part: Any, values: dict[str, Any]) -> Any:
    """A part with ``values`` replaced, checked anew (derived fields recomputed)."""
    given = {f.name: getattr(part, f.name) for f in dataclasses.fields(part) if f.init}
    return type(part)(**{**given, **values})


def _encode(value: Any) -> Any:
    if isinstance(value, (StairSpec, CourseSpec, RobotDescription)):
        return {"type": type(value).__name__, **value.to_dict()}
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {"type": type(value).__name__, **{k: _encode(v) for k, v in dataclasses.asdict(value).items()}}
    if isinstance(value, (tuple, list)):
        return [_encode(v) for v in value]
    return value


def _decode(value: Any) -> Any:
    if isinstance(value, list):
        return tuple(_decode(v) for v in value)
    if isinstance(value, dict):
        kind = value.get("type")
        if kind not in _JSON_TYPES:
            raise ValueError(f"env spec value {show(value)}: an object must carry a \"type\" of "
                             f"{', '.join(_JSON_TYPES)} (a course is given by its terrain name)")
        fields = {k: v for k, v in value.items() if k != "type"}
        if kind == "RobotDescription":
            return from_dict(fields, "env spec robot")
        return _JSON_TYPES[kind](**{k: _decode(v) for k, v in fields.items()})
    return value
