"""A curriculum over stair difficulty: training flights from easy to the whole training distribution.

:class:`StairCurriculum` wraps the stairs env. At each reset it draws the episode's flight from the
``train`` split of the random flights (:class:`~flipper_rl.sim.terrain.stairs.StairDistribution`), restricted
to the flights at or under the current level's difficulty, and hands it to the env as
``reset(options={"terrain": flight})``. Held-out flights are never drawn, at any level.

Difficulty (:func:`difficulty`): the mean of three parameters of a flight, each normalised to 0
(easiest) - 1 (hardest) over the distribution's range:

- the rise: a higher riser needs the front flippers to lift the nose higher and throws the centre
  of mass further back as the robot mounts and crests it;
- the tread, reversed: a shorter tread makes the flight steeper (more pitch, nearer a flip over
  the back) for the same rise;
- the friction ratio (friction / tan(slope)), reversed: the grip margin. Under 1 no track climbs
  the flight; the lower the ratio the less slip a bad flipper angle is forgiven.

The number of steps is left out: once on the flight the tracks span several nosings and the climb is
steady; the hard moments (mounting the first riser, cresting the top edge) come once whatever the
count. Each level keeps the steps uniform, as the distribution draws them.

Levels: level ``k`` of ``levels`` draws from the easiest ``(k + 1) / levels`` of the training flights
(the difficulty quantile, exact for any distribution's ranges: :func:`level_thresholds`); the top
level draws from the whole training distribution, unrestricted.

Promotion: the last ``window`` episodes played at the current level are kept; once there are
``window`` of them and their success rate (``info["goal_reached"]``) reaches ``promote_at``, the
level rises one notch; with ``demote_at`` set, a full window under it lowers the level one notch.
Each change starts a new window. An episode whose flight the caller chose
(``reset(options={"terrain": ...})``, e.g. DAgger's standard flights) is passed through unchanged
and does not count.

Hard-flight share: with ``hard_share`` > 0, that share of the draws (each decided by a coin of the
curriculum's generator) comes from the hardest ``hard_fraction`` of the training flights, whatever
the level; the rest as above. This is for fine-tuning a controller that already climbs: its
remaining failures and most of its swing sit on the hardest flights, which the plain distribution
draws rarely. Still training flights only.
"""

from __future__ import annotations

import functools
import math
from collections import deque
from dataclasses import dataclass, field, fields
from typing import Any

import gymnasium as gym
import numpy as np

from flipper_rl.sim.terrain.stairs import StairDistribution, StairSpec
from flipper_rl.validation import bounds, check_instance, show, validate_fields

MAX_LEVELS = 20
"""Most levels a curriculum may have (level 0 of 20 accepts one training draw in 20)."""
TRAIN_DISTRIBUTION = StairDistribution(split="train")
"""The default training distribution (the ``train`` terrain's)."""
SEED_TAG = 0x5C0C
"""Mixed into a reset seed for the curriculum's own generator: its draws are not the env's."""


@dataclass(frozen=True)
class CurriculumParams:
    """The parameters of a :class:`StairCurriculum` (each checked on construction).

    Attributes:
        levels: Number of levels, 2-20; the top one is the whole training distribution.
        window: Episodes at a level that a promotion (or demotion) is decided over.
        promote_at: Success rate over a full window that raises the level, in (0, 1].
        demote_at: Success rate over a full window under which the level falls (None: never falls);
            under ``promote_at``.
        start_level: Level of the first episode, 0 (easiest) to ``levels - 1``.
        hard_share: Share of the draws taken from the hardest ``hard_fraction`` of the training
            flights, in [0, 1] (0: none, every draw at the level).
        hard_fraction: Which flights count as hard: this top share of the training flights by
            difficulty, in (0, 1].
    """

    levels: int = field(default=4, metadata=bounds(ge=2, le=MAX_LEVELS))
    window: int = field(default=20, metadata=bounds(ge=1, le=10_000))
    promote_at: float = field(default=0.8, metadata=bounds(gt=0, le=1))
    demote_at: float | None = field(default=None, metadata=bounds(ge=0, lt=1))
    start_level: int = field(default=0, metadata=bounds(ge=0, le=MAX_LEVELS - 1))
    hard_share: float = field(default=0.0, metadata=bounds(ge=0, le=1))
    hard_fraction: float = field(default=0.25, metadata=bounds(gt=0, le=1))

    def __post_init__(self) -> None:
        validate_fields(self)
        if self.start_level >= self.levels:
            raise ValueError(f"start_level={self.start_level!r}; allowed: 0 to levels - 1 = {self.levels - 1}")
        if self.demote_at is not None and self.demote_at >= self.promote_at:
            raise ValueError(f"demote_at={self.demote_at!r}; allowed: under promote_at={self.promote_at!r} "
                             "(or None)")

    @classmethod
    def from_kwargs(cls, kwargs: dict[str, Any]) -> CurriculumParams:
        """The parameters from a dict of them (a run config's ``curriculum_kwargs``).

        Raises:
            ValueError: An unknown key (listing the allowed ones) or a bad value (naming it).
        """
        names = [f.name for f in fields(cls)]
        unknown = [k for k in kwargs if k not in names]
        if unknown:
            raise ValueError(f"unknown curriculum parameter(s) {', '.join(map(show, unknown))}; allowed: "
                             f"{', '.join(names)}")
        return cls(**kwargs)


