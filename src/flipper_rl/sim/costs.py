"""Safety costs of a step, for constrained RL: 1 where a safety rule is broken, 0 where it holds.

The constrained-MDP view (Altman 1999; Ray, Achiam and Amodei 2019): the reward says what to do, the
costs what must not happen, and a constrained learner keeps the expected sum of costs under a limit
instead of trading it against the reward at a fixed weight. The env reports the terms as
``info["cost_<term>"]`` and their sum as ``info["cost"]`` on every step, whatever the reward:

- ``tip``: the chair tipped over (the episode's flip).
- ``margin``: the force-angle tip-over margin (:mod:`flipper_rl.sim.stability`) held below
  ``margin_threshold_deg`` for the whole last second. The instantaneous margin dips below 0 at every
  pivot over a nosing and every drop onto the tracks; held for a second it separates a chair that is
  going over from one that is pivoting.
- ``seat``: the seat more than ``seat_limit_deg`` from level (a passenger slides, or is thrown).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from flipper_rl.validation import bounds, validate_fields

COST_TERMS = ("tip", "margin", "seat")
"""Cost terms, in the order the env reports them as ``info["cost_<term>"]``."""


@dataclass(frozen=True)
class SafetyCosts:
    """The thresholds of the cost terms.

    Attributes:
        margin_threshold_deg: A sustained margin below this costs (deg), -90 to 90.
        seat_limit_deg: A seat further than this from level costs (deg), 0 to 90.
    """

    margin_threshold_deg: float = field(default=5.0, metadata=bounds(ge=-90.0, le=90.0))
    seat_limit_deg: float = field(default=15.0, metadata=bounds(ge=0.0, le=90.0))

    def __post_init__(self) -> None:
        validate_fields(self)

    def terms(self, flipped: bool, sustained_margin_rad: float | None, seat_from_level_rad: float) -> dict[str, float]:
        """The step's cost terms.

        Args:
            flipped: The chair tipped over this step.
            sustained_margin_rad: The best margin of the last second (None before a second has passed;
                -inf while airborne, which counts: no support at all).
            seat_from_level_rad: The seat's pitch from level.
        """
        margin = sustained_margin_rad is not None and sustained_margin_rad < np.radians(self.margin_threshold_deg)
        return {"tip": float(flipped), "margin": float(margin),
                "seat": float(abs(seat_from_level_rad) > np.radians(self.seat_limit_deg))}