def _norm(value: float, lo_hi: tuple[float, float], harder_high: bool) -> float:
    lo, hi = lo_hi
    x = min(max((value - lo) / (hi - lo), 0.0), 1.0)
    return x if harder_high else 1.0 - x


def difficulty(spec: StairSpec, distribution: StairDistribution | None = None) -> float:
    """Difficulty of a flight, 0 (easiest) to 1 (hardest) over ``distribution``'s ranges (default: the
    training distribution's): the mean of its normalised rise, reversed tread and reversed friction
    ratio (friction / tan(slope)). A parameter outside its range counts as its end of the range."""
    dist = distribution or TRAIN_DISTRIBUTION
    ratio = spec.friction * spec.tread_m / spec.rise_m
    return (_norm(spec.rise_m, dist.rise_m, True) + _norm(spec.tread_m, dist.tread_m, False)
            + _norm(ratio, dist.friction_ratio, False)) / 3.0


def _sum3_cdf(x: float) -> float:
    """CDF of the sum of three independent U(0, 1) (Irwin-Hall, n = 3)."""
    if x <= 0.0:
        return 0.0
    if x <= 1.0:
        return x ** 3 / 6.0
    if x <= 2.0:
        return (-2.0 * x ** 3 + 9.0 * x ** 2 - 9.0 * x + 3.0) / 6.0
    if x <= 3.0:
        return 1.0 - (3.0 - x) ** 3 / 6.0
    return 1.0


def train_difficulty_cdf(d: float) -> float:
    """Share of the training flights with difficulty at most ``d``.

    The three normalised parameters are uniform over the training cells of the 4 x 4 x 4 checkerboard
    (reversing an axis keeps a cell's colour), so in each cell (a, b, c) the sum of the three is
    (a + b + c) / 4 plus a quarter of an Irwin-Hall(3) variable: the same for every distribution's ranges.
    """
    cells = [a + b + c for a in range(4) for b in range(4) for c in range(4) if (a + b + c) % 2 == 1]
    return sum(_sum3_cdf(4.0 * 3.0 * d - s) for s in cells) / len(cells)


@functools.cache
def difficulty_quantile(q: float) -> float:
    """The difficulty under which the share ``q`` (in [0, 1]) of the training flights lies."""
    lo, hi = 0.0, 1.0
    for _ in range(60):  # bisection on the increasing CDF
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if train_difficulty_cdf(mid) < q else (lo, mid)
    return hi


@functools.cache
def level_thresholds(levels: int) -> tuple[float, ...]:
    """Highest difficulty each level draws: the ``(k + 1) / levels`` quantile of the training flights
    (``inf`` for the top level: the whole distribution)."""
    return (*(difficulty_quantile((k + 1) / levels) for k in range(levels - 1)), math.inf)


class StairCurriculum(gym.Wrapper):
    """Draw each episode's flight from the training distribution, restricted to a difficulty level.

    See the module docstring for the difficulty, the levels and the promotion rule.
    ``info["curriculum_level"]`` and ``info["curriculum_difficulty"]`` (the flight's) are set at reset
    and at the last step of an episode (the level the episode was played at; a promotion it earned
    shows from the next reset on).

    Seeding: ``reset(seed=s)`` re-seeds the curriculum's own generator from ``s``, so the same seed
    draws the same flight at the same level; a reset without a seed goes on from that generator (as
    the env's own ``np_random`` does). The level and the window are the wrapper's state and are not
    reset. In :class:`gymnasium.vector.AsyncVectorEnv` each worker has its own wrapper: each keeps its
    own level and window and promotes on its own episodes only. :attr:`curriculum_state` reads and sets
    that state (``get_attr`` / ``set_attr`` on a vector env), e.g. to keep it across a resume.

    Args:
        env: The stairs env (its unwrapped env a :class:`~flipper_rl.envs.flipper.FlipperStairsEnv`), outside
            its TimeLimit so that truncated episodes count.
        levels, window, promote_at, demote_at, start_level, hard_share, hard_fraction: See
            :class:`CurriculumParams`.
        distribution: The training distribution (split ``"train"``). Default: the env's own when it
            draws from the training split, else ``StairDistribution(split="train")``.

    Raises:
        ValueError: Another env, a distribution of another split, or a bad parameter (naming it).
    """

    def __init__(self, env: gym.Env, levels: int = 4, window: int = 20, promote_at: float = 0.8,
                 demote_at: float | None = None, start_level: int = 0, hard_share: float = 0.0,
                 hard_fraction: float = 0.25, distribution: StairDistribution | None = None) -> None:
        from flipper_rl.envs.flipper import FlipperStairsEnv

        super().__init__(env)
        if not isinstance(env.unwrapped, FlipperStairsEnv):
            raise ValueError(f"StairCurriculum wraps the stairs env (FlipperStairsEnv), not "
                             f"{type(env.unwrapped).__name__}")
        self.params = CurriculumParams(levels, window, promote_at, demote_at, start_level, hard_share,
                                       hard_fraction)
        check_instance("distribution", distribution, StairDistribution, optional=True)
        if distribution is None:
            own = env.unwrapped.distribution
            distribution = own if own.split == "train" else TRAIN_DISTRIBUTION
        if distribution.split != "train":
            raise ValueError(f"distribution split={distribution.split!r}; allowed: 'train' (a curriculum never "
                             "draws held-out flights)")
        self.distribution = distribution
        self.thresholds = level_thresholds(self.params.levels)
        self.hard_threshold = difficulty_quantile(1.0 - self.params.hard_fraction)
        """Lowest difficulty of a hard flight (the ``1 - hard_fraction`` quantile)."""
        self.level = self.params.start_level
        self._results: deque[bool] = deque(maxlen=self.params.window)
        self._rng = np.random.default_rng()
        self._counting = False
        self._difficulty: float | None = None

    # --- state ---------------------------------------------------------------------------
    @property
    def curriculum_state(self) -> dict[str, Any]:
        """The level and the window's results so far (JSON-able)."""
        return {"level": self.level, "results": [bool(r) for r in self._results]}

    @curriculum_state.setter
    def curriculum_state(self, state: dict[str, Any]) -> None:
        if not isinstance(state, dict) or set(state) != {"level", "results"}:
            raise ValueError(f"curriculum_state={show(state)}; allowed: a dict with keys 'level' and 'results'")
        level, results = state["level"], state["results"]
        if not (isinstance(level, int) and 0 <= level < self.params.levels):
            raise ValueError(f"curriculum_state level={show(level)}; allowed: 0 to {self.params.levels - 1}")
        if not (isinstance(results, list) and len(results) <= self.params.window):
            raise ValueError(f"curriculum_state results={show(results)}; allowed: a list of at most "
                             f"{self.params.window} bools")
        self.level = level
        self._results = deque((bool(r) for r in results), maxlen=self.params.window)
        self._counting = False  # an episode in progress was drawn at the level before: it does not count

    @property
    def success_rate(self) -> float | None:
        """Success rate of the episodes in the current window (None before the first)."""
        return sum(self._results) / len(self._results) if self._results else None

    # --- draws and episodes ----------------------------------------------------------------
    def draw(self, rng: np.random.Generator, level: int | None = None) -> StairSpec:
        """One training flight at or under ``level``'s difficulty (default: the current level), or,
        with ``hard_share`` > 0 and that share of the time, one of the hardest ``hard_fraction``."""
        # the coin is drawn only with a hard share, so a curriculum without one draws as before
        if self.params.hard_share > 0 and rng.random() < self.params.hard_share:
            lo, hi = self.hard_threshold, math.inf
        else:
            lo, hi = -math.inf, self.thresholds[self.level if level is None else level]
        while True:  # rejection: the exact training distribution, restricted to [lo, hi]
            spec = self.distribution.sample(rng)
            if lo <= difficulty(spec, self.distribution) <= hi:
                return spec

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if seed is not None:
            self._rng = np.random.default_rng([SEED_TAG, int(seed)])
        options = dict(options or {})
        chosen = options.get("terrain", options.get("stairs"))
        self._counting = chosen is None
        if chosen is None:
            options.pop("stairs", None)
            chosen = options["terrain"] = self.draw(self._rng)
        self._difficulty = difficulty(chosen, self.distribution) if isinstance(chosen, StairSpec) else None
        obs, info = self.env.reset(seed=seed, options=options)
        return obs, self._add_info(info)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        if terminated or truncated:
            self._add_info(info)
            if self._counting:
                self._counting = False
                self._end_episode(bool(info.get("goal_reached", False)))
        return obs, reward, terminated, truncated, info

    def _add_info(self, info: dict[str, Any]) -> dict[str, Any]:
        info["curriculum_level"] = self.level
        if self._difficulty is not None:
            info["curriculum_difficulty"] = self._difficulty
        return info

    def _end_episode(self, success: bool) -> None:
        """Record one episode at the current level; promote or demote on a full window."""
        self._results.append(success)
        if len(self._results) < self.params.window:
            return
        rate = sum(self._results) / len(self._results)
        if rate >= self.params.promote_at and self.level < self.params.levels - 1:
            self.level += 1
            self._results.clear()
        elif self.params.demote_at is not None and rate < self.params.demote_at and self.level > 0:
            self.level -= 1
            self._results.clear()
